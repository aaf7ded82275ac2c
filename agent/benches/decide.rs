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
use imarl_agent::Agent;
use imarl_sim::Scene;
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

const SIZES: [(u16, u32); 3] = [(3, 10), (16, 50), (64, 200)];

/// Robot 0's agent after a full window of synthetic observations.
fn setup(scene: &Arc<Scene>, robots: u16, humans: u32) -> (Agent, u64) {
    imarl_agent::synthetic::agent_knowing(scene, robots, humans)
        .expect("the training scene has gates and goals")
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
