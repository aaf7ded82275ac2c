//! Scene-level tests of the agent (they need `imarl_sim::Scene`): shared
//! fixtures here, the tests by topic in the submodules.

mod anticipation;
mod belief_reference;
mod inference;
mod learning;
mod runtime;

use crate::{Agent, AgentConfig, PolicyKind};
use imarl_sim::{Goal, HumanId, Pos, RobotId, Scene, TargetId};
use std::sync::Arc;

pub(super) const ME: RobotId = RobotId(0);

pub(super) fn training() -> Arc<Scene> {
    Arc::new(Scene::builtin("training").expect("the training scene loads"))
}

/// A 100 m square: one building north of a crossroad, two gates west and east.
pub(super) fn tiny() -> Arc<Scene> {
    let text = r#"
        [map]
        width = 100.0
        height = 100.0
        [robots]
        camera_radius = 10.0
        speed = 2.0
        [[building]]
        name = "house"
        pos = [50.0, 90.0]
        [[entrance]]
        name = "west"
        pos = [0.0, 50.0]
        [[entrance]]
        name = "east"
        pos = [100.0, 50.0]
        [[crossroad]]
        name = "cross"
        pos = [50.0, 50.0]
        [[road]]
        between = ["west", "cross"]
        [[road]]
        between = ["east", "cross"]
        [[road]]
        between = ["house", "cross"]
    "#;
    Arc::new(Scene::from_toml("tiny.toml", text).expect("the tiny scene loads"))
}

pub(super) fn target(scene: &Scene, name: &str) -> TargetId {
    scene.target_by_name(name).expect("target exists").id
}

pub(super) fn agent(scene: &Arc<Scene>, config: AgentConfig) -> Agent {
    Agent::new(ME, scene.clone(), config, 7)
}

pub(super) fn eval() -> AgentConfig {
    AgentConfig::evaluation(PolicyKind::Intent)
}

/// Positions of a human walking the roads from `from` to `goal` at `speed` m/tick.
pub(super) fn walk(scene: &Scene, from: &str, goal: &str, speed: f32, ticks: usize) -> Vec<Pos> {
    let mut out = vec![Pos::origin(); ticks];
    let start = scene.target_by_name(from).unwrap().pos;
    scene
        .roads
        .predict_walk(start, target(scene, goal), speed, &mut out);
    out
}

pub(super) fn robot_belief(a: &Agent, robot: RobotId, goal: Goal) -> f32 {
    let b = a.beliefs();
    b.robot(robot).unwrap()[b.goal_index(goal).unwrap()]
}

pub(super) fn human_belief(a: &Agent, human: HumanId, goal: TargetId) -> f32 {
    let b = a.beliefs();
    let i = b.human_goals().iter().position(|&g| g == goal).unwrap();
    b.human(human).unwrap()[i]
}
