//! What an agent process has received and not yet fed to its agent, every
//! sample checked against the run first: robot ids and robot sets within the
//! run, counts within arrays, finite numbers near the map, ticks and epochs a
//! simulator of this run can have sent. A sample that fails is dropped whole
//! and counted once in [`Rejects`]. No IPC here: the shell receives, this
//! decides, so the tests feed it any bytes without processes.

use imarl_agent::{Agent, PolicyUpdate, Sighting};
use imarl_core::codec::{self, Reject, Rejects};
use imarl_core::engine::window::Window;
use imarl_schemas::{AgentCall, CallKind, Camera, Frame, PolicyUpdateMsg, SightingBatch};
use imarl_sim::{HumanId, Pos, RobotId, RobotSet, Scene};
use std::collections::BTreeMap;
use std::sync::Arc;

/// Epochs ahead of the current one whose newest frame is remembered: a
/// restarted simulator is one or two ahead; more are forged.
const EPOCHS_AHEAD: usize = 4;

/// What to do with a call that passed the checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Handle it; `new_epoch`: a restarted simulator, the agent forgets its
    /// history (ticks go back).
    Handle {
        /// The call.
        call: AgentCall,
        /// The call opened a new epoch.
        new_epoch: bool,
    },
    /// The run is over.
    Stop,
    /// Another agent (this pid) owns the robot now.
    TakenOver(u32),
    /// Dropped (invalid and counted, or of a replaced simulator, or a
    /// repeat of a call already decided).
    Drop,
}

/// What a call that arrives while the agent waits for its teammates'
/// batches does to that wait.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interim {
    /// This tick's call again, amended (a sharer died): wait for fewer.
    Amend(AgentCall),
    /// A restarted simulator's call, a stop or a take-over: nobody waits
    /// for this decision any more. Abandon it and handle the verdict.
    Abandon(Verdict),
    /// Dropped, as [`Inbox::call`] drops.
    Ignore,
}

/// The staged, validated samples of one agent process.
#[derive(Debug)]
pub struct Inbox {
    me: RobotId,
    robots: usize,
    scene: Arc<Scene>,
    window: Window,
    /// The simulator epoch this agent follows.
    pub epoch: u32,
    /// The newest valid frame's tick of this epoch and of a few later ones: a
    /// simulator publishes a tick's frame before any call of that tick, so a
    /// call beyond it was not sent by this run's simulator.
    newest_frame: BTreeMap<u32, u64>,
    /// The tick of the last call handled in this epoch (calls never go back).
    last_call: Option<u64>,
    /// The tick this epoch's last decision was made at: a decide call for it
    /// again (amended while the decision was on its way) is a repeat.
    decided: Option<u64>,
    /// Staged samples by (epoch, tick): this epoch's, and a later one's
    /// whose frames came (a restarted simulator's, before its first call).
    frames: Vec<Staged<RobotId>>,
    cameras: Vec<Staged<HumanId>>,
    batches: Vec<(u32, u64, RobotId, Vec<Sighting>)>,
    /// Samples dropped as invalid, by reason.
    pub rejects: Rejects,
    /// Samples of another epoch: what a replaced simulator (or the agents
    /// that heard it) sent last. Expected around a restart, not invalid.
    pub stale: u64,
}

/// A staged frame or camera sample: its epoch, tick and who was where.
type Staged<Id> = (u32, u64, Vec<(Id, Pos)>);

impl Inbox {
    /// An empty inbox for robot `me` of a run of `robots` robots.
    pub fn new(me: RobotId, robots: usize, scene: Arc<Scene>, window: u64) -> Self {
        Inbox {
            me,
            robots,
            scene,
            window: Window::new(window),
            epoch: 0,
            newest_frame: BTreeMap::new(),
            last_call: None,
            decided: None,
            frames: Vec::new(),
            cameras: Vec::new(),
            batches: Vec::new(),
            rejects: Rejects::default(),
            stale: 0,
        }
    }

    /// Whether a sample of `epoch` is kept: this epoch's, or a later one
    /// whose frames arrived. Older: a replaced simulator's, counted stale.
    fn current(&mut self, epoch: u32) -> bool {
        let ok = epoch == self.epoch || self.newest_frame.contains_key(&epoch);
        if !ok {
            self.stale += 1;
        }
        ok
    }

    fn tick(&mut self, tick: u64) -> bool {
        codec::tick(tick).map_err(|e| self.rejects.count(e)).is_ok()
    }

    /// A world frame.
    pub fn frame(&mut self, f: &Frame) {
        if f.epoch < self.epoch {
            self.stale += 1;
            return;
        }
        if f.count as usize > f.robots.len() {
            return self.rejects.count(Reject::Field);
        }
        if !self.tick(f.tick) {
            return;
        }
        let mut poses = Vec::with_capacity(f.count as usize);
        let mut seen = RobotSet::EMPTY;
        for p in &f.robots[..f.count as usize] {
            let pose = match p.present {
                0 => continue,
                1 => codec::robot(p.robot as u32, self.robots)
                    .and_then(|r| Ok((r, codec::position(&self.scene, p.x, p.y)?))),
                _ => Err(Reject::Field),
            };
            match pose {
                Ok((r, _)) if seen.contains(r) => return self.rejects.count(Reject::Field),
                Ok((r, pos)) => {
                    seen.insert(r);
                    poses.push((r, pos));
                }
                Err(e) => return self.rejects.count(e),
            }
        }
        let newest = self.newest_frame.entry(f.epoch).or_insert(f.tick);
        *newest = (*newest).max(f.tick);
        self.frames.push((f.epoch, f.tick, poses));
        if self.newest_frame.len() > EPOCHS_AHEAD {
            // Forged epochs: forget the farthest and what was staged in it.
            if let Some((far, _)) = self.newest_frame.pop_last() {
                self.frames.retain(|s| s.0 != far);
                self.cameras.retain(|s| s.0 != far);
                self.batches.retain(|s| s.0 != far);
            }
        }
    }

    /// This robot's camera.
    pub fn camera(&mut self, c: &Camera) {
        if c.robot != self.me.0 as u32 {
            return self.rejects.count(Reject::Robot);
        }
        if !self.current(c.epoch) {
            return;
        }
        if c.count as usize > c.humans.len() {
            return self.rejects.count(Reject::Field);
        }
        if !self.tick(c.tick) {
            return;
        }
        let mut seen = Vec::with_capacity(c.count as usize);
        for h in &c.humans[..c.count as usize] {
            match codec::position(&self.scene, h.x, h.y) {
                Ok(pos) => seen.push((HumanId(h.human), pos)),
                Err(e) => return self.rejects.count(e),
            }
        }
        self.cameras.push((c.epoch, c.tick, seen));
    }

    /// A teammate's sightings (this robot's own batches come back too: ignored).
    pub fn batch(&mut self, b: &SightingBatch) {
        let Ok(from) = codec::robot(b.robot, self.robots) else {
            return self.rejects.count(Reject::Robot);
        };
        if from == self.me {
            return;
        }
        if !self.current(b.epoch) {
            return;
        }
        if b.count as usize > b.entries.len() {
            return self.rejects.count(Reject::Field);
        }
        if !self.tick(b.tick) {
            return;
        }
        let mut sightings = Vec::with_capacity(b.count as usize);
        for e in &b.entries[..b.count as usize] {
            match codec::position(&self.scene, e.x, e.y) {
                Ok(pos) if e.tick <= b.tick => sightings.push(Sighting {
                    tick: e.tick,
                    human: HumanId(e.human),
                    pos,
                }),
                Ok(_) => return self.rejects.count(Reject::Tick),
                Err(e) => return self.rejects.count(e),
            }
        }
        self.batches.push((b.epoch, b.tick, from, sightings));
    }

    /// A policy update, when it is one an agent of this run can have made.
    pub fn update(&mut self, m: &PolicyUpdateMsg) -> Option<PolicyUpdate> {
        if !self.tick(m.tick) {
            return None;
        }
        codec::update_from_wire(m, self.robots)
            .map_err(|e| self.rejects.count(e))
            .ok()
    }

    /// Checks a call (after draining the frames received so far) and, for a
    /// valid call of a new epoch, moves to it. STOP and a take-over are
    /// obeyed only from a call that passes every check, so a forged sample
    /// cannot end an agent.
    pub fn call(&mut self, c: &AgentCall, pid: u32) -> Verdict {
        if let Err(why) = self.check_call(c) {
            self.rejects.count(why);
            return Verdict::Drop;
        }
        if c.epoch < self.epoch {
            self.stale += 1;
            return Verdict::Drop;
        }
        let new_epoch = c.epoch > self.epoch;
        if new_epoch {
            self.epoch = c.epoch;
            self.last_call = None;
            self.decided = None;
            let epoch = self.epoch;
            self.frames.retain(|s| s.0 == epoch);
            self.cameras.retain(|s| s.0 == epoch);
            self.batches.retain(|s| s.0 == epoch);
            self.newest_frame.retain(|&e, _| e >= epoch);
        }
        if c.kind.contains(CallKind::DECIDE) && self.decided == Some(c.tick) {
            self.stale += 1;
            return Verdict::Drop;
        }
        self.last_call = Some(c.tick);
        if c.kind.contains(CallKind::STOP) {
            return Verdict::Stop;
        }
        if c.owner != 0 && c.owner != pid {
            return Verdict::TakenOver(c.owner);
        }
        Verdict::Handle {
            call: *c,
            new_epoch,
        }
    }

    /// Checks a call that arrived while the agent decides at `tick` and
    /// waits for its teammates' batches. Only that tick's call of the same
    /// simulator amends the wait; whatever else passes [`Inbox::call`] ends
    /// it, so that no call is lost to the wait (a restarted simulator's first
    /// call, swallowed here, would leave both sides waiting for each other).
    pub fn call_while_deciding(&mut self, c: &AgentCall, pid: u32, tick: u64) -> Interim {
        let epoch = self.epoch;
        match self.call(c, pid) {
            Verdict::Handle {
                call,
                new_epoch: false,
            } if call.tick == tick && epoch == call.epoch => Interim::Amend(call),
            Verdict::Drop => Interim::Ignore,
            other => Interim::Abandon(other),
        }
    }

    /// Notes that the agent decided at `tick` of this epoch.
    pub fn decided(&mut self, tick: u64) {
        self.decided = Some(tick);
    }

    fn check_call(&self, c: &AgentCall) -> Result<(), Reject> {
        if c.robot != self.me.0 as u32 {
            return Err(Reject::Robot);
        }
        if c.kind.unknown() != CallKind::NONE || c.rewarded > 1 || c.goal_ended > 1 {
            return Err(Reject::Field);
        }
        codec::robot_set(c.deciders, self.robots)?;
        codec::robot_set(c.sync_with, self.robots)?;
        if c.rewarded == 1 && !(c.reward.is_finite() && c.reward.abs() <= codec::MAX_REWARD) {
            return Err(Reject::Number);
        }
        if c.epoch < self.epoch {
            return Ok(()); // stale, not invalid
        }
        // The simulator published this tick's frame before calling.
        match self.newest_frame.get(&c.epoch) {
            Some(&newest) if c.tick <= newest => {}
            _ => return Err(Reject::Tick),
        }
        if c.epoch == self.epoch && self.last_call.is_some_and(|last| c.tick < last) {
            return Err(Reject::Tick);
        }
        Ok(())
    }

    /// Feeds `agent` everything staged that is due at a call at `t` and
    /// that its window holds ([`Window`], the rule the in-process engine
    /// follows too); keeps later samples staged and forgets the rest.
    pub fn ingest(&mut self, t: u64, agent: &mut Agent) {
        let (w, epoch) = (self.window, self.epoch);
        self.frames.retain(|(e, tick, poses)| {
            if *e != epoch || !Window::own_due(*tick, t) {
                return true;
            }
            w.feed_frame(agent, t, *tick, poses);
            false
        });
        self.cameras.retain(|(e, tick, seen)| {
            if *e != epoch || !Window::own_due(*tick, t) {
                return true;
            }
            w.feed_camera(agent, t, *tick, seen);
            false
        });
        self.batches.retain(|(e, tick, _, sightings)| {
            if *e != epoch || !Window::shared_due(*tick, t) {
                return true;
            }
            w.feed_shared(agent, t, sightings);
            false
        });
    }

    /// Whether a batch for tick `t` from every robot of `from` is staged.
    pub fn have_batches(&self, t: u64, from: RobotSet) -> bool {
        from.iter().all(|r| {
            self.batches
                .iter()
                .any(|(e, tick, robot, _)| *e == self.epoch && *tick == t && *robot == r)
        })
    }

    /// Feeds `agent` the batches for tick `t` of the teammates in `from`.
    pub fn batches_at(&self, t: u64, from: RobotSet, agent: &mut Agent) {
        for (e, tick, robot, sightings) in &self.batches {
            if *e == self.epoch && *tick == t && from.contains(*robot) {
                self.window.feed_shared(agent, t, sightings);
            }
        }
    }
}

#[cfg(test)]
mod tests;
