//! [`WorldSnapshot`]: the world's whole state as plain serde data, and
//! [`World::restore`], which checks it against the scene and rebuilds a world
//! whose continuation is bit-identical to the original's.
//!
//! Positions are stored as `[f32; 2]` (the crate's `nalgebra` has no serde
//! feature). Derived state (camera lists, the spawn tables) is recomputed, not
//! stored.

use super::humans::Human;
use super::{Robot, World};
use crate::goal::{Goal, TargetKind};
use crate::ids::{HumanId, RobotId, RobotSet, TargetId, MAX_ROBOTS};
use crate::rng::Rng;
use crate::scene::{RoadPoint, Scene};
use crate::Pos;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The world's whole state, serialisable (restores bit-identically).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldSnapshot {
    /// [`Scene::fingerprint`] of the scene it was taken on.
    pub scene_fingerprint: u64,
    /// The tick it was taken at.
    pub tick: u64,
    /// The world's random generator, mid-stream.
    pub rng: Rng,
    /// The id the next spawned human gets.
    pub next_human: u32,
    /// Tick of the last spawn (0 before any).
    pub last_spawn_tick: u64,
    /// Entries into buildings so far.
    pub entered: u64,
    /// Entries observed by at least one robot so far.
    pub captured: u64,
    /// Alive humans, ascending id.
    pub humans: Vec<HumanSnapshot>,
    /// Every robot slot, present or not, by slot index.
    pub robots: Vec<RobotSnapshot>,
}

/// One human in a [`WorldSnapshot`] (true goal included: replay side).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HumanSnapshot {
    /// The human.
    pub id: HumanId,
    /// Position, metres.
    pub pos: [f32; 2],
    /// The node it walks to next.
    pub next: TargetId,
    /// Its true goal.
    pub goal: TargetId,
    /// Its speed, metres per tick.
    pub speed: f32,
}

/// One robot slot in a [`WorldSnapshot`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotSnapshot {
    /// Position, metres.
    pub pos: [f32; 2],
    /// Its goal (`None`: hover).
    pub goal: Option<Goal>,
    /// Whether the slot holds a robot.
    pub present: bool,
}

/// Why a snapshot could not be restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RestoreError {
    /// The snapshot was taken on another scene (or another version of it).
    #[error(
        "cannot restore world snapshot: it was taken on another scene (fingerprint {snapshot:016x}, scene `{scene}` has {fingerprint:016x})"
    )]
    OtherScene {
        /// The fingerprint the snapshot carries.
        snapshot: u64,
        /// The scene it was restored on.
        scene: String,
        /// That scene's fingerprint.
        fingerprint: u64,
    },
    /// The snapshot contradicts itself or its scene; says how.
    #[error("cannot restore world snapshot: {0}")]
    Inconsistent(String),
}

impl World {
    /// The whole state.
    pub fn snapshot(&self) -> WorldSnapshot {
        WorldSnapshot {
            scene_fingerprint: self.scene.fingerprint(),
            tick: self.tick,
            rng: self.rng.clone(),
            next_human: self.next_human,
            last_spawn_tick: self.last_spawn_tick,
            entered: self.entered,
            captured: self.captured,
            humans: self
                .humans
                .iter()
                .map(|h| HumanSnapshot {
                    id: h.id,
                    pos: [h.at.pos.x, h.at.pos.y],
                    next: h.at.next,
                    goal: h.goal,
                    speed: h.speed,
                })
                .collect(),
            robots: self
                .robots
                .iter()
                .map(|r| RobotSnapshot {
                    pos: [r.pos.x, r.pos.y],
                    goal: r.goal,
                    present: r.present,
                })
                .collect(),
        }
    }

    /// Rebuilds a world from a snapshot taken on the same scene.
    ///
    /// Refuses a snapshot of another scene (fingerprint mismatch) and one that
    /// is inconsistent in itself (unknown targets, humans out of order, a goal
    /// tracking a human not in town, …). The cameras are recomputed; the last
    /// step's outcome is not part of the state and starts empty.
    pub fn restore(scene: Arc<Scene>, snapshot: WorldSnapshot) -> Result<World, RestoreError> {
        let fail = |m: String| Err(RestoreError::Inconsistent(m));
        let fingerprint = scene.fingerprint();
        if snapshot.scene_fingerprint != fingerprint {
            return Err(RestoreError::OtherScene {
                snapshot: snapshot.scene_fingerprint,
                scene: scene.name.clone(),
                fingerprint,
            });
        }
        if snapshot.last_spawn_tick > snapshot.tick {
            return fail(format!(
                "last spawn tick {} is after the snapshot's tick {}",
                snapshot.last_spawn_tick, snapshot.tick
            ));
        }
        if snapshot.captured > snapshot.entered {
            return fail("more entries captured than entered".into());
        }
        let targets = scene.targets.len();
        let mut previous: Option<HumanId> = None;
        for h in &snapshot.humans {
            if previous.is_some_and(|p| p >= h.id) || h.id.0 >= snapshot.next_human {
                return fail(format!(
                    "human {} is out of order or not below next_human {}",
                    h.id.0, snapshot.next_human
                ));
            }
            previous = Some(h.id);
            if h.next.index() >= targets || h.goal.index() >= targets {
                return fail(format!("human {} names an unknown target", h.id.0));
            }
            if scene.targets[h.goal.index()].kind == TargetKind::Crossroad {
                return fail(format!("human {} is heading for a crossroad", h.id.0));
            }
            if !(h.pos.iter().all(|c| c.is_finite()) && h.speed.is_finite() && h.speed >= 0.0) {
                return fail(format!(
                    "human {} has a non-finite position or speed",
                    h.id.0
                ));
            }
        }
        if snapshot.robots.len() > MAX_ROBOTS {
            return fail(format!(
                "{} robot slots, at most {MAX_ROBOTS}",
                snapshot.robots.len()
            ));
        }
        for (i, r) in snapshot.robots.iter().enumerate() {
            if !r.pos.iter().all(|c| c.is_finite()) {
                return fail(format!("robot {i} has a non-finite position"));
            }
            match r.goal {
                Some(_) if !r.present => {
                    return fail(format!("robot {i} is absent but has a goal"));
                }
                Some(Goal::Monitor(t)) if t.index() >= targets => {
                    return fail(format!("robot {i} monitors unknown target {}", t.0));
                }
                Some(Goal::Track(h)) if !snapshot.humans.iter().any(|x| x.id == h) => {
                    return fail(format!("robot {i} tracks human {}, not in town", h.0));
                }
                _ => {}
            }
        }

        let mut world = World::empty(scene, snapshot.rng);
        world.tick = snapshot.tick;
        world.next_human = snapshot.next_human;
        world.last_spawn_tick = snapshot.last_spawn_tick;
        world.entered = snapshot.entered;
        world.captured = snapshot.captured;
        world.humans.extend(snapshot.humans.iter().map(|h| Human {
            id: h.id,
            at: RoadPoint {
                pos: Pos::new(h.pos[0], h.pos[1]),
                next: h.next,
            },
            goal: h.goal,
            speed: h.speed,
            arrived: false,
        }));
        let mut present = RobotSet::EMPTY;
        for (i, r) in snapshot.robots.iter().enumerate() {
            world.robots.push(Robot {
                pos: Pos::new(r.pos[0], r.pos[1]),
                goal: r.goal,
                present: r.present,
            });
            world
                .cameras
                .push(Vec::with_capacity(world.humans.capacity().max(16)));
            if r.present {
                present.insert(RobotId(i as u16));
            }
        }
        world.present = present;
        world.outcome.tick = world.tick;
        world.update_cameras();
        Ok(world)
    }
}
