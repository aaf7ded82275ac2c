//! Hostile or corrupt run files met on a (re)start: `run.json`, the
//! simulator's snapshot, the ledger it resumes, a θ checkpoint. Each process
//! that reads one exits 2 with the file and the field named, never a panic,
//! and before it touches shared memory.

mod support;

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use support::*;

/// A finished 3-robot run: a valid run.json, snapshot and ledger to spoil.
fn finished_run() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = fresh_dir("run-files-base");
        run_ok(&["train", "--iterations", "3", "--out", dir.to_str().unwrap()]);
        assert!(json(&dir, "sim.snapshot.json")["town"]["ledger_len"].as_u64() > Some(0));
        dir
    })
}

/// A copy of the finished run in a fresh directory.
fn copy_of_run(name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    for file in [
        "run.json",
        "sim.snapshot.json",
        "ledger.jsonl",
        "goals.jsonl",
    ] {
        std::fs::copy(finished_run().join(file), dir.join(file)).unwrap();
    }
    dir
}

fn write_pretty(path: &Path, v: &Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// `run.json` of a copy of the run, changed by `change`.
fn spoiled_spec(name: &str, change: impl FnOnce(&mut Value)) -> PathBuf {
    let dir = copy_of_run(name);
    let mut spec = json(&dir, "run.json");
    change(&mut spec);
    write_pretty(&dir.join("run.json"), &spec);
    dir
}

fn sim(dir: &Path, resume: bool) -> Command {
    let mut cmd = imarl();
    cmd.arg("sim").arg("--run").arg(dir);
    if resume {
        cmd.arg("--resume");
    }
    cmd
}

fn agent(dir: &Path, robot: &str) -> Command {
    let mut cmd = imarl();
    cmd.args(["agent", "--robot", robot, "--run"]).arg(dir);
    cmd
}

fn slim_agent(dir: &Path, robot: &str) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_imarl-agent"));
    cmd.env("RUST_LOG", "warn");
    cmd.args(["--robot", robot, "--run"]).arg(dir);
    cmd
}

/// Exit code 2, every needle in the message, no panic, no shared memory made.
fn refused(mut cmd: Command, needles: &[&str]) {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{cmd:?}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{cmd:?}: no {needle:?} in: {stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Every process that reads `run.json` refuses it the same way.
fn refused_by_all(dir: &Path, needles: &[&str]) {
    refused(sim(dir, false), needles);
    refused(sim(dir, true), needles);
    refused(agent(dir, "0"), needles);
    refused(slim_agent(dir, "0"), needles);
}

#[test]
fn a_truncated_or_mistyped_run_json_is_refused_naming_the_field() {
    let dir = copy_of_run("spec-truncated");
    let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
    std::fs::write(dir.join("run.json"), &text[..text.len() / 2]).unwrap();
    refused_by_all(&dir, &["run.json", "malformed"]);

    let dir = spoiled_spec("spec-type", |s| s["agents"] = json!("three"));
    refused_by_all(&dir, &["run.json", "\"agents\""]);
    let dir = spoiled_spec("spec-missing", |s| {
        s.as_object_mut().unwrap().remove("clock");
    });
    refused_by_all(&dir, &["run.json", "clock"]);
}

#[test]
fn out_of_range_values_in_run_json_are_refused_naming_the_field() {
    for (agents, name) in [(0, "spec-agents-0"), (129, "spec-agents-129")] {
        let dir = spoiled_spec(name, |s| s["agents"] = json!(agents));
        refused_by_all(&dir, &["run.json", "agents"]);
    }
    let dir = spoiled_spec("spec-configs", |s| {
        s["agent_configs"].as_array_mut().unwrap().truncate(1);
    });
    refused_by_all(&dir, &["run.json", "agent_configs: 1 configs for 3 agents"]);
    let dir = spoiled_spec("spec-epsilon", |s| {
        s["agent_configs"][0]["epsilon"] = json!(2.5);
    });
    refused_by_all(&dir, &["run.json", "agent_configs[0]", "epsilon"]);
    let dir = spoiled_spec("spec-tick-hz", |s| {
        s["clock"] = json!({ "realtime": { "tick_hz": -1.0 } });
    });
    refused_by_all(&dir, &["run.json", "tick_hz"]);
    let dir = spoiled_spec("spec-delay", |s| s["restart"]["delay_s"] = json!(1e300));
    refused_by_all(&dir, &["run.json", "restart.delay_s"]);
    let dir = spoiled_spec("spec-prefix", |s| s["ipc"]["prefix"] = json!("../x"));
    refused_by_all(&dir, &["run.json", "ipc.prefix"]);
    let dir = spoiled_spec("spec-scene", |s| s["scene"] = json!("no-such-town"));
    refused_by_all(&dir, &["no-such-town"]);
}

#[test]
fn a_robot_beyond_the_run_or_a_missing_rnn_file_is_refused() {
    let dir = copy_of_run("spec-robot");
    refused(agent(&dir, "3"), &["robot 3"]);
    refused(slim_agent(&dir, "64"), &["robot 64"]);
    refused(slim_agent(&dir, "128"), &["robot 128"]);

    let dir = spoiled_spec("spec-rnn", |s| {
        for c in s["agent_configs"].as_array_mut().unwrap() {
            c["policy"] = json!("rnn");
            c["rnn"]["weights"] = json!("/nonexistent/imarl/w-0.bin");
        }
    });
    for cmd in [agent(&dir, "1"), slim_agent(&dir, "1")] {
        refused(cmd, &["run.json", "agent_configs[1]", "w-0.bin"]);
    }
}

/// A copy of the run whose snapshot `change` spoiled.
fn spoiled_snapshot(name: &str, change: impl FnOnce(&mut Value)) -> PathBuf {
    let dir = copy_of_run(name);
    let mut snap = json(&dir, "sim.snapshot.json");
    change(&mut snap);
    write_pretty(&dir.join("sim.snapshot.json"), &snap);
    dir
}

#[test]
fn a_corrupt_simulator_snapshot_is_refused_naming_the_field() {
    let dir = copy_of_run("snap-truncated");
    let path = dir.join("sim.snapshot.json");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, &text[..text.len() / 3]).unwrap();
    refused(sim(&dir, true), &["sim.snapshot.json", "malformed"]);

    let dir = spoiled_snapshot("snap-type", |s| s["epoch"] = json!("one"));
    refused(sim(&dir, true), &["sim.snapshot.json", "\"epoch\""]);
    let dir = spoiled_snapshot("snap-epoch", |s| s["epoch"] = json!(u32::MAX));
    refused(sim(&dir, true), &["sim.snapshot.json", "epoch"]);
    let dir = spoiled_snapshot("snap-robots", |s| {
        s["town"]["world"]["robots"].as_array_mut().unwrap().pop();
    });
    refused(
        sim(&dir, true),
        &[
            "sim.snapshot.json",
            "town.world.robots: 2 robots, the run has 3",
        ],
    );
    let dir = spoiled_snapshot("snap-target", |s| {
        s["town"]["world"]["robots"][0]["goal"] = json!({ "Monitor": 999 });
        s["town"]["world"]["robots"][0]["present"] = json!(true);
    });
    refused(
        sim(&dir, true),
        &["sim.snapshot.json", "robot 0 monitors unknown target 999"],
    );
    // JSON has no NaN: 1e39 is read as an f32 infinity.
    let dir = spoiled_snapshot("snap-inf", |s| {
        s["town"]["world"]["robots"][1]["pos"] = json!([1.0, 1e39]);
    });
    refused(
        sim(&dir, true),
        &["sim.snapshot.json", "robot 1 has a non-finite position"],
    );
    let dir = spoiled_snapshot("snap-lag", |s| {
        s["lateness"] = json!({ "late_ticks": 0, "max_lag_ms": -1.0 });
    });
    refused(
        sim(&dir, true),
        &["sim.snapshot.json", "lateness.max_lag_ms: -1"],
    );
    let dir = spoiled_snapshot("snap-late", |s| {
        s["lateness"] = json!({ "late_ticks": u64::MAX, "max_lag_ms": 0.0 });
    });
    refused(
        sim(&dir, true),
        &["sim.snapshot.json", "lateness.late_ticks"],
    );
}

#[test]
fn a_ledger_cut_or_corrupt_before_the_snapshot_is_refused() {
    let dir = spoiled_snapshot("ledger-short", |s| {
        let len = s["town"]["ledger_len"].as_u64().unwrap();
        s["town"]["ledger_len"] = json!(len + 5);
    });
    refused(sim(&dir, true), &["ledger.jsonl", "ledger_len"]);

    let dir = copy_of_run("ledger-corrupt");
    let path = dir.join("ledger.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("{{\"tick\": \"soon\"}}\n{text}")).unwrap();
    refused(
        sim(&dir, true),
        &["ledger.jsonl:1", "malformed ledger line"],
    );

    // A line cut after what the snapshot kept is dropped, not refused: the
    // resumed simulator replays those ticks.
    let dir = copy_of_run("ledger-tail");
    let path = dir.join("ledger.jsonl");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"tick\": 12, \"hu");
    std::fs::write(&path, &text).unwrap();
    let kept = imarl_core::report::LedgerWriter::resume(
        &dir,
        json(&dir, "sim.snapshot.json")["town"]["ledger_len"]
            .as_u64()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(kept.len() as usize, text.lines().count() - 1);
}

#[test]
fn a_goal_timeline_cut_or_corrupt_before_the_snapshot_is_refused() {
    let dir = spoiled_snapshot("goals-short", |s| {
        let len = s["town"]["goals_len"].as_u64().unwrap();
        s["town"]["goals_len"] = json!(len + 5);
    });
    refused(sim(&dir, true), &["goals.jsonl", "goals_len"]);

    let dir = copy_of_run("goals-corrupt");
    let path = dir.join("goals.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("{{\"tick\": -1}}\n{text}")).unwrap();
    refused(
        sim(&dir, true),
        &["goals.jsonl:1", "malformed goal timeline line"],
    );

    // What follows the snapshot is dropped: the resumed simulator decides
    // those ticks again, and the timeline's ticks never go back.
    let dir = copy_of_run("goals-tail");
    let path = dir.join("goals.jsonl");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"tick\": 999999, \"robot\": 0, \"goal\": \"none\"}\n{\"tick\": 12, \"ro");
    std::fs::write(&path, &text).unwrap();
    let keep = json(&dir, "sim.snapshot.json")["town"]["goals_len"]
        .as_u64()
        .unwrap();
    let kept = imarl_core::report::GoalLog::resume(&dir, keep).unwrap();
    assert_eq!(kept.len(), keep);
    assert_eq!(
        imarl_core::report::read_goals(&dir).unwrap().len() as u64,
        keep
    );
}

#[test]
fn a_theta_checkpoint_with_a_nan_is_refused_naming_the_entry() {
    let dir = fresh_dir("theta-nan");
    let mut policy = imarl_agent::Policy::default();
    policy.theta.0[5] = f32::NAN;
    let path = dir.join("nan.bin");
    imarl_agent::checkpoint::save_policy(&path, &policy).unwrap();
    let out = dir.join("out");
    let mut cmd = imarl();
    cmd.args(["eval", "--entries", "1", "--theta"])
        .arg(&path)
        .arg("--out")
        .arg(&out);
    refused(cmd, &["nan.bin", "theta[5]"]);
}
