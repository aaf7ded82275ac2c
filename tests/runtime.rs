//! End-to-end tests of the runtime: the real `imarl` binary with a simulator
//! process and one agent process per robot over iceoryx2.

mod support;

use support::*;

#[test]
fn a_lockstep_run_equals_the_in_process_engine() {
    let (multi, inproc) = run_on_both_engines(
        "lockstep",
        &["train", "--iterations", "150", "--seed", "11"],
    );
    assert_same_run(
        &multi,
        &inproc,
        &["ledger.jsonl", "goals.jsonl", "theta.bin"],
    );
    // No tick of a lockstep run has a deadline: no lateness to report.
    let s = json(&multi, "summary.json");
    assert!(
        s.get("late_ticks").is_none() && s.get("max_lag_ms").is_none(),
        "{s}"
    );
    assert_no_leftovers(&multi);
}

#[test]
fn lockstep_runs_with_one_seed_are_identical() {
    let a = fresh_dir("seed-a");
    let b = fresh_dir("seed-b");
    for dir in [&a, &b] {
        run_ok(&[
            "train",
            "--iterations",
            "100",
            "--seed",
            "5",
            "--agents",
            "4",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert_no_leftovers(dir);
    }
    assert_eq!(comparable_summary(&a), comparable_summary(&b));
    assert_eq!(
        std::fs::read(a.join("theta.bin")).unwrap(),
        std::fs::read(b.join("theta.bin")).unwrap()
    );
    // And another seed gives another run.
    let c = fresh_dir("seed-c");
    run_ok(&[
        "train",
        "--iterations",
        "100",
        "--seed",
        "6",
        "--agents",
        "4",
        "--out",
        c.to_str().unwrap(),
    ]);
    assert_ne!(
        std::fs::read(a.join("ledger.jsonl")).unwrap(),
        std::fs::read(c.join("ledger.jsonl")).unwrap()
    );
}

#[test]
fn train_then_eval_captures_well_above_random() {
    // Paper, Table I: random 29.7 %, intent-aware ≈ 60 % after 300+ iterations.
    // Here: at least 10 points above random, averaged over three seeds.
    let mut intent = 0.0;
    let mut random = 0.0;
    let seeds = ["1", "2", "3"];
    for seed in seeds {
        let train = fresh_dir("train");
        run_ok(&[
            "train",
            "--iterations",
            "400",
            "--seed",
            seed,
            "--out",
            train.to_str().unwrap(),
        ]);
        let s = json(&train, "summary.json");
        assert_eq!(s["iterations"], 400);
        assert_eq!(s["agents"], 3);
        assert_eq!(s["final_goals"].as_array().unwrap().len(), 3);
        let eval = fresh_dir("eval");
        let theta = train.join("theta.bin");
        run_ok(&[
            "eval",
            "--theta",
            theta.to_str().unwrap(),
            "--entries",
            "150",
            "--seed",
            seed,
            "--out",
            eval.to_str().unwrap(),
        ]);
        intent += capture_rate(&eval);
        let base = fresh_dir("random");
        run_ok(&[
            "eval",
            "--policy",
            "random",
            "--entries",
            "150",
            "--seed",
            seed,
            "--out",
            base.to_str().unwrap(),
        ]);
        random += capture_rate(&base);
        assert_no_leftovers(&eval);
    }
    intent /= seeds.len() as f64;
    random /= seeds.len() as f64;
    assert!(
        intent > random + 0.10,
        "intent-aware {intent:.3} is not well above random {random:.3}"
    );
}

#[test]
fn a_realtime_run_works() {
    let dir = fresh_dir("realtime");
    run_ok(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "4000",
        "--iterations",
        "10",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s = json(&dir, "summary.json");
    assert_eq!(s["clock"], "realtime");
    assert!(s["iterations"].as_u64().unwrap() >= 10);
    // Lateness is reported; how much depends on the machine's load.
    let (ticks, late) = (s["ticks"].as_u64().unwrap(), s["late_ticks"].as_u64());
    assert!(late.is_some_and(|late| late <= ticks), "{s}");
    let lag = s["max_lag_ms"].as_f64().unwrap();
    assert!(lag.is_finite() && lag >= 0.0, "{s}");
    assert_no_leftovers(&dir);
}

#[test]
fn a_realtime_run_that_cannot_keep_up_reports_its_late_ticks() {
    // 100 kHz: a tick is due every 10 µs and late beyond 1 µs; one wake-up
    // from a timed sleep takes longer than that on any machine, and the
    // schedule does not slip, so a loop that cannot keep up is late on
    // every tick after its first miss.
    let dir = fresh_dir("realtime-late");
    run_ok(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "100000",
        "--ticks",
        "2000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s = json(&dir, "summary.json");
    let (ticks, late) = (
        s["ticks"].as_u64().unwrap(),
        s["late_ticks"].as_u64().unwrap(),
    );
    assert!(late > 0 && late <= ticks, "{s}");
    // At least one tick started a period (0.01 ms) after it was due.
    assert!(s["max_lag_ms"].as_f64().unwrap() > 0.01, "{s}");
    assert_no_leftovers(&dir);
}

#[test]
fn a_realtime_clock_starts_once_the_team_joined_and_decided() {
    // A realtime simulator starts its wall clock once its agents have joined
    // and made their first decisions, so their start-up is not simulated
    // time and never counts as lateness: every robot decides at tick 0
    // (before, the clock ran while they joined and none was there at tick
    // 0), and the summary counts the run's own ticks.
    let dir = fresh_dir("realtime-team");
    run_ok(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "20",
        "--agents",
        "4",
        "--ticks",
        "20",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s = json(&dir, "summary.json");
    let (ticks, late) = (s["ticks"].as_u64().unwrap(), s["late_ticks"].as_u64());
    assert_eq!(ticks, 20, "{s}");
    assert!(late.is_some_and(|late| late <= ticks), "{s}");
    let goals = jsonl(&dir, "goals.jsonl");
    for robot in 0..4u64 {
        let first = goals.iter().find(|g| g["robot"].as_u64() == Some(robot));
        let tick = first.and_then(|g| g["tick"].as_u64());
        assert_eq!(tick, Some(0), "robot {robot}'s first goal: {first:?}");
    }
    assert_no_leftovers(&dir);
}

#[test]
fn processes_json_names_every_child() {
    let dir = fresh_dir("procs");
    run_ok(&[
        "train",
        "--iterations",
        "5",
        "--agents",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let p = json(&dir, "processes.json");
    let children = p["children"].as_array().unwrap();
    assert_eq!(children.len(), 3);
    assert_eq!(children[0]["role"], "sim");
    assert_eq!(children[1]["robot"], 0);
    assert!(children.iter().all(|c| c["pid"].as_u64().unwrap() > 0));
}

#[test]
fn without_imarl_agent_beside_it_the_supervisor_starts_agents_as_imarl_agent() {
    // `cargo run` builds only `imarl`: its agents then run as `imarl agent`,
    // the same code as `imarl-agent`, so a lockstep run gives the same summary.
    let alone = fresh_dir("alone-bin");
    let exe = alone.join("imarl");
    std::fs::copy(env!("CARGO_BIN_EXE_imarl"), &exe).unwrap();
    let (slim, fallback) = (fresh_dir("with-slim"), fresh_dir("fallback"));
    let args = ["train", "--agents", "2", "--ticks", "600", "--out"];
    run_ok(&[&args[..], &[slim.to_str().unwrap()]].concat());
    let out = std::process::Command::new(&exe)
        .args(args)
        .arg(&fallback)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_no_leftovers(&fallback);
    assert_eq!(comparable_summary(&slim), comparable_summary(&fallback));
}

#[test]
fn a_lockstep_patrol_equals_the_in_process_engine() {
    // The patrol decides every tick, so this is the schedule's busiest case.
    for (command, stop) in [
        ("eval", ["--entries", "60"]),
        ("train", ["--iterations", "40"]),
    ] {
        let (multi, inproc) = run_on_both_engines(
            &format!("patrol-{command}"),
            &[
                command, "--policy", "patrol", stop[0], stop[1], "--seed", "21",
            ],
        );
        assert_same_run(&multi, &inproc, &["ledger.jsonl", "goals.jsonl"]);
        // The robots did leave their posts to track, and came back.
        let goals = std::fs::read_to_string(multi.join("goals.jsonl")).unwrap();
        assert!(goals.contains("track"), "{goals}");
        assert_no_leftovers(&multi);
    }
}

#[test]
fn a_lockstep_anticipating_team_equals_the_in_process_engine() {
    // It decides on events every tick and shares its n-step updates, so θ,
    // the ledger and every goal must agree bit for bit in training, and so
    // must an evaluation of the θ it learned.
    let mut theta: Option<std::path::PathBuf> = None;
    for (command, stop) in [
        ("train", ["--iterations", "40"]),
        ("eval", ["--entries", "40"]),
    ] {
        let mut args = vec![
            command,
            "--policy",
            "anticipate",
            stop[0],
            stop[1],
            "--seed",
            "21",
        ];
        let path: String;
        if let Some(t) = &theta {
            path = t.to_str().unwrap().to_string();
            args.extend(["--theta", &path]);
        }
        let (multi, inproc) = run_on_both_engines(&format!("anticipate-{command}"), &args);
        let mut files = vec!["ledger.jsonl", "goals.jsonl"];
        if command == "train" {
            files.push("theta.bin");
            theta = Some(inproc.join("theta.bin"));
        }
        assert_same_run(&multi, &inproc, &files);
        assert_no_leftovers(&multi);
    }
}

#[test]
fn train_keeps_the_try_that_caught_most_in_its_own_training() {
    // `--tries`: each team in DIR/tries/i from seed + i·2³², the one with the
    // highest training capture rate copied into DIR.
    let dir = fresh_dir("anticipate-tries");
    run_ok(&[
        "train",
        "--policy",
        "anticipate",
        "--iterations",
        "30",
        "--tries",
        "3",
        "--seed",
        "7",
        "--engine",
        "inproc",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let tries = json(&dir, "tries.json");
    let listed = tries["tries"].as_array().unwrap();
    assert_eq!(listed.len(), 3, "{tries}");
    let rates: Vec<f64> = (0..3)
        .map(|i| capture_rate(&dir.join("tries").join(i.to_string())))
        .collect();
    for (i, t) in listed.iter().enumerate() {
        assert_eq!(t["seed"].as_u64(), Some(7 + ((i as u64) << 32)), "{tries}");
        assert_eq!(t["capture_rate"].as_f64(), Some(rates[i]), "{tries}");
    }
    let best = rates.iter().cloned().fold(f64::MIN, f64::max);
    let kept = rates.iter().position(|&r| r == best).unwrap();
    let kept_dir = dir.join("tries").join(kept.to_string());
    assert_eq!(tries["kept"].as_str(), kept_dir.to_str(), "{tries}");
    for file in ["theta.bin", "summary.json", "goals.jsonl"] {
        assert!(
            std::fs::read(dir.join(file)).unwrap() == std::fs::read(kept_dir.join(file)).unwrap(),
            "{file} is not the kept try's"
        );
    }
}
