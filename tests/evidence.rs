//! The paper's claims as tests, on the real multi-process runtime (sections
//! IV-C and V-D). Every statistical claim uses the same fixed seeds and states
//! its tolerance next to the paper's figure; evaluations use held-out world
//! seeds (1000 + training seed).

mod support;

use imarl_agent::policy::{theta_index, AgentType};
use imarl_sim::{GoalType, RobotId};
use imarl_supervisor::engine::inproc::Engine;
use imarl_supervisor::spec::RunSpec;
use imarl_supervisor::town::EQUILIBRIUM_WINDOW;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};
use support::*;

/// Training seeds. The defaults were tuned on seeds 1–5 (evaluated on
/// 1001–1005); these are others, so the tests check, not fit.
const SEEDS: [u64; 5] = [11, 12, 13, 14, 15];

/// Trains a team for 1000 iterations (the default) as processes; its θ.
fn train(name: &str, seed: u64, extra: &[&str]) -> PathBuf {
    let dir = fresh_dir(&format!("{name}-{seed}"));
    let seed = seed.to_string();
    let mut args = vec!["train", "--seed", &seed, "--out", dir.to_str().unwrap()];
    args.extend(extra);
    run_ok(&args);
    dir.join("theta.bin")
}

/// A team trained for 1000 iterations on the training scene, per seed, as
/// processes; shared by the tests of this file (trained once).
fn models() -> &'static Vec<PathBuf> {
    static MODELS: OnceLock<Vec<PathBuf>> = OnceLock::new();
    MODELS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&seed| train("model", seed, &[]))
            .collect()
    })
}

fn eval(theta: Option<&Path>, extra: &[&str], seed: u64, name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    let seed = (1000 + seed).to_string();
    let mut args = vec![
        "eval",
        "--entries",
        "300",
        "--seed",
        &seed,
        "--out",
        dir.to_str().unwrap(),
    ];
    let theta_arg;
    if let Some(t) = theta {
        theta_arg = t.to_str().unwrap().to_string();
        args.extend(["--theta", &theta_arg]);
    }
    args.extend(extra);
    run_ok(&args);
    dir
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// One evaluation: its equilibrium tick, distinct fraction and run directory.
type Settled = (Option<u64>, Option<f64>, PathBuf);

/// Evaluates every model once (shared by the tests of this file).
fn equilibria() -> &'static Vec<Settled> {
    static RUNS: OnceLock<Vec<Settled>> = OnceLock::new();
    RUNS.get_or_init(|| {
        SEEDS
            .iter()
            .zip(models())
            .map(|(seed, theta)| {
                let dir = eval(Some(theta), &[], *seed, "equilibrium");
                let s = json(&dir, "summary.json");
                (
                    s["equilibrium_tick"].as_u64(),
                    s["distinct_fraction"].as_f64(),
                    dir,
                )
            })
            .collect()
    })
}

#[test]
fn every_equilibrium_that_forms_is_a_nash_equilibrium() {
    // Section IV-C: at the equilibrium each robot's goal is its best response
    // to its beliefs about the others. Checked in the in-process engine (it
    // equals the processes run, tested in runtime.rs), midway through the
    // equilibrium window: no robot's best response differs from its goal.
    let mut checked = 0;
    for ((tick, _, dir), theta) in equilibria().iter().zip(models()) {
        let Some(tick) = tick else { continue };
        let spec = RunSpec::load(dir).unwrap();
        let scene = Arc::new(imarl_sim::Scene::load(&spec.scene).unwrap());
        let policy = imarl_agent::checkpoint::load_policy(theta).unwrap();
        let mut engine = Engine::new(&spec, scene, policy, false).unwrap();
        let t = tick + EQUILIBRIUM_WINDOW / 2;
        engine.run_until(t).unwrap();
        let goals: Vec<_> = (0..3)
            .map(|r| engine.town().world().goal(RobotId(r)))
            .collect();
        for (r, agent) in engine.agents_mut().iter_mut().enumerate() {
            agent.update_beliefs(t);
            let best = agent.choose_goal(t);
            assert_eq!(
                Some(best),
                goals[r],
                "{}: robot {r} would rather switch at tick {t}",
                dir.display()
            );
        }
        checked += 1;
    }
    assert!(checked >= 1, "no seed reached an equilibrium to check");
}

#[test]
fn the_equilibrium_emerges_in_most_seeds() {
    // Paper, V-D: "finally three robots are monitoring three different
    // buildings". Tolerance: at least 4 of 5 seeds settle, and settled teams
    // hold distinct buildings on at least half of the remaining ticks.
    let runs = equilibria();
    let reached: Vec<f64> = runs.iter().filter_map(|(t, f, _)| t.and(*f)).collect();
    assert!(
        reached.len() >= 4,
        "only {} of 5 seeds reached an equilibrium",
        reached.len()
    );
    assert!(mean(&reached) >= 0.5, "distinct fractions {reached:?}");
}

#[test]
fn asynchrony_breaks_the_deadlock_that_synchronous_agents_cannot() {
    // Section IV-C, the bridge: two robots, two mirror-image buildings, no
    // humans. Synchronous agents (keep-goal probability 0: everyone re-decides
    // every tick) that start on the same building flee it together, forever;
    // asynchronous agents (0.9) settle on different buildings.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bridge.toml");
    let base = fresh_dir("bridge");
    // A hand-made θ (values buildings, dislikes sharing one), so this test is
    // about asynchrony alone, not about learning; no humans, so tracking is 0.
    let theta = hand_theta(&base.join("bridge-theta.bin"), 0.0);
    let mut collided = 0;
    for seed in 1..=6u64 {
        let mut settled = Vec::new();
        let mut first_goals = Vec::new();
        for keep in ["0", "0.9"] {
            let dir = fresh_dir(&format!("bridge-{keep}-{seed}"));
            run_ok(&[
                "eval",
                "--scene",
                scene.to_str().unwrap(),
                "--agents",
                "2",
                "--theta",
                theta.to_str().unwrap(),
                "--ticks",
                "3000",
                "--keep-goal",
                keep,
                "--seed",
                &seed.to_string(),
                "--out",
                dir.to_str().unwrap(),
            ]);
            settled.push(
                json(&dir, "summary.json")["equilibrium_tick"]
                    .as_u64()
                    .is_some(),
            );
            let goals = std::fs::read_to_string(dir.join("goals.jsonl")).unwrap();
            let first: Vec<Value> = goals
                .lines()
                .take(2)
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            first_goals.push(first[0]["goal"] == first[1]["goal"]);
        }
        // Asynchronous agents always settle.
        assert!(
            settled[1],
            "seed {seed}: asynchronous agents did not settle"
        );
        // Synchronous agents whose first choices collided never do.
        if first_goals[0] {
            collided += 1;
            assert!(
                !settled[0],
                "seed {seed}: synchronous agents left the deadlock"
            );
        }
    }
    // The deadlock half must be exercised: the first choices are ties broken
    // by each agent's own generator, so about half the seeds collide.
    assert!(
        collided >= 2,
        "only {collided} of 6 seeds started in a collision"
    );
}

#[test]
fn theta_means_what_fig_7_says() {
    // Fig. 7 (b): (i) a positive own value for monitoring a building and a
    // negative one for an entrance; (ii) monitoring the same building as another
    // robot is penalised relative to a different one; (iii) monitoring the
    // building a human heads to is valued over another building; (iv) other
    // agents' intents barely move the value of an entrance. Tolerance: each
    // holds for θ averaged over the five seeds.
    let mut avg = [0.0f64; imarl_agent::THETA_LEN];
    for theta in models() {
        let p = imarl_agent::checkpoint::load_policy(theta).unwrap();
        for (a, v) in avg.iter_mut().zip(p.theta.0) {
            *a += v as f64 / SEEDS.len() as f64;
        }
    }
    let at = |a, k, l, same| avg[theta_index(a, k, l, same)];
    use AgentType::*;
    use GoalType::*;
    let own_building = at(Own, Building, Building, false);
    let own_entrance = at(Own, Entrance, Entrance, false);
    assert!(own_building > 0.0, "own value of a building {own_building}");
    assert!(
        own_entrance < 0.0,
        "own value of an entrance {own_entrance}"
    );
    let same = at(Robot, Building, Building, true);
    let different = at(Robot, Building, Building, false);
    assert!(
        same < different,
        "robot on the same building {same} vs a different one {different}"
    );
    let human_same = at(Human, Building, Building, true);
    let human_different = at(Human, Building, Building, false);
    assert!(
        human_same > human_different,
        "human heading here {human_same} vs elsewhere {human_different}"
    );
    let influence = |k: GoalType| {
        [Robot, Human]
            .iter()
            .flat_map(|&a| {
                GoalType::ALL
                    .iter()
                    .flat_map(move |&l| [(a, l, false), (a, l, true)])
            })
            .map(|(a, l, s)| at(a, k, l, s).abs())
            .fold(0.0f64, f64::max)
    };
    assert!(
        influence(Entrance) < influence(Building),
        "entrance influence {} vs building influence {}",
        influence(Entrance),
        influence(Building)
    );
}

#[test]
fn capture_rates_on_the_training_scene_reproduce_table_1() {
    let mut intent = Vec::new();
    let mut random = Vec::new();
    let mut greedy = Vec::new();
    for (seed, (_, _, dir)) in SEEDS.iter().zip(equilibria()) {
        intent.push(capture_rate(dir));
        random.push(capture_rate(&eval(
            None,
            &["--policy", "random"],
            *seed,
            "t1-random",
        )));
        greedy.push(capture_rate(&eval(
            None,
            &["--policy", "greedy"],
            *seed,
            "t1-greedy",
        )));
    }
    // Intent-aware after 1000 iterations: paper 59.3 % (60.3–62.4 % from 300
    // on); we require a mean ≥ 55 %.
    assert!(mean(&intent) >= 0.55, "intent-aware {intent:?}");
    // Random and greedy: paper 29.7 % and 31.4 %; we require 30 % ± 10 points.
    for (name, xs) in [("random", &random), ("greedy", &greedy)] {
        assert!((mean(xs) - 0.30).abs() <= 0.10, "{name} {xs:?}");
    }
    // Intent-aware beats both baselines by a wide margin (paper: about 2×).
    assert!(
        mean(&intent) > mean(&greedy) + 0.15,
        "{intent:?} vs greedy {greedy:?}"
    );
}

#[test]
fn the_same_theta_transfers_to_the_testing_scene() {
    // Paper: 77.3 % on the testing scene with the 1000-iteration models; the
    // issue asks ≥ 70 %.
    let transfer: Vec<f64> = SEEDS
        .iter()
        .zip(models())
        .map(|(seed, theta)| {
            capture_rate(&eval(
                Some(theta),
                &["--scene", "testing"],
                *seed,
                "t1-testing",
            ))
        })
        .collect();
    assert!(mean(&transfer) >= 0.70, "testing scene {transfer:?}");
}

#[test]
fn paying_every_robot_instead_of_the_observers_cooperates_worse() {
    // Paper, V-D: rewarding the robots that capture an entry "is more
    // effective than assigning rewards to every robot in the team.
    // Cooperation might not emerge if a reward is distributed to every
    // robot." Trained on the training scene with `pay = "team"` (every robot
    // gets ±1/n on every entry), evaluated like the paper's rule. Tolerance:
    // the team rule settles in at least 2 fewer of the 5 seeds, and captures
    // less on average.
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/training-team-reward.toml");
    let mut team = Vec::new();
    let mut team_settled = 0;
    for seed in SEEDS {
        let theta = train("team", seed, &["--scene", scene.to_str().unwrap()]);
        let run = eval(Some(&theta), &[], seed, "team-eval");
        team_settled += json(&run, "summary.json")["equilibrium_tick"].is_u64() as usize;
        team.push(capture_rate(&run));
    }
    let observers: Vec<f64> = equilibria()
        .iter()
        .map(|(_, _, d)| capture_rate(d))
        .collect();
    let observers_settled = equilibria().iter().filter(|(t, _, _)| t.is_some()).count();
    assert!(
        team_settled + 2 <= observers_settled,
        "team rule settled in {team_settled} seeds, the observers' rule in {observers_settled}"
    );
    assert!(
        mean(&team) < mean(&observers),
        "team {team:?} vs observers {observers:?}"
    );
}

#[test]
fn patrol_on_road_posts_captures_most_entries_on_both_scenes() {
    // Not a claim of the paper: the hand-made patrol (three robots on the
    // road-graph posts, tracking whoever passes) that the issue puts beside
    // Table I, on held-out world seeds 1011–1015 (the rule was designed
    // looking at 1001–1005 only: training 86.7–91.7 %, mean 89.7 %; testing
    // 85.0–88.0 %, mean 86.5 %). Tolerances: training scene mean ≥ 85 % (the
    // issue's target), testing scene mean ≥ 82 %, no seed below 80 % on
    // either (a seed's rate over 300 entries has sd ≈ 2 points).
    let rates = |scene: &str| -> Vec<f64> {
        SEEDS
            .iter()
            .map(|&seed| {
                capture_rate(&eval(
                    None,
                    &["--policy", "patrol", "--scene", scene],
                    seed,
                    &format!("patrol-{scene}"),
                ))
            })
            .collect()
    };
    let training = rates("training");
    let testing = rates("testing");
    assert!(mean(&training) >= 0.85, "training scene {training:?}");
    assert!(mean(&testing) >= 0.82, "testing scene {testing:?}");
    for xs in [&training, &testing] {
        assert!(xs.iter().all(|&x| x >= 0.80), "a seed below 80 %: {xs:?}");
    }
}
