//! A synthetic scene state for benchmarks: one agent that has watched other
//! robots (half hovering over a target, half flying a road toward one) and
//! humans (walking from a gate toward a building or a gate) for a full window.
//! The criterion benches and `imarl-bench` time decisions on it.

use crate::{Agent, AgentConfig, Policy, PolicyKind, Source, Theta};
use imarl_sim::{HumanId, Pos, Rng, RobotId, Scene, TargetKind};
use std::sync::Arc;

/// Robot 0's agent with a random θ and a full window of observations of
/// `robots − 1` other robots and `humans` humans; returns it with the tick of
/// the last observation; `None` when the scene has no entrance or no goal.
pub fn agent_knowing(scene: &Arc<Scene>, robots: u16, humans: u32) -> Option<(Agent, u64)> {
    agent_of_kind_knowing(PolicyKind::Intent, scene, robots, humans)
}

/// [`agent_knowing`] with another policy (`Rnn`: its seeded initial W).
pub fn agent_of_kind_knowing(
    policy: PolicyKind,
    scene: &Arc<Scene>,
    robots: u16,
    humans: u32,
) -> Option<(Agent, u64)> {
    let config = AgentConfig::training(policy);
    let window = config.window;
    let mut agent = Agent::new(RobotId(0), scene.clone(), config, 1);
    let mut rng = Rng::new(3);
    let mut theta = Theta::zeros();
    for v in theta.0.iter_mut() {
        *v = rng.range_f32(-1.0, 1.0);
    }
    agent.set_policy(Policy {
        theta,
        ..Policy::default()
    });
    let gates: Vec<Pos> = scene
        .targets_of(TargetKind::Entrance)
        .map(|t| t.pos)
        .collect();
    let goals: Vec<_> = scene
        .targets
        .iter()
        .filter(|t| t.kind != TargetKind::Crossroad)
        .collect();
    if gates.is_empty() || goals.is_empty() {
        return None;
    }
    let steps = window as usize + 200;
    let walk = |from: Pos, speed: f32, rng: &mut Rng| {
        let to = goals[rng.below(goals.len() as u64) as usize];
        let mut out = vec![Pos::origin(); steps];
        scene.roads.predict_walk(from, to.id, speed, &mut out);
        let offset = rng.below(150) as usize;
        out.drain(..offset);
        out
    };
    let mut tracks: Vec<Vec<Pos>> = Vec::new();
    for r in 0..robots {
        if r % 2 == 1 {
            // Hovering over a target, with a little jitter.
            let at = goals[rng.below(goals.len() as u64) as usize].pos;
            tracks.push(
                (0..window)
                    .map(|_| {
                        Pos::new(
                            at.x + rng.range_f32(-0.5, 0.5),
                            at.y + rng.range_f32(-0.5, 0.5),
                        )
                    })
                    .collect(),
            );
        } else {
            let from = scene.robot_start.first().copied().unwrap_or(gates[0]);
            tracks.push(walk(from, scene.robot_speed, &mut rng));
        }
    }
    let walkers: Vec<Vec<Pos>> = (0..humans)
        .map(|_| {
            let from = gates[rng.below(gates.len() as u64) as usize];
            let speed = rng.range_f32(0.8, 1.2);
            walk(from, speed, &mut rng)
        })
        .collect();
    for t in 0..window {
        for (r, track) in tracks.iter().enumerate() {
            agent.observe_robot(t, RobotId(r as u16), track[t as usize]);
        }
        for (h, track) in walkers.iter().enumerate() {
            agent.observe_human(t, HumanId(h as u32), track[t as usize], Source::Teammate);
        }
    }
    Some((agent, window - 1))
}
