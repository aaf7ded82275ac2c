//! The world's behaviour: the paper's reward rule, capture counting, the spawn
//! rule's statistics, road-bound walking, tracking, determinism and snapshots.

use super::*;
use crate::goal::TargetKind;
use crate::ids::TargetId;
use std::collections::HashMap;

/// A tiny town (100 m × 100 m): w (0,50) —— c (50,50) —— e (100,50), the
/// building b at (50,90) north of c. Robots start at (10,90), 40 m from any
/// road. `humans` is the body of the `[humans]` section.
fn tiny(humans: &str) -> Arc<Scene> {
    let text = format!(
        r#"
[map]
width = 100.0
height = 100.0
[robots]
start = [[10.0, 90.0]]
[humans]
{humans}
[[building]]
name = "b"
pos = [50.0, 90.0]
[[entrance]]
name = "w"
pos = [0.0, 50.0]
[[entrance]]
name = "e"
pos = [100.0, 50.0]
[[crossroad]]
name = "c"
pos = [50.0, 50.0]
[[road]]
between = ["w", "c"]
[[road]]
between = ["c", "e"]
[[road]]
between = ["c", "b"]
"#
    );
    Arc::new(Scene::from_toml("tiny", &text).unwrap())
}

const B: TargetId = TargetId(0);
const W: TargetId = TargetId(1);

/// Steps until a tick with at least one entry (at most `limit` ticks).
fn until_entry(world: &mut World, limit: u64) -> StepOutcome {
    for _ in 0..limit {
        if !world.step().entries.is_empty() {
            return world.last_outcome().clone();
        }
    }
    panic!("no entry within {limit} ticks");
}

fn training() -> Arc<Scene> {
    Arc::new(Scene::builtin("training").unwrap())
}

/// A fixed goal schedule that exercises every goal kind: every 37 ticks each
/// robot picks the next target, or tracks the first human in its camera.
fn drive(world: &mut World) {
    let t = world.tick();
    if !t.is_multiple_of(37) {
        return;
    }
    let targets = world.scene().targets.len() as u64;
    let robots: Vec<RobotId> = world.robots().map(|(id, _)| id).collect();
    for r in robots {
        let goal = match world.camera(r).first() {
            Some(&(h, _)) if (t / 37 + r.0 as u64).is_multiple_of(3) => Goal::Track(h),
            _ => Goal::Monitor(TargetId(((t / 37 + 3 * r.0 as u64) % targets) as u16)),
        };
        world.set_goal(r, goal).unwrap();
    }
}

#[test]
fn two_observers_of_one_entry_get_half_each() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut world = World::new(scene, 1, 2);
    for r in 0..2 {
        world.set_goal(RobotId(r), Goal::Monitor(B)).unwrap();
    }
    let out = until_entry(&mut world, 5_000);
    assert_eq!(out.entries.len(), 1);
    let e = out.entries[0];
    assert_eq!(e.building, B);
    assert_eq!(e.observers, RobotSet(0b11));
    assert_eq!(e.reward_each, 0.5);
    assert!(e.captured());
    assert_eq!(out.rewards, vec![0.5, 0.5]);
    assert_eq!(out.rewarded, RobotSet(0b11));
}

#[test]
fn the_team_rule_pays_every_present_robot_one_over_n() {
    // `tiny` puts `[humans]` last before the targets, so a `[rewards]` table
    // can ride in the humans text only after its keys.
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0\n[rewards]\npay = \"team\"");
    assert_eq!(scene.rewards, crate::RewardRule::Team);
    let mut world = World::new(scene, 1, 3);
    world.set_goal(RobotId(0), Goal::Monitor(B)).unwrap();
    let out = until_entry(&mut world, 5_000);
    let e = out.entries[0];
    assert_eq!(e.observers, RobotSet(0b001));
    assert!((e.reward_each - 1.0 / 3.0).abs() < 1e-6);
    assert_eq!(e.paid(), RobotSet(0b111));
    assert_eq!(out.rewarded, RobotSet(0b111));
}

#[test]
fn an_unobserved_entry_costs_each_present_robot_one_over_n() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut world = World::new(scene, 2, 4);
    world.remove_robot(RobotId(2));
    // Robots hover at their start (10, 90), 40 m from the door.
    let out = until_entry(&mut world, 5_000);
    let e = out.entries[0];
    assert!(!e.captured());
    assert_eq!(e.present, RobotSet(0b1011));
    assert_eq!(e.reward_each, -1.0 / 3.0);
    assert_eq!(out.rewards.len(), 4, "one reward per slot");
    for (i, &r) in out.rewards.iter().enumerate() {
        let expected = if i == 2 { 0.0 } else { -1.0 / 3.0 };
        assert_eq!(r, expected, "robot {i}");
    }
    assert_eq!(
        out.rewarded,
        RobotSet(0b1011),
        "the absent robot gets nothing"
    );
}

#[test]
fn an_entry_with_no_robot_in_town_pays_nobody() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut world = World::new(scene, 3, 0);
    let out = until_entry(&mut world, 5_000);
    assert_eq!(out.entries[0].reward_each, 0.0);
    assert!(out.rewards.is_empty() && out.rewarded.is_empty());
    assert_eq!((world.entered(), world.captured()), (1, 0));
}

#[test]
fn entered_and_captured_count_every_entry() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut world = World::new(scene, 4, 1);
    world.set_goal(RobotId(0), Goal::Monitor(B)).unwrap();
    for _ in 0..3 {
        let out = until_entry(&mut world, 5_000);
        assert_eq!(out.rewards, vec![1.0]);
    }
    // Now watch the west gate, 58 m from the door: entries go unseen.
    world.set_goal(RobotId(0), Goal::Monitor(W)).unwrap();
    for _ in 0..2 {
        let out = until_entry(&mut world, 5_000);
        assert_eq!(out.rewards, vec![-1.0]);
    }
    assert_eq!((world.entered(), world.captured()), (5, 3));
}

#[test]
fn leavers_arrive_and_go_without_reward() {
    let scene = tiny("max_alive = 3\nbuilding_probability = 0.0");
    let mut world = World::new(scene, 5, 2);
    let mut seen = 0u32;
    for _ in 0..20_000 {
        let out = world.step();
        assert!(out.entries.is_empty() && out.rewarded.is_empty());
        for h in world.truth_humans() {
            assert_eq!(
                world.scene().targets[h.goal.index()].kind,
                TargetKind::Entrance
            );
            seen = seen.max(h.id.0 + 1);
        }
    }
    assert!(seen > 100, "only {seen} humans in 20 000 ticks");
    assert!(world.human_count() <= 3);
    assert_eq!(world.entered(), 0);
}

#[test]
fn spawns_wait_exactly_more_than_the_gap() {
    let scene = tiny("max_alive = 100\nspawn_gap = 5\nspawn_probability = 1.0");
    let mut world = World::new(scene, 6, 0);
    let mut spawn_ticks = Vec::new();
    let mut next = 0;
    for _ in 0..20 {
        world.step();
        if world.truth_humans().any(|h| h.id.0 == next) {
            spawn_ticks.push(world.tick());
            next += 1;
        }
    }
    assert_eq!(spawn_ticks, vec![6, 12, 18]);
}

/// The spawn rule (REFERENCE.md §1) over many ticks with `max_alive` never
/// binding: the gap between spawns is `spawn_gap` + a geometric number of
/// trials (mean `1/p`), so its mean is `spawn_gap + 1/p`; a new human heads
/// for a building with probability `building_probability`; entrances are
/// uniform; speeds are uniform in `[min, max]`.
#[test]
fn spawn_statistics_match_the_configured_rates() {
    let scene = tiny(
        "max_alive = 100000\nspawn_gap = 40\nspawn_probability = 0.025\nbuilding_probability = 0.9",
    );
    let mut world = World::new(scene.clone(), 7, 0);
    let ticks = 400_000u64;
    let (mut spawns, mut to_building, mut from_w) = (0u64, 0u64, 0u64);
    let mut speed_sum = 0.0f64;
    let mut last_spawn = 0u64;
    let mut gap_sum = 0u64;
    for _ in 0..ticks {
        world.step();
        let Some(newest) = world.humans.last() else {
            continue;
        };
        if newest.id.0 as u64 != spawns {
            continue;
        }
        spawns += 1;
        gap_sum += world.tick() - last_spawn;
        last_spawn = world.tick();
        to_building += u64::from(newest.goal == B);
        from_w += u64::from(newest.at.pos == scene.targets[W.index()].pos);
        assert!((0.8..1.2).contains(&newest.speed), "speed {}", newest.speed);
        speed_sum += f64::from(newest.speed);
    }
    let n = spawns as f64;
    let mean_gap = gap_sum as f64 / n;
    // Gap = 40 + K, K geometric with p = 1/40: mean 80, sd √(1−p)/p = 39.5.
    // About 5 000 spawns: standard error 39.5/√5000 ≈ 0.56; ±3 is > 5 σ.
    assert!(
        (mean_gap - 80.0).abs() < 3.0,
        "mean gap {mean_gap} over {spawns} spawns"
    );
    // Bernoulli(0.9): standard error √(0.09/5000) ≈ 0.0042; ±0.021 is 5 σ.
    let fraction = to_building as f64 / n;
    assert!(
        (fraction - 0.9).abs() < 0.021,
        "building fraction {fraction}"
    );
    // Two entrances, Bernoulli(0.5): standard error ≈ 0.0071; ±0.035 is 5 σ.
    let west = from_w as f64 / n;
    assert!((west - 0.5).abs() < 0.035, "west-gate fraction {west}");
    // Uniform [0.8, 1.2]: sd 0.115, standard error ≈ 0.0016; ±0.008 is 5 σ.
    let mean_speed = speed_sum / n;
    assert!((mean_speed - 1.0).abs() < 0.008, "mean speed {mean_speed}");
}

#[test]
fn building_weights_skew_the_choice_of_building() {
    let text = r#"
[map]
width = 100.0
height = 100.0
[humans]
max_alive = 100000
spawn_gap = 0
spawn_probability = 1.0
building_probability = 1.0
building_weights = [3, 1, 0]
[[building]]
name = "heavy"
pos = [50.0, 90.0]
[[building]]
name = "light"
pos = [50.0, 10.0]
[[building]]
name = "never"
pos = [90.0, 90.0]
[[entrance]]
name = "w"
pos = [0.0, 50.0]
[[entrance]]
name = "e"
pos = [100.0, 50.0]
[[crossroad]]
name = "c"
pos = [50.0, 50.0]
[[road]]
between = ["w", "c"]
[[road]]
between = ["c", "e"]
[[road]]
between = ["c", "heavy"]
[[road]]
between = ["c", "light"]
[[road]]
between = ["c", "never"]
"#;
    let scene = Arc::new(Scene::from_toml("weights", text).unwrap());
    let mut world = World::new(scene, 8, 0);
    let mut counts = [0u32; 3];
    let n = 8_000;
    for _ in 0..n {
        world.step();
        counts[world.humans.last().unwrap().goal.index()] += 1;
    }
    // Bernoulli(0.75) over 8 000 draws: standard error ≈ 0.0048; ±0.025 is 5 σ.
    let heavy = f64::from(counts[0]) / f64::from(n);
    assert!((heavy - 0.75).abs() < 0.025, "{counts:?}");
    assert_eq!(counts[2], 0, "a zero weight is never chosen");
}

#[test]
fn humans_walk_on_roads_and_arrive_at_their_goal() {
    let scene = training();
    let mut world = World::new(scene.clone(), 9, 3);
    let mut goals: HashMap<HumanId, (TargetId, u64, Pos)> = HashMap::new();
    let mut arrivals = 0;
    for _ in 0..30_000 {
        drive(&mut world);
        let entries: Vec<EntryEvent> = world.step().entries.clone();
        for e in entries {
            let (goal, _, _) = goals[&e.human];
            assert_eq!(e.building, goal, "entered the building it was heading for");
        }
        let alive: Vec<HumanTruth> = world.truth_humans().collect();
        goals.retain(|id, (goal, _, last)| {
            if alive.iter().any(|h| h.id == *id) {
                return true;
            }
            // Gone: its last position was within one step of its goal.
            let d = (scene.targets[goal.index()].pos - *last).norm();
            assert!(
                d <= scene.humans.speed_max + 1e-3,
                "human {id:?} left {d} m from its goal"
            );
            arrivals += 1;
            false
        });
        for h in alive {
            let off = scene.roads.distance_to_road(h.pos);
            assert!(
                off < 1e-3,
                "human {:?} is {off} m off the road at {:?}",
                h.id,
                h.pos
            );
            let entry = goals.entry(h.id).or_insert((h.goal, world.tick(), h.pos));
            entry.2 = h.pos;
            assert!(
                world.tick() - entry.1 < 400,
                "human {:?} walks for ever",
                h.id
            );
        }
    }
    assert!(arrivals > 300, "{arrivals} arrivals");
}

#[test]
fn humans_move_exactly_as_predict_walk_predicts_for_their_true_goal() {
    let scene = training();
    let mut world = World::new(scene.clone(), 10, 0);
    let mut checked = 0;
    let mut newest_seen: Option<HumanId> = None;
    let mut prediction = vec![Pos::origin(); 400];
    while checked < 5 {
        world.step();
        let Some(h) = world.humans.last().cloned() else {
            continue;
        };
        if newest_seen == Some(h.id) {
            continue;
        }
        // Spawned this tick, standing on its entrance.
        assert_eq!(h.at.pos, scene.targets[h.at.next.index()].pos);
        scene
            .roads
            .predict_walk(h.at.pos, h.goal, h.speed, &mut prediction);
        for expected in &prediction[1..] {
            world.step();
            match world.humans.iter().find(|x| x.id == h.id) {
                Some(now) => assert_eq!(now.at.pos, *expected),
                None => {
                    assert_eq!(*expected, scene.targets[h.goal.index()].pos);
                    break;
                }
            }
        }
        // Humans spawned meanwhile are no longer on their entrance.
        newest_seen = world.humans.last().map(|x| x.id);
        checked += 1;
    }
}

#[test]
fn a_tracking_robot_sees_its_human_once_in_its_disc_and_keeps_it_there() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut world = World::new(scene, 11, 2);
    while world.human_count() == 0 {
        world.step();
    }
    let human = world.truth_humans().next().unwrap().id;
    assert!(
        world.camera(RobotId(0)).is_empty(),
        "too far to see it by camera"
    );
    world.set_goal(RobotId(0), Goal::Track(human)).unwrap();
    let (mut ticks, mut caught) = (0, false);
    loop {
        let out = world.step().clone();
        ticks += 1;
        if !out.entries.is_empty() {
            assert!(out.goal_ended.contains(RobotId(0)));
            assert_eq!(out.goal_ended.len(), 1);
            assert_eq!(
                out.entries[0].observers,
                RobotSet(0b01),
                "the tracker saw the entry"
            );
            assert_eq!(
                world.goal(RobotId(0)),
                None,
                "hovers once its human is gone"
            );
            assert!(world.camera(RobotId(0)).is_empty());
            assert!(caught, "it caught up before the human arrived");
            break;
        }
        assert!(world.camera(RobotId(1)).is_empty());
        let r = world.robot_pos(RobotId(0)).unwrap();
        let h = world.truth_humans().next().unwrap().pos;
        // Seen only inside the disc: tracking steers, it does not see.
        let inside = (r - h).norm() <= world.scene().camera_radius;
        let seen = world.camera(RobotId(0));
        assert_eq!(seen.len(), usize::from(inside), "tick {ticks}");
        if inside {
            assert_eq!(seen[0].0, human);
        }
        // Flying 2 m/tick after a human walking at most 1.2: once inside the
        // disc it never leaves it.
        assert!(inside || !caught, "lost it out of the disc at tick {ticks}");
        caught |= inside;
        assert!(ticks < 1_000);
    }
    let out = world.step();
    assert!(out.goal_ended.is_empty(), "goal_ended lasts one tick");
}

#[test]
fn a_tracker_that_never_reaches_its_human_is_not_paid_for_its_entry() {
    let scene = tiny("max_alive = 1\nbuilding_probability = 1.0");
    let mut slow = (*scene).clone();
    slow.robot_speed = 0.01;
    let mut world = World::new(Arc::new(slow), 11, 2);
    while world.human_count() == 0 {
        world.step();
    }
    let human = world.truth_humans().next().unwrap().id;
    world.set_goal(RobotId(0), Goal::Track(human)).unwrap();
    for _ in 0..1_000 {
        let out = world.step().clone();
        assert!(world.camera(RobotId(0)).is_empty(), "too far to see it");
        if let Some(entry) = out.entries.first() {
            assert!(entry.observers.is_empty(), "tracking is not seeing");
            assert!(!entry.captured());
            return;
        }
    }
    panic!("the human never arrived");
}

#[test]
fn set_goal_refuses_absent_robots_unknown_targets_and_humans() {
    let mut world = World::new(tiny(""), 12, 2);
    world.remove_robot(RobotId(1));
    let absent = world.set_goal(RobotId(1), Goal::Monitor(B)).unwrap_err();
    assert_eq!(absent, GoalSetError::RobotAbsent(RobotId(1)));
    assert_eq!(absent.to_string(), "robot 1 is not in the world");
    assert!(world.set_goal(RobotId(63), Goal::Monitor(B)).is_err());
    assert!(world.set_goal(RobotId(500), Goal::Monitor(B)).is_err());
    let unknown = world.set_goal(RobotId(0), Goal::Monitor(TargetId(4)));
    assert!(matches!(
        unknown,
        Err(GoalSetError::UnknownTarget {
            target: TargetId(4),
            ..
        })
    ));
    assert!(unknown.unwrap_err().to_string().contains("target 4"));
    let human = world
        .set_goal(RobotId(0), Goal::Track(HumanId(0)))
        .unwrap_err();
    assert_eq!(human.to_string(), "human 0 is not in the world");
    assert!(world.clear_goal(RobotId(1)).is_err());
    world.set_goal(RobotId(0), Goal::Monitor(B)).unwrap();
    assert_eq!(world.goal(RobotId(0)), Some(Goal::Monitor(B)));
    world.clear_goal(RobotId(0)).unwrap();
    assert_eq!(world.goal(RobotId(0)), None);
}

#[test]
fn robots_fly_straight_and_hover_at_their_goal() {
    let mut world = World::new(tiny(""), 13, 1);
    world.set_goal(RobotId(0), Goal::Monitor(B)).unwrap(); // 40 m east
    world.step();
    assert_eq!(world.robot_pos(RobotId(0)), Some(Pos::new(12.0, 90.0)));
    for _ in 0..25 {
        world.step();
    }
    assert_eq!(
        world.robot_pos(RobotId(0)),
        Some(Pos::new(50.0, 90.0)),
        "exactly on it"
    );
}

#[test]
fn robots_join_and_leave_between_ticks() {
    let mut world = World::new(tiny(""), 14, 3);
    world.remove_robot(RobotId(1));
    assert_eq!(world.present(), RobotSet(0b101));
    assert_eq!(
        world.robots().map(|(id, _)| id).collect::<Vec<_>>(),
        [RobotId(0), RobotId(2)]
    );
    assert_eq!(world.robot_pos(RobotId(1)), None);
    assert_eq!(world.step().rewards.len(), 3);
    assert_eq!(
        world.add_robot(Some(Pos::new(1.0, 2.0))),
        RobotId(1),
        "lowest free slot"
    );
    assert_eq!(world.robot_pos(RobotId(1)), Some(Pos::new(1.0, 2.0)));
    assert_eq!(world.add_robot(None), RobotId(3));
    assert_eq!(world.robot_pos(RobotId(3)), Some(Pos::new(10.0, 90.0)));
    while world.try_add_robot(None).is_some() {}
    assert_eq!(world.present().len(), MAX_ROBOTS);
    assert_eq!(world.slots(), MAX_ROBOTS);
    world.remove_robot(RobotId(63));
    world.remove_robot(RobotId(63));
    assert_eq!(world.present().len(), MAX_ROBOTS - 1);
    assert!(world.camera(RobotId(63)).is_empty());
}

#[test]
fn cameras_hold_humans_inside_the_disc_in_id_order() {
    let scene = training();
    let mut world = World::new(scene.clone(), 15, 8);
    for _ in 0..5_000 {
        drive(&mut world);
        world.step();
        let humans: Vec<HumanTruth> = world.truth_humans().collect();
        for (r, pos) in world.robots() {
            let camera = world.camera(r);
            assert!(camera.windows(2).all(|w| w[0].0 < w[1].0), "sorted by id");
            let expected: Vec<(HumanId, Pos)> = humans
                .iter()
                .filter(|h| {
                    let r2 = scene.camera_radius * scene.camera_radius;
                    (h.pos - pos).norm_squared() <= r2
                })
                .map(|h| (h.id, h.pos))
                .collect();
            assert_eq!(camera, expected.as_slice());
        }
    }
}

#[test]
fn the_same_seed_and_goals_give_a_bit_identical_world() {
    let run = |seed| {
        let mut world = World::new(training(), seed, 3);
        let mut rewards = Vec::new();
        for _ in 0..5_000 {
            drive(&mut world);
            rewards.extend(world.step().rewards.iter().map(|r| r.to_bits()));
        }
        (world.snapshot(), rewards, world.entered())
    };
    let (a, ra, entered) = run(42);
    let (b, rb, _) = run(42);
    assert!(entered > 20, "the run should see entries ({entered})");
    assert_eq!(a, b);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    assert_eq!(ra, rb);
    let (c, _, _) = run(43);
    assert_ne!(a, c);
}

#[test]
fn a_restored_snapshot_continues_identically() {
    let scene = training();
    let mut world = World::new(scene.clone(), 16, 4);
    world.remove_robot(RobotId(2));
    for _ in 0..1_000 {
        drive(&mut world);
        world.step();
    }
    let json = serde_json::to_string(&world.snapshot()).unwrap();
    let mut restored = World::restore(scene, serde_json::from_str(&json).unwrap()).unwrap();
    assert_eq!(restored.snapshot(), world.snapshot());
    for r in 0..4 {
        assert_eq!(restored.camera(RobotId(r)), world.camera(RobotId(r)));
    }
    for _ in 0..2_000 {
        drive(&mut world);
        drive(&mut restored);
        let a = world.step().clone();
        assert_eq!(&a, restored.step());
        for r in 0..4 {
            assert_eq!(restored.camera(RobotId(r)), world.camera(RobotId(r)));
        }
    }
    assert_eq!(restored.snapshot(), world.snapshot());
    assert!(world.entered() > 10);
}

#[test]
fn restore_refuses_a_snapshot_of_another_scene_or_an_inconsistent_one() {
    let world = World::new(training(), 17, 2);
    let testing = Arc::new(Scene::builtin("testing").unwrap());
    let e = World::restore(testing, world.snapshot()).unwrap_err();
    assert!(matches!(e, RestoreError::OtherScene { .. }), "{e}");
    assert!(e.to_string().contains("another scene"), "{e}");

    let mut bad = world.snapshot();
    bad.robots[1].goal = Some(Goal::Track(HumanId(3)));
    let e = World::restore(training(), bad).unwrap_err();
    assert!(e.to_string().contains("tracks human 3"), "{e}");

    let mut bad = world.snapshot();
    bad.robots[0].goal = Some(Goal::Monitor(TargetId(99)));
    assert!(World::restore(training(), bad).is_err());
}
