//! A step allocates nothing in steady state: the outcome's and the cameras'
//! buffers are reused and humans live in a `Vec` reserved for `max_alive`.
//!
//! This is an integration test (its own binary) because it installs a counting
//! global allocator; counting is per thread, so the harness's other threads do
//! not disturb it.

use imarl_sim::{Goal, RobotId, Scene, TargetId, World};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::Arc;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn steady_state_steps_do_not_allocate() {
    let scene = Arc::new(Scene::builtin("training").unwrap());
    let targets = scene.targets.len() as u16;
    let mut world = World::new(scene, 5, 8);
    let drive = |world: &mut World| {
        let t = world.tick();
        for r in 0..8u16 {
            if (t + u64::from(r) * 13).is_multiple_of(50) {
                let goal = match world.camera(RobotId(r)).first() {
                    Some(&(h, _)) if r.is_multiple_of(2) => Goal::Track(h),
                    _ => Goal::Monitor(TargetId((t as u16 / 50 + r) % targets)),
                };
                world.set_goal(RobotId(r), goal).unwrap();
            }
        }
    };
    // Warm up: every buffer reaches its working size.
    for _ in 0..20_000 {
        drive(&mut world);
        world.step();
    }
    let (before, entered) = (allocations(), world.entered());
    for _ in 0..20_000 {
        drive(&mut world);
        world.step();
    }
    assert!(
        world.entered() > entered + 50,
        "the measured stretch has entries"
    );
    assert_eq!(allocations() - before, 0, "allocations during 20 000 steps");
    // The counter does count (the test would pass vacuously otherwise).
    let v = black_box(vec![1u8; 64]);
    assert!(allocations() > before, "{}", v.len());
}
