//! The simulator's side of a run, shared by the simulator process and the
//! in-process engine: the world, the lockstep schedule, the run's counters and
//! its end condition. No IPC here: the shells deliver the calls it plans.

pub mod bounds;
mod equilibrium;

pub use equilibrium::{distinct_buildings, EquilibriumTracker, EQUILIBRIUM_WINDOW};

use crate::lockstep::{Calls, Schedule};
use imarl_sim::{EntryEvent, Goal, RobotId, RobotSet, Scene, World, WorldSnapshot};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// When a run ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopAt {
    /// After this many reward iterations (ticks on which a reward occurred).
    Iterations(u64),
    /// After this many humans entered buildings.
    Entries(u64),
    /// After this many ticks.
    Ticks(u64),
}

/// The stall guard's default: ticks without the progress a run waits for.
/// The shipped scenes have an entry every ~100 ticks on average; 50 000
/// without one would take hundreds of spawns in a row that all leave.
pub const DEFAULT_STALL_TICKS: u64 = 50_000;

/// How a run ends: its stop rule and its stall guard.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EndRule {
    /// The goal of the run.
    pub stop: StopAt,
    /// A run that waits for iterations (or entries) ends, stalled, after this
    /// many ticks without one (a run bounded in ticks ends anyway).
    pub stall_ticks: u64,
}

/// The run's counters, all derivable from the ledger and the goal timeline.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TownStats {
    /// Reward iterations so far.
    pub iterations: u64,
    /// Equilibrium tracking.
    pub equilibrium: EquilibriumTracker,
    /// The last tick that made the progress the stop rule counts (a reward
    /// iteration, or an entry), 0 before any: the stall guard's clock.
    #[serde(default)]
    pub progress_tick: u64,
}

/// A goal change, for the timeline (Fig. 8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalChange {
    /// Tick decided at.
    pub tick: u64,
    /// Robot.
    pub robot: RobotId,
    /// New goal.
    pub goal: Goal,
}

/// The simulator's state of a run.
#[derive(Debug, Clone)]
pub struct Town {
    world: World,
    schedule: Schedule,
    stats: TownStats,
    end: EndRule,
    new_entries: Vec<EntryEvent>,
    new_goals: Vec<GoalChange>,
    last_rewards: Vec<f32>,
    rewarded: RobotSet,
    goal_ended: RobotSet,
}

/// Everything needed to resume a town (the simulator's snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TownSnapshot {
    /// The world.
    pub world: WorldSnapshot,
    /// Counters.
    pub stats: TownStats,
    /// Ledger entries written up to this snapshot.
    pub ledger_len: u64,
    /// Lines of the goal timeline written up to this snapshot.
    pub goals_len: u64,
}

impl Town {
    /// A town at tick 0 with `robots` robots and no live agent yet.
    pub fn new(scene: Arc<Scene>, seed: u64, robots: usize, window: u64, end: EndRule) -> Self {
        let world = World::new(scene, seed, robots);
        Town::from_world(world, TownStats::default(), window, end)
    }

    fn from_world(world: World, stats: TownStats, window: u64, end: EndRule) -> Self {
        Town {
            world,
            schedule: Schedule::new(window, CATCH_UP_AFTER),
            stats,
            end,
            new_entries: Vec::new(),
            new_goals: Vec::new(),
            last_rewards: vec![0.0; imarl_sim::MAX_ROBOTS],
            rewarded: RobotSet::EMPTY,
            goal_ended: RobotSet::EMPTY,
        }
    }

    /// Resumes from a snapshot; every robot's agent must join again.
    pub fn restore(
        scene: Arc<Scene>,
        snapshot: TownSnapshot,
        window: u64,
        end: EndRule,
    ) -> Result<Self, imarl_sim::RestoreError> {
        let world = World::restore(scene, snapshot.world)?;
        Ok(Town::from_world(world, snapshot.stats, window, end))
    }

    /// The snapshot of now; `ledger_len` and `goals_len` are how many lines
    /// the ledger and the goal timeline hold.
    pub fn snapshot(&self, ledger_len: u64, goals_len: u64) -> TownSnapshot {
        TownSnapshot {
            world: self.world.snapshot(),
            stats: self.stats.clone(),
            ledger_len,
            goals_len,
        }
    }

    /// The world (read only: goals change through [`Town::decided`]).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Counters.
    pub fn stats(&self) -> &TownStats {
        &self.stats
    }

    /// An agent took over `robot`.
    pub fn join(&mut self, robot: RobotId) {
        self.schedule.join(robot);
    }

    /// `robot`'s agent is gone; its robot keeps its goal.
    pub fn leave(&mut self, robot: RobotId) {
        self.schedule.leave(robot);
    }

    /// Robots whose agents are live.
    pub fn live(&self) -> RobotSet {
        self.schedule.live()
    }

    /// The calls of the current tick without stepping (the first decisions).
    pub fn calls_now(&mut self) -> Calls {
        let tick = self.world.tick();
        self.note_cameras();
        self.schedule.plan(tick, self.rewarded, self.goal_ended)
    }

    /// Steps the world one tick, records what happened, and plans the calls.
    pub fn advance(&mut self) -> Calls {
        let outcome = self.world.step();
        let tick = outcome.tick;
        self.new_entries.extend_from_slice(&outcome.entries);
        self.last_rewards.clear();
        self.last_rewards.extend_from_slice(&outcome.rewards);
        self.rewarded = outcome.rewarded;
        self.goal_ended = outcome.goal_ended;
        if !outcome.rewarded.is_empty() {
            self.stats.iterations += 1;
        }
        let progressed = match self.end.stop {
            StopAt::Iterations(_) => !outcome.rewarded.is_empty(),
            StopAt::Entries(_) | StopAt::Ticks(_) => !outcome.entries.is_empty(),
        };
        if progressed {
            self.stats.progress_tick = tick;
        }
        let distinct = distinct_buildings(&self.world);
        self.stats.equilibrium.record(tick, distinct);
        self.note_cameras();
        self.schedule.plan(tick, self.rewarded, self.goal_ended)
    }

    fn note_cameras(&mut self) {
        let tick = self.world.tick();
        for robot in self.schedule.live().iter() {
            if !self.world.camera(robot).is_empty() {
                self.schedule.saw(robot, tick);
            }
        }
    }

    /// `robot`'s reward at the current tick, if it got one.
    pub fn reward(&self, robot: RobotId) -> Option<f32> {
        self.rewarded
            .contains(robot)
            .then(|| self.last_rewards.get(robot.index()).copied().unwrap_or(0.0))
    }

    /// Whether `robot`'s goal ended at the current tick.
    pub fn goal_ended(&self, robot: RobotId) -> bool {
        self.goal_ended.contains(robot)
    }

    /// Applies a decision. An invalid goal (a human that just left) makes the
    /// robot hover; the agent will be called again when it wants.
    pub fn decided(
        &mut self,
        robot: RobotId,
        goal: Goal,
        next_decision: u64,
        updates: usize,
    ) -> bool {
        self.schedule
            .decided(robot, next_decision.max(self.world.tick() + 1));
        self.schedule.published_updates(updates);
        let changed = self.world.goal(robot) != Some(goal);
        let ok = self.world.set_goal(robot, goal).is_ok();
        if ok && changed {
            self.new_goals.push(GoalChange {
                tick: self.world.tick(),
                robot,
                goal,
            });
        }
        ok
    }

    /// Entry events since the last call (for the ledger).
    pub fn drain_entries(&mut self) -> std::vec::Drain<'_, EntryEvent> {
        self.new_entries.drain(..)
    }

    /// Goal changes since the last call (for the timeline), in (tick, robot)
    /// order whatever order the decisions arrived in.
    pub fn drain_goal_changes(&mut self) -> std::vec::Drain<'_, GoalChange> {
        self.new_goals.sort_by_key(|c| (c.tick, c.robot));
        self.new_goals.drain(..)
    }

    /// Whether the run is over: its stop rule is met, or it stalled.
    pub fn finished(&self) -> bool {
        self.reached() || self.stalled()
    }

    /// Whether the stop rule is met.
    pub fn reached(&self) -> bool {
        match self.end.stop {
            StopAt::Iterations(k) => self.stats.iterations >= k,
            StopAt::Entries(e) => self.world.entered() >= e,
            StopAt::Ticks(t) => self.world.tick() >= t,
        }
    }

    /// Whether the stall guard ended the run: `stall_ticks` ticks passed
    /// without what the stop rule waits for, short of the goal.
    pub fn stalled(&self) -> bool {
        !matches!(self.end.stop, StopAt::Ticks(_))
            && !self.reached()
            && self.world.tick().saturating_sub(self.stats.progress_tick) >= self.end.stall_ticks
    }

    /// The end rule.
    pub fn end_rule(&self) -> EndRule {
        self.end
    }
}

/// Unread policy updates that trigger a catch-up call: half the agents'
/// update buffer ([`UPDATE_BUFFER`]).
pub const CATCH_UP_AFTER: usize = UPDATE_BUFFER / 2;

/// Policy updates an agent keeps unread; the simulator calls a sleeper to catch
/// up at half of it, so none is ever lost. Both engines' schedules depend on it.
pub const UPDATE_BUFFER: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;

    fn town(stop: StopAt, stall_ticks: u64) -> Town {
        let scene = Arc::new(Scene::builtin("training").unwrap());
        Town::new(scene, 1, 3, 16, EndRule { stop, stall_ticks })
    }

    fn run_out(town: &mut Town) {
        while !town.finished() {
            town.advance();
        }
    }

    #[test]
    fn a_run_without_progress_ends_stalled_at_the_guard() {
        // No entry can come before tick 138 on the training scene.
        for stop in [StopAt::Iterations(5), StopAt::Entries(5)] {
            let mut t = town(stop, 100);
            run_out(&mut t);
            assert!(t.stalled() && !t.reached(), "{stop:?}");
            assert_eq!(t.world().tick(), 100);
        }
    }

    #[test]
    fn progress_restarts_the_guard_and_a_run_in_ticks_never_stalls() {
        let mut t = town(StopAt::Entries(20), 5_000);
        run_out(&mut t);
        assert!(t.reached() && !t.stalled());
        assert!(t.stats().progress_tick > 0);
        let mut t = town(StopAt::Ticks(300), 100);
        run_out(&mut t);
        assert!(t.reached() && !t.stalled());
        assert_eq!(t.world().tick(), 300);
    }

    #[test]
    fn the_guard_survives_a_snapshot() {
        let mut t = town(StopAt::Entries(1_000), 400);
        while t.world().entered() == 0 {
            t.advance();
        }
        let at = t.world().tick();
        let snap = t.snapshot(0, 0);
        assert_eq!(snap.stats.progress_tick, at);
        let json = serde_json::to_string(&snap).unwrap();
        let scene = t.world().scene().clone();
        let r = Town::restore(
            scene,
            serde_json::from_str(&json).unwrap(),
            16,
            t.end_rule(),
        )
        .unwrap();
        assert_eq!(
            r.stats().progress_tick,
            at,
            "a resumed simulator keeps the guard's clock"
        );
    }
}
