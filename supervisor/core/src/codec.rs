//! Between the wire (schemas) and the libraries (sim, agent): conversions, and
//! the validation every received sample goes through. A sample that fails is
//! dropped and counted ([`Rejects`]), never trusted.

use imarl_agent::{PolicyUpdate, THETA_LEN};
use imarl_schemas::{GoalKind, PolicyUpdateMsg, RobotMask, WireGoal, PHI_BLOCK};
use imarl_sim::{Goal, HumanId, Pos, RobotId, RobotSet, Scene, TargetId};

const _: () = assert!(THETA_LEN == imarl_schemas::THETA_LEN);
const _: () = assert!(imarl_sim::MAX_ROBOTS == imarl_schemas::MAX_ROBOTS);

/// Why a received sample was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// A robot id outside the run's robots.
    Robot,
    /// A NaN or infinite number, or a coordinate far outside the map.
    Number,
    /// A tick that goes backwards, or an epoch from the past.
    Tick,
    /// A count larger than the array, an unknown kind, a wrong goal.
    Field,
}

/// Counts of dropped samples by reason (reported in logs and the summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rejects {
    /// Robot ids out of range.
    pub robot: u64,
    /// Non-finite or out-of-map numbers.
    pub number: u64,
    /// Ticks going backwards.
    pub tick: u64,
    /// Malformed fields.
    pub field: u64,
}

impl Rejects {
    /// Counts one rejection.
    pub fn count(&mut self, why: Reject) {
        match why {
            Reject::Robot => self.robot += 1,
            Reject::Number => self.number += 1,
            Reject::Tick => self.tick += 1,
            Reject::Field => self.field += 1,
        }
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.robot + self.number + self.tick + self.field
    }
}

/// The latest tick a sample may carry: 2⁴⁸ ticks are thousands of years of
/// any run, and every tick below it leaves room for `tick + window`
/// arithmetic; beyond it a tick was forged or corrupted.
pub const MAX_TICK: u64 = 1 << 48;

/// The largest |reward| a call may carry: an entry pays ±1 shared among the
/// robots it pays, so only a forged reward comes near it.
pub const MAX_REWARD: f32 = 1e3;

/// A position from the wire: finite and within a margin of the map.
pub fn position(scene: &Scene, x: f32, y: f32) -> Result<Pos, Reject> {
    let margin = 1_000.0;
    let ok = x.is_finite()
        && y.is_finite()
        && x > -margin
        && y > -margin
        && x < scene.width + margin
        && y < scene.height + margin;
    ok.then(|| Pos::new(x, y)).ok_or(Reject::Number)
}

/// A robot id from the wire, checked against the run's robot count.
pub fn robot(id: u32, robots: usize) -> Result<RobotId, Reject> {
    ((id as usize) < robots)
        .then_some(RobotId(id as u16))
        .ok_or(Reject::Robot)
}

/// A goal to the wire.
pub fn goal_to_wire(goal: Option<Goal>) -> WireGoal {
    match goal {
        None => WireGoal {
            kind: GoalKind::None.wire(),
            id: 0,
        },
        Some(Goal::Monitor(t)) => WireGoal {
            kind: GoalKind::Monitor.wire(),
            id: t.0 as u32,
        },
        Some(Goal::Track(h)) => WireGoal {
            kind: GoalKind::Track.wire(),
            id: h.0,
        },
    }
}

/// A goal from the wire, checked against the scene's targets.
pub fn goal_from_wire(scene: &Scene, goal: WireGoal) -> Result<Option<Goal>, Reject> {
    match GoalKind::from_wire(goal.kind).ok_or(Reject::Field)? {
        GoalKind::None => Ok(None),
        GoalKind::Monitor if (goal.id as usize) < scene.targets.len() => {
            Ok(Some(Goal::Monitor(TargetId(goal.id as u16))))
        }
        GoalKind::Track => Ok(Some(Goal::Track(HumanId(goal.id)))),
        GoalKind::Monitor => Err(Reject::Field),
    }
}

/// A robot set from the wire: no robot beyond the run's.
pub fn robot_set(mask: RobotMask, robots: usize) -> Result<RobotSet, Reject> {
    let set = RobotSet::from_words(mask);
    let team = u128::MAX
        .checked_shr(128 - robots.min(128) as u32)
        .unwrap_or(0);
    (set.0 & !team == 0).then_some(set).ok_or(Reject::Robot)
}

/// A tick from the wire: at most [`MAX_TICK`].
pub fn tick(tick: u64) -> Result<u64, Reject> {
    (tick <= MAX_TICK).then_some(tick).ok_or(Reject::Tick)
}

/// An agent's report, validated ([`report_from_wire`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    /// An agent (process `pid`) takes over `robot`.
    Join {
        /// The robot.
        robot: RobotId,
        /// The agent's process.
        pid: u32,
    },
    /// It decided.
    Decided {
        /// The robot.
        robot: RobotId,
        /// The agent's process.
        pid: u32,
        /// Simulator epoch it decided in.
        epoch: u32,
        /// The tick decided at.
        tick: u64,
        /// The goal (`None`: a goal the scene does not have).
        goal: Option<Goal>,
        /// Its next decision tick.
        next_decision_tick: u64,
        /// Policy updates published with it (0 or 1).
        updates: usize,
    },
    /// It leaves cleanly.
    Leave {
        /// The robot.
        robot: RobotId,
        /// The agent's process.
        pid: u32,
    },
}

/// An agent's report from the wire: this schema, a robot of the run, a kind
/// it knows, a process id, a decision tick within [`MAX_TICK`]. A decision naming no
/// goal of the scene keeps `goal: None` (its robot is then not waited for).
pub fn report_from_wire(
    r: &imarl_schemas::AgentReport,
    robots: usize,
    scene: &Scene,
) -> Result<Report, Reject> {
    use imarl_schemas::ReportKind;
    let robot = robot(r.robot, robots)?;
    if r.schema != imarl_schemas::SCHEMA_VERSION || r.pid == 0 {
        return Err(Reject::Field);
    }
    let pid = r.pid;
    match ReportKind::from_wire(r.kind).ok_or(Reject::Field)? {
        ReportKind::Join => Ok(Report::Join { robot, pid }),
        ReportKind::Leave => Ok(Report::Leave { robot, pid }),
        ReportKind::Decided => {
            if r.updates > 1 {
                return Err(Reject::Field);
            }
            Ok(Report::Decided {
                robot,
                pid,
                epoch: r.epoch,
                tick: tick(r.tick)?,
                goal: goal_from_wire(scene, r.goal).ok().flatten(),
                // Any tick: an agent that keeps its goal for ever sends u64::MAX.
                next_decision_tick: r.next_decision_tick,
                updates: r.updates as usize,
            })
        }
    }
}

/// The simulator's status from the wire: of this run's robots, a flag that
/// is 0 or 1, a tick within [`MAX_TICK`] (the supervisor's watermark).
pub fn status_check(s: &imarl_schemas::Status, robots: usize) -> Result<(), Reject> {
    if s.robots as usize != robots {
        return Err(Reject::Robot);
    }
    robot_set(s.live, robots)?;
    if s.finished > 1 {
        return Err(Reject::Field);
    }
    tick(s.tick)?;
    Ok(())
}

/// Where own-goal type `k`'s entries of φ sit in θ.
fn block_index(k: usize, i: usize) -> usize {
    (i / 8) * 32 + k * 8 + (i % 8)
}

/// A policy update to the wire: only the rows of its own-goal type travel.
pub fn update_to_wire(update: &PolicyUpdate, epoch: u32) -> PolicyUpdateMsg {
    let k = own_type(&update.phi);
    let mut phi = [0.0f32; PHI_BLOCK];
    for (i, v) in phi.iter_mut().enumerate() {
        *v = update.phi[block_index(k, i)];
    }
    PolicyUpdateMsg {
        tick: update.tick,
        robot: update.robot.0 as u32,
        epoch,
        alpha_delta: update.alpha_delta,
        beta_delta: update.beta_delta,
        own_type: k as u32,
        reserved: 0,
        phi,
    }
}

/// The own-goal type of a φ: the one whose self entry is set (φ[self][k][k] = 1).
fn own_type(phi: &[f32; THETA_LEN]) -> usize {
    (0..4).find(|&k| phi[k * 8 + k] != 0.0).unwrap_or(0)
}

/// The largest |α·δ| or |β·δ| a learning step may carry: step sizes are at
/// most 1 and rewards ±1, so only a diverged or forged step comes near it.
pub const MAX_STEP: f32 = 1e3;

/// The largest φ entry: a sum of intent probabilities over the agents of one
/// type (at most 128 robots, and far fewer humans alive at once).
pub const MAX_PHI: f32 = 4096.0;

/// A policy update from the wire, validated: robot in range, numbers finite
/// and bounded, φ shaped as an agent makes it.
pub fn update_from_wire(msg: &PolicyUpdateMsg, robots: usize) -> Result<PolicyUpdate, Reject> {
    let robot = robot(msg.robot, robots)?;
    if msg.own_type >= 4 {
        return Err(Reject::Field);
    }
    let finite = msg.alpha_delta.is_finite()
        && msg.beta_delta.is_finite()
        && msg.alpha_delta.abs() <= MAX_STEP
        && msg.beta_delta.abs() <= MAX_STEP
        // A range check also refuses NaN and infinities.
        && msg.phi.iter().all(|v| (0.0..=MAX_PHI).contains(v));
    if !finite {
        return Err(Reject::Number);
    }
    let k = msg.own_type as usize;
    // φ's own part is the one-hot of the own goal type (eq. 5): a sample
    // without it was not made by an agent.
    let own_part = (0..8).all(|l| msg.phi[l] == if l == k { 1.0 } else { 0.0 });
    if !own_part {
        return Err(Reject::Field);
    }
    let mut phi = [0.0f32; THETA_LEN];
    for (i, v) in msg.phi.iter().enumerate() {
        phi[block_index(k, i)] = *v;
    }
    Ok(PolicyUpdate {
        tick: msg.tick,
        robot,
        alpha_delta: msg.alpha_delta,
        beta_delta: msg.beta_delta,
        phi,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_update_survives_the_wire() {
        let mut phi = [0.0f32; THETA_LEN];
        let k = 2;
        phi[k * 8 + k] = 1.0; // self
        phi[32 + k * 8 + 5] = 0.25; // robot, same crossroad... any slot
        phi[64 + k * 8 + 1] = 0.5; // human
        let update = PolicyUpdate {
            tick: 7,
            robot: RobotId(1),
            alpha_delta: 0.01,
            beta_delta: -0.02,
            phi,
        };
        let back = update_from_wire(&update_to_wire(&update, 0), 3).unwrap();
        assert_eq!(back, update);
    }

    #[test]
    fn hostile_reports_are_rejected_by_reason() {
        let scene = Scene::builtin("training").unwrap();
        let ok = imarl_schemas::AgentReport {
            schema: imarl_schemas::SCHEMA_VERSION,
            kind: imarl_schemas::ReportKind::Decided.wire(),
            robot: 2,
            pid: 7,
            goal: WireGoal {
                kind: GoalKind::Monitor.wire(),
                id: 0,
            },
            next_decision_tick: u64::MAX, // keeps its goal for ever: valid
            ..Default::default()
        };
        assert!(report_from_wire(&ok, 3, &scene).is_ok());
        let bad = |r: imarl_schemas::AgentReport| report_from_wire(&r, 3, &scene).unwrap_err();
        assert_eq!(
            bad(imarl_schemas::AgentReport { robot: 3, ..ok }),
            Reject::Robot
        );
        assert_eq!(
            bad(imarl_schemas::AgentReport { schema: 2, ..ok }),
            Reject::Field
        );
        assert_eq!(
            bad(imarl_schemas::AgentReport { pid: 0, ..ok }),
            Reject::Field
        );
        assert_eq!(
            bad(imarl_schemas::AgentReport { kind: 9, ..ok }),
            Reject::Field
        );
        assert_eq!(
            bad(imarl_schemas::AgentReport { updates: 2, ..ok }),
            Reject::Field
        );
        assert_eq!(
            bad(imarl_schemas::AgentReport {
                tick: u64::MAX,
                ..ok
            }),
            Reject::Tick
        );
        let unknown = WireGoal {
            kind: GoalKind::Monitor.wire(),
            id: 999,
        };
        match report_from_wire(
            &imarl_schemas::AgentReport {
                goal: unknown,
                ..ok
            },
            3,
            &scene,
        ) {
            Ok(Report::Decided { goal: None, .. }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn garbage_updates_are_rejected() {
        let mut msg = PolicyUpdateMsg {
            robot: 9,
            ..PolicyUpdateMsg::default()
        };
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Robot));
        msg.robot = 0;
        msg.alpha_delta = f32::NAN;
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Number));
        msg.alpha_delta = 0.0;
        msg.own_type = 7;
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Field));
        // Well-typed but not made by an agent: no one-hot own part, or
        // a step or φ no learning step can have.
        msg.own_type = 1;
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Field));
        msg.phi[1] = 1.0;
        assert!(update_from_wire(&msg, 3).is_ok());
        msg.alpha_delta = 1e20;
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Number));
        msg.alpha_delta = 0.01;
        msg.phi[9] = -0.5;
        assert_eq!(update_from_wire(&msg, 3), Err(Reject::Number));
    }
}

#[cfg(test)]
mod fuzz {
    //! Random bytes as messages: validation never panics and never lets a
    //! non-finite number or an out-of-range id through.
    use super::*;
    use proptest::prelude::*;

    fn from_bytes<T: Copy + Default>(bytes: &[u8]) -> T {
        let mut value = T::default();
        let size = std::mem::size_of::<T>();
        // SAFETY: every message is #[repr(C)] plain data made of integers and
        // floats, for which any bit pattern is a valid value.
        unsafe {
            let dst = std::slice::from_raw_parts_mut(&mut value as *mut T as *mut u8, size);
            for (d, s) in dst.iter_mut().zip(bytes.iter().cycle()) {
                *d = *s;
            }
        }
        value
    }

    /// `value` with the bytes at `(offset % size)` overwritten.
    fn mutated<T: Copy>(mut value: T, edits: &[(usize, u8)]) -> T {
        let size = std::mem::size_of::<T>();
        // SAFETY: as in `from_bytes`.
        unsafe {
            let bytes = std::slice::from_raw_parts_mut(&mut value as *mut T as *mut u8, size);
            for &(at, b) in edits {
                bytes[at % size] = b;
            }
        }
        value
    }

    proptest! {
        #[test]
        fn random_updates_are_validated(bytes in proptest::collection::vec(any::<u8>(), 1..512)) {
            let msg: PolicyUpdateMsg = from_bytes(&bytes);
            if let Ok(u) = update_from_wire(&msg, 3) {
                prop_assert!(u.robot.0 < 3);
                prop_assert!(u.alpha_delta.is_finite() && u.beta_delta.is_finite());
                prop_assert!(u.phi.iter().all(|v| v.is_finite()));
            }
        }

        /// Agent reports as the simulator reads them, and what a valid one
        /// does to a real town (no IPC: the pure part of `nodes::sim`).
        #[test]
        fn random_reports_are_validated_and_never_panic_the_town(
            bytes in proptest::collection::vec(any::<u8>(), 1..64),
            edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..4),
        ) {
            let scene = std::sync::Arc::new(Scene::builtin("training").unwrap());
            let mut town = crate::town::Town::new(
                scene.clone(), 1, 3, 16, crate::town::EndRule {
                    stop: crate::town::StopAt::Ticks(100),
                    stall_ticks: crate::town::DEFAULT_STALL_TICKS,
                });
            // Random bytes, and a valid decision with a few bytes overwritten.
            let valid = imarl_schemas::AgentReport {
                schema: imarl_schemas::SCHEMA_VERSION,
                kind: imarl_schemas::ReportKind::Decided.wire(),
                robot: 1,
                pid: 7,
                goal: WireGoal {
                    kind: GoalKind::Track.wire(),
                    id: 3,
                },
                ..Default::default()
            };
            for report in [from_bytes(&bytes), mutated(valid, &edits)] {
                match report_from_wire(&report, 3, &scene) {
                    Ok(Report::Decided { robot, goal, next_decision_tick, updates, tick, .. }) => {
                        prop_assert!(robot.index() < 3 && updates <= 1 && tick <= MAX_TICK);
                        if let Some(goal) = goal {
                            town.decided(robot, goal, next_decision_tick, updates);
                        }
                        town.advance();
                    }
                    Ok(Report::Join { robot, pid } | Report::Leave { robot, pid }) => {
                        prop_assert!(robot.index() < 3 && pid != 0);
                        town.join(robot);
                    }
                    Err(_) => {}
                }
            }
        }

        #[test]
        fn random_statuses_are_validated(bytes in proptest::collection::vec(any::<u8>(), 1..64)) {
            let status: imarl_schemas::Status = from_bytes(&bytes);
            if status_check(&status, 3).is_ok() {
                prop_assert!(status.robots == 3 && RobotSet::from_words(status.live).0 >> 3 == 0 && status.tick <= MAX_TICK);
            }
        }

        #[test]
        fn random_goals_and_positions_are_validated(kind in any::<u32>(), id in any::<u32>(), x in any::<f32>(), y in any::<f32>()) {
            let scene = Scene::builtin("training").unwrap();
            if let Ok(Some(Goal::Monitor(t))) = goal_from_wire(&scene, WireGoal { kind, id }) {
                prop_assert!(t.index() < scene.targets.len());
            }
            if let Ok(p) = position(&scene, x, y) {
                prop_assert!(p.x.is_finite() && p.y.is_finite());
            }
            let _ = robot(id, 3);
        }
    }
}
