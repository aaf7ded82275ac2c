//! Scene-level tests of the agent: inference on the shipped training scene,
//! utility against the naive eq. 10, learning, order independence, timers and
//! baselines.

use crate::inference::goal_type;
use crate::policy::{theta_index, AgentType};
use crate::{Agent, AgentConfig, PolicyKind, PolicyUpdate, Source, Theta, THETA_LEN};
use imarl_sim::{Goal, HumanId, Pos, Rng, RobotId, Scene, TargetId};
use std::sync::Arc;

const ME: RobotId = RobotId(0);

fn training() -> Arc<Scene> {
    Arc::new(Scene::builtin("training").expect("the training scene loads"))
}

/// A 100 m square: one building north of a crossroad, two gates west and east.
fn tiny() -> Arc<Scene> {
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

fn target(scene: &Scene, name: &str) -> TargetId {
    scene.target_by_name(name).expect("target exists").id
}

fn agent(scene: &Arc<Scene>, config: AgentConfig) -> Agent {
    Agent::new(ME, scene.clone(), config, 7)
}

fn eval() -> AgentConfig {
    AgentConfig::evaluation(PolicyKind::Intent)
}

/// Positions of a human walking the roads from `from` to `goal` at `speed` m/tick.
fn walk(scene: &Scene, from: &str, goal: &str, speed: f32, ticks: usize) -> Vec<Pos> {
    let mut out = vec![Pos::origin(); ticks];
    let start = scene.target_by_name(from).unwrap().pos;
    scene
        .roads
        .predict_walk(start, target(scene, goal), speed, &mut out);
    out
}

fn robot_belief(a: &Agent, robot: RobotId, goal: Goal) -> f32 {
    let b = a.beliefs();
    b.robot(robot).unwrap()[b.goal_index(goal).unwrap()]
}

fn human_belief(a: &Agent, human: HumanId, goal: TargetId) -> f32 {
    let b = a.beliefs();
    let i = b.human_goals().iter().position(|&g| g == goal).unwrap();
    b.human(human).unwrap()[i]
}

#[test]
fn a_hovering_robot_is_believed_to_monitor_its_target() {
    let scene = training();
    let mut a = agent(&scene, eval());
    let library = target(&scene, "library");
    for t in 0..16 {
        a.observe_robot(t, RobotId(1), scene.targets[library.index()].pos);
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
    }
    a.update_beliefs(15);
    let p = robot_belief(&a, RobotId(1), Goal::Monitor(library));
    assert!(p > 0.9, "belief on the hovered target {p}");
}

#[test]
fn a_flying_robot_is_believed_to_head_for_its_target() {
    let scene = training();
    let mut a = agent(&scene, eval());
    let museum = target(&scene, "museum");
    let start = Pos::new(100.0, 100.0);
    let goal = scene.targets[museum.index()].pos;
    let dir = (goal - start).normalize();
    for t in 0..6u64 {
        a.observe_robot(t, RobotId(1), start + dir * (scene.robot_speed * t as f32));
    }
    a.update_beliefs(5);
    let p = robot_belief(&a, RobotId(1), Goal::Monitor(museum));
    assert!(p > 0.8, "belief on the target flown to {p}");
}

#[test]
fn a_walking_human_route_is_inferred_within_a_few_ticks_of_the_branch() {
    let scene = training();
    let mut a = agent(&scene, eval());
    let library = target(&scene, "library");
    let square = scene.target_by_name("market-square").unwrap().pos;
    let path = walk(&scene, "west-gate", "library", 1.0, 140);
    let branch = path
        .iter()
        .position(|p| (p - square).norm() < 1e-3)
        .expect("passes the square");
    let mut first_sure = None;
    for (t, &p) in path.iter().enumerate() {
        let t = t as u64;
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
        a.observe_human(t, HumanId(4), p, Source::Teammate);
        a.update_beliefs(t);
        let belief = human_belief(&a, HumanId(4), library);
        if belief > 0.8 && first_sure.is_none() {
            first_sure = Some(t as usize);
        }
        if t as usize > branch + 7 {
            assert!(belief > 0.8, "tick {t} (branch at {branch}): {belief}");
        }
    }
    let first = first_sure.expect("the route is found");
    // β = 2 /m: sure 5 ticks (5 m of walking) after the branch.
    assert!(
        first <= branch + 6,
        "sure only {} ticks after the branch",
        first - branch
    );
}

#[test]
fn one_observation_leaves_beliefs_uniform() {
    let scene = training();
    let mut a = agent(&scene, eval());
    a.observe_robot(3, RobotId(1), Pos::new(20.0, 20.0));
    a.observe_human(3, HumanId(0), Pos::new(70.0, 110.0), Source::Own);
    a.update_beliefs(3);
    let b = a.beliefs();
    let r = b.robot(RobotId(1)).unwrap();
    let h = b.human(HumanId(0)).unwrap();
    assert!(
        r.iter().all(|&p| (p - 1.0 / r.len() as f32).abs() < 1e-6),
        "{r:?}"
    );
    assert!(
        h.iter().all(|&p| (p - 1.0 / h.len() as f32).abs() < 1e-6),
        "{h:?}"
    );
    assert_eq!(h.len(), 8, "humans may head for 5 buildings and 3 gates");
}

/// Fills θ with distinct values so every slot matters.
fn varied_theta() -> Theta {
    let mut theta = Theta::zeros();
    for (i, t) in theta.0.iter_mut().enumerate() {
        *t = ((i as f32) * 0.731).sin();
    }
    theta
}

/// A few seconds of a busy town seen by robot 0: robots 1 and 2 fly, three
/// humans walk; the own camera sees two of them.
fn feed_town(a: &mut Agent, scene: &Scene, until: u64) {
    let walks = [
        walk(scene, "west-gate", "library", 1.0, 64),
        walk(scene, "south-gate", "clinic", 0.9, 64),
        walk(scene, "north-gate", "bank", 1.1, 64),
    ];
    for t in 0..=until {
        let f = t as f32;
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
        a.observe_robot(t, RobotId(1), Pos::new(100.0 + 2.0 * f, 100.0));
        a.observe_robot(t, RobotId(2), scene.target_by_name("school").unwrap().pos);
        for (i, w) in walks.iter().enumerate() {
            let source = if i == 2 {
                Source::Teammate
            } else {
                Source::Own
            };
            a.observe_human(t, HumanId(i as u32), w[t as usize], source);
        }
    }
}

#[test]
fn utility_equals_the_naive_sum_of_eq_10() {
    let scene = training();
    let mut a = agent(&scene, eval());
    a.set_policy(crate::Policy {
        theta: varied_theta(),
        ..Default::default()
    });
    feed_town(&mut a, &scene, 12);
    let _ = a.decide(12);
    let theta = a.policy().theta;
    let b = a.beliefs();
    assert_eq!(
        a.values().len(),
        scene.targets.len() + 3,
        "every target and 3 trackable humans"
    );
    for &(goal, q) in a.values() {
        // φ_k(h) built one term at a time from eq. 5 / 10.
        let k = goal_type(&scene, goal);
        let mut phi = [0.0f64; THETA_LEN];
        phi[theta_index(AgentType::Own, k, k, false)] = 1.0;
        for (_, belief) in b.robots() {
            for (l, &p) in b.robot_goals().iter().zip(belief) {
                phi[theta_index(AgentType::Robot, k, goal_type(&scene, *l), *l == goal)] +=
                    p as f64;
            }
        }
        for (human, belief) in b.humans() {
            for (l, &p) in b.human_goals().iter().zip(belief) {
                let same = goal == Goal::Monitor(*l) || goal == Goal::Track(human);
                let lt = goal_type(&scene, Goal::Monitor(*l));
                phi[theta_index(AgentType::Human, k, lt, same)] += p as f64;
            }
        }
        let naive: f64 = theta.0.iter().zip(&phi).map(|(&t, &p)| t as f64 * p).sum();
        assert!((q as f64 - naive).abs() < 1e-5, "{goal:?}: {q} vs {naive}");
    }
}

#[test]
fn track_candidates_are_humans_seen_within_track_recent() {
    let scene = training();
    let mut a = agent(&scene, eval());
    a.observe_robot(10, ME, Pos::new(100.0, 100.0));
    a.observe_human(10, HumanId(1), Pos::new(70.0, 110.0), Source::Own);
    a.observe_human(8, HumanId(2), Pos::new(130.0, 110.0), Source::Teammate);
    let _ = a.decide(10);
    let tracks: Vec<Goal> = a
        .values()
        .iter()
        .map(|v| v.0)
        .filter(|g| matches!(g, Goal::Track(_)))
        .collect();
    assert_eq!(
        tracks,
        vec![Goal::Track(HumanId(1))],
        "human 2 was seen 2 ticks ago"
    );
    assert_eq!(
        a.beliefs().known_humans(),
        &[HumanId(1), HumanId(2)],
        "but is still believed about"
    );
}

/// Drives one agent (its own updates looped back) for `ticks` on a reward
/// rule; returns the agent.
fn train(
    scene: &Arc<Scene>,
    config: AgentConfig,
    ticks: u64,
    reward: impl Fn(Goal, &mut Rng) -> f32,
) -> Agent {
    let mut a = agent(scene, config);
    let mut world = Rng::new(99);
    let mut goal = None;
    let mut next = 0;
    for t in 0..ticks {
        a.observe_robot(t, ME, Pos::new(50.0, 60.0));
        let r = goal.map_or(0.0, |g| reward(g, &mut world));
        if r != 0.0 {
            a.receive_reward(t, r);
        }
        if t >= next || r != 0.0 {
            let d = a.decide(t);
            if let Some(u) = d.update {
                a.receive_update(u);
            }
            goal = Some(d.goal);
            next = d.next_decision_tick;
        }
    }
    a
}

#[test]
fn learning_converges_to_the_better_goal() {
    let scene = tiny();
    let house = Goal::Monitor(target(&scene, "house"));
    // Monitoring the house catches a visitor now and then (+1); anywhere else
    // the visitor goes unseen (−1).
    let a = train(&scene, AgentConfig::default(), 30_000, |g, rng| {
        if !rng.chance(0.05) {
            0.0
        } else if g == house {
            1.0
        } else {
            -1.0
        }
    });
    let theta = a.policy().theta;
    use imarl_sim::GoalType::*;
    assert!(
        theta.own_value(Building) > theta.own_value(Entrance) + 0.2,
        "{theta:?}"
    );
    assert!(
        theta.own_value(Building) > theta.own_value(Crossroad) + 0.2,
        "{theta:?}"
    );
    assert!(a.policy().updates_applied > 500);
    // Its greedy choice is now the house.
    let mut frozen = agent(&scene, eval());
    frozen.set_policy(a.policy().clone());
    frozen.observe_robot(0, ME, Pos::new(50.0, 60.0));
    assert_eq!(frozen.decide(0).goal, house);
}

#[test]
fn the_keep_goal_frequency_matches_the_configured_probability() {
    let scene = tiny();
    for (q, ticks) in [(0.98, 400_000u64), (0.9, 100_000)] {
        let config = AgentConfig {
            keep_goal_probability: q,
            ..eval()
        };
        let mut a = agent(&scene, config);
        a.observe_robot(0, ME, Pos::new(50.0, 60.0));
        let (mut t, mut decisions) = (0, 0u64);
        while t < ticks {
            t = a.decide(t).next_decision_tick;
            decisions += 1;
        }
        // Re-decisions per tick estimate 1 − q; the count of a renewal process
        // over T ticks has sd ≈ sqrt(T·(1 − q)·q): 8000 ± 89 and 10000 ± 95.
        // A 5 % tolerance is > 4 sd.
        let rate = decisions as f64 / ticks as f64;
        assert!(
            (rate - (1.0 - q)).abs() < 0.05 * (1.0 - q),
            "q {q}: rate {rate}"
        );
    }
}

fn fake_update(tick: u64, robot: u16, seed: u64) -> PolicyUpdate {
    let mut rng = Rng::new(seed);
    let mut phi = [0.0f32; THETA_LEN];
    for p in phi.iter_mut() {
        *p = rng.range_f32(-1.0, 1.0);
    }
    PolicyUpdate {
        tick,
        robot: RobotId(robot),
        alpha_delta: rng.range_f32(-0.1, 0.1),
        beta_delta: rng.range_f32(-0.1, 0.1),
        phi,
    }
}

#[test]
fn agents_fed_the_same_data_in_other_orders_decide_identically() {
    let scene = training();
    let config = AgentConfig {
        epsilon: 0.5,
        ..AgentConfig::default()
    };
    let mut a = agent(&scene, config.clone());
    let mut b = agent(&scene, config);
    let walks = [
        walk(&scene, "west-gate", "library", 1.0, 80),
        walk(&scene, "south-gate", "clinic", 0.9, 80),
    ];
    let updates: Vec<PolicyUpdate> = (0..30)
        .map(|i| fake_update(1 + i / 3, (i % 3) as u16 + 1, i))
        .collect();
    for wake in 0..8u64 {
        // Observations of ticks (wake·8 − 8, wake·8], with teammates' stale copies.
        let mut obs = Vec::new();
        for t in (wake * 8).saturating_sub(8)..=wake * 8 {
            let f = t as f32;
            obs.push((t, None, Pos::new(100.0, 100.0 - f), Source::Own));
            obs.push((
                t,
                Some(RobotId(1)),
                Pos::new(100.0 + 2.0 * f, 100.0),
                Source::Own,
            ));
            for (i, w) in walks.iter().enumerate() {
                let source = if i == 0 {
                    Source::Own
                } else {
                    Source::Teammate
                };
                obs.push((t, Some(RobotId(60 + i as u16)), w[t as usize], source));
            }
        }
        let feed = |agent: &mut Agent, obs: &[(u64, Option<RobotId>, Pos, Source)]| {
            for &(t, who, pos, source) in obs {
                match who {
                    None => agent.observe_robot(t, ME, pos),
                    Some(RobotId(r)) if r >= 60 => {
                        agent.observe_human(t, HumanId(r as u32 - 60), pos, source)
                    }
                    Some(r) => agent.observe_robot(t, r, pos),
                }
            }
        };
        feed(&mut a, &obs);
        obs.reverse();
        feed(&mut b, &obs);
        feed(&mut b, &obs[..obs.len() / 2]);
        let now = wake * 8;
        let due: Vec<&PolicyUpdate> = updates
            .iter()
            .filter(|u| u.tick <= now && u.tick + 8 > now)
            .collect();
        for u in &due {
            a.receive_update(**u);
        }
        for u in due.iter().rev() {
            b.receive_update(**u);
            b.receive_update(**u);
        }
        for (t, r) in [(now, 1.0), (now.saturating_sub(1), -0.5)] {
            a.receive_reward(t, r);
        }
        for (t, r) in [(now.saturating_sub(1), -0.5), (now, 1.0)] {
            b.receive_reward(t, r);
        }
        let (da, db) = (a.decide(now), b.decide(now));
        assert_eq!(da, db, "wake {wake}");
        for (va, vb) in a.values().iter().zip(b.values()) {
            assert_eq!((va.0, va.1.to_bits()), (vb.0, vb.1.to_bits()));
        }
        if let Some(u) = da.update {
            a.receive_update(u);
            b.receive_update(u);
        }
    }
    let (pa, pb) = (a.policy(), b.policy());
    assert!(pa.updates_applied > 20);
    let bits = |p: &crate::Policy| p.theta.0.map(f32::to_bits);
    assert_eq!(bits(pa), bits(pb));
    assert_eq!(pa.average_reward.to_bits(), pb.average_reward.to_bits());
}

#[test]
fn updates_apply_only_before_the_decision_tick_and_only_once() {
    let scene = tiny();
    let mut a = agent(&scene, eval());
    a.observe_robot(0, ME, Pos::new(50.0, 60.0));
    a.receive_update(fake_update(5, 1, 1));
    a.receive_update(fake_update(6, 2, 2));
    let _ = a.decide(6);
    assert_eq!(a.policy().updates_applied, 1);
    assert_eq!(a.queued_updates(), 1);
    a.receive_update(fake_update(5, 1, 1)); // already applied
    assert_eq!(a.stale_updates(), 1);
    let _ = a.decide(7);
    assert_eq!(a.policy().updates_applied, 2);
    assert_eq!(a.policy().last_applied, Some((6, RobotId(2))));
}

#[test]
fn without_shared_policy_teammates_updates_are_ignored() {
    let scene = tiny();
    let mut a = agent(
        &scene,
        AgentConfig {
            shared_policy: false,
            ..AgentConfig::default()
        },
    );
    a.receive_update(fake_update(1, 1, 1));
    a.receive_update(fake_update(1, 0, 2));
    a.observe_robot(2, ME, Pos::new(50.0, 60.0));
    let _ = a.decide(2);
    assert_eq!(a.policy().updates_applied, 1);
    assert_eq!(a.policy().last_applied, Some((1, ME)));
}

#[test]
fn ties_keep_the_current_goal() {
    // θ = 0: every goal is worth 0; an evaluating agent must not hop.
    let scene = training();
    let mut a = agent(&scene, eval());
    a.observe_robot(0, ME, Pos::new(100.0, 100.0));
    let first = a.decide(0).goal;
    for t in 1..50 {
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
        assert_eq!(a.decide(t).goal, first);
    }
}

#[test]
fn movement_cost_prefers_the_nearer_of_equal_goals() {
    let scene = training();
    let config = AgentConfig {
        movement_cost: 0.01,
        ..eval()
    };
    let mut a = agent(&scene, config);
    let mut theta = Theta::zeros();
    theta.0[theta_index(
        AgentType::Own,
        imarl_sim::GoalType::Building,
        imarl_sim::GoalType::Building,
        false,
    )] = 1.0;
    a.set_policy(crate::Policy {
        theta,
        ..Default::default()
    });
    let school = scene.target_by_name("school").unwrap();
    a.observe_robot(0, ME, school.pos + nalgebra::Vector2::new(3.0, 0.0));
    assert_eq!(a.decide(0).goal, Goal::Monitor(school.id));
}

#[test]
fn random_keeps_its_goal_until_the_timer() {
    let scene = training();
    let mut a = agent(&scene, AgentConfig::training(PolicyKind::Random));
    a.observe_robot(0, ME, Pos::new(100.0, 100.0));
    let d = a.decide(0);
    assert!(d.update.is_none());
    let mut timers = vec![d.next_decision_tick];
    for t in 1..d.next_decision_tick.min(300) {
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
        a.receive_reward(t, 1.0);
        let again = a.decide(t);
        assert_eq!(
            (again.goal, again.next_decision_tick),
            (d.goal, d.next_decision_tick),
            "tick {t}"
        );
    }
    // When the timer expires it draws again.
    let mut t = d.next_decision_tick;
    for _ in 0..20 {
        a.observe_robot(t, ME, Pos::new(100.0, 100.0));
        let again = a.decide(t);
        timers.push(again.next_decision_tick);
        t = again.next_decision_tick;
    }
    let mean = (t as f64) / timers.len() as f64;
    assert!(mean > 100.0, "keep times of mean 500 ticks, got {mean}");
    assert_eq!(a.policy().updates_applied, 0);
}

#[test]
fn greedy_tracks_an_observed_human_and_drops_a_lost_one() {
    let scene = training();
    let mut a = agent(&scene, AgentConfig::training(PolicyKind::Greedy));
    let at = Pos::new(100.0, 100.0);
    a.observe_robot(0, ME, at);
    a.observe_human(
        0,
        HumanId(5),
        at + nalgebra::Vector2::new(9.0, 0.0),
        Source::Own,
    );
    a.observe_human(
        0,
        HumanId(6),
        at + nalgebra::Vector2::new(4.0, 0.0),
        Source::Teammate,
    );
    let d = a.decide(0);
    assert_eq!(
        d.goal,
        Goal::Track(HumanId(6)),
        "the nearest observed human"
    );
    // Human 6 is seen no more: at the next reward the goal is invalid.
    for t in 1..4 {
        a.observe_robot(t, ME, at);
        a.observe_human(t, HumanId(5), at, Source::Own);
    }
    a.receive_reward(3, 1.0);
    assert_eq!(a.decide(3).goal, Goal::Track(HumanId(5)));
    // Nobody seen: a random static goal.
    for t in 4..8 {
        a.observe_robot(t, ME, at);
    }
    let d = a.decide(d.next_decision_tick.max(7) + 1_000_000);
    assert!(matches!(d.goal, Goal::Monitor(_)), "{:?}", d.goal);
}

#[test]
fn an_ended_tracking_goal_is_not_chosen_again() {
    let scene = training();
    let mut a = agent(&scene, AgentConfig::training(PolicyKind::Greedy));
    let at = Pos::new(100.0, 100.0);
    a.observe_robot(0, ME, at);
    a.observe_human(0, HumanId(5), at, Source::Own);
    assert_eq!(a.decide(0).goal, Goal::Track(HumanId(5)));
    // The human entered a building at tick 1: still "recent", but gone.
    a.observe_robot(1, ME, at);
    a.goal_ended();
    assert!(matches!(a.decide(1).goal, Goal::Monitor(_)));
}

#[test]
fn take_unshared_returns_own_sightings_once() {
    let scene = tiny();
    let mut a = agent(&scene, eval());
    let mut out = Vec::new();
    a.observe_human(1, HumanId(1), Pos::new(1.0, 50.0), Source::Own);
    a.observe_human(2, HumanId(2), Pos::new(2.0, 50.0), Source::Teammate);
    a.take_unshared(2, &mut out);
    assert_eq!(
        out.iter().map(|s| (s.tick, s.human)).collect::<Vec<_>>(),
        vec![(1, HumanId(1))]
    );
    a.take_unshared(2, &mut out);
    assert!(out.is_empty());
    a.observe_human(3, HumanId(1), Pos::new(3.0, 50.0), Source::Own);
    a.take_unshared(3, &mut out);
    assert_eq!(out.len(), 1);
}

#[test]
fn reset_history_accepts_ticks_going_back() {
    let scene = tiny();
    let mut a = agent(&scene, eval());
    a.observe_robot(100, ME, Pos::new(50.0, 60.0));
    a.observe_human(100, HumanId(1), Pos::new(50.0, 50.0), Source::Own);
    let _ = a.decide(100);
    a.reset_history();
    a.observe_robot(40, ME, Pos::new(50.0, 60.0));
    a.observe_human(40, HumanId(1), Pos::new(50.0, 52.0), Source::Own);
    let _ = a.decide(40);
    assert_eq!(a.history().now(), Some(40));
    assert!(a.values().iter().any(|v| v.0 == Goal::Track(HumanId(1))));
}

#[test]
fn the_own_value_prior_weights_robot_goals_by_their_type() {
    use imarl_sim::GoalType::*;
    let scene = training();
    let mut a = agent(
        &scene,
        AgentConfig {
            prior: crate::Prior::OwnValue,
            ..eval()
        },
    );
    let mut theta = Theta::zeros();
    theta.0[theta_index(AgentType::Own, Building, Building, false)] = (3.0f32).ln();
    a.set_policy(crate::Policy {
        theta,
        ..Default::default()
    });
    a.observe_robot(0, RobotId(1), Pos::new(20.0, 20.0));
    a.update_beliefs(0);
    // No evidence: p(g) ∝ exp(θ_own(type g)), buildings 3 : 1.
    let b = a.beliefs();
    let belief = b.robot(RobotId(1)).unwrap();
    let (building, other) = (belief[0], belief[scene.targets.len() - 1]);
    assert_eq!(goal_type(&scene, b.robot_goals()[0]), Building);
    assert!(
        (building / other - 3.0).abs() < 1e-4,
        "{building} / {other}"
    );
}
