//! The supervisor: launches the simulator and one agent process per robot,
//! keeps the team's policy replica (for `theta.bin` and for restarting agents),
//! watches its children, restarts them by policy, and writes the run's files.

use anyhow::{Context, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use imarl_agent::Policy;
use imarl_core::codec::{self, Rejects};
use imarl_core::engine::replica::Replica;
use imarl_core::report::{RunEnd, Summary, WorldEnd};
use imarl_core::spec::RunSpec;
use imarl_ipc::resources::{clean_stale_runs, remove_run_resources};
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, Svc};
use imarl_schemas::{services, ControlKind, PolicySnapshot, PolicyUpdateMsg, Status};
use std::path::Path;
use std::time::{Duration, Instant};
use tracing::{info, warn};

use crate::children::{kill_all, write_processes_file, Children};
use crate::control::ControlOut;
use crate::hosts::Remote;

/// The supervisor's ports on the run's services.
struct Ports {
    updates: Subscriber<Svc, PolicyUpdateMsg, ()>,
    snapshot: Publisher<Svc, PolicySnapshot, ()>,
    status: Subscriber<Svc, Status, ()>,
}

/// Runs a whole town as processes and returns its summary; with `hosts`,
/// the agents of its remote robots run on another host (`imarl join`).
pub fn run(
    spec: &RunSpec,
    initial: Policy,
    progress: &dyn Fn(&Status),
    hosts: Option<&imarl_relay::RunHosts>,
) -> Result<(Summary, Policy)> {
    let started = Instant::now();
    let cpu = imarl_core::report::CpuSince::now(true);
    clean_stale_runs();
    std::fs::create_dir_all(&spec.ipc.root)?;
    std::fs::write(
        spec.ipc.root.join("supervisor.pid"),
        std::process::id().to_string(),
    )?;
    let janitor = imarl_ipc::janitor::Janitor::start(&spec.ipc);
    let result = supervise(spec, initial, progress, started, cpu, hosts);
    if janitor.removed() > 0 {
        warn!(
            files = janitor.removed(),
            "removed half-made iceoryx2 resources of killed processes"
        );
    }
    drop(janitor);
    // A recorded run's shared memory goes once its recorder has left
    // (`watch::record::around`): removed under it, the recorder's ports
    // found their storage gone and iceoryx2 warned at every recorded run's end.
    if !spec.ipc.recorded {
        remove_run_resources(&spec.ipc);
    }
    result
}

fn supervise(
    spec: &RunSpec,
    initial: Policy,
    progress: &dyn Fn(&Status),
    started: Instant,
    cpu: imarl_core::report::CpuSince,
    hosts: Option<&imarl_relay::RunHosts>,
) -> Result<(Summary, Policy)> {
    let mut remote = Remote::start(hosts, spec)?;
    let node = spec.ipc.node("supervisor")?;
    let n = spec.agents;
    let ports = Ports::open(spec, &node)?;
    let mut control = ControlOut::open(spec, &node)?;
    let mut replica = Replica::new(initial);
    let mut rejects = Rejects::default();
    std::fs::remove_file(imarl_core::report::rejects_path(&spec.out)).ok();
    publish_snapshot(&ports, &replica)?;
    let mut children = Children::spawn(spec, |r| !Remote::has(&remote, r))?;
    let mut applied = replica.policy().updates_applied;
    let mut watermark = 0u64;

    loop {
        let interrupted = node.wait(Duration::from_millis(5)).is_err();
        if interrupted && !children.terminating {
            info!("termination requested: stopping the run");
            control.send(ControlKind::Stop, 0);
            children.terminate();
        }
        // Status first, then updates: every update of a tick before the
        // status tick is then in hand (lockstep publishes them before moving on).
        drain_status(&ports, &mut watermark, &mut rejects, n, progress)?;
        drain_updates(&ports, &mut replica, &mut rejects, n)?;
        replica.apply_before(watermark);
        if let Some(link) = remote.as_mut() {
            let lost = link
                .lost(spec)
                .inspect_err(|_| kill_all(&mut children.list))?;
            let ending = children.sim_finished || children.terminating;
            for r in lost.into_iter().filter(|_| !ending) {
                control.send(ControlKind::RobotDown, r as u32);
            }
        }
        // Deliver the snapshot's history to (re)started agents as they subscribe.
        ports.snapshot.update_connections().ok();
        if replica.policy().updates_applied != applied {
            applied = replica.policy().updates_applied;
            publish_snapshot(&ports, &replica)?;
        }
        let robot_down = |r: usize| control.send(ControlKind::RobotDown, r as u32);
        let exited = children.reap(spec, robot_down)?;
        let restarted = children.restart_due(spec)?;
        control.flush(children.sim_pid())?;
        if exited || restarted {
            write_processes_file(spec, &children.list)?;
        }
        if children.all_ended() || children.wind_down() {
            break;
        }
    }
    let relayed = remote.map(Remote::finish).transpose()?;
    drain_updates(&ports, &mut replica, &mut rejects, n)?;
    replica.flush();
    let end = RunEnd {
        world: WorldEnd::read(&spec.out)?,
        restarts: children.restarts,
        average_reward: Some(replica.policy().average_reward),
        // The supervisor's own, and what its agents recorded at their exit.
        rejected: rejects.total() + imarl_core::report::recorded_rejects(&spec.out),
        wall_s: started.elapsed().as_secs_f64(),
        // Every child of this process waited for since the run began: the
        // simulator and the agents (a `--record` recorder belongs to the
        // caller and ends later).
        run_cpu_s: cpu.seconds(),
    };
    let mut summary = Summary::of(spec, imarl_core::spec::EngineKind::Processes, &end)?;
    summary.relay_gaps = relayed.map(|(gaps, _)| gaps);
    summary.relay_bytes = relayed.map(|(_, bytes)| bytes);
    Ok((summary, replica.policy().clone()))
}

impl Ports {
    /// The supervisor's ports on the run's services.
    fn open(spec: &RunSpec, node: &Node<Svc>) -> Result<Ports> {
        let (ipc, n) = (&spec.ipc, spec.agents);
        Ok(Ports {
            updates: ipc::pubsub::<PolicyUpdateMsg>(
                ipc,
                node,
                services::POLICY_UPDATE,
                qos::policy_update(n),
            )?
            .subscriber_builder()
            .set_degradation_handler(imarl_ipc::on_degradation)
            .buffer_size(ipc::REPLICA_BUFFER)
            .create()
            .context("update subscriber")?,
            snapshot: ipc::publisher(
                ipc,
                node,
                services::POLICY_SNAPSHOT,
                qos::policy_snapshot(n),
            )?,
            status: ipc::subscriber(ipc, node, services::STATUS, qos::status(n))?,
        })
    }
}

fn drain_updates(
    ports: &Ports,
    replica: &mut Replica,
    rejects: &mut Rejects,
    robots: usize,
) -> Result<()> {
    while let Some(s) = ports.updates.receive()? {
        match codec::update_from_wire(s.payload(), robots) {
            Ok(u) => replica.push(u),
            Err(e) => rejects.count(e),
        }
    }
    Ok(())
}

fn drain_status(
    ports: &Ports,
    watermark: &mut u64,
    rejects: &mut Rejects,
    robots: usize,
    progress: &dyn Fn(&Status),
) -> Result<()> {
    while let Some(s) = ports.status.receive()? {
        let status = s.payload();
        if let Err(e) = codec::status_check(status, robots) {
            rejects.count(e);
            continue;
        }
        *watermark = (*watermark).max(status.tick);
        progress(status);
    }
    Ok(())
}

fn publish_snapshot(ports: &Ports, replica: &Replica) -> Result<()> {
    let policy = replica.policy();
    let snapshot = PolicySnapshot {
        through_tick: replica.through_tick(),
        updates_applied: policy.updates_applied,
        average_reward: policy.average_reward,
        reserved: 0,
        theta: policy.theta.0,
    };
    ports
        .snapshot
        .send_copy(snapshot)
        .context("policy snapshot")?;
    Ok(())
}

/// Whether a path is inside a directory we can write (checked before a run starts).
pub fn check_writable(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(".imarl-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    std::fs::remove_file(&probe).ok();
    Ok(())
}
