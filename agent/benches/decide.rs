//! Criterion micro-benchmarks of one agent's decision, at robots × humans
//! 3×10, 16×50 and 64×200 on the training scene:
//!
//! * `belief_update`: eq. 11–12 for every other robot and human
//!   ([`Agent::update_beliefs`]);
//! * `choose_goal`: the utility of every candidate goal from the current
//!   beliefs plus the ε-greedy choice ([`Agent::choose_goal`], eq. 4–6, 10);
//! * `aggregates`: the once-per-decision sums of the beliefs that every
//!   candidate's φ is read from ([`Aggregates::update`]).
//!
//! The input is the one `imarl-bench` times end to end
//! (`supervisor/src/bench/decision.rs`, `setup`): R − 1 other robots, half
//! hovering over a target and half flying a road, and H humans walking from
//! a gate, over a full 16-tick window. Run: `cargo bench -p imarl-agent --bench decide`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use imarl_agent::features::Aggregates;
use imarl_agent::{Agent, AgentConfig, Policy, PolicyKind, Source, Theta};
use imarl_sim::{HumanId, Pos, Rng, RobotId, Scene, TargetKind};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

const SIZES: [(u16, u32); 3] = [(3, 10), (16, 50), (64, 200)];

/// Robot 0's agent with a random θ and a full window of observations of
/// `robots − 1` other robots and `humans` humans, and the last tick.
fn setup(scene: &Arc<Scene>, robots: u16, humans: u32) -> (Agent, u64) {
    let config = AgentConfig::training(PolicyKind::Intent);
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
    (agent, window - 1)
}

fn bench_decision(c: &mut Criterion) {
    let scene = Arc::new(Scene::builtin("training").expect("the training scene ships"));
    let mut group = c.benchmark_group("belief_update");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(3));
    for (robots, humans) in SIZES {
        let (mut agent, tick) = setup(&scene, robots, humans);
        group.bench_function(
            BenchmarkId::from_parameter(format!("{robots}x{humans}")),
            |b| b.iter(|| agent.update_beliefs(black_box(tick))),
        );
    }
    group.finish();

    let mut group = c.benchmark_group("choose_goal");
    for (robots, humans) in SIZES {
        let (mut agent, tick) = setup(&scene, robots, humans);
        agent.update_beliefs(tick);
        group.bench_function(
            BenchmarkId::from_parameter(format!("{robots}x{humans}")),
            |b| b.iter(|| agent.choose_goal(black_box(tick))),
        );
    }
    group.finish();

    let mut group = c.benchmark_group("aggregates");
    for (robots, humans) in SIZES {
        let (mut agent, tick) = setup(&scene, robots, humans);
        agent.update_beliefs(tick);
        let mut aggregates = Aggregates::default();
        group.bench_function(
            BenchmarkId::from_parameter(format!("{robots}x{humans}")),
            |b| b.iter(|| aggregates.update(black_box(agent.beliefs()), &scene)),
        );
    }
    group.finish();
}

criterion_group!(benches, bench_decision);
criterion_main!(benches);
