//! What the runtime relies on: keep-goal timers, baselines, sharing, resets.

use super::*;
use crate::Source;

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
fn an_agent_is_refused_not_panicked_for_a_bad_config_or_rnn_file() {
    let scene = training();
    let mut config = eval();
    config.epsilon = f64::NAN;
    let err = Agent::try_new(ME, scene.clone(), config, 1).unwrap_err();
    assert!(matches!(err, crate::AgentCreateError::Config(_)), "{err}");
    assert!(err.to_string().contains("epsilon"), "{err}");

    let mut config = AgentConfig::evaluation(PolicyKind::Rnn);
    let missing = std::env::temp_dir().join(format!("imarl-no-such-w-{}", std::process::id()));
    config.rnn.weights = Some(missing);
    let err = Agent::try_new(ME, scene, config, 1).unwrap_err();
    assert!(matches!(err, crate::AgentCreateError::RnnLoad(_)), "{err}");
}
