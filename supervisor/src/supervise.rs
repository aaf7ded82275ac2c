//! The supervisor: launches the simulator and one agent process per robot,
//! keeps the team's policy replica (for `theta.bin` and for restarting agents),
//! watches its children, restarts them by policy, and writes the run's files.

use anyhow::{bail, Context, Result};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use imarl_agent::Policy;
use imarl_core::codec::{self, Rejects};
use imarl_core::engine::replica::Replica;
use imarl_core::report::{ProcessEntry, ProcessRole, Processes, RunEnd, Summary, WorldEnd};
use imarl_core::spec::{Restart, RunSpec};
use imarl_ipc::resources::{clean_stale_runs, remove_run_resources};
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, RunIpc, Svc};
use imarl_schemas::{services, Control, ControlKind, PolicySnapshot, PolicyUpdateMsg, Status};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};
use tracing::{info, warn};

use crate::hosts::Remote;

/// One supervised child.
pub(crate) struct Supervised {
    pub(crate) role: Role,
    pub(crate) child: Option<Child>,
    pub(crate) pid: u32,
    restarts: u32,
    recent: Vec<Instant>,
    pub(crate) restart_at: Option<Instant>,
    /// When the current incarnation started.
    started: Option<Instant>,
    /// Restarts in a row of incarnations that died young (the delay's exponent).
    backoff: u32,
    pub(crate) done: bool,
}

/// An incarnation that lived this long was not crash-looping: its restart
/// waits the base delay again. (Doubling on every restart in the window made
/// a drill's restarts wait up to 2 s each although every process was sound.)
const HEALTHY_AFTER: Duration = Duration::from_secs(1);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Role {
    Sim,
    Agent(usize),
}

struct Ports {
    updates: Subscriber<Svc, PolicyUpdateMsg, ()>,
    snapshot: Publisher<Svc, PolicySnapshot, ()>,
    control: Publisher<Svc, Control, ()>,
    sim_wake: Notifier<Svc>,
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
    let ipc = &spec.ipc;
    let mut remote = Remote::start(hosts, spec)?;
    let node = ipc.node("supervisor")?;
    let n = spec.agents;
    let ports = Ports {
        updates: ipc::pubsub::<PolicyUpdateMsg>(
            ipc,
            &node,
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
            &node,
            services::POLICY_SNAPSHOT,
            qos::policy_snapshot(n),
        )?,
        control: ipc::publisher(ipc, &node, services::CONTROL, qos::control(n))?,
        sim_wake: ipc::notifier(ipc, &node, services::SIM_WAKE)?,
        status: ipc::subscriber(ipc, &node, services::STATUS, qos::status(n))?,
    };
    let mut replica = Replica::new(initial);
    let mut rejects = Rejects::default();
    std::fs::remove_file(imarl_core::report::rejects_path(&spec.out)).ok();
    publish_snapshot(&ports, &replica)?;

    let mut children = vec![Supervised::new(Role::Sim)];
    children.extend(
        (0..n)
            .filter(|&r| !Remote::has(&remote, r))
            .map(|r| Supervised::new(Role::Agent(r))),
    );
    for c in children.iter_mut() {
        c.spawn(spec, false)?;
    }
    write_processes_file(spec, &children)?;
    let mut restarts = 0u64;
    let mut applied = replica.policy().updates_applied;
    let mut sim_finished = false;
    let mut terminating = false;
    let mut stop_sent_at: Option<Instant> = None;
    let mut watermark = 0u64;

    loop {
        let interrupted = node.wait(Duration::from_millis(5)).is_err();
        if interrupted && !terminating {
            info!("termination requested: stopping the run");
            terminating = true;
            send_control(&ports, ControlKind::Stop.wire(), 0)?;
            stop_sent_at = Some(Instant::now());
        }
        // Status first, then updates: every update of a tick before the
        // status tick is then in hand (lockstep publishes them before moving on).
        drain_status(&ports, &mut watermark, &mut rejects, n, progress)?;
        drain_updates(&ports, &mut replica, &mut rejects, n)?;
        replica.apply_before(watermark);
        if let Some(link) = remote.as_mut() {
            let lost = link.lost(spec).inspect_err(|_| kill_all(&mut children))?;
            for r in lost.into_iter().filter(|_| !sim_finished && !terminating) {
                send_control(&ports, ControlKind::RobotDown.wire(), r as u32)?;
            }
        }
        // Deliver the snapshot's history to (re)started agents as they subscribe.
        ports.snapshot.update_connections().ok();
        if replica.policy().updates_applied != applied {
            applied = replica.policy().updates_applied;
            publish_snapshot(&ports, &replica)?;
        }
        let mut changed = false;
        for i in 0..children.len() {
            let Some(status) = children[i].try_wait()? else {
                continue;
            };
            changed = true;
            let role = children[i].role;
            match role {
                Role::Sim if status.success() => {
                    children[i].done = true;
                    sim_finished = true;
                }
                Role::Sim => {
                    warn!(%status, "simulator died");
                    clean_dead_nodes(ipc);
                    if terminating {
                        children[i].done = true;
                        sim_finished = true;
                    } else if children[i].may_restart(spec, status) {
                        restarts += 1;
                    } else {
                        kill_all(&mut children);
                        bail!("the simulator died ({status}) and may not be restarted");
                    }
                }
                Role::Agent(_) if sim_finished || terminating || status.success() => {
                    children[i].done = true;
                }
                Role::Agent(r) => {
                    warn!(robot = r, %status, "agent died");
                    clean_dead_nodes(ipc);
                    send_control(&ports, ControlKind::RobotDown.wire(), r as u32)?;
                    if children[i].may_restart(spec, status) {
                        restarts += 1;
                    } else {
                        children[i].done = true;
                    }
                }
            }
        }
        for c in children.iter_mut() {
            if c.restart_at.is_some_and(|at| Instant::now() >= at) && !sim_finished {
                c.restart_at = None;
                let resume = c.role == Role::Sim;
                c.spawn(spec, resume)?;
                info!(role = ?c.role, pid = c.pid, "restarted");
                changed = true;
            }
        }
        if changed {
            write_processes_file(spec, &children)?;
        }
        if sim_finished && children.iter().all(|c| c.done || c.child.is_none()) {
            break;
        }
        if sim_finished || stop_sent_at.is_some_and(|at| at.elapsed() > Duration::from_secs(10)) {
            // Agents got STOP; give them a moment, then end them.
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline
                && children
                    .iter_mut()
                    .any(|c| !c.done && c.child.is_some() && c.try_wait().ok().flatten().is_none())
            {
                std::thread::sleep(Duration::from_millis(5));
            }
            kill_all(&mut children);
            break;
        }
    }
    let relayed = remote.map(Remote::finish).transpose()?;
    drain_updates(&ports, &mut replica, &mut rejects, n)?;
    replica.flush();
    let world: WorldEnd = {
        let path = WorldEnd::path(&spec.out);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("the simulator left no {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("malformed {}", path.display()))?
    };
    let end = RunEnd {
        world,
        restarts,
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

fn send_control(ports: &Ports, kind: u32, robot: u32) -> Result<()> {
    ports
        .control
        .send_copy(Control { kind, robot })
        .context("control")?;
    ports.sim_wake.notify().context("notify")?;
    Ok(())
}

pub(crate) fn kill_all(children: &mut [Supervised]) {
    for c in children.iter_mut() {
        if let Some(child) = c.child.as_mut() {
            child.kill().ok();
            child.wait().ok();
        }
        c.child = None;
        c.done = true;
    }
}

pub(crate) fn write_processes_file(spec: &RunSpec, children: &[Supervised]) -> Result<()> {
    let entries: Vec<ProcessEntry> = children
        .iter()
        .map(|c| ProcessEntry {
            role: match c.role {
                Role::Sim => ProcessRole::Sim,
                Role::Agent(_) => ProcessRole::Agent,
            },
            robot: match c.role {
                Role::Sim => None,
                Role::Agent(r) => Some(r),
            },
            pid: c.pid,
            restarts: c.restarts,
        })
        .collect();
    Processes {
        supervisor: std::process::id(),
        children: entries,
    }
    .write(&spec.out)?;
    let pids: Vec<String> = children.iter().map(|c| c.pid.to_string()).collect();
    std::fs::write(spec.ipc.root.join("children.pids"), pids.join("\n")).ok();
    Ok(())
}

/// The command that starts an agent: `imarl-agent` beside `exe` (the slim
/// binary: 2 MiB fewer resident pages of code), else `exe agent`.
fn agent_command(exe: &Path) -> Command {
    let slim = exe.with_file_name("imarl-agent");
    if slim.is_file() {
        Command::new(slim)
    } else {
        let mut cmd = Command::new(exe);
        cmd.arg("agent");
        cmd
    }
}

impl Supervised {
    pub(crate) fn new(role: Role) -> Self {
        Supervised {
            role,
            child: None,
            pid: 0,
            restarts: 0,
            recent: Vec::new(),
            restart_at: None,
            started: None,
            backoff: 0,
            done: false,
        }
    }

    pub(crate) fn spawn(&mut self, spec: &RunSpec, resume: bool) -> Result<()> {
        let exe = std::env::current_exe().context("cannot find the imarl executable")?;
        let mut cmd;
        match self.role {
            Role::Sim => {
                cmd = Command::new(exe);
                cmd.arg("sim");
                if resume {
                    cmd.arg("--resume");
                }
            }
            Role::Agent(r) => {
                cmd = agent_command(&exe);
                cmd.arg("--robot").arg(r.to_string());
            }
        }
        cmd.arg("--run").arg(&spec.out).arg("--child");
        // Own process group: a Ctrl-C at the terminal reaches the supervisor,
        // which stops the children in order.
        cmd.process_group(0);
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start the {:?} process", self.role))?;
        self.pid = child.id();
        self.child = Some(child);
        self.started = Some(Instant::now());
        self.done = false;
        Ok(())
    }

    pub(crate) fn try_wait(&mut self) -> Result<Option<ExitStatus>> {
        let Some(child) = self.child.as_mut() else {
            return Ok(None);
        };
        match child.try_wait()? {
            Some(status) => {
                self.child = None;
                Ok(Some(status))
            }
            None => Ok(None),
        }
    }

    /// Applies the restart policy; schedules a restart and returns true when allowed.
    pub(crate) fn may_restart(&mut self, spec: &RunSpec, status: ExitStatus) -> bool {
        let policy = spec.restart;
        let wanted = match policy.restart {
            Restart::Never => false,
            Restart::OnFailure => !status.success(),
            Restart::Always => true,
        };
        if !wanted {
            return false;
        }
        let now = Instant::now();
        let window = Duration::from_secs_f64(policy.window_s);
        self.recent.retain(|t| now.duration_since(*t) < window);
        if self.recent.len() as u32 >= policy.max_restarts {
            warn!(role = ?self.role, "restart limit reached ({} in {:.0} s)", policy.max_restarts, policy.window_s);
            return false;
        }
        if self
            .started
            .is_some_and(|s| now.duration_since(s) >= HEALTHY_AFTER)
        {
            self.backoff = 0;
        }
        let delay =
            (policy.delay_s * 2f64.powi(self.backoff.min(30) as i32)).min(policy.max_delay_s);
        self.backoff += 1;
        self.recent.push(now);
        self.restarts += 1;
        self.restart_at = Some(now + Duration::from_secs_f64(delay));
        true
    }
}

/// Frees the iceoryx2 resources of dead nodes of this run (one process, the
/// supervisor, does this, so cleanups never race; iceoryx2 issue #1880).
pub(crate) fn clean_dead_nodes(ipc: &RunIpc) {
    let Ok(config) = ipc.config() else { return };
    let mut dead = Vec::new();
    let _ = Node::<Svc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    for view in dead {
        if let Err(e) = view.try_remove_stale_resources() {
            warn!("cannot clean a dead node: {e:?}");
        }
    }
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
