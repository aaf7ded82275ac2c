//! The world: one [`World::step`] per tick, deterministic given the scene, the
//! seed and the goals set between ticks.
//!
//! # Order of one step (pinned: changing it changes every seeded run)
//!
//! 1. `tick += 1`.
//! 2. Robots move toward their goals, straight (they fly), by
//!    `min(robot_speed, remaining distance)`; a robot at its goal hovers.
//!    A tracking robot flies toward its human's position of the previous tick.
//! 3. Humans walk along the roads ([`crate::RoadGraph::walk_toward`]) by their
//!    own speed; those reaching their goal are collected as arrivals.
//! 4. For each arrival at a building (in human id order): the observers are the
//!    present robots whose camera disc (radius `camera_radius`, robots' new
//!    positions, the human on the door point) holds the human (tracking does
//!    not count: a robot sees only what is in its disc); the reward rule pays `+1/m` to each of `m >= 1` observers, else
//!    `−1/n` to each of the `n` present robots; an [`EntryEvent`] records it.
//!    Arrivals at an entrance (leavers) pay nothing.
//! 5. Arrived humans are removed; a robot tracking one gets goal `None`
//!    (hover) and is listed in [`StepOutcome::goal_ended`].
//! 6. Spawn check, RNG draws in this order: spawn chance; entrance index;
//!    building-or-leave chance; goal index; speed (see `humans.rs`).
//! 7. Every present robot's camera list is computed (the humans in its disc),
//!    sorted by human id.
//!
//! [`World::new`] and [`World::restore`] compute the cameras of tick 0 (resp.
//! the snapshot's tick) too, so [`World::camera`] is always current.
//!
//! # Who may read what
//!
//! Agents get [`World::robots`], [`World::present`] and [`World::camera`]:
//! positions only. [`World::truth_humans`] exposes true goals and is for
//! evaluation and replay.
//!
//! # Cost
//!
//! A step allocates nothing in steady state: the outcome's and the cameras'
//! buffers are cleared and refilled, humans live in a `Vec` reserved for
//! `max_alive`.

mod grid;
mod humans;
mod outcome;
mod snapshot;
mod step;

#[cfg(test)]
mod tests;

pub use outcome::{EntryEvent, StepOutcome};
pub use snapshot::{HumanSnapshot, RestoreError, RobotSnapshot, WorldSnapshot};

/// Why [`World::set_goal`] or [`World::clear_goal`] refused a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalSetError {
    /// The robot has not joined the world (or has left it).
    RobotAbsent(RobotId),
    /// A monitor goal names a target the scene does not have.
    UnknownTarget {
        /// The target asked for.
        target: TargetId,
        /// How many targets the scene has.
        targets: usize,
    },
    /// A track goal names a human who is not in the world.
    HumanAbsent(HumanId),
}

impl std::fmt::Display for GoalSetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GoalSetError::RobotAbsent(r) => write!(f, "robot {} is not in the world", r.0),
            GoalSetError::UnknownTarget { target, targets } => {
                write!(f, "unknown target {} (the scene has {targets})", target.0)
            }
            GoalSetError::HumanAbsent(h) => write!(f, "human {} is not in the world", h.0),
        }
    }
}

impl std::error::Error for GoalSetError {}

use crate::goal::Goal;
use crate::ids::{HumanId, RobotId, RobotSet, TargetId, MAX_ROBOTS};
use crate::rng::Rng;
use crate::scene::Scene;
use crate::Pos;
use grid::Grid;
use humans::{Human, Spawner};
use std::sync::Arc;

/// The stream of [`Rng::for_stream`] the world draws from, so a world and an
/// agent seeded with the same run seed never share random numbers.
pub const WORLD_RNG_STREAM: u64 = 0x5749_4D41_524C_574F; // "WIMARLWO"

/// Humans' `Vec` is reserved for `max_alive` up to this many (a scene may set
/// `max_alive` huge to mean "no limit").
const HUMANS_RESERVE_CAP: usize = 1024;

/// A human as the world knows it, true goal included. EVALUATION AND REPLAY
/// SIDE ONLY: agents never receive this.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanTruth {
    /// The human.
    pub id: HumanId,
    /// Where it is.
    pub pos: Pos,
    /// Where it is heading (true intent).
    pub goal: TargetId,
}

/// One robot slot.
#[derive(Debug, Clone, PartialEq)]
struct Robot {
    pos: Pos,
    goal: Option<Goal>,
    present: bool,
}

/// The town at one tick.
#[derive(Debug, Clone)]
pub struct World {
    scene: Arc<Scene>,
    tick: u64,
    rng: Rng,
    /// Alive humans in ascending id order (spawned in order, removed in place).
    humans: Vec<Human>,
    next_human: u32,
    last_spawn_tick: u64,
    robots: Vec<Robot>,
    present: RobotSet,
    /// `cameras[i]`: what robot slot `i` sees this tick.
    cameras: Vec<Vec<(HumanId, Pos)>>,
    entered: u64,
    captured: u64,
    outcome: StepOutcome,
    spawner: Spawner,
    /// Humans bucketed by position as of the last camera update.
    grid: Grid,
}

impl World {
    /// A world at tick 0 with `robots` robots (slots `0..robots`) at the scene's start points, goals none (hover).
    ///
    /// The RNG is `Rng::for_stream(seed, WORLD_RNG_STREAM)`. Panics if
    /// `robots > MAX_ROBOTS`.
    pub fn new(scene: Arc<Scene>, seed: u64, robots: usize) -> World {
        assert!(
            robots <= MAX_ROBOTS,
            "{robots} robots requested, at most {MAX_ROBOTS}"
        );
        let mut world = World::empty(scene, Rng::for_stream(seed, WORLD_RNG_STREAM));
        for _ in 0..robots {
            world.add_robot(None);
        }
        world.update_cameras();
        world
    }

    /// A world with no robot and no human at tick 0.
    fn empty(scene: Arc<Scene>, rng: Rng) -> World {
        let reserve = scene.humans.max_alive.min(HUMANS_RESERVE_CAP);
        World {
            spawner: Spawner::new(&scene),
            grid: Grid::new(scene.width, scene.height, scene.camera_radius),
            scene,
            tick: 0,
            rng,
            humans: Vec::with_capacity(reserve),
            next_human: 0,
            last_spawn_tick: 0,
            robots: Vec::with_capacity(MAX_ROBOTS),
            present: RobotSet::EMPTY,
            cameras: Vec::with_capacity(MAX_ROBOTS),
            entered: 0,
            captured: 0,
            outcome: StepOutcome::default(),
        }
    }

    /// The scene.
    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    /// Current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Sets a robot's goal for the next steps; refuses an absent robot, unknown target or unknown human.
    pub fn set_goal(&mut self, robot: RobotId, goal: Goal) -> Result<(), GoalSetError> {
        if !self.is_present(robot) {
            return Err(GoalSetError::RobotAbsent(robot));
        }
        match goal {
            Goal::Monitor(t) if t.index() >= self.scene.targets.len() => {
                return Err(GoalSetError::UnknownTarget {
                    target: t,
                    targets: self.scene.targets.len(),
                });
            }
            Goal::Track(h) if self.human_index(h).is_none() => {
                return Err(GoalSetError::HumanAbsent(h));
            }
            _ => {}
        }
        self.robots[robot.index()].goal = Some(goal);
        Ok(())
    }

    /// Clears a robot's goal: it hovers where it is. Refuses an absent robot.
    pub fn clear_goal(&mut self, robot: RobotId) -> Result<(), GoalSetError> {
        if !self.is_present(robot) {
            return Err(GoalSetError::RobotAbsent(robot));
        }
        self.robots[robot.index()].goal = None;
        Ok(())
    }

    /// A robot's current goal (`None`: hover where it is).
    pub fn goal(&self, robot: RobotId) -> Option<Goal> {
        self.robots.get(robot.index()).and_then(|r| r.goal)
    }

    /// Advances one tick (see the module docs for the order of events).
    pub fn step(&mut self) -> &StepOutcome {
        // (1)
        self.tick += 1;
        self.outcome.reset(self.tick, self.robots.len());
        // (2)
        self.move_robots();
        // (3)
        let mut any_arrived = false;
        for h in &mut self.humans {
            any_arrived |= h.walk(&self.scene.roads);
        }
        if any_arrived {
            // (4)
            self.pay_entries();
            // (5)
            self.remove_arrived();
        }
        // (6)
        self.spawn();
        // (7)
        self.update_cameras();
        &self.outcome
    }

    /// The outcome of the last [`World::step`] (empty at tick 0 and after a restore).
    pub fn last_outcome(&self) -> &StepOutcome {
        &self.outcome
    }

    /// Robots present, `(id, position)` in id order.
    pub fn robots(&self) -> impl Iterator<Item = (RobotId, Pos)> + '_ {
        self.robots
            .iter()
            .enumerate()
            .filter(|(_, r)| r.present)
            .map(|(i, r)| (RobotId(i as u16), r.pos))
    }

    /// A present robot's position (`None` for an absent slot).
    pub fn robot_pos(&self, robot: RobotId) -> Option<Pos> {
        self.robots
            .get(robot.index())
            .filter(|r| r.present)
            .map(|r| r.pos)
    }

    /// The set of robots present.
    pub fn present(&self) -> RobotSet {
        self.present
    }

    /// How many robot slots exist (present or not): the length of
    /// [`StepOutcome::rewards`].
    pub fn slots(&self) -> usize {
        self.robots.len()
    }

    /// Humans in a robot's camera this tick (inside its disc), `(id, position)` in id order.
    ///
    /// Empty for an absent robot.
    pub fn camera(&self, robot: RobotId) -> &[(HumanId, Pos)] {
        self.cameras
            .get(robot.index())
            .map_or(&[], |c| c.as_slice())
    }

    /// Adds a robot in the lowest free slot at `pos` (or the scene start point).
    ///
    /// The start point of slot `i` is `robot_start[i % len]`. Its camera is
    /// computed at once. Panics if `MAX_ROBOTS` robots are present; see
    /// [`World::try_add_robot`].
    pub fn add_robot(&mut self, pos: Option<Pos>) -> RobotId {
        self.try_add_robot(pos)
            .unwrap_or_else(|| panic!("the world already holds {MAX_ROBOTS} robots"))
    }

    /// Like [`World::add_robot`], `None` when `MAX_ROBOTS` robots are present.
    pub fn try_add_robot(&mut self, pos: Option<Pos>) -> Option<RobotId> {
        let slot = match self.robots.iter().position(|r| !r.present) {
            Some(slot) => slot,
            None if self.robots.len() < MAX_ROBOTS => {
                self.robots.push(Robot {
                    pos: Pos::origin(),
                    goal: None,
                    present: false,
                });
                self.cameras
                    .push(Vec::with_capacity(self.humans.capacity().max(16)));
                self.robots.len() - 1
            }
            None => return None,
        };
        let pos = pos.unwrap_or_else(|| self.start_point(slot));
        self.robots[slot] = Robot {
            pos,
            goal: None,
            present: true,
        };
        let id = RobotId(slot as u16);
        self.present.insert(id);
        self.update_camera(slot);
        Some(id)
    }

    /// Where the robot of slot `slot` starts.
    fn start_point(&self, slot: usize) -> Pos {
        let starts = &self.scene.robot_start;
        if starts.is_empty() {
            Pos::new(self.scene.width / 2.0, self.scene.height / 2.0)
        } else {
            starts[slot % starts.len()]
        }
    }

    /// Removes a robot (its slot stays free).
    ///
    /// Its goal and camera are cleared; removing an absent robot does nothing.
    pub fn remove_robot(&mut self, robot: RobotId) {
        if let Some(r) = self.robots.get_mut(robot.index()) {
            r.present = false;
            r.goal = None;
            self.cameras[robot.index()].clear();
            self.present.remove(robot);
        }
    }

    /// EVALUATION SIDE: every human with its true goal.
    ///
    /// Agents must never be given this (the paper: robots infer intents from
    /// observed trajectories only).
    pub fn truth_humans(&self) -> impl Iterator<Item = HumanTruth> + '_ {
        self.humans.iter().map(|h| HumanTruth {
            id: h.id,
            pos: h.at.pos,
            goal: h.goal,
        })
    }

    /// How many humans are in town.
    pub fn human_count(&self) -> usize {
        self.humans.len()
    }

    /// Humans that entered a building so far.
    pub fn entered(&self) -> u64 {
        self.entered
    }

    /// Entries observed by at least one robot so far.
    pub fn captured(&self) -> u64 {
        self.captured
    }

    /// Whether `robot` is a present slot (any id, no shift overflow).
    fn is_present(&self, robot: RobotId) -> bool {
        robot.index() < MAX_ROBOTS && self.present.contains(robot)
    }

    /// Index of human `id` in `humans` (kept sorted by id).
    fn human_index(&self, id: HumanId) -> Option<usize> {
        self.humans.binary_search_by_key(&id, |h| h.id).ok()
    }
}
