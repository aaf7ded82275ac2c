//! The in-process engine: the simulator's [`Town`] and every [`Agent`] in one
//! process, driven by the same lockstep schedule and the same ingestion rules
//! as the processes. A lockstep multi-process run with the same seed gives the
//! same ledger, the same goals and a bit-identical θ.

use super::agent_seed;
use super::replica::Replica;
use super::window::Window;
use crate::lockstep::Calls;
use crate::report::{GoalLog, LedgerWriter};
use crate::spec::RunSpec;
use crate::town::Town;
use anyhow::Result;
use imarl_agent::{Agent, Policy, Sighting};
use imarl_sim::{HumanId, Pos, RobotId, Scene};
use std::collections::VecDeque;
use std::sync::Arc;

/// A tick's data kept for agents that are called later.
struct Stamped<T> {
    tick: u64,
    data: Vec<T>,
}

/// The last `window` ticks of something, reusing its buffers.
struct Recent<T> {
    items: VecDeque<Stamped<T>>,
    window: Window,
}

impl<T: Copy> Recent<T> {
    fn new(window: Window) -> Self {
        Recent {
            items: VecDeque::new(),
            window,
        }
    }

    fn push(&mut self, tick: u64, data: impl Iterator<Item = T>) {
        let mut slot = match self.items.front() {
            Some(front) if self.window.expired(front.tick, tick) => self.items.pop_front().unwrap(),
            _ => Stamped {
                tick,
                data: Vec::new(),
            },
        };
        slot.tick = tick;
        slot.data.clear();
        slot.data.extend(data);
        self.items.push_back(slot);
    }

    /// Items after tick `after` that are due at a call at `call`.
    fn since(&self, after: Option<u64>, call: u64) -> impl Iterator<Item = &Stamped<T>> {
        self.items
            .iter()
            .filter(move |s| after.is_none_or(|a| s.tick > a) && Window::own_due(s.tick, call))
    }
}

/// A shared batch of sightings.
struct Batch {
    tick: u64,
    robot: RobotId,
    sightings: Vec<Sighting>,
}

/// Everything one agent has not seen yet at a call: the robots' frames, its
/// own camera and its teammates' shared sightings since its last call.
struct Feed<'a> {
    frames: &'a Recent<(RobotId, Pos)>,
    camera: &'a Recent<(HumanId, Pos)>,
    batches: &'a VecDeque<Batch>,
    window: Window,
    after: Option<u64>,
    robot: RobotId,
    t: u64,
}

impl Feed<'_> {
    /// Gives it to `agent`.
    fn into(self, agent: &mut Agent) {
        let (after, t, window) = (self.after, self.t, self.window);
        for frame in self.frames.since(after, t) {
            window.feed_frame(agent, t, frame.tick, &frame.data);
        }
        for seen in self.camera.since(after, t) {
            window.feed_camera(agent, t, seen.tick, &seen.data);
        }
        let from = after.unwrap_or(0);
        for b in self
            .batches
            .iter()
            .filter(|b| b.robot != self.robot && b.tick >= from && Window::shared_due(b.tick, t))
        {
            window.feed_shared(agent, t, &b.sightings);
        }
    }
}

/// The in-process engine.
pub struct Engine {
    scene: Arc<Scene>,
    town: Town,
    agents: Vec<Agent>,
    last_call: Vec<Option<u64>>,
    frames: Recent<(RobotId, Pos)>,
    cameras: Vec<Recent<(HumanId, Pos)>>,
    batches: VecDeque<Batch>,
    replica: Replica,
    window: Window,
    ledger: Option<LedgerWriter>,
    goals: Option<GoalLog>,
    unshared: Vec<Sighting>,
    pending: Option<Calls>,
}

impl Engine {
    /// A town with every agent joined, starting from `policy`. With `files`,
    /// the ledger and the goal timeline are written into the run directory.
    pub fn new(spec: &RunSpec, scene: Arc<Scene>, policy: Policy, files: bool) -> Result<Self> {
        let window = Window::new(spec.window());
        let mut town = Town::new(
            scene.clone(),
            spec.seed,
            spec.agents,
            window.ticks(),
            spec.end_rule(),
        );
        let mut agents = Vec::with_capacity(spec.agents);
        if spec
            .agent_configs
            .iter()
            .any(|c| c.policy == imarl_agent::PolicyKind::Rnn)
        {
            crate::heap::keep_freed_memory();
        }
        for (i, config) in spec.agent_configs.iter().enumerate() {
            let robot = RobotId(i as u16);
            let mut agent = Agent::new(
                robot,
                scene.clone(),
                config.clone(),
                agent_seed(spec.seed, i),
            );
            agent.set_policy(policy.clone());
            agents.push(agent);
            town.join(robot);
        }
        let (ledger, goals) = if files {
            (
                Some(LedgerWriter::create(&spec.out)?),
                Some(GoalLog::create(&spec.out)?),
            )
        } else {
            (None, None)
        };
        let mut engine = Engine {
            scene,
            town,
            last_call: vec![None; spec.agents],
            frames: Recent::new(window),
            cameras: (0..spec.agents).map(|_| Recent::new(window)).collect(),
            batches: VecDeque::new(),
            replica: Replica::new(policy),
            window,
            agents,
            ledger,
            goals,
            unshared: Vec::new(),
            pending: None,
        };
        engine.record_observations();
        Ok(engine)
    }

    /// Runs to the end condition; `progress` is called after every tick.
    pub fn run(&mut self, mut progress: impl FnMut(&Town)) -> Result<()> {
        while self.step()? {
            progress(&self.town);
        }
        progress(&self.town);
        self.replica.flush();
        Ok(())
    }

    /// Runs until the world reaches `tick` (its decisions made) or the run ends.
    pub fn run_until(&mut self, tick: u64) -> Result<()> {
        while self.town.world().tick() < tick && self.step()? {}
        Ok(())
    }

    /// Delivers the current tick's calls; then, unless the run is over,
    /// advances the world one tick. Returns whether the run goes on.
    fn step(&mut self) -> Result<bool> {
        let calls = self.pending.take().unwrap_or_else(|| self.town.calls_now());
        self.deliver(&calls);
        self.replica.apply_before(calls.tick + 1);
        self.write_records()?;
        if self.town.finished() {
            return Ok(false);
        }
        self.pending = Some(self.town.advance());
        self.record_observations();
        Ok(true)
    }

    /// The agents, mutably (tests inspect their beliefs and values).
    pub fn agents_mut(&mut self) -> &mut [Agent] {
        &mut self.agents
    }

    /// The town (world, counters).
    pub fn town(&self) -> &Town {
        &self.town
    }

    /// The team's policy (every agent's copy equals it).
    pub fn policy(&self) -> &Policy {
        self.replica.policy()
    }

    /// The agents.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    fn record_observations(&mut self) {
        let world = self.town.world();
        let tick = world.tick();
        self.frames.push(tick, world.robots());
        for (i, camera) in self.cameras.iter_mut().enumerate() {
            let seen = world.camera(RobotId(i as u16));
            if !seen.is_empty() {
                camera.push(tick, seen.iter().copied());
            }
        }
        let window = self.window;
        while self
            .batches
            .front()
            .is_some_and(|b| window.expired(b.tick, tick))
        {
            self.batches.pop_front();
        }
    }

    fn deliver(&mut self, calls: &Calls) {
        let t = calls.tick;
        for robot in calls.called().iter() {
            self.ingest(robot, t);
        }
        for robot in calls.deciders.iter() {
            let i = robot.index();
            let agent = &mut self.agents[i];
            for b in self
                .batches
                .iter()
                .filter(|b| b.tick == t && b.robot != robot && calls.sharers.contains(b.robot))
            {
                self.window.feed_shared(agent, t, &b.sightings);
            }
            let decision = agent.decide(t);
            let updates = decision.update.is_some() as usize;
            self.town
                .decided(robot, decision.goal, decision.next_decision_tick, updates);
            if let Some(update) = decision.update {
                for a in self.agents.iter_mut() {
                    a.receive_update(update);
                }
                self.replica.push(update);
            }
        }
    }

    /// Copies of the agents as they would stand if every one were called at
    /// the current tick: each has been given everything it has not seen yet
    /// and has updated its beliefs (eq. 11–12). The engine itself is left
    /// untouched, so a test can ask what each robot would choose at this tick
    /// without changing the run that follows.
    pub fn agents_informed_now(&self) -> Vec<Agent> {
        let t = self.town.world().tick();
        let mut agents = self.agents.clone();
        for (i, agent) in agents.iter_mut().enumerate() {
            self.feed(RobotId(i as u16), t).into(agent);
            agent.apply_updates(t);
            agent.update_beliefs(t);
        }
        agents
    }

    /// What robot `robot`'s agent has not seen yet at a call at `t`.
    fn feed(&self, robot: RobotId, t: u64) -> Feed<'_> {
        Feed {
            frames: &self.frames,
            camera: &self.cameras[robot.index()],
            batches: &self.batches,
            window: self.window,
            after: self.last_call[robot.index()],
            robot,
            t,
        }
    }

    /// One agent's call: everything it has not seen yet, then its share.
    fn ingest(&mut self, robot: RobotId, t: u64) {
        let i = robot.index();
        let feed = Feed {
            frames: &self.frames,
            camera: &self.cameras[i],
            batches: &self.batches,
            window: self.window,
            after: self.last_call[i],
            robot,
            t,
        };
        let agent = &mut self.agents[i];
        if let Err(e) = agent.reached_iterations(self.town.stats().iterations) {
            tracing::warn!("cannot write an RNN checkpoint: {e}");
        }
        feed.into(agent);
        if let Some(reward) = self.town.reward(robot) {
            agent.receive_reward(t, reward);
        }
        if self.town.goal_ended(robot) {
            agent.goal_ended();
        }
        self.unshared.clear();
        agent.take_unshared(t, &mut self.unshared);
        if !self.unshared.is_empty() {
            self.batches.push_back(Batch {
                tick: t,
                robot,
                sightings: self.unshared.clone(),
            });
        }
        self.last_call[i] = Some(t);
    }

    fn write_records(&mut self) -> Result<()> {
        if let Some(ledger) = self.ledger.as_mut() {
            for e in self.town.drain_entries() {
                ledger.append(&self.scene, &e)?;
            }
        } else {
            self.town.drain_entries();
        }
        if let Some(goals) = self.goals.as_mut() {
            for c in self.town.drain_goal_changes() {
                goals.append(&self.scene, &c)?;
            }
        } else {
            self.town.drain_goal_changes();
        }
        Ok(())
    }
}
