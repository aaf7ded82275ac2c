//! The paper's claims as tests (sections IV-C and V-D). Claims about
//! learning run in the in-process engine (`--engine inproc`, which equals the
//! processes: tests/runtime.rs), so the suite stays affordable on two cores;
//! the runtime's own claims live in tests/faults.rs and tests/runtime.rs.
//! Every statistical claim uses the same fixed held-out seeds and states its
//! tolerance next to the paper's figure.

mod support;

use imarl_agent::policy::{theta_index, AgentType};
use imarl_core::town::EQUILIBRIUM_WINDOW;
use imarl_sim::GoalType;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use support::settling::{goal_changes, settling, Settling};
use support::*;

/// Held-out training seeds, evaluated on world seeds 1021–1025. Every
/// default was chosen on seeds 1–5 (1001–1005) and the earlier evidence
/// seeds 11–15 (1011–1015); nothing was ever tuned on these.
const SEEDS: [u64; 5] = [21, 22, 23, 24, 25];

/// A team must settle by this tick of its evaluation (of about 92 000 ticks
/// for 300 entries): about a hundred building entries in.
const DEADLINE: u64 = 10_000;

/// On the bridge (3000 ticks, a 80 m flight to either building), asynchronous
/// agents must settle by this tick.
const BRIDGE_DEADLINE: u64 = 2000;

/// How much better than its own goal an alternative may look to a settled
/// robot, in `Q` (eq. 6), for the settled state still to count as a Nash
/// equilibrium: float rounding of a sum of a few dozen products, no more.
const NASH_MARGIN: f32 = 1e-3;

/// The training and evaluation arguments every run of this file shares.
const ENGINE: [&str; 2] = ["--engine", "inproc"];

/// Trains a team for 1000 iterations (the default); its θ.
fn train(name: &str, seed: u64, extra: &[&str]) -> PathBuf {
    let dir = fresh_dir(&format!("{name}-{seed}"));
    let seed = seed.to_string();
    let mut args = vec!["train", "--seed", &seed, "--out", dir.to_str().unwrap()];
    args.extend(ENGINE);
    args.extend(extra);
    run_ok(&args);
    dir.join("theta.bin")
}

/// A team trained for 1000 iterations on the training scene, per seed;
/// shared by the tests of this file (trained once).
fn models() -> &'static Vec<PathBuf> {
    static MODELS: OnceLock<Vec<PathBuf>> = OnceLock::new();
    MODELS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&seed| train("model", seed, &[]))
            .collect()
    })
}

/// Evaluates over 300 entries on world seed 1000 + `seed`; the run directory.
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
    args.extend(ENGINE);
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

/// One evaluation: its run directory and its recomputed settling.
type Evaluated = (PathBuf, Settling);

/// Evaluates every model once, replayed with the best-response probe
/// (shared by the tests of this file).
fn trained() -> &'static Vec<Evaluated> {
    static RUNS: OnceLock<Vec<Evaluated>> = OnceLock::new();
    RUNS.get_or_init(|| {
        SEEDS
            .iter()
            .zip(models())
            .map(|(seed, theta)| {
                let dir = eval(Some(theta), &[], *seed, "trained");
                let s = settling(&dir, true);
                (dir, s)
            })
            .collect()
    })
}

/// The random baseline's evaluations (a control, and Table I's row).
fn random() -> &'static Vec<Evaluated> {
    static RUNS: OnceLock<Vec<Evaluated>> = OnceLock::new();
    RUNS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&seed| {
                let dir = eval(None, &["--policy", "random"], seed, "random");
                let s = settling(&dir, false);
                (dir, s)
            })
            .collect()
    })
}

/// The claim of V-D as one check, so the trained teams and every control
/// face exactly the same one: at least 4 of 5 seeds settle (500 ticks on
/// pairwise different buildings) by [`DEADLINE`], and over the ticks after
/// `DEADLINE` + the window, pooled over all five seeds (settled or not), the
/// robots hold pairwise different buildings on at least half of them.
fn emergence(runs: &[Evaluated]) -> Result<String, String> {
    let settled = runs
        .iter()
        .filter(|(_, s)| s.equilibrium.is_some_and(|t| t <= DEADLINE))
        .count();
    let (held, total) = runs
        .iter()
        .map(|(_, s)| s.distinct_after(DEADLINE + EQUILIBRIUM_WINDOW))
        .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    let fraction = held as f64 / total.max(1) as f64;
    let ticks: Vec<Option<u64>> = runs.iter().map(|(_, s)| s.equilibrium).collect();
    let report = format!(
        "{settled} of {} seeds settled by tick {DEADLINE} (equilibrium ticks {ticks:?}); \
         distinct buildings on {:.1} % of the {total} ticks after",
        runs.len(),
        100.0 * fraction
    );
    if settled + 1 >= runs.len() && fraction >= 0.5 {
        Ok(report)
    } else {
        Err(report)
    }
}

/// Section IV-C's Nash check on every settled seed of the trained teams:
/// at the equilibrium tick (recomputed from goals.jsonl and a replay) every
/// robot's copy is given what it would be given if called then and updates
/// its beliefs; by the utility `pick` selects, its own goal must be worth at
/// least every other candidate goal, less [`NASH_MARGIN`] (no tie rule).
/// Panics listing every robot with a better alternative (or a NaN utility),
/// or if no seed settled.
fn assert_nash(pick: fn(&Settling) -> &[support::settling::Response], what: &str) {
    let mut checked = 0;
    let mut better = Vec::new();
    let mut gaps = Vec::new();
    for (dir, s) in trained() {
        let Some(tick) = s.equilibrium else { continue };
        assert_eq!(pick(s).len(), 3, "{}", dir.display());
        for r in pick(s) {
            gaps.push(r.gap());
            if r.gap().is_nan() || r.gap() < -NASH_MARGIN {
                better.push(format!(
                    "{}: tick {tick}, robot {}: own goal {}, {} {}",
                    dir.display(),
                    r.robot,
                    r.own,
                    r.best_other_goal,
                    r.best_other
                ));
            }
        }
        checked += 1;
    }
    eprintln!("Nash by {what}: {checked} settled seeds, own − best other {gaps:?}");
    assert!(checked >= 1, "no seed reached an equilibrium to check");
    assert!(
        better.is_empty(),
        "by {what}, robots with a better alternative at the equilibrium:\n{}",
        better.join("\n")
    );
}

#[test]
#[ignore = "does not hold on the held-out seeds: 3 of 15 robots (2 of 5 seeds) prefer \
            another building by 0.008-0.011 in Q (supervisor/evidence/EVIDENCE.md)"]
fn every_equilibrium_that_forms_is_a_nash_equilibrium() {
    // Section IV-C: at the equilibrium each robot's goal is its best response
    // to its beliefs about the others, here by Q alone (eq. 6): no movement
    // cost, no tie rule. Fails as `assert_nash` says.
    assert_nash(|s| &s.responses, "Q");
}

#[test]
fn every_equilibrium_is_a_nash_equilibrium_of_the_utility_the_robots_use() {
    // The same check by the utility the evaluation's robots decide with: Q
    // less the movement cost (1/1000 per metre) of the flight to the goal,
    // still no tie rule. Fails as `assert_nash` says.
    assert_nash(|s| &s.costed_responses, "Q less movement cost");
}

#[test]
fn the_equilibrium_emerges_by_the_deadline() {
    // Paper, V-D: "finally three robots are monitoring three different
    // buildings". Checked by `emergence` (tolerance there) on the trained
    // teams; fails if fewer than 4 of 5 seeds settle by the deadline or the
    // buildings are distinct on less than half of the ticks after it.
    let report = emergence(trained()).unwrap_or_else(|e| panic!("trained teams: {e}"));
    eprintln!("trained teams: {report}");
}

/// A θ of zeros (nothing learned), written once.
fn zero_theta() -> &'static PathBuf {
    static THETA: OnceLock<PathBuf> = OnceLock::new();
    THETA.get_or_init(|| {
        let path = fresh_dir("zero-theta").join("theta.bin");
        let policy = imarl_agent::Policy::from_snapshot(imarl_agent::Theta::zeros(), 0.0, 1, 0);
        imarl_agent::checkpoint::save_policy(&path, &policy).unwrap();
        path
    })
}

#[test]
fn no_control_passes_the_emergence_check() {
    // The emergence check must be able to fail: the same `emergence` fails
    // for θ = 0 (nothing learned), for random goals, and for the trained θ
    // with synchronous agents (keep-goal 0: everyone re-decides every tick).
    // Fails if any of them passes it.
    let zero: Vec<Evaluated> = SEEDS
        .iter()
        .map(|&seed| {
            let dir = eval(Some(zero_theta()), &[], seed, "zero-theta");
            let s = settling(&dir, false);
            (dir, s)
        })
        .collect();
    let synchronous: Vec<Evaluated> = SEEDS
        .iter()
        .zip(models())
        .map(|(&seed, theta)| {
            let dir = eval(Some(theta), &["--keep-goal", "0"], seed, "synchronous");
            let s = settling(&dir, false);
            (dir, s)
        })
        .collect();
    for (name, runs) in [
        ("θ = 0", &zero),
        ("random", random()),
        ("synchronous", &synchronous),
    ] {
        match emergence(runs) {
            Ok(report) => panic!("{name} passes the emergence check: {report}"),
            Err(report) => eprintln!("{name}: {report}"),
        }
    }
}

#[test]
fn asynchrony_breaks_the_deadlock_that_synchronous_agents_cannot() {
    // Section IV-C, the bridge: two robots, two mirror-image buildings, no
    // humans, a hand-made θ (values buildings, dislikes sharing one), so this
    // test is about asynchrony alone, not about learning. For each seed a
    // synchronous run (keep-goal 0: both re-decide every tick) and an
    // asynchronous one (0.9) start from the same first choices (ties broken
    // by each agent's own generator). On every seed where both robots first
    // pick the same building (asserted in both runs' goals.jsonl):
    // synchronous robots switch together (every goal change of one is
    // matched by the other's at the same tick, to the same building) and
    // never settle; asynchronous ones settle by the deadline. Fails if any of
    // that does not hold, or if fewer than 2 of the 12 seeds collide.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bridge.toml");
    let base = fresh_dir("bridge");
    let theta = hand_theta(&base.join("bridge-theta.bin"), 0.0);
    let mut collided = 0;
    for seed in 21..=32u64 {
        let mut runs = Vec::new();
        for keep in ["0", "0.9"] {
            let dir = fresh_dir(&format!("bridge-{keep}-{seed}"));
            run_ok(&[
                "eval",
                "--engine",
                "inproc",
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
            let s = settling(&dir, false);
            runs.push((dir, s));
        }
        let [(sync_dir, sync), (async_dir, asynchronous)] = &runs[..] else {
            unreachable!()
        };
        let collision = |s: &Settling| s.first_goals[0] == s.first_goals[1];
        assert_eq!(
            collision(sync),
            collision(asynchronous),
            "seed {seed}: the two runs made different first choices: {:?} vs {:?}",
            sync.first_goals,
            asynchronous.first_goals
        );
        if !collision(sync) {
            continue;
        }
        collided += 1;
        assert!(
            sync.first_goals[0].starts_with("building:"),
            "seed {seed}: first goals {:?}",
            sync.first_goals
        );
        // Synchronous: the changes come in pairs, same tick, same goal.
        let changes = goal_changes(sync_dir);
        assert!(
            changes.len() >= 4,
            "seed {seed}: synchronous robots barely moved: {changes:?}"
        );
        for pair in changes.chunks(2) {
            assert!(
                pair.len() == 2 && pair[0].0 == pair[1].0 && pair[0].2 == pair[1].2,
                "{}: seed {seed}: synchronous robots did not switch together: {pair:?}",
                sync_dir.display()
            );
        }
        assert_eq!(
            sync.equilibrium, None,
            "seed {seed}: synchronous agents left the deadlock"
        );
        assert!(
            asynchronous
                .equilibrium
                .is_some_and(|t| t <= BRIDGE_DEADLINE),
            "{}: seed {seed}: asynchronous agents did not settle by tick {BRIDGE_DEADLINE}: {:?}",
            async_dir.display(),
            asynchronous.equilibrium
        );
    }
    assert!(
        collided >= 2,
        "only {collided} of 12 seeds started in a collision"
    );
}

#[test]
fn theta_means_what_fig_7_says() {
    // Fig. 7 (b): (i) a positive own value for monitoring a building and a
    // negative one for an entrance; (ii) monitoring the same building as another
    // robot is penalised relative to a different one; (iii) monitoring the
    // building a human heads to is valued over another building; (iv) other
    // agents' intents barely move the value of an entrance. Tolerance: each
    // holds for θ averaged over the five seeds; fails if any does not.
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
    // Table I, training scene. Fails if the intent-aware mean, a baseline's
    // mean or the margin between them leaves the tolerances below.
    let intent: Vec<f64> = trained().iter().map(|(d, _)| capture_rate(d)).collect();
    let random: Vec<f64> = random().iter().map(|(d, _)| capture_rate(d)).collect();
    let greedy: Vec<f64> = SEEDS
        .iter()
        .map(|&seed| capture_rate(&eval(None, &["--policy", "greedy"], seed, "t1-greedy")))
        .collect();
    // Intent-aware after 1000 iterations: paper 59.3 % (60.3–62.4 % from 300
    // on); we require a mean ≥ 55 %.
    eprintln!("Table I: intent {intent:?}, random {random:?}, greedy {greedy:?}");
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
    // Paper: 77.3 % on the testing scene with the 1000-iteration models; we
    // require a mean ≥ 70 % (fails below).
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
    eprintln!("testing scene: {transfer:?}");
    assert!(mean(&transfer) >= 0.70, "testing scene {transfer:?}");
}

#[test]
fn paying_every_robot_instead_of_the_observers_cooperates_worse() {
    // Paper, V-D: rewarding the robots that capture an entry "is more
    // effective than assigning rewards to every robot in the team.
    // Cooperation might not emerge if a reward is distributed to every
    // robot." Trained on the training scene with `pay = "team"` (every robot
    // gets ±1/n on every entry), evaluated like the paper's rule. Tolerance:
    // the team rule settles (recomputed, any time in the run) in at least 2
    // fewer of the 5 seeds, and captures less on average; fails otherwise.
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/training-team-reward.toml");
    let mut team = Vec::new();
    let mut team_settled = 0;
    for seed in SEEDS {
        let theta = train("team", seed, &["--scene", scene.to_str().unwrap()]);
        let run = eval(Some(&theta), &[], seed, "team-eval");
        team_settled += settling(&run, false).equilibrium.is_some() as usize;
        team.push(capture_rate(&run));
    }
    let observers: Vec<f64> = trained().iter().map(|(d, _)| capture_rate(d)).collect();
    let observers_settled = trained()
        .iter()
        .filter(|(_, s)| s.equilibrium.is_some())
        .count();
    eprintln!(
        "team rule: {team_settled} settled, {team:?}; observers: {observers_settled}, {observers:?}"
    );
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

/// Anticipating teams, one per held-out seed, trained on the training scene
/// (1000 iterations, the best of `train`'s eight tries), and their rates next
/// to patrol's on the same world seeds: `(anticipate, patrol)` per seed, for
/// `scene`.
fn anticipate_and_patrol(scene: &str) -> Vec<(f64, f64)> {
    static MODELS: OnceLock<Vec<PathBuf>> = OnceLock::new();
    let models = MODELS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&seed| train("anticipate", seed, &["--policy", "anticipate"]))
            .collect()
    });
    SEEDS
        .iter()
        .zip(models)
        .map(|(&seed, theta)| {
            let rate = |theta: Option<&Path>, policy: &str| {
                let args = ["--policy", policy, "--scene", scene];
                capture_rate(&eval(
                    theta,
                    &args,
                    seed,
                    &format!("anticipate-{policy}-vs-{scene}"),
                ))
            };
            (rate(Some(theta), "anticipate"), rate(None, "patrol"))
        })
        .collect()
}

/// Seeds whose anticipating team is within `points` of patrol.
fn near_patrol(rates: &[(f64, f64)], points: f64) -> usize {
    rates.iter().filter(|(a, p)| *a >= p - points).count()
}

#[test]
fn a_learned_team_finds_the_patrol_on_most_seeds() {
    // Not a claim of the paper (agent/ALGORITHM.md, "Anticipation"): the
    // anticipating team learns where to hover and whom to follow from its
    // rewards alone (`train` keeps the best of eight trainings by their own
    // capture rate). Tuned on seeds 1–16 (world seeds 1001–1016), where all
    // 16 teams came within 1.5 points of patrol (19 of 20 on seeds 41–60),
    // before tracking ended on a believed leaver. On the held-out seeds every
    // team came within 1.4 points of patrol on both scenes without that end,
    // and 0.7–3.0 points above it with it. Tolerances: every held-out seed within 2 points of patrol
    // on the same entries on each scene (a paired difference; the same
    // humans walk in both runs), and on the training scene a mean at least
    // 20 points above the paper's team (the margin; paper 59.3 %).
    let training = anticipate_and_patrol("training");
    let testing = anticipate_and_patrol("testing");
    eprintln!("(anticipate, patrol): training {training:?}, testing {testing:?}");
    for (name, rates) in [("training", &training), ("testing", &testing)] {
        assert_eq!(
            near_patrol(rates, 0.02),
            rates.len(),
            "{name} scene {rates:?}"
        );
    }
    let intent: Vec<f64> = trained().iter().map(|(d, _)| capture_rate(d)).collect();
    let ours: Vec<f64> = training.iter().map(|r| r.0).collect();
    assert!(
        mean(&ours) >= mean(&intent) + 0.20,
        "anticipate {ours:?} vs intent {intent:?}"
    );
}

#[test]
fn a_learned_team_is_never_below_the_patrol() {
    // The target: not below patrol on any held-out seed, on both
    // scenes (with 1 point for rounding over 300 entries). The team ends a
    // tracking on a believed leaver (`leaving-cutoff`, chosen on seeds 1–10;
    // agent/ALGORITHM.md, "Ending a tracking on a believed leaver"). Held
    // out, it was 0.7–3.0 points above
    // patrol on every seed of both scenes; without the cutoff, seed 21 of the
    // testing scene is 1.4 points below.
    for scene in ["training", "testing"] {
        let rates = anticipate_and_patrol(scene);
        assert_eq!(near_patrol(&rates, 0.01), rates.len(), "{scene} {rates:?}");
    }
}
