//! Whether a team settled, recomputed from what a run wrote (`goals.jsonl`)
//! and the robots' positions of a replay in the in-process engine, without
//! the summary's code (`town::equilibrium`), so a bug there cannot make an
//! evidence test agree with it.

use imarl_core::engine::inproc::Engine;
use imarl_core::report::goal_label;
use imarl_core::spec::RunSpec;
use imarl_core::town::EQUILIBRIUM_WINDOW;
use imarl_sim::{Goal, RobotId, Scene, TargetKind};
use std::path::Path;
use std::sync::Arc;

/// One robot's comparison at a probed tick: the utility `Q` (eq. 6, no
/// movement cost, no tie rule) of its own goal and of its best alternative.
#[derive(Debug, Clone)]
pub struct Response {
    /// The robot.
    pub robot: u16,
    /// `Q` of the goal it holds.
    pub own: f32,
    /// The largest `Q` of any other candidate goal (−∞ when it has none).
    pub best_other: f32,
    /// That goal, as goals.jsonl writes it.
    pub best_other_goal: String,
}

impl Response {
    /// `own − best_other`: ≥ 0 when no alternative is better (NaN stays NaN).
    pub fn gap(&self) -> f32 {
        self.own - self.best_other
    }
}

/// A run's settling, tick by tick.
#[derive(Debug, Clone)]
pub struct Settling {
    /// `distinct[t]`: at tick `t` every robot held a building of its own,
    /// pairwise different, with the door inside its camera (`[0]` is false).
    pub distinct: Vec<bool>,
    /// The first tick of the first run of [`EQUILIBRIUM_WINDOW`] distinct ticks.
    pub equilibrium: Option<u64>,
    /// Every robot's best-response comparison by `Q` at the equilibrium
    /// tick, under its own beliefs at that tick (only when asked for).
    pub responses: Vec<Response>,
    /// The same by the utility it decides with (`Q` less movement cost).
    pub costed_responses: Vec<Response>,
    /// The robots' first goals (`goals.jsonl`'s tick-0 lines), by robot.
    pub first_goals: Vec<String>,
}

impl Settling {
    /// Share of the ticks after `from` (exclusive) with distinct buildings,
    /// as (distinct ticks, ticks).
    pub fn distinct_after(&self, from: u64) -> (u64, u64) {
        let after = self.distinct.iter().skip(from as usize + 1);
        let total = after.clone().count() as u64;
        (after.filter(|d| **d).count() as u64, total)
    }
}

/// The goal changes of `goals.jsonl`: (tick, robot, label).
pub fn goal_changes(dir: &Path) -> Vec<(u64, usize, String)> {
    let text = std::fs::read_to_string(dir.join("goals.jsonl")).unwrap();
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (
                v["tick"].as_u64().unwrap(),
                v["robot"].as_u64().unwrap() as usize,
                v["goal"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Replays the run of `dir` (its `run.json`, in the in-process engine, which
/// equals the processes) and recomputes its settling from its `goals.jsonl`
/// and the replay's positions. With `probe`, also every robot's best-response
/// comparison at the equilibrium tick (intent policy only).
pub fn settling(dir: &Path, probe: bool) -> Settling {
    let spec = RunSpec::load(dir).unwrap();
    let scene = Arc::new(Scene::load(&spec.scene).unwrap());
    let policy = imarl_nodes::agent::initial_policy(&spec).unwrap();
    let mut engine = Engine::new(&spec, scene.clone(), policy, false).unwrap();
    let changes = goal_changes(dir);
    let n = spec.agents;
    let first_goals = (0..n)
        .map(|r| {
            changes
                .iter()
                .find(|c| c.0 == 0 && c.1 == r)
                .map_or("none".to_string(), |c| c.2.clone())
        })
        .collect();
    let mut goals = vec!["none".to_string(); n];
    let mut next = 0;
    let mut distinct = vec![false];
    let mut run_start: Option<u64> = None;
    let mut start_responses = (Vec::new(), Vec::new());
    let mut equilibrium = None;
    let mut responses = (Vec::new(), Vec::new());
    let mut t = 0;
    loop {
        t += 1;
        engine.run_until(t).unwrap();
        let world = engine.town().world();
        if world.tick() < t {
            break;
        }
        // The world at tick t acts on the decisions made before t.
        while next < changes.len() && changes[next].0 < t {
            goals[changes[next].1] = changes[next].2.clone();
            next += 1;
        }
        // The replay is of the same run: its goals are the file's (a tracked
        // human who entered a building ends the goal unlogged).
        for (r, goal) in goals.iter().enumerate() {
            let replayed = goal_label(&scene, world.goal(RobotId(r as u16)));
            assert!(
                &replayed == goal || (replayed == "none" && goal.starts_with("track:")),
                "{}: the replay's robot {r} holds {replayed}, goals.jsonl {goal} at tick {t}",
                dir.display()
            );
        }
        let held = distinct_buildings(&scene, &goals, |r| world.robot_pos(RobotId(r as u16)));
        distinct.push(held);
        if equilibrium.is_some() {
            continue;
        }
        if !held {
            run_start = None;
            continue;
        }
        if run_start.is_none() {
            run_start = Some(t);
            if probe {
                start_responses = best_responses(&engine);
            }
        }
        if t + 1 - run_start.unwrap() >= EQUILIBRIUM_WINDOW {
            equilibrium = run_start;
            responses = std::mem::take(&mut start_responses);
        }
    }
    Settling {
        distinct,
        equilibrium,
        responses: responses.0,
        costed_responses: responses.1,
        first_goals,
    }
}

/// Whether every robot's goal label names a building, pairwise different,
/// whose door is within the camera radius of the robot's position.
fn distinct_buildings(
    scene: &Scene,
    goals: &[String],
    pos: impl Fn(usize) -> Option<imarl_sim::Pos>,
) -> bool {
    let mut held: Vec<&str> = Vec::new();
    for (r, goal) in goals.iter().enumerate() {
        let Some(name) = goal.strip_prefix("building:") else {
            return false;
        };
        let Some(target) = scene
            .targets
            .iter()
            .find(|t| t.kind == TargetKind::Building && t.name == name)
        else {
            return false;
        };
        let Some(at) = pos(r) else { return false };
        if (target.pos - at).norm() > scene.camera_radius || held.contains(&name) {
            return false;
        }
        held.push(name);
    }
    !goals.is_empty()
}

/// Every robot's own goal against its best alternative under its own
/// beliefs at the engine's current tick (copies of the agents, given what
/// they would be given if called now): by `Q` alone, and by the utility the
/// agent decides with at evaluation, `Q` less its movement cost for the
/// flight to the goal.
fn best_responses(engine: &Engine) -> (Vec<Response>, Vec<Response>) {
    let world = engine.town().world();
    let t = world.tick();
    let scene = world.scene();
    let mut agents = engine.agents_informed_now();
    let mut plain = Vec::new();
    let mut costed = Vec::new();
    for (r, agent) in agents.iter_mut().enumerate() {
        let robot = RobotId(r as u16);
        agent.choose_goal(t);
        let own_goal = world.goal(robot).expect("a settled robot has a goal");
        let history = agent.history();
        let at = history.latest_robot(robot).map(|o| o.pos);
        let cost = agent.config().movement_cost;
        let flight = |g: Goal| {
            let to = match g {
                Goal::Monitor(target) => Some(scene.targets[target.index()].pos),
                Goal::Track(h) => history
                    .human_slot(h)
                    .and_then(|s| history.latest_human(s))
                    .map(|o| o.pos),
            };
            match (at, to) {
                (Some(a), Some(b)) => (cost * (b - a).norm() as f64) as f32,
                _ => 0.0,
            }
        };
        plain.push(compare(robot, own_goal, agent.values(), |_| 0.0, scene));
        costed.push(compare(robot, own_goal, agent.values(), flight, scene));
    }
    (plain, costed)
}

/// `own_goal` against the best other goal of `values`, each less `cost(goal)`.
fn compare(
    robot: RobotId,
    own_goal: Goal,
    values: &[(Goal, f32)],
    cost: impl Fn(Goal) -> f32,
    scene: &Scene,
) -> Response {
    let own = values
        .iter()
        .find(|(g, _)| *g == own_goal)
        .map(|(g, q)| q - cost(*g))
        .expect("a robot's own goal is among its candidates");
    // NaN-aware: a NaN alternative makes best_other NaN, so the gap is NaN
    // and any `gap >= -margin` check fails.
    let mut best_other = f32::NEG_INFINITY;
    let mut best_other_goal = None;
    for &(g, q) in values.iter().filter(|(g, _)| *g != own_goal) {
        let u = q - cost(g);
        if u.is_nan() || best_other.is_nan() {
            best_other = f32::NAN;
        } else if u > best_other {
            (best_other, best_other_goal) = (u, Some(g));
        }
    }
    Response {
        robot: robot.0,
        own,
        best_other,
        best_other_goal: goal_label(scene, best_other_goal),
    }
}
