//! Scenes: the town's map and every parameter of the world, loaded from TOML.
//!
//! A scene is read in two steps: `file.rs` parses the TOML into plain serde
//! structs (unknown keys refused), `validate.rs` checks everything the world
//! relies on and builds the [`Scene`]. The file format is documented in
//! `sim/SCENES.md`. Two scenes ship inside the crate ([`Scene::builtin`]).

mod file;
mod fingerprint;
pub use fingerprint::fnv1a64;
pub mod generate;
mod roads;
pub mod rules;
mod validate;

#[cfg(test)]
mod tests;

pub use generate::{generate, GeneratedTown, TownGenerateError, TownParams};
pub use roads::{NearestRoad, RoadGraph, RoadPoint};

use crate::goal::TargetKind;
use crate::ids::TargetId;
use crate::Pos;
use std::path::Path;

/// The shipped training scene (5 buildings), `sim/scenes/training.toml`.
const TRAINING_TOML: &str = include_str!("../../scenes/training.toml");
/// The shipped testing scene (4 buildings, another layout), `sim/scenes/testing.toml`.
const TESTING_TOML: &str = include_str!("../../scenes/testing.toml");

/// A static target of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Its index in [`Scene::targets`].
    pub id: TargetId,
    /// Its unique name in the scene file.
    pub name: String,
    /// Building, entrance or crossroad.
    pub kind: TargetKind,
    /// Where it is (a building's door point), in metres.
    pub pos: Pos,
}

/// How humans appear and walk (defaults: the authors' released code).
#[derive(Debug, Clone, PartialEq)]
pub struct HumanParams {
    /// At most this many humans at once (10).
    pub max_alive: usize,
    /// A spawn becomes possible once more than this many ticks passed since the last (40).
    pub spawn_gap: u64,
    /// Then a spawn happens with this probability per tick (1/40).
    pub spawn_probability: f64,
    /// A new human heads for a building with this probability (0.9), else leaves.
    pub building_probability: f64,
    /// Walking speed range, metres per tick; each human draws its own.
    pub speed_min: f32,
    /// Upper end of the walking speed range.
    pub speed_max: f32,
    /// Relative weight of each building (in the order of `Scene::buildings()`); uniform if `None`.
    pub building_weights: Option<Vec<f64>>,
}

/// A whole scene: map, robots' and humans' parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The scene's name (file stem, or the name given in the file).
    pub name: String,
    /// Map extent: x in `[0, width]`, y in `[0, height]`, metres.
    pub width: f32,
    /// See `width`.
    pub height: f32,
    /// Radius of each robot's camera disc, metres.
    pub camera_radius: f32,
    /// Robot flying speed, metres per tick.
    pub robot_speed: f32,
    /// Where robots start (robot i at `robot_start[i % len]`).
    pub robot_start: Vec<Pos>,
    /// Human parameters.
    pub humans: HumanParams,
    /// Every static target; `targets[i].id == TargetId(i)`.
    pub targets: Vec<Target>,
    /// The road graph over the targets.
    pub roads: RoadGraph,
    /// Who a building entry pays.
    pub rewards: crate::RewardRule,
}

/// Why a scene was refused: the file (or source name) and the problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scene {source_name}: {problem}")]
pub struct SceneError {
    /// The file path or the built-in name.
    pub source_name: String,
    /// What is wrong, naming the key or target.
    pub problem: String,
}

impl Scene {
    /// A shipped scene by name: `training` or `testing`.
    pub fn builtin(name: &str) -> Result<Scene, SceneError> {
        let text = match name {
            "training" => TRAINING_TOML,
            "testing" => TESTING_TOML,
            _ => {
                return Err(SceneError {
                    source_name: name.to_string(),
                    problem: format!(
                        "no built-in scene of that name (built-in: {})",
                        Self::builtin_names().join(", ")
                    ),
                })
            }
        };
        Self::parse(&format!("built-in {name}"), name, text)
    }

    /// Names of the shipped scenes.
    pub fn builtin_names() -> &'static [&'static str] {
        &["training", "testing"]
    }

    /// A shipped name, or else a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Scene, SceneError> {
        if Self::builtin_names().contains(&name_or_path) {
            Self::builtin(name_or_path)
        } else {
            Self::from_path(Path::new(name_or_path))
        }
    }

    /// [`Scene::load`] for a run that ends on building entries or reward
    /// iterations: a scene under which no human can ever enter a building is
    /// refused too (see [`Scene::no_entry`]), since such a run would never end.
    pub fn load_for_entries(name_or_path: &str) -> Result<Scene, SceneError> {
        let scene = Self::load(name_or_path)?;
        match scene.no_entry() {
            None => Ok(scene),
            Some(why) => Err(SceneError {
                source_name: name_or_path.to_string(),
                problem: format!(
                    "{why}, so a run waiting for entries would never end (bound it with --ticks)"
                ),
            }),
        }
    }

    /// Why no human can ever enter a building in this scene, naming the key;
    /// `None` when entries can happen. A scene without entries is still valid
    /// for a run bounded in ticks (the bridge of section IV-C has no humans).
    pub fn no_entry(&self) -> Option<String> {
        validate::no_entry(&self.humans)
    }

    /// Loads and validates a TOML scene file.
    pub fn from_path(path: &Path) -> Result<Scene, SceneError> {
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            source_name: source_name.clone(),
            problem: format!("cannot read the file: {e}"),
        })?;
        Self::from_toml(&source_name, &text)
    }

    /// Parses and validates TOML text; `source_name` names it in errors.
    ///
    /// The scene's name defaults to the file stem of `source_name`.
    pub fn from_toml(source_name: &str, text: &str) -> Result<Scene, SceneError> {
        let stem = Path::new(source_name)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(source_name);
        Self::parse(source_name, stem, text)
    }

    fn parse(source_name: &str, default_name: &str, text: &str) -> Result<Scene, SceneError> {
        file::parse(text)
            .and_then(|f| validate::build(f, default_name))
            .map_err(|problem| SceneError {
                source_name: source_name.to_string(),
                problem,
            })
    }

    /// The targets of one kind, in index order.
    pub fn targets_of(&self, kind: TargetKind) -> impl Iterator<Item = &Target> {
        self.targets.iter().filter(move |t| t.kind == kind)
    }

    /// The buildings, in index order (the order of `building_weights`).
    pub fn buildings(&self) -> impl Iterator<Item = &Target> {
        self.targets_of(TargetKind::Building)
    }

    /// The entrances, in index order.
    pub fn entrances(&self) -> impl Iterator<Item = &Target> {
        self.targets_of(TargetKind::Entrance)
    }

    /// A target by its id (`None` when out of range).
    pub fn target(&self, id: TargetId) -> Option<&Target> {
        self.targets.get(id.index())
    }

    /// A target by its name in the scene file.
    pub fn target_by_name(&self, name: &str) -> Option<&Target> {
        self.targets.iter().find(|t| t.name == name)
    }

    /// A stable 64-bit fingerprint of the scene's content (checked on snapshot restore).
    ///
    /// FNV-1a over the canonical content: name, map extent, robot and human
    /// parameters, every target (name, kind, coordinates' bits) and every road,
    /// in order. Stable across runs, platforms and versions of this crate
    /// (until the scene format changes, which changes the leading tag).
    pub fn fingerprint(&self) -> u64 {
        fingerprint::of(self)
    }
}
