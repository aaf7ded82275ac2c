//! Intent inference on the training scene, the utility of eq. 10 and the choice.

use super::*;
use crate::inference::goal_type;
use crate::policy::{theta_index, AgentType};
use crate::{Source, Theta, THETA_LEN};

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
    // β = 0.5 /m: a whole window (16 ticks, 32 m) of straight flight.
    for t in 0..16u64 {
        a.observe_robot(t, RobotId(1), start + dir * (scene.robot_speed * t as f32));
    }
    a.update_beliefs(15);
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
        // From then on the true goal keeps most of the probability.
        if t as usize > branch + 14 {
            assert!(belief > 0.5, "tick {t} (branch at {branch}): {belief}");
        }
    }
    let first = first_sure.expect("the route is found");
    // β = 0.5 /m: sure within about 12 ticks (12 m of walking) of the branch.
    assert!(
        first <= branch + 14,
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

/// Decisions until a robot on a building takes the crossroad its θ now
/// prefers, with `building_keep_probability = p` (agent seed `seed`).
fn decisions_until_it_leaves_its_building(p: f64, seed: u64) -> u64 {
    use imarl_sim::GoalType::{Building, Crossroad};
    let scene = training();
    let config = AgentConfig {
        building_keep_probability: p,
        ..eval()
    };
    let mut a = Agent::new(ME, scene.clone(), config, seed);
    let value = |k, v| {
        let mut theta = Theta::zeros();
        theta.0[theta_index(AgentType::Own, k, k, false)] = v;
        crate::Policy {
            theta,
            ..Default::default()
        }
    };
    let school = scene.target_by_name("school").unwrap();
    a.set_policy(value(Building, 1.0));
    a.observe_robot(0, ME, school.pos);
    assert!(
        matches!(a.decide(0).goal, Goal::Monitor(t) if scene.targets[t.index()].kind == imarl_sim::TargetKind::Building)
    );
    a.set_policy(value(Crossroad, 1.0));
    for t in 1..10_000 {
        a.observe_robot(t, ME, school.pos);
        if let Goal::Monitor(g) = a.decide(t).goal {
            if scene.targets[g.index()].kind == imarl_sim::TargetKind::Crossroad {
                return t;
            }
        }
    }
    panic!("never left its building");
}

#[test]
fn the_building_keep_probability_holds_a_building_for_geometric_decisions() {
    assert_eq!(decisions_until_it_leaves_its_building(0.0, 1), 1);
    // Leaving takes Geometric(0.1) decisions: mean 10, sd 9.5, so the mean
    // of 400 has sd 0.47; ±2 is more than 4 sd.
    let n = 400;
    let mean = (0..n)
        .map(|seed| decisions_until_it_leaves_its_building(0.9, seed) as f64)
        .sum::<f64>()
        / n as f64;
    assert!((mean - 10.0).abs() < 2.0, "{mean}");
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
