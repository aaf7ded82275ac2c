//! The positions a figure needs and a run's files do not hold: the run is
//! replayed in-process ([`imarl_core::engine::inproc::Engine`], lockstep and
//! deterministic for a seed, so it is the same run), sampling every robot's
//! position and whether the team is on pairwise different buildings.

use super::goals::Timeline;
use anyhow::{Context, Result};
use imarl_agent::Policy;
use imarl_core::engine::inproc::Engine;
use imarl_core::report::goal_label;
use imarl_core::spec::RunSpec;
use imarl_sim::{RobotId, Scene};
use std::path::Path;
use std::sync::Arc;

/// What the replay saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The replayed run's scene.
    pub scene: Arc<Scene>,
    /// Per robot, its position every `every` ticks up to `window`.
    pub paths: Vec<Vec<(f32, f32)>>,
    /// Sampling period of `paths`, ticks.
    pub every: u64,
    /// Last tick of `paths`.
    pub window: u64,
    /// Per tick, whether every robot hovers over its own building ([`imarl_core::town::distinct_buildings`]).
    pub distinct: Vec<bool>,
    /// Ticks at which a robot's goal differed from the run's `goals.jsonl`
    /// (0: the replay is the recorded run; a robot hovering with no goal after
    /// its tracked human left is not counted).
    pub goal_mismatches: u64,
}

/// Replays the run in `run_dir` (its `run.json` and θ) in-process, calling
/// `each` with the town after every tick; the run's scene and team size.
pub fn replay(
    run_dir: &Path,
    each: impl FnMut(&imarl_core::town::Town),
) -> Result<(Arc<Scene>, usize)> {
    let spec = RunSpec::load(run_dir)?;
    let scene = Arc::new(
        Scene::load(&spec.scene).with_context(|| format!("scene of {}", run_dir.display()))?,
    );
    let policy = match &spec.theta_in {
        None => Policy::default(),
        Some(path) => {
            imarl_agent::checkpoint::load_policy_of(path, spec.policy).with_context(|| {
                format!("cannot load θ {} of {}", path.display(), run_dir.display())
            })?
        }
    };
    let mut engine = Engine::new(&spec, scene.clone(), policy, false)?;
    engine.run(each)?;
    Ok((scene, spec.agents))
}

/// Replays the run in `run_dir` in-process, sampling positions every
/// `every` ticks up to tick `window`.
pub fn record(run_dir: &Path, timeline: &Timeline, window: u64, every: u64) -> Result<Recording> {
    let spec = RunSpec::load(run_dir)?;
    let robots = spec.agents;
    let every = every.max(1);
    let mut paths = vec![Vec::new(); robots];
    let mut distinct = Vec::new();
    let mut goal_mismatches = 0;
    let (scene, _) = replay(run_dir, |town| {
        let world = town.world();
        let tick = world.tick();
        distinct.push(imarl_core::town::distinct_buildings(world));
        if tick <= window && tick.is_multiple_of(every) {
            for (robot, pos) in world.robots() {
                if let Some(path) = paths.get_mut(robot.index()) {
                    path.push((pos.x, pos.y));
                }
            }
        }
        // The engine reports a tick after moving the world to it and before
        // that tick's decisions (the last report: after them).
        let decided = if town.finished() {
            tick
        } else {
            tick.saturating_sub(1)
        };
        let differs = (0..robots).any(|r| match world.goal(RobotId(r as u16)) {
            // Hovering after a tracked human left is not a goal change.
            None => false,
            Some(goal) => {
                timeline.goal_at(r, decided) != Some(goal_label(world.scene(), Some(goal)).as_str())
            }
        });
        goal_mismatches += differs as u64;
    })?;
    Ok(Recording {
        scene,
        paths,
        every,
        window,
        distinct,
        goal_mismatches,
    })
}
