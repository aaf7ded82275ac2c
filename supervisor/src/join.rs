//! `imarl join`: the host supervisor of a robot host. It greets the run over
//! zenoh (the run spec and scene come from there, no shared directory),
//! makes its own iceoryx2 domain as a real other host has, starts, watches
//! and restarts its robots' agents with the run's restart policy and the
//! supervisor's own code, and relays their services to the run.

use crate::children::{clean_dead_nodes, kill_all, write_processes_file, Role, Supervised};
use anyhow::{anyhow, Context, Result};
use imarl_core::errors::bad_input;
use imarl_core::spec::{write_json, RunSpec};
use imarl_ipc::resources::{clean_stale_runs, remove_run_resources};
use imarl_ipc::{self as ipc, qos, Isolation as _, RunIpc};
use imarl_relay::{greet, session, GreetError, HostLink};
use imarl_schemas::{services, Control, ControlKind};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tracing::{info, warn};

/// `imarl join`'s arguments.
#[derive(Debug, clap::Args)]
pub struct JoinArgs {
    /// The run's endpoint (its `--listen`), `tcp/HOST:PORT`.
    #[arg(long)]
    pub connect: String,
    /// The robots whose agents run here: some of the run's
    /// `--remote-robots` that no other host brings.
    #[arg(long, value_delimiter = ',', required = true)]
    pub robots: Vec<usize>,
    /// The run's join secret (the run writes it to DIR/join.token).
    #[arg(long)]
    pub token_file: PathBuf,
    /// This host's run directory (default runs/join-<run id>).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// Runs `imarl join`.
pub fn join(a: JoinArgs) -> Result<()> {
    session::check_endpoint(&a.connect).map_err(bad_input)?;
    let mut robots = a.robots.clone();
    robots.sort_unstable();
    robots.dedup();
    if robots.len() != a.robots.len() {
        return Err(bad_input(anyhow!(
            "--robots: {:?} names a robot twice",
            a.robots
        )));
    }
    let secret = session::read_secret(&a.token_file).map_err(bad_input)?;
    let zenoh = match session::connect(&a.connect, &secret) {
        Ok(s) => s,
        // The run is there but the handshake failed: the secret.
        Err(e) if reachable(&a.connect) => {
            return Err(bad_input(e.context(format!(
                "the run at {} refused this host: check --token-file {} (the run writes DIR/join.token)",
                a.connect,
                a.token_file.display()
            ))))
        }
        Err(e) => return Err(e),
    };
    let greeting = match greet(&zenoh, &robots) {
        Ok(g) => g,
        Err(GreetError::Refused(why)) => {
            session::close(&zenoh);
            return Err(bad_input(anyhow!(
                "the run at {} refused this host: {why}",
                a.connect
            )));
        }
        Err(GreetError::NoAnswer(e)) => {
            session::close(&zenoh);
            return Err(e.context(format!("no run answered at {}", a.connect)));
        }
    };
    let dir = a
        .dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/join-{}", greeting.run_id)));
    crate::supervise::check_writable(&dir).map_err(bad_input)?;
    let spec = host_spec(&greeting, &dir)?;
    info!(run = %greeting.run_id, ?robots, dir = %dir.display(), "joining");
    clean_stale_runs();
    std::fs::create_dir_all(&spec.ipc.root)
        .with_context(|| format!("cannot create {}", spec.ipc.root.display()))?;
    // A host supervisor killed with SIGKILL cannot clean up: the next run or
    // join on this host does it once this pid and its children are dead.
    std::fs::write(
        spec.ipc.root.join("supervisor.pid"),
        std::process::id().to_string(),
    )
    .with_context(|| format!("cannot write {}", spec.ipc.root.display()))?;
    let janitor = imarl_ipc::janitor::Janitor::start(&spec.ipc);
    let result = supervise_host(&zenoh, &greeting, &spec, &robots);
    drop(janitor);
    session::close(&zenoh);
    remove_run_resources(&spec.ipc);
    result
}

/// Whether a TCP connection to `endpoint` (`tcp/HOST:PORT`) opens.
fn reachable(endpoint: &str) -> bool {
    use std::net::ToSocketAddrs;
    let Some(addr) = endpoint
        .strip_prefix("tcp/")
        .and_then(|a| a.to_socket_addrs().ok())
        .and_then(|mut a| a.next())
    else {
        return false;
    };
    std::net::TcpStream::connect_timeout(&addr, Duration::from_secs(2)).is_ok()
}

/// The run's spec as this host's agents read it: this host's directory,
/// iceoryx2 domain and process, the scene written here when it is a file.
fn host_spec(greeting: &imarl_relay::greeting::Greeting, dir: &Path) -> Result<RunSpec> {
    let mut spec = greeting.spec.clone();
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let pid = std::process::id();
    spec.ipc = RunIpc::fresh(&format!("{}h{pid:x}", greeting.run_id), spec.agents);
    spec.supervisor_pid = pid;
    // θ reaches agents as the supervisor's snapshot, never from a file.
    spec.theta_in = None;
    if let Some(text) = &greeting.scene_text {
        let name = Path::new(&spec.scene)
            .file_name()
            .map(|n| n.to_owned())
            .unwrap_or_else(|| "scene.toml".into());
        let path = dir.join(name);
        imarl_core::spec::write_atomic(&path, text.as_bytes())?;
        spec.scene = path.to_string_lossy().into_owned();
    }
    spec.out = dir.clone();
    spec.validate()
        .map_err(|problem| bad_input(anyhow!("the run's spec: {problem}")))?;
    write_json(&RunSpec::path(&dir), &spec)?;
    Ok(spec)
}

fn supervise_host(
    zenoh: &imarl_relay::Session,
    greeting: &imarl_relay::greeting::Greeting,
    spec: &RunSpec,
    robots: &[usize],
) -> Result<()> {
    let node = spec.ipc.node("host")?;
    // A dead agent is declared down the way the run's supervisor does it:
    // on the control service, which crosses to the run's simulator.
    let control = ipc::publisher::<Control>(
        &spec.ipc,
        &node,
        services::CONTROL,
        qos::control(spec.agents),
    )?;
    let sim_wake = ipc::notifier(&spec.ipc, &node, services::SIM_WAKE)?;
    let link = HostLink::start(zenoh, greeting, &spec.ipc, robots)?;
    let mut children: Vec<Supervised> = robots
        .iter()
        .map(|&r| Supervised::new(Role::Agent(r)))
        .collect();
    for c in children.iter_mut() {
        c.spawn(spec, false)?;
    }
    write_processes_file(spec, &children)?;
    // Ok(true) when the agents ended on the run's stop: the host then leaves
    // in order; stopped by hand, its going is robots lost to the run.
    let outcome = loop {
        if node.wait(Duration::from_millis(5)).is_err() {
            info!("termination requested: stopping this host's agents");
            break Ok(false);
        }
        if !link.run_alive() {
            break Err(anyhow!("lost the run: its relay is gone"));
        }
        let mut changed = false;
        for c in children.iter_mut() {
            let Some(status) = c.try_wait()? else {
                continue;
            };
            changed = true;
            let Role::Agent(r) = c.role else { continue };
            if status.success() {
                c.done = true;
                continue;
            }
            warn!(robot = r, %status, "agent died");
            clean_dead_nodes(&spec.ipc);
            control
                .send_copy(Control {
                    kind: ControlKind::RobotDown.wire(),
                    robot: r as u32,
                })
                .context("control")?;
            sim_wake.notify().context("notify")?;
            if !c.may_restart(spec, status) {
                c.done = true;
            }
        }
        for c in children.iter_mut() {
            if c.restart_at
                .is_some_and(|at| std::time::Instant::now() >= at)
            {
                c.restart_at = None;
                c.spawn(spec, false)?;
                info!(role = ?c.role, pid = c.pid, "restarted");
                changed = true;
            }
        }
        if changed {
            write_processes_file(spec, &children)?;
        }
        if children.iter().all(|c| c.done) {
            break Ok(true);
        }
    };
    kill_all(&mut children);
    let gaps = link.gaps();
    match outcome {
        Ok(true) => link.leave(zenoh)?,
        _ => link.stop()?,
    }
    if gaps > 0 {
        warn!(gaps, "the run's stream to this host skipped messages");
    }
    outcome.map(|_| ())
}
