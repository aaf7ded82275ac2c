//! imarl's town-surveillance world as a pure library (no IPC, no files but the
//! scene loader): a continuous 2-D town with buildings, entrances and crossroads
//! joined by roads, humans who walk to a building or leave, and aerial robots
//! whose goals are set from outside each tick. Start with [`Scene::load`] and
//! [`World::new`]; the scene file format is documented in `sim/SCENES.md`.
//!
//! ```
//! use std::sync::Arc;
//! use imarl_sim::{Goal, RobotId, Scene, TargetId, World};
//! let scene = Arc::new(Scene::builtin("training").unwrap());
//! let mut world = World::new(scene, 42, 3);
//! world.set_goal(RobotId(0), Goal::Monitor(TargetId(0))).unwrap();
//! let outcome = world.step();
//! println!("tick {} entries {}", outcome.tick, outcome.entries.len());
//! ```
#![warn(missing_docs)]

pub mod goal;
pub mod ids;
pub mod reward;
pub mod rng;
pub mod scene;
pub mod world;

pub use goal::{Goal, GoalType, TargetKind};
pub use ids::{HumanId, RobotId, RobotSet, TargetId, MAX_ROBOTS};
pub use reward::RewardRule;
pub use rng::Rng;
pub use scene::{
    fnv1a64, HumanParams, NearestRoad, RoadGraph, RoadPoint, Scene, SceneError, Target, TownParams,
};
pub use world::{
    EntryEvent, GoalSetError, HumanSnapshot, HumanTruth, RestoreError, RobotSnapshot, StepOutcome,
    World, WorldSnapshot, WORLD_RNG_STREAM,
};

/// A point or displacement in the town, in metres (x east, y north).
pub type Pos = nalgebra::Point2<f32>;
