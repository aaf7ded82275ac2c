//! How a run ends: the stall guard, honest CPU figures, and a closed stdout.

mod support;

use std::io::Read;
use std::process::{Command, Stdio};
use support::*;

/// The training scene's first entry cannot come before tick 138 (no spawn
/// before tick 41, every route at least 116 m, walkers at most 1.2 m/tick),
/// so `--stall-ticks 100` stalls every seed deterministically, at tick 100.
fn stalled_run(engine: &str, command: &str, seed: u64) -> std::path::PathBuf {
    let dir = fresh_dir(&format!("stall-{engine}-{command}-{seed}"));
    let out = imarl()
        .args([
            command,
            "--engine",
            engine,
            "--policy",
            "random",
            "--stall-ticks",
            "100",
            "--seed",
            &seed.to_string(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{command} {engine}: {stderr}");
    let waited = if command == "train" {
        "no reward iteration for 100 ticks"
    } else {
        "no building entry for 100 ticks"
    };
    assert!(
        stderr.contains("the run stalled") && stderr.contains(waited),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["stalled"], true, "{summary}");
    assert_eq!(summary["stall_ticks"], 100);
    assert_eq!(summary["ticks"], 100);
    assert_eq!(summary["entered"], 0);
    dir
}

#[test]
fn a_run_that_never_progresses_ends_stalled_with_its_summary_in_both_engines() {
    for seed in [1, 2, 3] {
        for command in ["train", "eval"] {
            let processes = stalled_run("processes", command, seed);
            let inproc = stalled_run("inproc", command, seed);
            assert_eq!(comparable_summary(&processes), comparable_summary(&inproc));
            assert_no_leftovers(&processes);
        }
    }
}

#[test]
fn a_run_that_progresses_is_not_stalled() {
    let dir = fresh_dir("not-stalled");
    run_ok(&[
        "eval",
        "--engine",
        "inproc",
        "--policy",
        "random",
        "--entries",
        "5",
        "--stall-ticks",
        "5000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["stalled"], false);
    assert_eq!(summary["entered"], 5);
}

/// `cargo run` execs the binary in its own place: the CPU of whatever the
/// process waited for before (the compile) must not be the run's. Here a
/// shell first waits for an inproc training that burns CPU, then execs a
/// short processes run, which inherits the shell's children's CPU time.
#[test]
fn run_cpu_counts_the_runs_own_processes_only() {
    let dir = fresh_dir("cpu-baseline");
    let burn = dir.join("burn");
    let run = dir.join("run");
    let script = r#""$0" train --engine inproc --iterations 6000 --out "$1" > /dev/null && exec "$0" eval --policy random --ticks 200 --out "$2""#;
    let out = Command::new("sh")
        .args(["-c", script, env!("CARGO_BIN_EXE_imarl")])
        .arg(&burn)
        .arg(&run)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let burned = json(&burn, "summary.json")["run_cpu_s"].as_f64().unwrap();
    let own = json(&run, "summary.json")["run_cpu_s"].as_f64().unwrap();
    // A 200-tick run of 4 processes costs well under the burn (6000
    // iterations of training); without the baseline it would count the burn
    // as well, and so be above it whatever the machine's speed.
    assert!(burned > 0.0, "the burn took no CPU: {burned} s");
    assert!(
        own < burned,
        "run_cpu_s {own} s includes the burn's {burned} s"
    );
}

/// Runs `imarl args…` with stdout a pipe whose reader closes it after
/// `keep` bytes; returns (exit code, stderr).
fn with_closed_stdout(args: &[&str], keep: usize) -> (Option<i32>, String) {
    let mut child = imarl()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = vec![0u8; keep];
    stdout.read_exact(&mut first).ok();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_closed_stdout_is_a_quiet_exit() {
    let dir = fresh_dir("closed-stdout");
    let train = dir.join("train");
    run_ok(&[
        "train",
        "--engine",
        "inproc",
        "--iterations",
        "20",
        "--out",
        train.to_str().unwrap(),
    ]);
    let theta = train.join("theta.bin");
    let (code, stderr) = with_closed_stdout(&["explain", theta.to_str().unwrap()], 1);
    assert_eq!(code, Some(0), "explain: {stderr}");
    assert!(stderr.is_empty(), "explain: {stderr}");
    let eval = dir.join("eval");
    for engine in ["inproc", "processes"] {
        let args = [
            "eval",
            "--engine",
            engine,
            "--theta",
            theta.to_str().unwrap(),
            "--entries",
            "3",
            "--out",
            eval.to_str().unwrap(),
        ];
        // Nothing read at all: the first line already meets a closed pipe.
        let (code, stderr) = with_closed_stdout(&args, 0);
        assert_eq!(code, Some(0), "eval {engine}: {stderr}");
        assert!(
            !stderr.contains("panicked") && !stderr.contains("error"),
            "{stderr}"
        );
        assert_eq!(json(&eval, "summary.json")["entered"], 3);
    }
}
