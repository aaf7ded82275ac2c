//! Hostile samples through the agent process's inbox and on into a real
//! agent: random bytes, valid samples with random bytes overwritten, and the
//! named edge cases. Nothing panics, every sample is either taken or counted
//! (rejected, or stale), and what is taken is within the run.

use super::*;
use imarl_agent::AgentConfig;
use imarl_schemas::{HumanSeen, RobotPose, SharedSighting};
use proptest::prelude::*;

const ROBOTS: usize = 3;
const ME: RobotId = RobotId(1);
const PID: u32 = 4242;

fn scene() -> Arc<Scene> {
    Arc::new(Scene::builtin("training").unwrap())
}

fn inbox() -> Inbox {
    Inbox::new(ME, ROBOTS, scene(), 16)
}

fn agent() -> Agent {
    Agent::new(
        ME,
        scene(),
        AgentConfig::training(imarl_agent::PolicyKind::Intent),
        7,
    )
}

/// A value of a wire type from bytes (repeated to its size).
fn from_bytes<T: Copy + Default>(bytes: &[u8]) -> T {
    let mut value = T::default();
    let size = std::mem::size_of::<T>();
    // SAFETY: every message read here is #[repr(C)] plain data made only of
    // integers and floats (no bool, enum or padding), for which any bit
    // pattern is a valid value.
    unsafe {
        let dst = std::slice::from_raw_parts_mut(&mut value as *mut T as *mut u8, size);
        for (d, s) in dst.iter_mut().zip(bytes.iter().cycle()) {
            *d = *s;
        }
    }
    value
}

fn frame(epoch: u32, tick: u64) -> Frame {
    let mut f = Frame {
        epoch,
        tick,
        count: ROBOTS as u32,
        ..Frame::default()
    };
    for (r, pose) in f.robots.iter_mut().enumerate().take(ROBOTS) {
        *pose = RobotPose {
            robot: r as u16,
            present: 1,
            x: 100.0 + r as f32,
            y: 100.0,
        };
    }
    f
}

fn camera(epoch: u32, tick: u64) -> Camera {
    let mut c = Camera {
        epoch,
        tick,
        robot: ME.0 as u32,
        count: 2,
        ..Camera::default()
    };
    c.humans[0] = HumanSeen {
        human: 5,
        x: 120.0,
        y: 90.0,
    };
    c.humans[1] = HumanSeen {
        human: 6,
        x: 130.0,
        y: 95.0,
    };
    c
}

fn batch(epoch: u32, tick: u64, robot: u32) -> SightingBatch {
    let mut b = SightingBatch {
        epoch,
        tick,
        robot,
        count: 1,
        ..SightingBatch::default()
    };
    b.entries[0] = SharedSighting {
        human: 9,
        tick: tick.saturating_sub(1),
        x: 200.0,
        y: 150.0,
    };
    b
}

fn call(epoch: u32, tick: u64) -> AgentCall {
    AgentCall {
        epoch,
        kind: CallKind::DECIDE | CallKind::SYNC,
        tick,
        sync_with: [0b101, 0],
        deciders: [0b111, 0],
        reward: 0.5,
        rewarded: 1,
        goal_ended: 0,
        robot: ME.0 as u32,
        owner: PID,
        iterations: 3,
    }
}

/// What one sample did to the inbox: taken, or counted once.
fn accounted(before: (u64, u64), inbox: &Inbox) -> u64 {
    inbox.rejects.total() + inbox.stale - before.0 - before.1
}

fn counts(inbox: &Inbox) -> (u64, u64) {
    (inbox.rejects.total(), inbox.stale)
}

/// Feeds one sample of kind `kind` and, for a call it lets through, runs the
/// agent as the process does. Returns whether the inbox took it.
fn feed(inbox: &mut Inbox, agent: &mut Agent, kind: u8, bytes: &[u8]) -> bool {
    let before = counts(inbox);
    let staged = (inbox.frames.len(), inbox.cameras.len(), inbox.batches.len());
    let taken = match kind % 5 {
        0 => {
            inbox.frame(&from_bytes::<Frame>(bytes));
            inbox.frames.len() > staged.0
        }
        1 => {
            inbox.camera(&from_bytes::<Camera>(bytes));
            inbox.cameras.len() > staged.1
        }
        2 => {
            let b: SightingBatch = from_bytes(bytes);
            inbox.batch(&b);
            if b.robot == ME.0 as u32 {
                return false; // its own batch back: neither taken nor counted
            }
            inbox.batches.len() > staged.2
        }
        3 => match inbox.update(&from_bytes::<PolicyUpdateMsg>(bytes)) {
            Some(u) => {
                assert!(u.robot.index() < ROBOTS);
                assert!(u.phi.iter().all(|v| v.is_finite()));
                agent.receive_update(u);
                true
            }
            None => false,
        },
        _ => handle(inbox, agent, &from_bytes::<AgentCall>(bytes)),
    };
    assert_eq!(
        accounted(before, inbox),
        u64::from(!taken),
        "a sample is taken or counted once"
    );
    taken
}

/// What the process does with a call.
fn handle(inbox: &mut Inbox, agent: &mut Agent, c: &AgentCall) -> bool {
    match inbox.call(c, PID) {
        Verdict::Handle { call, new_epoch } => {
            assert!(call.tick <= codec::MAX_TICK);
            for set in [call.deciders, call.sync_with] {
                assert_eq!(RobotSet::from_words(set).0 >> ROBOTS, 0);
            }
            if new_epoch {
                agent.reset_history();
            }
            inbox.ingest(call.tick, agent);
            if call.rewarded != 0 {
                assert!(call.reward.is_finite());
                agent.receive_reward(call.tick, call.reward);
            }
            let mut unshared = Vec::new();
            agent.take_unshared(call.tick, &mut unshared);
            let mut from = RobotSet::from_words(call.sync_with);
            from.remove(ME);
            inbox.batches_at(call.tick, from, agent);
            if call.kind.contains(CallKind::DECIDE) {
                let d = agent.decide(call.tick);
                assert!(d.update.is_none_or(|u| u.phi.iter().all(|v| v.is_finite())));
            }
            true
        }
        Verdict::Stop | Verdict::TakenOver(_) => true,
        Verdict::Drop => false,
    }
}

/// A valid run's first samples, so random ones meet a live inbox.
fn primed() -> (Inbox, Agent) {
    let (mut inbox, mut agent) = (inbox(), agent());
    inbox.frame(&frame(0, 0));
    inbox.camera(&camera(0, 0));
    assert!(handle(&mut inbox, &mut agent, &call(0, 0)));
    inbox.frame(&frame(0, 10));
    inbox.batch(&batch(0, 10, 0));
    assert_eq!(counts(&inbox), (0, 0));
    (inbox, agent)
}

fn valid_bytes(kind: u8) -> Vec<u8> {
    fn raw<T: Copy>(v: T) -> Vec<u8> {
        // SAFETY: reading the bytes of plain data without padding.
        unsafe {
            std::slice::from_raw_parts(&v as *const T as *const u8, std::mem::size_of::<T>())
                .to_vec()
        }
    }
    match kind % 5 {
        0 => raw(frame(0, 11)),
        1 => raw(camera(0, 11)),
        2 => raw(batch(0, 11, 2)),
        3 => {
            let mut m = PolicyUpdateMsg {
                tick: 10,
                robot: 2,
                own_type: 1,
                alpha_delta: 0.01,
                ..PolicyUpdateMsg::default()
            };
            m.phi[1] = 1.0;
            raw(m)
        }
        _ => raw(call(0, 10)),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Random bytes as every message the agent process reads.
    #[test]
    fn random_bytes_of_every_message_are_taken_or_counted(
        samples in proptest::collection::vec(
            (any::<u8>(), proptest::collection::vec(any::<u8>(), 1..64)), 1..24)
    ) {
        let (mut inbox, mut agent) = primed();
        for (kind, bytes) in &samples {
            feed(&mut inbox, &mut agent, *kind, bytes);
        }
    }

    /// Valid samples with a few bytes overwritten: they reach the deeper
    /// checks (robot sets, epochs, ticks, NaN in one field) that random
    /// bytes rarely pass the first check to meet.
    #[test]
    fn valid_samples_with_random_bytes_overwritten_are_taken_or_counted(
        samples in proptest::collection::vec(
            (any::<u8>(), proptest::collection::vec((any::<usize>(), any::<u8>()), 1..4)), 1..24)
    ) {
        let (mut inbox, mut agent) = primed();
        for (kind, edits) in &samples {
            let mut bytes = valid_bytes(*kind);
            for &(at, b) in edits {
                let n = bytes.len();
                bytes[at % n] = b;
            }
            feed(&mut inbox, &mut agent, *kind, &bytes);
        }
    }

    /// Every field of a call from arbitrary values, NaN and infinities included.
    #[test]
    fn calls_of_arbitrary_fields_never_panic_the_agent(
        epoch in prop_oneof![Just(0u32), Just(1), any::<u32>()],
        kind in any::<u32>().prop_map(CallKind::from_bits),
        tick in prop_oneof![0u64..64, Just(u64::MAX), Just(codec::MAX_TICK), any::<u64>()],
        sets in (any::<u64>(), any::<u64>(), any::<u64>()),
        reward in prop_oneof![any::<f32>(), Just(f32::NAN), Just(f32::INFINITY), Just(f32::MAX)],
        flags in (0u32..3, 0u32..3),
        owner in prop_oneof![Just(0u32), Just(PID), any::<u32>()],
    ) {
        let (mut inbox, mut agent) = primed();
        let c = AgentCall {
            epoch, kind, tick,
            sync_with: [sets.0 & if sets.0 % 2 == 0 { 0b111 } else { u64::MAX }, 0],
            deciders: [
                sets.1 & if sets.1 % 2 == 0 { 0b111 } else { u64::MAX },
                if sets.1 % 4 == 1 { sets.2 } else { 0 },
            ],
            reward, rewarded: flags.0, goal_ended: flags.1,
            robot: ME.0 as u32, owner, iterations: 0,
        };
        let before = counts(&inbox);
        let taken = handle(&mut inbox, &mut agent, &c);
        prop_assert_eq!(accounted(before, &inbox), u64::from(!taken));
    }
}

#[test]
fn a_decider_beyond_the_team_is_rejected_not_a_panic() {
    let (mut inbox, mut agent) = primed();
    for bit in [ROBOTS as u32, 63, 64, 127] {
        let (word, bit) = (bit as usize / 64, bit % 64);
        let mut c = call(0, 10);
        c.deciders[word] |= 1 << bit;
        assert!(!handle(&mut inbox, &mut agent, &c));
        let mut c = call(0, 10);
        c.sync_with[word] |= 1 << bit;
        assert!(!handle(&mut inbox, &mut agent, &c));
    }
    assert_eq!(inbox.rejects.robot, 8);
    assert!(handle(&mut inbox, &mut agent, &call(0, 10)));
}

#[test]
fn counts_beyond_the_arrays_are_rejected() {
    let mut inbox = inbox();
    let mut f = frame(0, 0);
    f.count = imarl_schemas::MAX_ROBOTS as u32 + 1;
    inbox.frame(&f);
    let mut c = camera(0, 0);
    c.count = u32::MAX;
    inbox.camera(&c);
    let mut b = batch(0, 0, 0);
    b.count = imarl_schemas::MAX_SHARED as u32 + 1;
    inbox.batch(&b);
    assert_eq!(inbox.rejects.field, 3);
    assert!(inbox.frames.is_empty() && inbox.cameras.is_empty() && inbox.batches.is_empty());
}

#[test]
fn non_finite_numbers_are_rejected_whole_samples() {
    let mut inbox = inbox();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e9] {
        let mut f = frame(0, 0);
        f.robots[2].y = bad;
        inbox.frame(&f);
        let mut c = camera(0, 0);
        c.humans[1].x = bad;
        inbox.camera(&c);
        let mut b = batch(0, 0, 0);
        b.entries[0].y = bad;
        inbox.batch(&b);
    }
    assert_eq!(inbox.rejects.number, 12);
    assert!(inbox.frames.is_empty() && inbox.cameras.is_empty() && inbox.batches.is_empty());
    let (mut inbox, mut agent) = primed();
    for bad in [f32::NAN, f32::INFINITY, 1e4] {
        let mut c = call(0, 10);
        c.reward = bad;
        assert!(!handle(&mut inbox, &mut agent, &c));
    }
    assert_eq!(inbox.rejects.number, 3);
}

#[test]
fn robots_out_of_range_duplicated_or_not_this_one_are_rejected() {
    let mut inbox = inbox();
    let mut f = frame(0, 0);
    f.robots[1].robot = ROBOTS as u16;
    inbox.frame(&f);
    let mut f = frame(0, 0);
    f.robots[1].robot = 0; // robot 0 twice
    inbox.frame(&f);
    let mut f = frame(0, 0);
    f.robots[0].present = 2;
    inbox.frame(&f);
    let mut c = camera(0, 0);
    c.robot = 0; // another robot's camera
    inbox.camera(&c);
    inbox.batch(&batch(0, 0, 99));
    let mut c = call(0, 0);
    c.robot = 2;
    assert_eq!(inbox.call(&c, PID), Verdict::Drop);
    assert_eq!(inbox.rejects.robot, 4);
    assert_eq!(inbox.rejects.field, 2);
}

#[test]
fn ticks_far_ahead_or_going_back_are_rejected() {
    let (mut inbox, mut agent) = primed();
    // The newest frame is tick 10: a call beyond it was not sent by the simulator.
    assert!(!handle(&mut inbox, &mut agent, &call(0, 11)));
    assert!(!handle(&mut inbox, &mut agent, &call(0, u64::MAX)));
    let mut f = frame(0, u64::MAX);
    f.count = 0;
    inbox.frame(&f);
    assert!(handle(&mut inbox, &mut agent, &call(0, 10)));
    // Calls never go back within an epoch.
    assert!(!handle(&mut inbox, &mut agent, &call(0, 9)));
    let mut b = batch(0, 12, 0);
    b.entries[0].tick = 13; // a sighting after its batch
    inbox.batch(&b);
    assert_eq!(inbox.rejects.tick, 5);
    // The same tick again is an amended call (a sharer died): taken.
    assert!(handle(&mut inbox, &mut agent, &call(0, 10)));
}

#[test]
fn an_epoch_ahead_is_followed_only_once_its_frames_came() {
    let (mut inbox, mut agent) = primed();
    // A forged epoch: no frame of it, so the agent does not leave its simulator.
    for epoch in [1, 7, u32::MAX] {
        assert!(!handle(&mut inbox, &mut agent, &call(epoch, 0)));
    }
    assert_eq!(inbox.epoch, 0);
    // A restarted simulator: its frames first, then its calls (ticks go back).
    inbox.frame(&frame(1, 4));
    inbox.camera(&camera(1, 4));
    match inbox.call(&call(1, 4), PID) {
        Verdict::Handle { new_epoch, .. } => assert!(new_epoch),
        other => panic!("{other:?}"),
    }
    assert_eq!(inbox.epoch, 1);
    assert_eq!(inbox.cameras.len(), 1, "the new epoch's camera is kept");
    // The old simulator's late samples are stale, not invalid.
    let before = inbox.rejects.total();
    inbox.frame(&frame(0, 11));
    assert_eq!(inbox.call(&call(0, 10), PID), Verdict::Drop);
    assert_eq!(inbox.rejects.total(), before);
}

#[test]
fn a_forged_stop_or_take_over_does_not_end_the_agent() {
    let (mut inbox, _) = primed();
    let mut stop = call(0, 50);
    stop.kind = CallKind::STOP;
    assert_eq!(
        inbox.call(&stop, PID),
        Verdict::Drop,
        "beyond the newest frame"
    );
    stop.kind = CallKind::STOP | CallKind::from_bits(1 << 9);
    stop.tick = 10;
    assert_eq!(inbox.call(&stop, PID), Verdict::Drop, "an unknown kind bit");
    let mut other = call(7, 10);
    other.owner = 99;
    assert_eq!(
        inbox.call(&other, PID),
        Verdict::Drop,
        "an epoch without frames"
    );
    stop.kind = CallKind::STOP;
    assert_eq!(inbox.call(&stop, PID), Verdict::Stop);
}

#[test]
fn forged_epochs_cannot_stage_without_bound() {
    let mut inbox = inbox();
    for epoch in 1..100 {
        inbox.frame(&frame(epoch, 0));
        inbox.camera(&camera(epoch, 0));
    }
    assert!(inbox.newest_frame.len() <= EPOCHS_AHEAD);
    assert!(inbox.frames.len() <= EPOCHS_AHEAD && inbox.cameras.len() <= EPOCHS_AHEAD);
}

#[test]
fn a_restarted_simulators_call_ends_a_wait_instead_of_being_lost() {
    let (mut inbox, _) = primed();
    // Deciding at tick 10 of epoch 0, waiting for a teammate's batch.
    let mut amended = call(0, 10);
    amended.sync_with = [0b001, 0];
    assert_eq!(
        inbox.call_while_deciding(&amended, PID, 10),
        Interim::Amend(amended)
    );
    // The simulator died; its successor publishes a frame, then calls.
    inbox.frame(&frame(1, 4));
    match inbox.call_while_deciding(&call(1, 4), PID, 10) {
        Interim::Abandon(Verdict::Handle { call, new_epoch }) => {
            assert!(new_epoch);
            assert_eq!((call.epoch, call.tick), (1, 4));
        }
        other => panic!("the new epoch's call must end the wait: {other:?}"),
    }
    assert_eq!(inbox.epoch, 1);
    let mut stop = call(1, 4);
    stop.kind = CallKind::STOP;
    assert_eq!(
        inbox.call_while_deciding(&stop, PID, 4),
        Interim::Abandon(Verdict::Stop)
    );
}

#[test]
fn a_decide_call_repeated_after_the_decision_is_dropped_as_stale() {
    let (mut inbox, _) = primed();
    assert!(matches!(
        inbox.call(&call(0, 10), PID),
        Verdict::Handle { .. }
    ));
    inbox.decided(10);
    let before = counts(&inbox);
    // Amended after the decision had left: deciding twice would apply the
    // tick's update twice everywhere.
    assert_eq!(inbox.call(&call(0, 10), PID), Verdict::Drop);
    assert_eq!(
        counts(&inbox),
        (before.0, before.1 + 1),
        "stale, not invalid"
    );
    let mut stop = call(0, 10);
    stop.kind = CallKind::STOP;
    assert_eq!(
        inbox.call(&stop, PID),
        Verdict::Stop,
        "a stop at that tick still stops"
    );
}
