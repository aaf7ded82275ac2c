//! A fixed number of belief updates on the bench's input, for a profiler
//! whose counts must repeat on a busy machine (criterion picks its own
//! iteration count):
//! `valgrind --tool=callgrind target/release/examples/belief_profile 64 200 20`.
//! Arguments: robots, humans, updates (default 64 200 20). Prints the
//! fastest and the median update (wall time: noisy on a shared machine).

use imarl_sim::Scene;
use std::sync::Arc;

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("robots humans updates, as integers"))
        .collect();
    let arg = |i: usize, default: u64| args.get(i).copied().unwrap_or(default);
    let (robots, humans, updates) = (arg(0, 64) as u16, arg(1, 200) as u32, arg(2, 20));
    let scene = Arc::new(Scene::builtin("training").expect("the training scene ships"));
    let (mut agent, tick) = imarl_agent::synthetic::agent_knowing(&scene, robots, humans)
        .expect("the training scene has gates and goals");
    let mut us = Vec::with_capacity(updates as usize);
    for _ in 0..updates {
        let start = std::time::Instant::now();
        agent.update_beliefs(std::hint::black_box(tick));
        us.push(start.elapsed().as_secs_f64() * 1e6);
    }
    us.sort_by(f64::total_cmp);
    let sum: f32 = agent.beliefs().robots().flat_map(|(_, b)| b).sum();
    let (min, p50) = (
        us.first().copied().unwrap_or(0.0),
        us[us.len() / 2..].first().copied().unwrap_or(0.0),
    );
    println!("{updates} updates at {robots}x{humans}: min {min:.1} µs, p50 {p50:.1} µs (robot beliefs sum {sum})");
}
