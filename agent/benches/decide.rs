//! Timing of one agent's decision, printed as a table (no criterion: a plain
//! `harness = false` bench). Run: `cargo bench -p imarl-agent`.
//!
//! * "belief update": eq. 11–12 for every other robot and human
//!   ([`Agent::update_beliefs`]);
//! * "decision": the utility of every candidate goal from the current beliefs
//!   plus the choice ([`Agent::choose_goal`]).

use imarl_agent::{Agent, AgentConfig, Policy, PolicyKind, Source, Theta};
use imarl_sim::{HumanId, Pos, Rng, RobotId, Scene, TargetKind};
use std::sync::Arc;
use std::time::Instant;

fn percentiles(mut ns: Vec<u128>) -> (f64, f64, f64) {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q) as usize] as f64 / 1000.0;
    (at(0.5), at(0.99), at(1.0))
}

fn setup(scene: &Arc<Scene>, robots: u16, humans: u32) -> Agent {
    let mut a = Agent::new(
        RobotId(0),
        scene.clone(),
        AgentConfig::evaluation(PolicyKind::Intent),
        1,
    );
    let mut theta = Theta::zeros();
    let mut rng = Rng::new(3);
    for t in theta.0.iter_mut() {
        *t = rng.range_f32(-1.0, 1.0);
    }
    a.set_policy(Policy {
        theta,
        ..Policy::default()
    });
    let gates: Vec<_> = scene.targets_of(TargetKind::Entrance).collect();
    let goals: Vec<_> = scene
        .targets
        .iter()
        .filter(|t| t.kind != TargetKind::Crossroad)
        .collect();
    let mut walks = Vec::new();
    for _ in 0..humans {
        let from = gates[rng.below(gates.len() as u64) as usize].pos;
        let to = goals[rng.below(goals.len() as u64) as usize].id;
        let mut out = vec![Pos::origin(); 200];
        scene
            .roads
            .predict_walk(from, to, rng.range_f32(0.8, 1.2), &mut out);
        walks.push((rng.below(150) as usize, out));
    }
    let dirs: Vec<(Pos, nalgebra::Vector2<f32>)> = (0..robots)
        .map(|_| {
            let p = Pos::new(rng.range_f32(0.0, 200.0), rng.range_f32(0.0, 200.0));
            let angle = rng.range_f32(0.0, std::f32::consts::TAU);
            (p, nalgebra::Vector2::new(angle.cos(), angle.sin()))
        })
        .collect();
    for t in 0..16u64 {
        for (r, (p, d)) in dirs.iter().enumerate() {
            a.observe_robot(t, RobotId(r as u16), p + d * (2.0 * t as f32));
        }
        for (h, (offset, w)) in walks.iter().enumerate() {
            a.observe_human(
                t,
                HumanId(h as u32),
                w[offset + t as usize],
                Source::Teammate,
            );
        }
    }
    a
}

fn main() {
    let scene = Arc::new(Scene::builtin("training").expect("training scene"));
    println!("| robots | humans | candidate goals | belief update p50 / p99 (µs) | decision p50 / p99 / max (µs) |");
    println!("|---:|---:|---:|---:|---:|");
    for (robots, humans) in [(3u16, 10u32), (10, 50), (64, 200)] {
        let mut a = setup(&scene, robots, humans);
        let (mut beliefs, mut decisions) = (Vec::new(), Vec::new());
        for i in 0..400 {
            let start = Instant::now();
            a.update_beliefs(15);
            let mid = Instant::now();
            std::hint::black_box(a.choose_goal(15));
            let end = Instant::now();
            if i >= 20 {
                beliefs.push((mid - start).as_nanos());
                decisions.push((end - mid).as_nanos());
            }
        }
        let (b50, b99, _) = percentiles(beliefs);
        let (d50, d99, dmax) = percentiles(decisions);
        println!(
            "| {robots} | {humans} | {} | {b50:.1} / {b99:.1} | {d50:.2} / {d99:.2} / {dmax:.2} |",
            a.values().len()
        );
    }
}
