//! Faults: agents and the simulator killed with SIGKILL mid-run, the
//! supervisor killed, and what must survive each (the rule: nothing is lost).

mod support;

use imarl_core::report::read_goals;
use imarl_ipc::Isolation as _;
use serde_json::Value;
use std::mem::size_of;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Starts `imarl args…` in the background.
fn start(args: &[&str]) -> Child {
    imarl()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits (bounded) until `cond` holds; a watchdog, not a timing assertion.
fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn ledger_lines(dir: &Path) -> Vec<Value> {
    jsonl(dir, "ledger.jsonl")
}

fn pid_of(dir: &Path, index: usize) -> Option<u32> {
    let text = std::fs::read_to_string(dir.join("processes.json")).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    v["children"][index]["pid"].as_u64().map(|p| p as u32)
}

fn kill9(pid: u32) {
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
}

/// Waits for the run to end, at most `limit` (a watchdog: a hung run fails
/// the test instead of hanging it), and requires success.
fn finish_within(child: Child, limit: Duration) -> std::process::Output {
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(child.wait_with_output().unwrap()).ok());
    let Ok(out) = rx.recv_timeout(limit) else {
        kill9(pid);
        panic!("the run hung for {limit:?}");
    };
    assert!(
        out.status.success(),
        "run failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn finish(child: Child) -> std::process::Output {
    finish_within(child, Duration::from_secs(300))
}

/// The ledger accounts for every entry, and the summary equals it.
fn assert_ledger_whole(dir: &Path) {
    let ledger = ledger_lines(dir);
    let summary = json(dir, "summary.json");
    let captured = ledger.iter().filter(|l| l["captured"] == true).count() as u64;
    assert_eq!(summary["entered"].as_u64().unwrap(), ledger.len() as u64);
    assert_eq!(summary["captured"].as_u64().unwrap(), captured);
    let world = json(dir, "world.json");
    assert_eq!(
        world["entered"].as_u64().unwrap(),
        ledger.len() as u64,
        "world and ledger disagree"
    );
    let mut humans: Vec<u64> = ledger
        .iter()
        .map(|l| l["human"].as_u64().unwrap())
        .collect();
    humans.sort();
    humans.dedup();
    assert_eq!(
        humans.len(),
        ledger.len(),
        "a human entered twice in the ledger"
    );
    let ticks: Vec<u64> = ledger.iter().map(|l| l["tick"].as_u64().unwrap()).collect();
    assert!(
        ticks.windows(2).all(|w| w[0] <= w[1]),
        "ledger ticks go back"
    );
}

/// A ledger's entries as (tick, human, building).
fn entries(dir: &Path) -> Vec<(u64, u64, String)> {
    ledger_lines(dir)
        .iter()
        .map(|l| {
            (
                l["tick"].as_u64().unwrap(),
                l["human"].as_u64().unwrap(),
                l["building"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Humans never react to robots, so a run's building entries depend on its
/// seed and length alone: a killed run's ledger must equal, entry for entry,
/// that of an uninterrupted run of the same seed and as many ticks (here the
/// in-process engine with random goals, as cheap as a run gets). Also the
/// simulator's own account (`world.json`) of captures must equal the
/// ledger's. Fails on a lost, duplicated, shifted or invented entry.
fn assert_ledger_equals_an_uninterrupted_run(dir: &Path) {
    let spec = json(dir, "run.json");
    let world = json(dir, "world.json");
    let ticks = world["ticks"].as_u64().unwrap().to_string();
    let seed = spec["seed"].as_u64().unwrap().to_string();
    let clean = fresh_dir("uninterrupted");
    run_ok(&[
        "eval",
        "--engine",
        "inproc",
        "--policy",
        "random",
        "--seed",
        &seed,
        "--ticks",
        &ticks,
        "--out",
        clean.to_str().unwrap(),
    ]);
    let (killed, whole) = (entries(dir), entries(&clean));
    assert!(!killed.is_empty());
    if let Some(i) = (0..killed.len().max(whole.len())).find(|&i| killed.get(i) != whole.get(i)) {
        panic!(
            "{}: entry {i} is {:?}, an uninterrupted run's is {:?} ({} against {} entries)",
            dir.display(),
            killed.get(i),
            whole.get(i),
            killed.len(),
            whole.len()
        );
    }
    let captured = ledger_lines(dir)
        .iter()
        .filter(|l| l["captured"] == true)
        .count() as u64;
    assert_eq!(
        world["captured"].as_u64(),
        Some(captured),
        "world.json's captures against the ledger's"
    );
}

fn joins(dir: &Path) -> Vec<Value> {
    jsonl(dir, "joins.jsonl")
}

#[test]
fn a_killed_agent_restarts_with_the_teams_policy_and_nothing_is_lost() {
    let dir = fresh_dir("kill-agent");
    let child = start(&[
        "train",
        "--iterations",
        "3000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    wait_until("training under way", || ledger_lines(&dir).len() >= 200);
    let victim = pid_of(&dir, 2).unwrap();
    kill9(victim);
    wait_until("a new agent for robot 1", || {
        pid_of(&dir, 2).is_some_and(|p| p != victim)
    });
    finish(child);
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["restarts"], 1);
    assert_eq!(summary["iterations"], 3000);
    assert_ledger_whole(&dir);
    assert_ledger_equals_an_uninterrupted_run(&dir);
    // The restarted agent resumed from the team's θ, not from zero.
    let robot1: Vec<Value> = joins(&dir)
        .into_iter()
        .filter(|j| j["robot"] == 1)
        .collect();
    assert_eq!(robot1.len(), 2, "{robot1:?}");
    assert!(
        robot1[1]["updates_applied"].as_u64().unwrap() > 0,
        "{robot1:?}"
    );
    assert_no_leftovers(&dir);
}

/// Collects a child's stderr as it comes, so a test can wait for a line.
fn stderr_of(child: &mut Child) -> std::sync::Arc<std::sync::Mutex<String>> {
    use std::io::BufRead;
    let text = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let pipe = child.stderr.take().unwrap();
    let sink = text.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
            let mut t = sink.lock().unwrap();
            t.push_str(&line);
            t.push('\n');
        }
    });
    text
}

#[test]
fn the_restart_limit_holds() {
    // Robot 0's agent (child 1) is killed three times with at most two
    // restarts allowed. Each kill must land on a live agent (asserted), and
    // the third must reach the supervisor while the run goes on: the run is
    // long (it ends by SIGTERM), and the test waits for the supervisor's
    // "restart limit reached" before stopping it. Fails if a kill found no
    // process, the limit was never hit, or the run restarted a third time.
    let dir = fresh_dir("restart-limit");
    let mut child = start(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "2000",
        "--iterations",
        "100000",
        "--max-restarts",
        "2",
        "--restart-delay",
        "0.01",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stderr = stderr_of(&mut child);
    // Each agent is killed only once it joined (joins.jsonl names its pid),
    // so the kills test the limit, not start-up (kill-at-start does that).
    let joined = |pid: u32| {
        joins(&dir)
            .iter()
            .any(|j| j["pid"].as_u64() == Some(pid as u64))
    };
    wait_until("the run under way", || pid_of(&dir, 1).is_some());
    for round in 0..3 {
        let victim = pid_of(&dir, 1).unwrap();
        wait_until("the agent joined", || joined(victim));
        let landed = unsafe { libc::kill(victim as i32, libc::SIGKILL) } == 0;
        assert!(landed, "kill {} found no agent {victim}", round + 1);
        if round < 2 {
            wait_until("a restarted agent", || {
                pid_of(&dir, 1).is_some_and(|p| p != victim)
            });
        }
    }
    wait_until("the supervisor refusing a third restart", || {
        stderr.lock().unwrap().contains("restart limit reached")
    });
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before the limit was tested"
    );
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let mut status = None;
    wait_until("the run to stop", || {
        status = child.try_wait().unwrap();
        status.is_some()
    });
    let status = status.unwrap();
    assert!(
        status.success(),
        "run failed: {status}\n{}",
        stderr.lock().unwrap()
    );
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["restarts"], 2, "{summary}");
    let procs = json(&dir, "processes.json");
    assert_eq!(procs["children"][1]["restarts"], 2);
    assert_ledger_whole(&dir);
    assert_no_leftovers(&dir);
}

/// A realtime evaluation of the random policy at `hz` for `ticks` ticks,
/// with `restart` flags, started in the background.
fn realtime_random_eval(dir: &Path, hz: &str, ticks: &str, restart: &[&str]) -> Child {
    let mut args = vec![
        "eval",
        "--policy",
        "random",
        "--clock",
        "realtime",
        "--tick-hz",
        hz,
        "--ticks",
        ticks,
    ];
    args.extend_from_slice(restart);
    args.extend(["--out", dir.to_str().unwrap()]);
    start(&args)
}

/// The pids of every agent that joined the run in `dir`.
fn joined_pids(dir: &Path) -> Vec<u64> {
    joins(dir)
        .iter()
        .filter_map(|j| j["pid"].as_u64())
        .collect()
}

#[test]
fn agents_killed_while_they_start_never_hang_the_run() {
    // Robot 0's agent is killed 30 times, each incarnation 0–29 ms after it
    // appears (a fixed spread of delays), so several die while creating their
    // iceoryx2 ports. The half-made files they leave would hang the
    // supervisor's dead-node cleanup forever without the janitor, which
    // removes them (its unit test checks the rule deterministically). The run
    // must finish, count every restart, keep its ledger whole and leave
    // nothing behind.
    let dir = fresh_dir("kill-at-start");
    let child = realtime_random_eval(
        &dir,
        "1000",
        "20000",
        &[
            "--restart",
            "always",
            "--max-restarts",
            "1000",
            "--restart-delay",
            "0",
        ],
    );
    wait_until("the run under way", || pid_of(&dir, 1).is_some());
    let mut last = None;
    let mut victims = Vec::new();
    for i in 0..30u64 {
        wait_until("a new agent for robot 0", || {
            pid_of(&dir, 1).is_some_and(|p| Some(p) != last)
        });
        let victim = pid_of(&dir, 1).unwrap();
        std::thread::sleep(Duration::from_millis((i * 7) % 30));
        kill9(victim);
        victims.push(victim);
        last = Some(victim);
    }
    finish_within(child, Duration::from_secs(120));
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["restarts"], 30, "{summary}");
    // The kills landed during start-up: most incarnations never joined
    // (exec, scene, iceoryx2 ports and the policy snapshot take 0.1-0.3 s
    // here; each was killed 0-29 ms after it appeared).
    let joined = joined_pids(&dir);
    let unjoined = victims
        .iter()
        .filter(|&&v| !joined.contains(&(v as u64)))
        .count();
    assert!(unjoined >= 10, "only {unjoined} of 30 kills hit a start-up");
    assert_ledger_whole(&dir);
    assert_no_leftovers(&dir);
}

#[test]
fn a_realtime_run_whose_robot_never_joins_still_runs_to_its_end() {
    // Robot 0's agent is killed as soon as it appears, before it can join
    // (start-up takes 0.1-0.3 s here), and is not restarted. A realtime
    // simulator waits for its team before it starts its clock, but a robot
    // declared down counts as there: the supervisor holds the RobotDown
    // until the simulator listens (often this kill comes before), so the
    // clock starts with the team that is there, not at the wait's bound.
    let dir = fresh_dir("never-joins");
    let child = realtime_random_eval(&dir, "200", "200", &["--restart", "never"]);
    wait_until("robot 0's agent", || pid_of(&dir, 1).is_some());
    let victim = pid_of(&dir, 1).unwrap();
    kill9(victim);
    let out = finish_within(child, Duration::from_secs(120));
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        !log.contains("starting the clock without the whole team"),
        "the simulator never heard that robot 0 is down:\n{log}"
    );
    let joined = joined_pids(&dir);
    assert!(
        !joined.contains(&(victim as u64)),
        "the kill came after robot 0 joined: the test needs a robot that never joins"
    );
    let s = json(&dir, "summary.json");
    let (ticks, late) = (s["ticks"].as_u64().unwrap(), s["late_ticks"].as_u64());
    assert_eq!(ticks, 200, "{s}");
    assert!(late.is_some_and(|late| late <= ticks), "{s}");
    let robot0 = read_goals(&dir)
        .unwrap()
        .iter()
        .filter(|g| g.robot == 0)
        .count();
    assert_eq!(robot0, 0, "robot 0 never joined, yet decided");
    assert_no_leftovers(&dir);
}

/// A 3000-iteration training (a snapshot every 200 ticks, `extra` args)
/// whose simulator is killed once training is under way; returns its
/// directory when the run has ended.
fn train_and_kill_the_simulator(name: &str, extra: &[&str]) -> std::path::PathBuf {
    let dir = fresh_dir(name);
    let out = dir.to_str().unwrap().to_string();
    let mut args = vec!["train", "--iterations", "3000", "--snapshot-every", "200"];
    args.extend_from_slice(extra);
    args.extend(["--out", &out]);
    let child = start(&args);
    wait_until("training under way", || ledger_lines(&dir).len() >= 300);
    kill9(pid_of(&dir, 0).unwrap());
    finish(child);
    dir
}

#[test]
fn a_killed_simulator_resumes_from_its_snapshot() {
    // The ledger is cut back to the snapshot and the ticks since are
    // replayed: the result must equal an uninterrupted run's ledger.
    let dir = train_and_kill_the_simulator("kill-sim", &[]);
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["restarts"], 1);
    assert_eq!(summary["iterations"], 3000);
    assert_ledger_whole(&dir);
    assert_ledger_equals_an_uninterrupted_run(&dir);
    assert_no_leftovers(&dir);
}

#[test]
fn a_recording_goes_on_across_a_simulator_restart() {
    // Faults tests run side by side: an idle recorder would starve.
    let record = ["--record", "--record-priority", "normal"];
    let dir = train_and_kill_the_simulator("kill-sim-recorded", &record);
    assert_eq!(json(&dir, "summary.json")["restarts"], 1);
    assert_no_leftovers(&dir);
    let recording = dir.join("run.mcap");
    // Both simulators' frames, each epoch's ticks without a gap (the second
    // resumes from a snapshot, before the first one's last frame).
    let frames: Vec<(u64, u64)> = messages(&recording)["imarl/frame"]
        .iter()
        .map(|m| {
            let f: imarl_schemas::Frame = decoded(m);
            (f.epoch as u64, f.tick)
        })
        .collect();
    for epoch in [0, 1] {
        let ticks: Vec<u64> = frames
            .iter()
            .filter(|f| f.0 == epoch)
            .map(|f| f.1)
            .collect();
        assert!(ticks.len() > 100, "epoch {epoch}: {} frames", ticks.len());
        assert!(
            ticks.windows(2).all(|w| w[1] == w[0] + 1),
            "epoch {epoch}: a gap in the frames"
        );
    }
    let last_status: imarl_schemas::Status =
        decoded(messages(&recording)["imarl/status"].last().unwrap());
    assert_eq!(last_status.finished, 1, "{last_status:?}");
    let stats = recording_stats(&recording);
    for key in ["dropped_detected", "tapes_lost", "tapes_malformed"] {
        assert_eq!(stats[key], "0", "{key}: {stats:?}");
    }
}

#[test]
fn a_killed_supervisor_leaves_no_orphan_and_the_next_run_cleans_up() {
    let dir = fresh_dir("kill-supervisor");
    let child = start(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "1000",
        "--iterations",
        "100000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    wait_until("all children started", || pid_of(&dir, 3).is_some());
    let pids: Vec<u32> = (0..4).map(|i| pid_of(&dir, i).unwrap()).collect();
    kill9(child.id());
    let mut child = child;
    child.wait().unwrap();
    wait_until("children gone", || {
        pids.iter()
            .all(|&p| unsafe { libc::kill(p as i32, 0) } != 0 || is_zombie(p))
    });
    // The dead run's shared memory is still there; the next run removes it.
    let next = fresh_dir("after-kill");
    run_ok(&[
        "train",
        "--iterations",
        "3",
        "--engine",
        "processes",
        "--out",
        next.to_str().unwrap(),
    ]);
    assert_no_leftovers(&dir);
    assert_no_leftovers(&next);
}

fn is_zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split_whitespace().nth(2) == Some("Z"))
        .unwrap_or(true)
}

#[test]
fn sigterm_on_the_supervisor_stops_cleanly_and_writes_the_summary() {
    let dir = fresh_dir("sigterm");
    let child = start(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "1000",
        "--iterations",
        "100000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    wait_until("the run under way", || ledger_lines(&dir).len() >= 2);
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    finish(child);
    let summary = json(&dir, "summary.json");
    assert!(summary["iterations"].as_u64().unwrap() < 100000);
    assert_ledger_whole(&dir);
    assert_no_leftovers(&dir);
}

#[test]
fn an_agent_started_by_hand_takes_over_its_robot() {
    // Event-driven: the run goes on until the hand-started agent has joined
    // with the team's policy and the run has gone on with it; then it is
    // stopped, and the hand agent must leave on the simulator's stop call
    // (obeyed only from a call that passes every check: it was following).
    let dir = fresh_dir("takeover");
    let child = start(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "3000",
        "--iterations",
        "100000",
        "--restart",
        "never",
        "--out",
        dir.to_str().unwrap(),
    ]);
    wait_until("training under way", || ledger_lines(&dir).len() >= 30);
    let victim = pid_of(&dir, 2).unwrap();
    kill9(victim);
    // The user brings robot 1 back by hand.
    let by_hand = imarl()
        .args(["agent", "--run", dir.to_str().unwrap(), "--robot", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let hand_pid = by_hand.id() as u64;
    wait_until("the hand agent joined", || {
        joins(&dir)
            .iter()
            .any(|j| j["pid"].as_u64() == Some(hand_pid))
    });
    let joined_at = ledger_lines(&dir).len();
    wait_until("the run went on with it", || {
        ledger_lines(&dir).len() >= joined_at + 20
    });
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    finish(child);
    let out = by_hand.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let robot1: Vec<Value> = joins(&dir)
        .into_iter()
        .filter(|j| j["robot"] == 1)
        .collect();
    assert_eq!(robot1.len(), 2, "{robot1:?}");
    assert_eq!(robot1[1]["pid"].as_u64(), Some(hand_pid));
    assert!(robot1[1]["updates_applied"].as_u64().unwrap() > 0);
    assert_ledger_whole(&dir);
    assert_no_leftovers(&dir);
}

/// A value of a wire type from bytes.
fn garbage<T: Copy + Default>(bytes: &[u8]) -> T {
    let mut v = T::default();
    // SAFETY: the messages are #[repr(C)] integers and floats: any bits are a value.
    unsafe {
        let dst =
            std::slice::from_raw_parts_mut(&mut v as *mut T as *mut u8, std::mem::size_of::<T>());
        dst.copy_from_slice(&bytes[..dst.len()]);
    }
    v
}

#[test]
fn hostile_samples_on_every_service_cannot_crash_stop_or_steer_a_run() {
    use imarl_ipc::{self as ipc, qos, RunIpc};
    use imarl_schemas::{
        services, AgentCall, AgentReport, CallKind, Camera, Frame, PolicyUpdateMsg, ReportKind,
        SightingBatch, Status, SCHEMA_VERSION,
    };
    let dir = fresh_dir("garbage");
    // Realtime at 2000 Hz for 6000 ticks: at least 3 s, whatever the load,
    // so every hostile sample below is sent and read while the run goes on.
    let child = start(&[
        "train",
        "--clock",
        "realtime",
        "--tick-hz",
        "2000",
        "--ticks",
        "6000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    wait_until("the run under way", || {
        pid_of(&dir, 3).is_some()
            && std::fs::read_to_string(dir.join("goals.jsonl")).is_ok_and(|g| !g.is_empty())
    });
    // A stray process of the same run (it knows the prefix and root) publishes
    // on every service a process of the run reads.
    let spec = json(&dir, "run.json");
    let run: RunIpc = serde_json::from_value(spec["ipc"].clone()).unwrap();
    let node = run.node("stray").unwrap();
    let frames = ipc::publisher::<Frame>(&run, &node, services::FRAME, qos::frame(3)).unwrap();
    let reports =
        ipc::publisher::<AgentReport>(&run, &node, services::REPORT, qos::report(3)).unwrap();
    let updates = ipc::publisher::<PolicyUpdateMsg>(
        &run,
        &node,
        services::POLICY_UPDATE,
        qos::policy_update(3),
    )
    .unwrap();
    let batches =
        ipc::publisher::<SightingBatch>(&run, &node, services::SIGHTINGS, qos::sightings(3))
            .unwrap();
    let statuses = ipc::publisher::<Status>(&run, &node, services::STATUS, qos::status(3)).unwrap();
    let cameras: Vec<_> = (0..3)
        .map(|r| {
            ipc::publisher::<Camera>(&run, &node, &services::camera(r), qos::camera()).unwrap()
        })
        .collect();
    let calls: Vec<_> = (0..3)
        .map(|r| ipc::publisher::<AgentCall>(&run, &node, &services::call(r), qos::call()).unwrap())
        .collect();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut noise = |n: usize| -> Vec<u8> {
        (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state as u8
            })
            .collect()
    };
    // Fewer samples per subscriber than its buffer holds: none is overwritten
    // unread, so every one is counted and the total is known exactly.
    let mut expected = 0u64;
    // The supervisor's status buffer holds 4: three.
    for _ in 0..3 {
        statuses
            .send_copy(garbage(&noise(size_of::<Status>())))
            .unwrap();
        expected += 1;
    }
    for _ in 0..12 {
        frames
            .send_copy(garbage(&noise(size_of::<Frame>())))
            .unwrap();
        batches
            .send_copy(garbage(&noise(size_of::<SightingBatch>())))
            .unwrap();
        // Read by the three agents and the supervisor.
        updates
            .send_copy(garbage(&noise(size_of::<PolicyUpdateMsg>())))
            .unwrap();
        reports
            .send_copy(garbage(&noise(size_of::<AgentReport>())))
            .unwrap();
        for camera in &cameras {
            camera
                .send_copy(garbage(&noise(size_of::<Camera>())))
                .unwrap();
        }
        expected += 3 + 3 + 4 + 1 + 3;
        std::thread::sleep(Duration::from_millis(1));
    }
    // Named edge cases, each of a robot of the run and so past the first check.
    for r in 0..3u32 {
        let call = AgentCall {
            robot: r,
            ..AgentCall::default()
        };
        for hostile in [
            AgentCall {
                deciders: [1 << 3, 0],
                kind: CallKind::DECIDE,
                ..call
            }, // a decider beyond the team
            AgentCall {
                sync_with: [1 << 63, 0],
                kind: CallKind::DECIDE,
                ..call
            },
            AgentCall {
                sync_with: [0, 1],
                kind: CallKind::DECIDE,
                ..call
            }, // robot 64, in the mask's second word
            AgentCall {
                rewarded: 1,
                reward: f32::NAN,
                ..call
            },
            AgentCall {
                rewarded: 1,
                reward: f32::INFINITY,
                ..call
            },
            AgentCall {
                kind: CallKind::STOP,
                tick: u64::MAX,
                ..call
            }, // a forged STOP far ahead
            AgentCall {
                kind: CallKind::STOP,
                epoch: 7,
                ..call
            }, // a forged STOP of an epoch never seen
            AgentCall {
                kind: CallKind::DECIDE,
                owner: 1,
                epoch: u32::MAX,
                ..call
            }, // a forged take-over
            AgentCall {
                kind: CallKind::from_bits(1 << 20),
                ..call
            },
        ] {
            calls[r as usize].send_copy(hostile).unwrap();
            expected += 1;
        }
        let mut camera = Camera {
            robot: r,
            count: 65,
            ..Camera::default()
        };
        cameras[r as usize].send_copy(camera).unwrap();
        camera.count = 1;
        camera.humans[0].x = f32::NAN;
        cameras[r as usize].send_copy(camera).unwrap();
        expected += 2;
    }
    let mut frame = Frame {
        count: u32::MAX,
        ..Frame::default()
    };
    frames.send_copy(frame).unwrap();
    frame.count = 1;
    frame.robots[0].present = 1;
    frame.robots[0].robot = 64;
    frames.send_copy(frame).unwrap();
    frame.robots[0].robot = 0;
    frame.robots[0].x = f32::INFINITY;
    frames.send_copy(frame).unwrap();
    expected += 3 * 3;
    let batch = SightingBatch {
        robot: 1,
        count: 257,
        ..SightingBatch::default()
    };
    batches.send_copy(batch).unwrap();
    batches
        .send_copy(SightingBatch { robot: 3, ..batch })
        .unwrap();
    // Robot 1's own batches come back to it, ignored: two agents count the first.
    expected += 2 + 3;
    let report = AgentReport {
        schema: SCHEMA_VERSION,
        robot: 1,
        pid: std::process::id(),
        ..AgentReport::default()
    };
    for hostile in [
        AgentReport {
            kind: ReportKind::Decided.wire(),
            updates: 7,
            ..report
        },
        AgentReport {
            kind: ReportKind::Decided.wire(),
            tick: u64::MAX,
            ..report
        },
        AgentReport { kind: 99, ..report },
        AgentReport {
            kind: ReportKind::Join.wire(),
            pid: 0,
            ..report
        },
        AgentReport {
            kind: ReportKind::Join.wire(),
            robot: 3,
            ..report
        },
        AgentReport {
            kind: ReportKind::Join.wire(),
            schema: 2,
            ..report
        },
    ] {
        reports.send_copy(hostile).unwrap();
        expected += 1;
    }
    // The publishers live on until the run ends: an agent connects to a new
    // publisher when it next reads, and what a publisher that left first
    // sent is lost to a subscriber that never connected to it.
    let out = finish(child);
    drop((frames, reports, updates, batches, statuses, cameras, calls));
    drop(node);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary = json(&dir, "summary.json");
    assert_eq!(summary["ticks"].as_u64(), Some(6000), "{summary}");
    assert_eq!(
        summary["restarts"].as_u64(),
        Some(0),
        "no process died: {summary}"
    );
    let processes = json(&dir, "processes.json");
    assert!(processes["children"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c["restarts"] == 0));
    // Every hostile sample was counted once, and nothing the run's own
    // processes sent was.
    let rejected = summary["rejected_samples"].as_u64().unwrap();
    assert_eq!(rejected, expected, "{summary}");
    assert_ledger_whole(&dir);
    // Nor did it steer the team's θ: a run of this length moves no entry
    // far from 0, and a NaN fails this check (a fold with max would skip it).
    let policy = imarl_agent::checkpoint::load_policy(&dir.join("theta.bin")).unwrap();
    for (i, v) in policy.theta.0.iter().enumerate() {
        assert!(
            v.is_finite() && v.abs() < 5.0,
            "θ was steered: θ[{i}] = {v}"
        );
    }
    assert!(policy.average_reward.is_finite() && policy.average_reward.abs() < 5.0);
}

/// Starts a 4000-entry evaluation (`extra` args) with a hand-made θ that
/// values buildings and dislikes sharing one, so the team settles whatever
/// learning does; returns its run directory and the running `imarl`.
fn settling_eval(name: &str, extra: &[&str]) -> (std::path::PathBuf, Child) {
    let dir = fresh_dir(name);
    let theta = hand_theta(&dir.join("hand-theta.bin"), -1.0);
    let out = dir.join("run");
    let mut args = vec![
        "eval",
        "--theta",
        theta.to_str().unwrap(),
        "--entries",
        "4000",
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let child = start(&args);
    (out, child)
}

#[test]
fn the_equilibrium_survives_an_agent_restart() {
    // A hand-made θ that values buildings and dislikes sharing one (so the
    // equilibrium forms whatever learning does; this test is about the
    // runtime): three robots settle on three buildings; one agent is
    // killed; its robot keeps its goal while the agent is down, and the
    // restarted agent rejoins and holds the three-building assignment (it
    // does not break it: `the_equilibrium_re_forms_after_a_restart_that_
    // breaks_it` shows re-forming). Fails if the agent never comes back or
    // the team does not hold distinct buildings for a window after the kill.
    let (out, child) = settling_eval("eq-restart", &[]);
    wait_until("the team settled", || ledger_lines(&out).len() >= 60);
    let kill_tick = ledger_lines(&out).last().unwrap()["tick"].as_u64().unwrap();
    let victim = pid_of(&out, 2).unwrap();
    kill9(victim);
    wait_until("the agent restarted", || {
        pid_of(&out, 2).is_some_and(|p| p != victim)
    });
    finish(child);
    let s = json(&out, "summary.json");
    assert_eq!(s["restarts"], 1);
    let eq = s["equilibrium_tick"]
        .as_u64()
        .expect("an equilibrium before the kill");
    assert!(eq < kill_tick, "equilibrium at {eq}, kill at {kill_tick}");
    assert!(
        imarl_supervisor::chaos::reformed_after(&out, kill_tick).unwrap(),
        "the three-building assignment did not re-form after tick {kill_tick}"
    );
    assert_ledger_whole(&out);
}

#[test]
fn the_equilibrium_re_forms_after_a_restart_that_breaks_it() {
    // The claim: a team whose assignment is broken by a restart settles on
    // distinct buildings again by its agents' own decisions. The break is
    // made certain: the simulator is killed after the team settled, and its
    // only snapshot is the first one (tick 0), so the world resumes with every
    // robot at the launch point and no goal; the agents live on (θ and state
    // kept) and start over from their empty histories. Fails if the resumed
    // world kept a goal or a position, if the goal timeline kept the ticks the
    // world lost (ticks going back), if no equilibrium forms after the
    // restart, or if an entry is lost.
    let (out, child) = settling_eval("eq-broken", &["--snapshot-every", "1000000000"]);
    wait_until("the team settled", || {
        imarl_supervisor::chaos::settled_after(&out, 0)
            .ok()
            .flatten()
            .is_some()
    });
    let snapshot = json(&out, "sim.snapshot.json");
    let world = &snapshot["town"]["world"];
    assert_eq!(world["tick"], 0, "the snapshot the simulator resumes from");
    let robots = world["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3);
    for (i, r) in robots.iter().enumerate() {
        assert!(
            r["goal"].is_null(),
            "robot {i} resumes with goal {}",
            r["goal"]
        );
        assert_eq!(
            r["pos"], robots[0]["pos"],
            "robot {i} is not at the launch point"
        );
    }
    let settled_goals = read_goals(&out).unwrap().len();
    assert!(
        settled_goals >= 3,
        "the settled team set {settled_goals} goals"
    );
    kill9(pid_of(&out, 0).unwrap());
    finish(child);
    let s = json(&out, "summary.json");
    assert_eq!(s["restarts"], 1);
    let goals = read_goals(&out).unwrap();
    assert!(
        goals.windows(2).all(|w| w[0].tick <= w[1].tick),
        "goals.jsonl goes back in time: it kept the ticks the world replayed"
    );
    let robots_deciding: std::collections::BTreeSet<u16> = goals.iter().map(|g| g.robot).collect();
    assert_eq!(
        robots_deciding.len(),
        3,
        "robots that chose a goal after the restart"
    );
    assert!(
        imarl_supervisor::chaos::reformed_after(&out, 0).unwrap(),
        "no equilibrium after the restart: {goals:?}"
    );
    assert_ledger_whole(&out);
    assert_ledger_equals_an_uninterrupted_run(&out);
}

#[test]
fn the_chaos_drill_performs_every_kill_it_is_asked_and_reports_each_restart() {
    // A hand-made θ (buildings valued, sharing disliked) so the team settles
    // whatever learning did; 8 kills (above the default restart limit of 5,
    // so the drill raises it and says so), the simulator among them.
    let dir = fresh_dir("chaos");
    let theta = hand_theta(&dir.join("hand-theta.bin"), -1.0);
    let out = dir.join("run");
    let run = run_ok(&[
        "chaos",
        "--theta",
        theta.to_str().unwrap(),
        "--seconds",
        "4",
        "--kills",
        "8",
        "--sim",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let printed = String::from_utf8_lossy(&run.stdout);
    assert!(
        printed.contains("restart settings       --max-restarts 9"),
        "{printed}"
    );
    let report = json(&out, "chaos.json");
    let kills = report["kills"].as_array().unwrap();
    assert_eq!(kills.len(), 8, "{report}");
    assert!(
        kills.iter().any(|k| k["role"] == "sim"),
        "seed 3 kills the simulator too"
    );
    assert_eq!(report["restarts"], 8);
    assert_eq!(report["lost_ledger_entries"], 0);
    for k in kills {
        let (respawn, down) = (
            k["respawn_s"].as_f64().unwrap(),
            k["downtime_s"].as_f64().unwrap(),
        );
        assert!(0.0 < respawn && respawn <= down, "{k}");
    }
    let p50 = report["downtime_p50_s"].as_f64().unwrap();
    assert!(p50 > 0.0 && p50 <= report["downtime_max_s"].as_f64().unwrap());
    assert!(
        report["settled_after_s"].as_f64().is_some(),
        "the team did not settle: {report}"
    );
    assert_eq!(report["equilibrium_reformed"], true);
    assert_no_leftovers(&out);
}

#[test]
fn a_chaos_drill_that_cannot_fit_its_kills_is_refused_up_front() {
    let dir = fresh_dir("chaos-refused");
    let out = imarl()
        .args(["chaos", "--seconds", "2", "--kills", "100", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--kills 100 in --seconds 2") && stderr.contains("--seconds 25"),
        "{stderr}"
    );
    assert!(!dir.join("processes.json").exists(), "nothing may start");
}
