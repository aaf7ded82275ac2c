//! Cost of one `World::step` (no criterion: prints a table).
//!
//! `cargo bench -p imarl-sim --bench step`. The target is a few µs for 64
//! robots and 200 humans, far below an agent's decision.

use imarl_sim::{Goal, RobotId, Scene, TargetId, World};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

/// Runs `ticks` steps of a world with `robots` robots and a crowd capped at
/// `humans`; returns (mean µs per step, mean humans alive, mean camera
/// entries per step over all robots).
fn measure(robots: usize, humans: usize, ticks: u32) -> (f64, f64, f64) {
    let mut scene = Scene::builtin("training").unwrap();
    if humans > 10 {
        // Spawn every tick and walk slowly so the cap is reached and held.
        scene.humans.max_alive = humans;
        scene.humans.spawn_gap = 0;
        scene.humans.spawn_probability = 1.0;
        scene.humans.speed_min = 0.3;
        scene.humans.speed_max = 0.5;
    }
    let targets = scene.targets.len() as u16;
    let mut world = World::new(Arc::new(scene), 1, robots);
    let drive = |world: &mut World| {
        let t = world.tick();
        for r in 0..robots as u16 {
            if (t + u64::from(r) * 7).is_multiple_of(100) {
                let goal = match world.camera(RobotId(r)).first() {
                    Some(&(h, _)) if r.is_multiple_of(3) => Goal::Track(h),
                    _ => Goal::Monitor(TargetId((t as u16 / 100 + r) % targets)),
                };
                world.set_goal(RobotId(r), goal).unwrap();
            }
        }
    };
    for _ in 0..2_000 {
        drive(&mut world);
        world.step();
    }
    let (mut alive, mut seen) = (0usize, 0usize);
    let mut elapsed = 0.0;
    for _ in 0..ticks {
        drive(&mut world);
        let start = Instant::now();
        black_box(world.step());
        elapsed += start.elapsed().as_secs_f64();
        alive += world.human_count();
        seen += (0..robots as u16)
            .map(|r| world.camera(RobotId(r)).len())
            .sum::<usize>();
    }
    let per_tick = |x: usize| x as f64 / f64::from(ticks);
    (
        elapsed * 1e6 / f64::from(ticks),
        per_tick(alive),
        per_tick(seen),
    )
}

fn main() {
    println!(
        "{:>7} {:>12} {:>14} {:>10}",
        "robots", "humans", "camera rows", "µs/step"
    );
    for (robots, humans) in [(3, 10), (8, 10), (64, 10), (64, 200)] {
        let (us, alive, seen) = measure(robots, humans, 20_000);
        println!("{robots:>7} {alive:>12.1} {seen:>14.1} {us:>10.3}");
    }
}
