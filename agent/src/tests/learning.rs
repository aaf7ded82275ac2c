//! Learning (eq. 7–9) and the one team policy: convergence, update order.

use super::*;
use crate::policy::AgentType;
use crate::{PolicyUpdate, Source, THETA_LEN};
use imarl_sim::Rng;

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

/// Two buildings north and south of a crossroad, two gates.
fn two_buildings() -> Arc<Scene> {
    let text = r#"
        [map]
        width = 100.0
        height = 100.0
        [[building]]
        name = "north"
        pos = [50.0, 95.0]
        [[building]]
        name = "south"
        pos = [50.0, 5.0]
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
        between = ["north", "cross"]
        [[road]]
        between = ["south", "cross"]
    "#;
    Arc::new(Scene::from_toml("two.toml", text).expect("the scene loads"))
}

#[test]
fn learning_avoids_the_building_another_robot_monitors() {
    // Robot 1 hovers over "north". Visitors enter either building; the world's
    // reward (section V-B): +1/m to each of the m robots watching the entry,
    // −1/2 to both robots when nobody does. So for this robot "north" earns
    // +1/2 − 1/2 per pair of visitors, "south" +1, anything else −1/2.
    let scene = two_buildings();
    let north = target(&scene, "north");
    let south = Goal::Monitor(target(&scene, "south"));
    let north_pos = scene.targets[north.index()].pos;
    let mut a = agent(&scene, AgentConfig::default());
    let mut world = Rng::new(5);
    let (mut goal, mut next) = (None, 0);
    for t in 0..30_000u64 {
        a.observe_robot(t, ME, Pos::new(50.0, 50.0));
        a.observe_robot(t, RobotId(1), north_pos);
        let mine = goal.unwrap_or(Goal::Monitor(TargetId(99)));
        let r = if !world.chance(0.05) {
            0.0
        } else if world.chance(0.5) {
            if mine == Goal::Monitor(north) {
                0.5
            } else {
                0.0
            }
        } else if mine == south {
            1.0
        } else {
            -0.5
        };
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
    use imarl_sim::GoalType::Building;
    let theta = a.policy().theta;
    let same = theta.get(AgentType::Robot, Building, Building, true);
    let different = theta.get(AgentType::Robot, Building, Building, false);
    assert!(
        same < different - 0.05,
        "same-building {same} vs different-building {different}"
    );
    let mut frozen = agent(&scene, eval());
    frozen.set_policy(a.policy().clone());
    for t in 0..16 {
        frozen.observe_robot(t, ME, Pos::new(50.0, 50.0));
        frozen.observe_robot(t, RobotId(1), north_pos);
    }
    assert_eq!(frozen.decide(15).goal, south);
}
