//! Watching a run: a lockstep run recorded to MCAP (`--record`), the
//! recording read back with the mcap crate, replayed under a fresh isolation
//! into a second recording that must equal the first message for message, and
//! the terminal view rendered from it.

mod support;

use imarl_schemas::{AgentCall, AgentReport, Frame, Status, Truth};
use std::collections::BTreeMap;
use std::path::Path;
use support::{
    assert_no_leftovers, assert_no_warnings, decoded, fresh_dir, messages, recording_stats, run_ok,
};

/// A 2-robot run of 400 ticks recorded with `--record`; `clock` extra args.
fn record_short_run(name: &str, clock: &[&str]) -> std::path::PathBuf {
    let dir = fresh_dir(name);
    let mut args = vec![
        "train",
        "--agents",
        "2",
        "--ticks",
        "400",
        "--seed",
        "3",
        "--record",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(clock);
    let out = run_ok(&args);
    assert_no_leftovers(&dir);
    assert_no_warnings(&out);
    dir
}

#[test]
fn a_recording_lists_every_channel_with_its_schema() {
    let dir = record_short_run("watch-channels", &[]);
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let topics: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let expect = [
        ("imarl/frame", "Frame", "imarl.Frame.v2"),
        ("imarl/status", "Status", "imarl.Status.v2"),
        ("imarl/viewer/truth", "Truth", "imarl.Truth.v1"),
        ("imarl/sim/report", "AgentReport", "imarl.AgentReport.v1"),
        ("imarl/sightings", "SightingBatch", "imarl.SightingBatch.v1"),
        (
            "imarl/policy/update",
            "PolicyUpdate",
            "imarl.PolicyUpdate.v1",
        ),
        (
            "imarl/policy/theta",
            "PolicySnapshot",
            "imarl.PolicySnapshot.v1",
        ),
        ("imarl/control", "Control", "imarl.Control.v1"),
        ("imarl/robot/0/camera", "Camera", "imarl.Camera.v1"),
        ("imarl/robot/1/camera", "Camera", "imarl.Camera.v1"),
        ("imarl/robot/0/call", "AgentCall", "imarl.AgentCall.v3"),
        ("imarl/robot/1/call", "AgentCall", "imarl.AgentCall.v3"),
    ];
    for (topic, ty, type_name) in expect {
        let (name, enc, msg_enc) = topics
            .get(topic)
            .unwrap_or_else(|| panic!("no channel {topic}: {topics:?}"));
        // ROS 2's encodings, which Foxglove decodes without a plugin.
        assert_eq!(name, &format!("imarl/msg/{ty}"));
        assert_eq!(enc, "ros2msg");
        assert_eq!(msg_enc, "cdr");
        let s = summary.schemas.values().find(|s| &s.name == name).unwrap();
        let text = std::str::from_utf8(&s.data).unwrap();
        assert!(
            text.starts_with(&format!("# {type_name}\n")),
            "{name}: {text}"
        );
    }
    assert_eq!(topics.len(), expect.len());
    // Frames: one per tick 0..=400 unless the recorder lost some, and the
    // metadata says how many it lost.
    let all = messages(&dir.join("run.mcap"));
    let frames = all["imarl/frame"].len() as u64;
    let stats = recording_stats(&dir.join("run.mcap"));
    let ch: serde_json::Value = serde_json::from_str(&stats["channel imarl/frame"]).unwrap();
    let dropped = ch["dropped"]
        .as_u64()
        .expect("the recording's metadata counts frame losses");
    // And what the recording cost the recorder in CPU.
    let cpu_s: f64 = stats["cpu_s"].parse().unwrap();
    assert!(cpu_s > 0.0 && cpu_s.is_finite(), "cpu_s {cpu_s}");
    assert_eq!(frames + dropped, 401, "frames {frames}, dropped {dropped}");
    // A recorded run's frame buffers hold what the recorder drains: no loss.
    assert_eq!(dropped, 0, "a recording lost {dropped} frames");
    let statuses = &all["imarl/status"];
    let last: Status = decoded(statuses.last().unwrap());
    assert_eq!(last.finished, 1);
    assert_eq!(last.tick, 400);
    assert!(all["imarl/robot/0/call"].len() > 1);
}

#[test]
fn a_long_lockstep_recording_loses_nothing_on_any_channel() {
    // 20 000 ticks at full lockstep speed: the idle-priority recorder falls
    // behind now and then, and the simulator waits for it (watch::gate).
    // Before, statuses and calls overflowed their small buffers unseen.
    let dir = fresh_dir("watch-lossless");
    let out = run_ok(&[
        "train",
        "--ticks",
        "20000",
        "--seed",
        "4",
        "--record",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_no_leftovers(&dir);
    assert_no_warnings(&out);
    let all = messages(&dir.join("run.mcap"));
    let ticks = |topic: &str, tick: fn(&[u8]) -> u64| -> Vec<u64> {
        all[topic].iter().map(|m| tick(m)).collect()
    };
    let every_tick: Vec<u64> = (0..=20_000).collect();
    let frames = ticks("imarl/frame", |m| decoded::<Frame>(m).tick);
    assert_same_ticks("frame", &frames, &every_tick);
    let truth = ticks("imarl/viewer/truth", |m| decoded::<Truth>(m).tick);
    assert_same_ticks("truth", &truth, &every_tick);
    // A status every 16 ticks and the final one.
    let mut status_ticks: Vec<u64> = (0..=20_000).step_by(16).collect();
    status_ticks.push(20_000);
    let statuses = ticks("imarl/status", |m| decoded::<Status>(m).tick);
    assert_same_ticks("status", &statuses, &status_ticks);
    // Every decision call has its robot's decision report, tick for tick.
    let reports: Vec<AgentReport> = all["imarl/sim/report"].iter().map(|m| decoded(m)).collect();
    for robot in 0..3u32 {
        let decide_calls: Vec<u64> = all[&imarl_schemas::services::call(robot as usize)]
            .iter()
            .map(|m| decoded::<AgentCall>(m))
            .filter(|c| c.kind.bits() & 1 == 1)
            .map(|c| c.tick)
            .collect();
        let decided: Vec<u64> = reports
            .iter()
            .filter(|r| r.robot == robot && r.kind == 2)
            .map(|r| r.tick)
            .collect();
        assert!(
            decide_calls.len() > 100,
            "robot {robot}: {} calls",
            decide_calls.len()
        );
        assert_same_ticks(&format!("robot {robot}'s reports"), &decided, &decide_calls);
    }
    let world = support::json(&dir, "world.json");
    assert!(world["recorder_holds"].is_u64(), "{world}");
}

/// Asserts a channel holds the expected ticks, naming the first missing ones.
fn assert_same_ticks(what: &str, got: &[u64], expected: &[u64]) {
    if got != expected {
        let missing: Vec<&u64> = expected
            .iter()
            .filter(|t| !got.contains(t))
            .take(8)
            .collect();
        panic!(
            "{what}: {} messages, expected {}; first missing ticks {missing:?}",
            got.len(),
            expected.len()
        );
    }
}

/// Replays `DIR/run.mcap` into a second recording (as fast as possible) and
/// asserts both hold the same messages, in the same order, on every channel.
fn replay_equals_recording(dir: &Path, name: &str) -> BTreeMap<String, Vec<Vec<u8>>> {
    let replay_dir = fresh_dir(name);
    let again = replay_dir.join("again.mcap");
    run_ok(&[
        "replay",
        dir.join("run.mcap").to_str().unwrap(),
        "--speed",
        "0",
        "--run",
        replay_dir.to_str().unwrap(),
        "--record",
        again.to_str().unwrap(),
    ]);
    assert_no_leftovers(&replay_dir);
    let first = messages(&dir.join("run.mcap"));
    let second = messages(&again);
    assert_eq!(
        first.keys().collect::<Vec<_>>(),
        second.keys().collect::<Vec<_>>()
    );
    for (topic, msgs) in &first {
        let replayed = &second[topic];
        assert_eq!(msgs.len(), replayed.len(), "{topic}: message count");
        for (i, (a, b)) in msgs.iter().zip(replayed).enumerate() {
            assert_eq!(a, b, "{topic} message {i}");
        }
    }
    first
}

#[test]
fn a_replay_republishes_a_lockstep_recording_message_for_message() {
    let dir = record_short_run("watch-replay-lockstep", &[]);
    let first = replay_equals_recording(&dir, "watch-replay-lockstep-out");
    assert!(!first["imarl/frame"].is_empty());
    assert!(!first["imarl/robot/0/call"].is_empty());
}

#[test]
fn a_replay_republishes_a_realtime_recording_message_for_message() {
    // Realtime at 1 kHz: the simulator is paced by its clock, not by the
    // recorder, and still every message is recorded and replayed.
    let dir = record_short_run(
        "watch-replay-realtime",
        &["--clock", "realtime", "--tick-hz", "1000"],
    );
    let first = replay_equals_recording(&dir, "watch-replay-realtime-out");
    let frames = first["imarl/frame"].len();
    assert!(frames > 100, "{frames} frames");
    assert!(first["imarl/viewer/truth"].len() > 100);
}

#[test]
fn the_view_renders_the_end_of_a_recorded_run() {
    let dir = record_short_run("watch-view", &[]);
    let snap = dir.join("view.txt");
    run_ok(&[
        "view",
        "--recording",
        dir.join("run.mcap").to_str().unwrap(),
        "--snapshot",
        snap.to_str().unwrap(),
        "--width",
        "120",
        "--height",
        "36",
    ]);
    let text = std::fs::read_to_string(&snap).unwrap();
    assert_eq!(text.lines().count(), 36, "{text}");
    // A recording as imarl wrote them before CDR (the same records, its
    // channels `json` with `jsonschema`) is refused, naming what it found.
    let old = dir.join("old.mcap");
    rewrite_as_json(&dir.join("run.mcap"), &old);
    let replay = support::imarl()
        .args(["replay", old.to_str().unwrap(), "--speed", "0"])
        .args(["--run", dir.join("replay").to_str().unwrap()])
        .output()
        .unwrap();
    let view = support::imarl()
        .args([
            "view",
            "--recording",
            old.to_str().unwrap(),
            "--snapshot",
            "-",
        ])
        .output()
        .unwrap();
    assert_eq!(replay.status.code(), Some(2));
    assert!(!view.status.success());
    for out in [replay, view] {
        let said = String::from_utf8_lossy(&out.stderr);
        assert!(
            said.contains("\"json\" with \"jsonschema\"") && said.contains("cdr"),
            "{said}"
        );
    }
    for needle in [
        "imarl view",
        "tick 400",
        "FINISHED",
        "capture rate",
        "R0",
        "R1",
        "B0",
        "E0",
        "GROUND TRUTH",
    ] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
}

#[test]
fn a_viewer_and_top_attach_to_a_running_town_and_leave_it_undisturbed() {
    // Event-driven: the run lasts until the viewer and top have been there
    // (a run of fixed length ended first on a busy machine); then it is
    // stopped and must end cleanly, having rejected nothing.
    let dir = fresh_dir("watch-live");
    let mut run = support::imarl()
        .args([
            "eval",
            "--policy",
            "random",
            "--agents",
            "2",
            "--clock",
            "realtime",
            "--tick-hz",
            "1000",
            "--ticks",
            "100000000",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !dir.join("processes.json").exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "the run never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let snap = dir.join("live.txt");
    run_ok(&[
        "view",
        "--run",
        dir.to_str().unwrap(),
        "--snapshot",
        snap.to_str().unwrap(),
    ]);
    let top = run_ok(&["top", "--run", dir.to_str().unwrap(), "--once"]);
    unsafe { libc::kill(run.id() as i32, libc::SIGTERM) };
    let status = run.wait().unwrap();
    assert!(status.success(), "the run failed: {status}");
    let text = std::fs::read_to_string(&snap).unwrap();
    for needle in ["tick ", "capture rate", "R0", "R1", "processes", "agent 1"] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
    let top = String::from_utf8_lossy(&top.stdout);
    for needle in ["tick rate", "imarl/frame", "sim", "agent 0", "MB"] {
        assert!(top.contains(needle), "no {needle:?} in\n{top}");
    }
    // Undisturbed: stopped by the signal, not by a fault, nothing rejected.
    let summary = support::json(&dir, "summary.json");
    assert!(
        summary["ticks"].as_u64().unwrap() < 100_000_000,
        "{summary}"
    );
    assert_eq!(summary["rejected_samples"], 0, "{summary}");
    // Once it is over, nobody attaches to it (that would leave an iceoryx2 root behind).
    let late = support::imarl()
        .args(["top", "--run", dir.to_str().unwrap(), "--once"])
        .output()
        .unwrap();
    assert!(!late.status.success());
    assert!(String::from_utf8_lossy(&late.stderr).contains("is not running"));
    assert_no_leftovers(&dir);
}

/// Starts a lockstep `--record`ed training of `ticks` ticks (`extra` args)
/// and returns it with its recorder's pid, read from `run.json` as soon as
/// the supervisor wrote it (before the run's first tick: the recorder is
/// subscribed by then). The caller waits for the child it is given
/// (clippy's zombie check sees only this body).
#[allow(clippy::zombie_processes)]
fn start_recorded(dir: &Path, ticks: &str, extra: &[&str]) -> (std::process::Child, libc::pid_t) {
    let mut child = support::imarl()
        .args(["train", "--ticks", ticks, "--seed", "5", "--record"])
        .args(extra)
        .args(["--out", dir.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let pid = std::fs::read_to_string(dir.join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["ipc"]["recorder_pid"].as_u64());
        if let Some(pid) = pid {
            return (child, pid as libc::pid_t);
        }
        if std::time::Instant::now() >= deadline {
            child.kill().ok();
            child.wait().ok();
            panic!("the run never started");
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

#[test]
fn a_stalled_recorder_holds_the_run_and_the_recording_stays_complete() {
    // The recorder is stopped (SIGSTOP) for 7 s before the run's first
    // tick: the simulator must wait for it however long (a simulator that
    // gave up on a slow recorder would leave a recording without the
    // messages that overflowed its buffers while the run still succeeded).
    // 300 ticks are fewer than the gate lets the simulator run ahead: that
    // run is held only at its end, before the agents leave (a run that ended
    // first left the recorder publishers it could no longer connect to: an
    // idle recorder on a busy machine lost their messages).
    for ticks in [300u64, 3000] {
        let dir = fresh_dir("watch-stalled-recorder");
        let (child, recorder) = start_recorded(&dir, &ticks.to_string(), &[]);
        unsafe { libc::kill(recorder, libc::SIGSTOP) };
        std::thread::sleep(std::time::Duration::from_secs(7));
        assert!(
            !dir.join("summary.json").exists(),
            "{ticks} ticks: the run went on without its recorder"
        );
        unsafe { libc::kill(recorder, libc::SIGCONT) };
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_no_leftovers(&dir);
        let recording = dir.join("run.mcap");
        assert_eq!(recording_stats(&recording)["complete"], "true");
        let all = messages(&recording);
        let ticks_seen: Vec<u64> = all["imarl/frame"]
            .iter()
            .map(|m| decoded::<Frame>(m).tick)
            .collect();
        assert_same_ticks("frame", &ticks_seen, &(0..=ticks).collect::<Vec<u64>>());
        // Every agent's leaving is in it: the recorder met them all.
        let leaves = all["imarl/sim/report"]
            .iter()
            .filter(|m| decoded::<AgentReport>(m).kind == 3)
            .count();
        assert_eq!(leaves, 3, "{ticks} ticks: the agents' leaving reports");
        let world = support::json(&dir, "world.json");
        assert!(
            world["recorder_held_s"].as_f64().unwrap() > 5.0,
            "the simulator did not wait: {world}"
        );
        assert_eq!(world["recorder_gone"], false);
    }
}

#[test]
fn a_recorder_that_dies_fails_the_run_loudly_and_its_recording_is_refused() {
    for best_effort in [false, true] {
        let dir = fresh_dir("watch-dead-recorder");
        let extra: &[&str] = if best_effort {
            &["--record-best-effort"]
        } else {
            &[]
        };
        let (child, recorder) = start_recorded(&dir, "3000", extra);
        unsafe { libc::kill(recorder, libc::SIGKILL) };
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        // The run itself is whole: it went on without the recorder.
        assert_eq!(support::json(&dir, "summary.json")["ticks"], 3000);
        assert_eq!(support::json(&dir, "world.json")["recorder_gone"], true);
        assert_no_leftovers(&dir);
        assert!(stderr.contains("is incomplete"), "{stderr}");
        if best_effort {
            assert!(out.status.success(), "{stderr}");
            assert!(stderr.contains("WARN"), "{stderr}");
        } else {
            assert_eq!(out.status.code(), Some(1), "{stderr}");
        }
        // Replay refuses what the dead recorder left (exit 2, bad input).
        let replay = support::imarl()
            .args([
                "replay",
                dir.join("run.mcap").to_str().unwrap(),
                "--speed",
                "0",
            ])
            .args([
                "--run",
                fresh_dir("watch-dead-recorder-replay").to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(replay.status.code(), Some(2), "{replay:?}");
        assert!(String::from_utf8_lossy(&replay.stderr).contains("run.mcap"));
    }
}

#[test]
fn a_replay_refuses_an_incomplete_recording_unless_allowed() {
    let dir = record_short_run("watch-incomplete", &[]);
    let whole = std::fs::read(dir.join("run.mcap")).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let replay = |extra: &[&str]| {
        let run = fresh_dir("watch-incomplete-replay");
        let out = support::imarl()
            .args(["replay", cut.to_str().unwrap(), "--speed", "0"])
            .args(["--run", run.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap();
        // A refused replay writes nothing; one that ran leaves nothing behind.
        if run.join("run.json").exists() {
            assert_no_leftovers(&run);
        }
        out
    };
    let refused = replay(&[]);
    assert_eq!(refused.status.code(), Some(2), "{refused:?}");
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(
        said.contains("incomplete") && said.contains("cut.mcap"),
        "{said}"
    );
    let allowed = replay(&["--allow-incomplete"]);
    assert!(allowed.status.success(), "{allowed:?}");
    let said = String::from_utf8_lossy(&allowed.stdout);
    assert!(said.contains("replayed"), "{said}");
}

/// Copies a recording with every channel's encodings changed to JSON's.
fn rewrite_as_json(from: &Path, to: &Path) {
    let bytes = std::fs::read(from).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Metadata(m) = record.unwrap() {
            w.write_metadata(&m).unwrap();
        }
    }
    let mut ids = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().unwrap();
            let s = w.add_schema(&schema.name, "jsonschema", b"{}").unwrap();
            let meta = BTreeMap::new();
            w.add_channel(s, &m.channel.topic, "json", &meta).unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
}
