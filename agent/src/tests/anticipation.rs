//! The anticipating agent's options: a post, interceptions from it, and the
//! flight back.

use super::*;
use crate::policy::{theta_index, AgentType, Policy};
use crate::Source;
use imarl_sim::GoalType;

const MATE: RobotId = RobotId(1);

/// An evaluating anticipating agent whose θ values any tracking above any post.
fn keen_tracker(scene: &Arc<Scene>) -> Agent {
    let mut a = agent(scene, AgentConfig::evaluation(PolicyKind::Anticipate));
    let mut policy = Policy::default();
    let own_track = theta_index(AgentType::Own, GoalType::Track, GoalType::Track, false);
    policy.theta.0[own_track] = 1.0;
    a.set_policy(policy);
    a
}

fn robots(a: &mut Agent, tick: u64, me: Pos, mate: Pos) {
    a.observe_robot(tick, ME, me);
    a.observe_robot(tick, MATE, mate);
}

#[test]
fn a_robot_leaves_its_post_only_for_a_human_nobody_follows_and_then_flies_back() {
    let scene = tiny();
    let cross = scene.targets[target(&scene, "cross").index()].pos;
    let far = Pos::new(5.0, 95.0);
    let mut a = keen_tracker(&scene);
    robots(&mut a, 0, cross, far);
    let Goal::Monitor(post) = a.decide(0).goal else {
        panic!("the first decision is a post");
    };
    // A human walks into the camera with a teammate on top of it: no option.
    let (followed, free) = (HumanId(1), HumanId(2));
    let near = Pos::new(cross.x + 2.0, cross.y);
    robots(&mut a, 1, cross, near);
    a.observe_human(1, followed, near, Source::Own);
    assert_eq!(
        a.decide(1).goal,
        Goal::Monitor(post),
        "a followed human is no option"
    );
    // A second one nobody is on: the robot goes for it.
    let other = Pos::new(cross.x - 2.0, cross.y);
    robots(&mut a, 2, cross, near);
    a.observe_human(2, followed, near, Source::Own);
    a.observe_human(2, free, other, Source::Own);
    assert_eq!(a.decide(2).goal, Goal::Track(free));
    // Its human out of sight and nobody else in view: back to the post, with
    // no decision (nothing to learn from, nothing drawn).
    for t in 3..8 {
        robots(&mut a, t, other, far);
    }
    let back = a.decide(7);
    assert_eq!(back.goal, Goal::Monitor(post));
    assert!(back.update.is_none());
}
