//! The simulator process: the world's clock. It publishes every tick's frame
//! and cameras without waking anyone, and at decision ticks calls the agents
//! the lockstep schedule names, then (lockstep) sleeps until every decider has
//! reported. It writes the reward ledger, the goal timeline and snapshots.

use crate::tap::{OpenTap, Tap};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use imarl_core::codec::{self, Rejects};
use imarl_core::errors::bad_input;
use imarl_core::lateness::Lateness;
use imarl_core::lockstep::Calls;
use imarl_core::report::{GoalLog, LedgerWriter, WorldEnd};
use imarl_core::spec::{write_json, Clock, RunSpec};
use imarl_core::team_wait::{Gate, TeamWait};
use imarl_core::town::{Town, TownSnapshot};
use imarl_ipc::lifeline;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, Svc};
use imarl_schemas::{
    services, AgentCall, AgentReport, CallKind, Camera, Control, ControlKind, Frame, HumanSeen,
    RobotPose, Status, MAX_SEEN, SCHEMA_VERSION,
};
use imarl_sim::{RobotId, RobotSet, Scene};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// The simulator's snapshot file: the town plus its incarnation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SimSnapshot {
    /// Incarnation that wrote it.
    pub epoch: u32,
    /// The town.
    pub town: TownSnapshot,
    /// Realtime runs: how late the ticks up to this snapshot started, so a
    /// restarted simulator's summary counts every incarnation's.
    #[serde(default)]
    pub lateness: Lateness,
}

/// Where the simulator keeps its latest snapshot.
pub fn snapshot_path(dir: &Path) -> PathBuf {
    dir.join("sim.snapshot.json")
}

struct Ports {
    frame: Publisher<Svc, Frame, ()>,
    cameras: Vec<Publisher<Svc, Camera, ()>>,
    calls: Vec<Publisher<Svc, AgentCall, ()>>,
    wakes: Vec<Notifier<Svc>>,
    reports: Subscriber<Svc, AgentReport, ()>,
    control: Subscriber<Svc, Control, ()>,
    status: Publisher<Svc, Status, ()>,
    /// Viewers and recorders (EVALUATION SIDE: no agent reads it).
    tap: Box<dyn Tap>,
}

struct Sim {
    spec: RunSpec,
    scene: Arc<Scene>,
    town: Town,
    ports: Ports,
    epoch: u32,
    owners: Vec<Option<u32>>,
    ledger: LedgerWriter,
    goals: GoalLog,
    rejects: Rejects,
    stop_requested: bool,
    /// Realtime: how late ticks started, the snapshot's on a resume.
    lateness: Lateness,
    /// When the clock started: the team was there (a resumed simulator:
    /// when it went on).
    clock_started: Instant,
}

/// Runs the simulator of the run in `dir`; `resume`: continue from its
/// snapshot; `open_tap`: its viewers' and recorders' tap.
pub fn run(dir: &Path, resume: bool, child: bool, open_tap: OpenTap) -> Result<()> {
    let spec = RunSpec::load(dir)?;
    if child && !lifeline::tie_to_parent(spec.supervisor_pid) {
        bail!("supervisor {} is gone", spec.supervisor_pid);
    }
    let _span = tracing::info_span!("sim").entered();
    let scene = Arc::new(load_scene(&spec)?);
    // The run's files first: a snapshot or ledger that cannot be resumed
    // from is refused before this process touches shared memory.
    let window = spec.window();
    let n = spec.agents;
    let resume = resume && snapshot_path(dir).exists();
    let Resumed {
        epoch,
        town,
        lateness,
        ledger,
        goals,
    } = if resume {
        let mut resumed = restore(dir, &spec, &scene)?;
        // Agents that live on keep their robots; they decide at the next tick.
        for r in 0..n {
            resumed.town.join(RobotId(r as u16));
        }
        resumed.epoch += 1;
        let tick = resumed.town.world().tick();
        info!(tick, epoch = resumed.epoch, "resumed from snapshot");
        resumed
    } else {
        // A simulator that died before its first snapshot starts over, in a
        // new epoch if agents already knew the old one.
        Resumed {
            epoch: u32::from(snapshot_path(dir).exists() || dir.join("world.json").exists()),
            town: Town::new(scene.clone(), spec.seed, n, window, spec.end_rule()),
            lateness: Lateness::default(),
            ledger: LedgerWriter::create(dir)?,
            goals: GoalLog::create(dir)?,
        }
    };
    let ipc = &spec.ipc;
    let node = ipc.node("sim")?;
    let ports = Ports {
        frame: ipc::publisher(ipc, &node, services::FRAME, qos::frame(n))?,
        cameras: (0..n)
            .map(|r| ipc::publisher(ipc, &node, &services::camera(r), qos::camera()))
            .collect::<Result<_>>()?,
        calls: (0..n)
            .map(|r| ipc::publisher(ipc, &node, &services::call(r), qos::call()))
            .collect::<Result<_>>()?,
        wakes: (0..n)
            .map(|r| ipc::notifier(ipc, &node, &services::wake(r)))
            .collect::<Result<_>>()?,
        reports: ipc::subscriber(ipc, &node, services::REPORT, qos::report(n))?,
        control: ipc::subscriber(ipc, &node, services::CONTROL, qos::control(n))?,
        status: ipc::publisher(ipc, &node, services::STATUS, qos::status(n))?,
        tap: open_tap(ipc, &node, n)?,
    };
    let listener = ipc::listener(ipc, &node, services::SIM_WAKE)?;
    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let _guard = waitset
        .attach_notification(&listener)
        .context("waitset attach")?;

    let mut sim = Sim {
        owners: vec![None; n],
        spec,
        scene,
        town,
        ports,
        epoch,
        ledger,
        goals,
        rejects: Rejects::default(),
        stop_requested: false,
        lateness,
        clock_started: Instant::now(),
    };
    sim.run(&waitset, &listener, resume)?;
    Ok(())
}

/// The scene `run.json` names; one that does not load is bad input.
pub(crate) fn load_scene(spec: &RunSpec) -> Result<Scene> {
    Scene::load(&spec.scene)
        .with_context(|| format!("scene {} named by run.json", spec.scene))
        .map_err(bad_input)
}

/// What a simulator starts from: its epoch, town and lateness, and the
/// ledger and goal timeline (on a restart, the snapshot's, the files cut
/// back to it).
struct Resumed {
    epoch: u32,
    town: Town,
    lateness: Lateness,
    ledger: LedgerWriter,
    goals: GoalLog,
}

/// Reads and checks the snapshot a restarted simulator resumes from: a
/// truncated, mistyped or inconsistent file is bad input (exit 2) naming it
/// and what is wrong, never a panic later.
fn restore(dir: &Path, spec: &RunSpec, scene: &Arc<Scene>) -> Result<Resumed> {
    let path = snapshot_path(dir);
    let name = path.display();
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read simulator snapshot {name}"))
        .map_err(bad_input)?;
    let snap: SimSnapshot = imarl_core::spec::parse_json(&path, "simulator snapshot", &text)?;
    let bad = |what: String| bad_input(anyhow!("simulator snapshot {name}: {what}"));
    if snap.epoch == u32::MAX {
        return Err(bad(format!("epoch: {}, no epoch follows it", snap.epoch)));
    }
    let slots = snap.town.world.robots.len();
    if slots != spec.agents {
        return Err(bad(format!(
            "town.world.robots: {slots} robots, the run has {}",
            spec.agents
        )));
    }
    let (epoch, lateness) = (snap.epoch, snap.lateness);
    let (ledger_len, goals_len) = (snap.town.ledger_len, snap.town.goals_len);
    if !(lateness.max_lag_ms.is_finite() && lateness.max_lag_ms >= 0.0) {
        return Err(bad(format!(
            "lateness.max_lag_ms: {}, not a duration",
            lateness.max_lag_ms
        )));
    }
    let town = Town::restore(scene.clone(), snap.town, spec.window(), spec.end_rule())
        .map_err(|e| bad(format!("town.world: {e}")))?;
    let tick = town.world().tick();
    if lateness.late_ticks > tick {
        return Err(bad(format!(
            "lateness.late_ticks: {}, more than the {tick} ticks simulated",
            lateness.late_ticks
        )));
    }
    Ok(Resumed {
        epoch,
        town,
        lateness,
        ledger: LedgerWriter::resume(dir, ledger_len)?,
        goals: GoalLog::resume(dir, goals_len)?,
    })
}

impl Sim {
    fn run(
        &mut self,
        waitset: &WaitSet<Svc>,
        listener: &Listener<Svc>,
        resume: bool,
    ) -> Result<()> {
        let lockstep = matches!(self.spec.clock, Clock::Lockstep);
        // A resumed simulator's agents live on: it goes on at once.
        if !resume {
            let n = self.spec.agents;
            let wait = if lockstep {
                TeamWait::lockstep(n)
            } else {
                TeamWait::realtime(n)
            };
            self.await_team(waitset, listener, wait)?;
        }
        self.clock_started = Instant::now();
        let tick_period = match self.spec.clock {
            Clock::Realtime { tick_hz } => Duration::from_secs_f64(1.0 / tick_hz),
            Clock::Lockstep => Duration::ZERO,
        };
        let mut next_tick_at = Instant::now();
        self.snapshot()?;
        self.publish_tick()?;
        let mut calls = self.town.calls_now();
        // Realtime: the team's first decisions are start-up too (64 agents
        // deciding at once held a loaded simulator 0.25 s at its first
        // ticks); the clock starts when they are in, or after a bounded wait.
        let mut first = !resume;
        loop {
            self.call(&calls, lockstep)?;
            if lockstep {
                self.await_decisions(waitset, listener, &calls, None)?;
            } else if std::mem::take(&mut first) {
                let until = Instant::now() + TeamWait::realtime(self.spec.agents).limit;
                self.await_decisions(waitset, listener, &calls, Some(until))?;
                next_tick_at = Instant::now();
            }
            self.write_records()?;
            let tick = self.town.world().tick();
            if tick > 0 && tick.is_multiple_of(self.spec.snapshot_every.max(1)) {
                self.snapshot()?;
            }
            if self.town.finished() || self.stop_requested {
                break;
            }
            if !lockstep {
                next_tick_at += tick_period;
                loop {
                    // Drain before looking at the time: a simulator that has
                    // fallen behind never sleeps, and must still apply
                    // decisions and hear a stop.
                    self.drain_reports(None, &mut RobotSet::EMPTY.clone())?;
                    self.drain_control(None)?;
                    let left = next_tick_at.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        break;
                    }
                    // The waitset's epoll counts whole milliseconds and
                    // rounds up, which started a 20 Hz tick 0-1 ms late every
                    // time (a third of 64-agent ticks beyond the tolerance):
                    // wait whole milliseconds on it, and sleep the last
                    // fraction of one precisely after a look at it.
                    let whole_ms = Duration::from_millis(left.as_millis() as u64);
                    let r = ipc::sleep_on(waitset, listener, whole_ms)?;
                    if matches!(r, WaitSetRunResult::TerminationRequest) {
                        self.stop_requested = true;
                    }
                    if whole_ms.is_zero() {
                        std::thread::sleep(left);
                    }
                }
                if self.stop_requested {
                    break;
                }
                // The tick starts now: how long after it was due.
                let lag = Instant::now().saturating_duration_since(next_tick_at);
                if self.lateness.tick_started(tick_period, lag) {
                    let tick = tick + 1;
                    let live = self.town.live().len();
                    debug!(
                        tick,
                        lag_ms = lag.as_secs_f64() * 1e3,
                        live,
                        "tick started late"
                    );
                }
            }
            calls = self.town.advance();
            self.publish_tick()?;
        }
        self.finish()
    }

    /// Waits until the team the run was launched with is there (lockstep:
    /// joined; realtime: joined or declared down, so that an agent killed
    /// while it starts does not hold the clock) or `wait` says to go on.
    fn await_team(
        &mut self,
        waitset: &WaitSet<Svc>,
        listener: &Listener<Svc>,
        wait: TeamWait,
    ) -> Result<()> {
        let started = Instant::now();
        let mut down = RobotSet::EMPTY;
        loop {
            // Look before sleeping, and nap briefly: an agent that joined
            // before this simulator subscribed reaches it through the
            // report's history, which its next `update_connections` (every
            // 10 ms) delivers without a wake-up (measured: 100 ms naps made
            // start-up 0.1 s longer).
            self.drain_reports(None, &mut RobotSet::EMPTY.clone())?;
            down.0 |= self.drain_control(None)?.0;
            let live = self.town.live();
            let present = if wait.start_anyway {
                RobotSet(live.0 | down.0).len()
            } else {
                live.len()
            };
            let waited = started.elapsed();
            match wait.gate(present, self.stop_requested, waited) {
                Gate::Wait => {}
                Gate::Start => break,
                Gate::StartShort => {
                    warn!(
                        joined = live.len(),
                        agents = wait.team,
                        waited_s = waited.as_secs_f64(),
                        "starting the clock without the whole team"
                    );
                    return Ok(());
                }
                Gate::GiveUp if self.stop_requested => {
                    bail!("stopped before every agent joined")
                }
                Gate::GiveUp => bail!(
                    "only {} of {} agents joined within {} s",
                    live.len(),
                    wait.team,
                    wait.limit.as_secs()
                ),
            }
            let r = ipc::sleep_on(waitset, listener, Duration::from_millis(10))?;
            if matches!(r, WaitSetRunResult::TerminationRequest) {
                if !wait.start_anyway {
                    bail!("terminated before every agent joined");
                }
                self.stop_requested = true;
            }
        }
        info!(
            agents = self.spec.agents,
            joined = self.town.live().len(),
            "the team is there"
        );
        Ok(())
    }

    /// Frame and cameras of the current tick (no wake-ups), status now and then.
    fn publish_tick(&mut self) -> Result<()> {
        let world = self.town.world();
        let tick = world.tick();
        self.ports.tap.before_tick(self.epoch, tick)?;
        let mut frame = Frame {
            epoch: self.epoch,
            tick,
            ..Frame::default()
        };
        for (robot, pos) in world.robots() {
            frame.robots[frame.count as usize] = RobotPose {
                robot: robot.0,
                present: 1,
                x: pos.x,
                y: pos.y,
            };
            frame.count += 1;
        }
        let sample = self.ports.frame.loan_uninit()?;
        let taped = self.ports.tap.watched();
        if taped {
            self.ports.tap.frame(self.epoch, &frame)?;
        }
        sample.write_payload(frame).send().context("frame")?;
        for (r, publisher) in self.ports.cameras.iter().enumerate() {
            let tap = &mut self.ports.tap;
            let seen = world.camera(RobotId(r as u16));
            if seen.is_empty() {
                continue;
            }
            let mut camera = Camera {
                epoch: self.epoch,
                robot: r as u32,
                tick,
                ..Camera::default()
            };
            for (slot, (h, pos)) in camera.humans.iter_mut().zip(seen.iter().take(MAX_SEEN)) {
                *slot = HumanSeen {
                    human: h.0,
                    x: pos.x,
                    y: pos.y,
                };
                camera.count += 1;
            }
            if taped {
                tap.camera(self.epoch, &camera)?;
            }
            let sample = publisher.loan_uninit()?;
            sample.write_payload(camera).send().context("camera")?;
        }
        // Viewers' ground truth, every tick, no notification (EVALUATION SIDE).
        let realtime = !matches!(self.spec.clock, Clock::Lockstep);
        self.ports.tap.end_tick(self.epoch, world, realtime)?;
        if tick.is_multiple_of(16) {
            self.publish_status(false)?;
        }
        Ok(())
    }

    fn publish_status(&mut self, finished: bool) -> Result<()> {
        let world = self.town.world();
        let mut status = Status {
            epoch: self.epoch,
            finished: finished as u32,
            tick: world.tick(),
            entered: world.entered(),
            captured: world.captured(),
            iterations: self.town.stats().iterations,
            live: self.town.live().to_words(),
            robots: self.spec.agents as u32,
            ..Status::default()
        };
        for r in 0..self.spec.agents {
            status.goals[r] = codec::goal_to_wire(world.goal(RobotId(r as u16)));
        }
        self.ports.tap.status(&status)?;
        let sample = self.ports.status.loan_uninit()?;
        sample.write_payload(status).send().context("status")?;
        Ok(())
    }

    fn call_one(&mut self, robot: RobotId, calls: &Calls, kind: CallKind) -> Result<()> {
        let mut sync_with = calls.sharers;
        sync_with.remove(robot);
        let reward = self.town.reward(robot);
        let call = AgentCall {
            epoch: self.epoch,
            kind,
            tick: calls.tick,
            sync_with: sync_with.to_words(),
            deciders: calls.deciders.to_words(),
            reward: reward.unwrap_or(0.0),
            rewarded: reward.is_some() as u32,
            goal_ended: self.town.goal_ended(robot) as u32,
            robot: robot.0 as u32,
            owner: self.owners[robot.index()].unwrap_or(0),
            iterations: self.town.stats().iterations.min(u32::MAX as u64) as u32,
        };
        self.ports.tap.call(&call)?;
        self.ports.calls[robot.index()]
            .send_copy(call)
            .context("call")?;
        self.ports.wakes[robot.index()].notify().context("wake")?;
        Ok(())
    }

    fn call(&mut self, calls: &Calls, lockstep: bool) -> Result<()> {
        let realtime = if lockstep {
            CallKind::NONE
        } else {
            CallKind::REALTIME
        };
        for robot in calls.called().iter() {
            let mut kind = realtime;
            if calls.deciders.contains(robot) {
                kind |= CallKind::DECIDE;
            }
            if calls.sharers.contains(robot) {
                kind |= CallKind::SYNC;
            }
            if calls.catch_up.contains(robot) {
                kind |= CallKind::CATCH_UP;
            }
            self.call_one(robot, calls, kind)?;
        }
        Ok(())
    }

    fn await_decisions(
        &mut self,
        waitset: &WaitSet<Svc>,
        listener: &Listener<Svc>,
        calls: &Calls,
        until: Option<Instant>,
    ) -> Result<()> {
        let mut awaiting = RobotSet(calls.deciders.0 & self.town.live().0);
        let mut calls = *calls;
        let before_until = || until.is_none_or(|t| Instant::now() < t);
        while !awaiting.is_empty() && !self.stop_requested && before_until() {
            let r = ipc::sleep_on(waitset, listener, Duration::from_millis(200))?;
            if matches!(r, WaitSetRunResult::TerminationRequest) {
                self.stop_requested = true;
            }
            self.drain_reports(Some(calls.tick), &mut awaiting)?;
            let dead = self.drain_control(Some(&mut awaiting))?;
            if dead.0 & calls.sharers.0 != 0 {
                // A sharer died: tell the waiting deciders not to wait for it.
                calls.sharers = RobotSet(calls.sharers.0 & !dead.0);
                for robot in awaiting.iter() {
                    self.call_one(robot, &calls, CallKind::DECIDE)?;
                }
            }
        }
        Ok(())
    }

    /// Applies reports; in lockstep only decisions for `tick` count.
    fn drain_reports(&mut self, tick: Option<u64>, awaiting: &mut RobotSet) -> Result<()> {
        while let Some(s) = self.ports.reports.receive()? {
            let report = *s.payload();
            if report.schema != SCHEMA_VERSION {
                warn!(
                    robot = report.robot,
                    schema = report.schema,
                    "refused an agent of another schema version"
                );
            }
            match codec::report_from_wire(&report, self.spec.agents, &self.scene) {
                Ok(r) => self.apply_report(r, tick, awaiting),
                Err(e) => self.rejects.count(e),
            }
        }
        Ok(())
    }

    /// Applies one validated report (no IPC: what a hostile report can do
    /// to the town is tested in `codec`'s fuzz tests through `Town::decided`).
    fn apply_report(&mut self, report: codec::Report, tick: Option<u64>, awaiting: &mut RobotSet) {
        use codec::Report;
        let (robot, pid) = match report {
            Report::Join { robot, pid }
            | Report::Leave { robot, pid }
            | Report::Decided { robot, pid, .. } => (robot, pid),
        };
        let taken_over = self.owners[robot.index()].is_some_and(|owner| owner != pid);
        match report {
            Report::Join { .. } => {
                info!(robot = robot.0, pid, "agent joined");
                self.owners[robot.index()] = Some(pid);
                self.town.join(robot);
            }
            // Another agent took this robot over: the old one is not heard.
            _ if taken_over => self.rejects.count(codec::Reject::Robot),
            Report::Leave { .. } => {
                self.town.leave(robot);
                awaiting.remove(robot);
            }
            Report::Decided {
                epoch,
                tick: decided_at,
                goal,
                next_decision_tick,
                updates,
                ..
            } => {
                // A resumed simulator learns the owners from their reports.
                self.owners[robot.index()] = Some(pid);
                if epoch != self.epoch || tick.is_some_and(|t| t != decided_at) {
                    self.rejects.count(codec::Reject::Tick);
                    return;
                }
                let Some(goal) = goal else {
                    self.rejects.count(codec::Reject::Field);
                    awaiting.remove(robot);
                    return;
                };
                self.town.decided(robot, goal, next_decision_tick, updates);
                awaiting.remove(robot);
            }
        }
    }

    /// Applies control messages; returns the robots declared dead.
    fn drain_control(&mut self, mut awaiting: Option<&mut RobotSet>) -> Result<RobotSet> {
        let mut dead = RobotSet::EMPTY;
        while let Some(s) = self.ports.control.receive()? {
            let c = *s.payload();
            match ControlKind::from_wire(c.kind) {
                Some(ControlKind::RobotDown) => match codec::robot(c.robot, self.spec.agents) {
                    Ok(robot) => {
                        info!(robot = robot.0, "agent down; its robot keeps its goal");
                        self.town.leave(robot);
                        self.owners[robot.index()] = None;
                        dead.insert(robot);
                        if let Some(a) = awaiting.as_deref_mut() {
                            a.remove(robot);
                        }
                    }
                    Err(e) => self.rejects.count(e),
                },
                Some(ControlKind::Stop) => self.stop_requested = true,
                None => self.rejects.count(codec::Reject::Field),
            }
        }
        Ok(dead)
    }

    fn write_records(&mut self) -> Result<()> {
        let entries: Vec<_> = self.town.drain_entries().collect();
        for e in &entries {
            self.ledger.append(&self.scene, e)?;
        }
        let changes: Vec<_> = self.town.drain_goal_changes().collect();
        for c in &changes {
            self.goals.append(&self.scene, c)?;
        }
        Ok(())
    }

    fn snapshot(&self) -> Result<()> {
        let snap = SimSnapshot {
            epoch: self.epoch,
            town: self.town.snapshot(self.ledger.len(), self.goals.len()),
            lateness: self.lateness,
        };
        write_json(&snapshot_path(&self.spec.out), &snap)
    }

    fn finish(&mut self) -> Result<()> {
        self.ports
            .tap
            .settle(self.epoch, self.town.world().tick())?;
        for r in 0..self.spec.agents {
            let robot = RobotId(r as u16);
            let call = AgentCall {
                epoch: self.epoch,
                kind: CallKind::STOP,
                tick: self.town.world().tick(),
                robot: r as u32,
                ..AgentCall::default()
            };
            self.ports.tap.call(&call)?;
            self.ports.calls[robot.index()].send_copy(call).ok();
            self.ports.wakes[robot.index()].notify().ok();
        }
        self.publish_status(true)?;
        // Recorders get the last ticks, calls and status.
        self.ports.tap.flush()?;
        self.snapshot()?;
        let mut end = WorldEnd::of(&self.town, self.spec.agents, self.rejects.total());
        self.ports.tap.finish(&mut end);
        end.sim_cpu_s = imarl_core::report::cpu_seconds(false);
        end.clock_s = Some(self.clock_started.elapsed().as_secs_f64());
        if !matches!(self.spec.clock, Clock::Lockstep) {
            end.late_ticks = Some(self.lateness.late_ticks);
            end.max_lag_ms = Some(self.lateness.max_lag_ms);
        }
        write_json(&WorldEnd::path(&self.spec.out), &end)?;
        info!(
            tick = end.ticks,
            iterations = end.iterations,
            rejected = self.rejects.total(),
            "run finished"
        );
        Ok(())
    }
}
