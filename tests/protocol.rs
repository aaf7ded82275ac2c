//! The agent's side of the call protocol, against a scripted simulator: a
//! real `imarl-agent` process, and this test publishing what a simulator
//! publishes, in an order a whole run reaches only by chance (a simulator
//! killed while a decider waits for a teammate's batch, then resumed).

mod support;

use iceoryx2::port::update_connections::UpdateConnections as _;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, RunIpc};
use imarl_schemas::{
    services, AgentCall, AgentReport, CallKind, Frame, PolicySnapshot, ReportKind, RobotPose,
};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

const ROBOTS: usize = 3;

/// A frame of `epoch` at `tick` with every robot at the map's corner.
fn frame(epoch: u32, tick: u64) -> Frame {
    let mut f = Frame {
        epoch,
        tick,
        ..Frame::default()
    };
    for r in 0..ROBOTS {
        f.robots[r] = RobotPose {
            robot: r as u16,
            present: 1,
            x: 1.0,
            y: 1.0,
        };
    }
    f.count = ROBOTS as u32;
    f
}

/// A call to robot 0 to decide at `tick`, sharing with `sync_with`.
fn decide(epoch: u32, tick: u64, sync_with: u64) -> AgentCall {
    AgentCall {
        epoch,
        kind: CallKind::DECIDE | CallKind::SYNC,
        tick,
        sync_with: [sync_with, 0],
        deciders: [0b001, 0],
        ..AgentCall::default()
    }
}

/// Kills the agent if the test fails before it ends.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        self.0.kill().ok();
        self.0.wait().ok();
    }
}

#[test]
fn a_resumed_simulators_call_reaches_an_agent_that_waits_for_a_teammate() {
    // A finished run leaves a run.json naming its isolation and scene.
    let dir = fresh_dir("protocol");
    let out = dir.to_str().unwrap();
    run_ok(&[
        "train",
        "--iterations",
        "3",
        "--engine",
        "processes",
        "--out",
        out,
    ]);
    std::fs::remove_file(dir.join("joins.jsonl")).ok();
    let spec = json(&dir, "run.json");
    let run: RunIpc = serde_json::from_value(spec["ipc"].clone()).unwrap();
    let node = run.node("scripted-sim").unwrap();
    let snapshot = ipc::publisher::<PolicySnapshot>(
        &run,
        &node,
        services::POLICY_SNAPSHOT,
        qos::policy_snapshot(ROBOTS),
    )
    .unwrap();
    snapshot.send_copy(PolicySnapshot::default()).unwrap();
    let frames = ipc::publisher::<Frame>(&run, &node, services::FRAME, qos::frame(ROBOTS)).unwrap();
    let calls = ipc::publisher::<AgentCall>(&run, &node, &services::call(0), qos::call()).unwrap();
    let wake = ipc::notifier(&run, &node, &services::wake(0)).unwrap();
    let reports =
        ipc::subscriber::<AgentReport>(&run, &node, services::REPORT, qos::report(ROBOTS)).unwrap();
    let agent = Reaped(
        Command::new(env!("CARGO_BIN_EXE_imarl-agent"))
            .args(["--run", out, "--robot", "0"])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    // The agent's reports, (kind, epoch, tick), within a watchdog.
    let next_report = || {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            // A late subscriber gets the history when the publisher looks.
            snapshot.update_connections().unwrap();
            if let Some(r) = reports.receive().unwrap() {
                let r = *r.payload();
                return (r.kind, r.epoch, r.tick);
            }
            assert!(Instant::now() < deadline, "the agent went silent");
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    assert_eq!(next_report().0, ReportKind::Join.wire());
    let call = |c: AgentCall| {
        calls.send_copy(c).unwrap();
        wake.notify().unwrap();
    };

    // Epoch 0, tick 10: robot 0 decides and waits for robot 1's batch, which
    // never comes (its simulator is about to die).
    for t in 0..=10 {
        frames.send_copy(frame(0, t)).unwrap();
    }
    call(decide(0, 10, 0b010));
    std::thread::sleep(Duration::from_millis(300));
    // The resumed simulator, epoch 1, from a snapshot at tick 4: its frame,
    // then its call. The agent must answer it, not the dead one's tick 10
    // (whose batch wait lasts 5 s: an answer to it would come first, after it).
    frames.send_copy(frame(1, 4)).unwrap();
    call(decide(1, 4, 0));
    let decided = ReportKind::Decided.wire();
    assert_eq!(next_report(), (decided, 1, 4), "the resumed call was lost");

    // The same call again (amended while the decision was on its way) is a
    // repeat: deciding twice would apply the tick's update twice.
    call(decide(1, 4, 0));
    call(AgentCall {
        epoch: 1,
        kind: CallKind::STOP,
        tick: 4,
        ..AgentCall::default()
    });
    assert_eq!(next_report().0, ReportKind::Leave.wire(), "decided twice");
    let mut agent = agent;
    let status = agent.0.wait().unwrap();
    assert!(status.success(), "agent: {status}");
    drop((snapshot, frames, calls, wake, reports, node));
    imarl_ipc::resources::remove_run_resources(&run);
    assert_no_leftovers(&dir);
}
