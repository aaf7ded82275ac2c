//! The processes a supervisor starts and watches: each child's restart
//! policy (backoff, a limit per window), and the whole set of one run with
//! what the supervisor knows of how it ends.

use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use imarl_core::report::{ProcessEntry, ProcessRole, Processes};
use imarl_core::spec::{Restart, RunSpec};
use imarl_ipc::Isolation as _;
use imarl_ipc::{RunIpc, Svc};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};
use tracing::warn;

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

/// The children of one run (its simulator and its local agents), and what
/// the supervisor knows of the run's end.
pub(crate) struct Children {
    pub(crate) list: Vec<Supervised>,
    /// Restarts done so far (the summary's count).
    pub(crate) restarts: u64,
    /// The simulator ended the run and exited.
    pub(crate) sim_finished: bool,
    /// A termination was asked for (the run's STOP is out).
    pub(crate) terminating: bool,
    stop_sent_at: Option<Instant>,
}

impl Children {
    /// Starts the simulator and an agent for every robot `local` says runs here.
    pub(crate) fn spawn(spec: &RunSpec, local: impl Fn(usize) -> bool) -> Result<Children> {
        let mut list = vec![Supervised::new(Role::Sim)];
        list.extend(
            (0..spec.agents)
                .filter(|&r| local(r))
                .map(|r| Supervised::new(Role::Agent(r))),
        );
        for c in list.iter_mut() {
            c.spawn(spec, false)?;
        }
        write_processes_file(spec, &list)?;
        Ok(Children {
            list,
            restarts: 0,
            sim_finished: false,
            terminating: false,
            stop_sent_at: None,
        })
    }

    /// Notes that the run's STOP went out.
    pub(crate) fn terminate(&mut self) {
        self.terminating = true;
        self.stop_sent_at = Some(Instant::now());
    }

    /// Handles the children that exited: a finished simulator ends the run,
    /// a dead one is restarted (resuming) or ends it; a dead agent's robot
    /// is declared down through `robot_down` and the agent restarted by
    /// policy. Returns whether any exited.
    pub(crate) fn reap(
        &mut self,
        spec: &RunSpec,
        mut robot_down: impl FnMut(usize),
    ) -> Result<bool> {
        let mut changed = false;
        for i in 0..self.list.len() {
            let Some(status) = self.list[i].try_wait()? else {
                continue;
            };
            changed = true;
            let ending = self.sim_finished || self.terminating;
            let c = &mut self.list[i];
            match c.role {
                Role::Sim if status.success() => {
                    c.done = true;
                    self.sim_finished = true;
                }
                Role::Sim => {
                    warn!(%status, "simulator died");
                    clean_dead_nodes(&spec.ipc);
                    if self.terminating {
                        c.done = true;
                        self.sim_finished = true;
                    } else if c.may_restart(spec, status) {
                        self.restarts += 1;
                    } else {
                        kill_all(&mut self.list);
                        anyhow::bail!("the simulator died ({status}) and may not be restarted");
                    }
                }
                Role::Agent(_) if ending || status.success() => c.done = true,
                Role::Agent(r) => {
                    warn!(robot = r, %status, "agent died");
                    clean_dead_nodes(&spec.ipc);
                    robot_down(r);
                    if c.may_restart(spec, status) {
                        self.restarts += 1;
                    } else {
                        c.done = true;
                    }
                }
            }
        }
        Ok(changed)
    }

    /// Starts again the children whose restart delay passed (not once the
    /// simulator finished); returns whether any started.
    pub(crate) fn restart_due(&mut self, spec: &RunSpec) -> Result<bool> {
        let mut changed = false;
        for c in self.list.iter_mut() {
            if c.restart_at.is_some_and(|at| Instant::now() >= at) && !self.sim_finished {
                c.restart_at = None;
                let resume = c.role == Role::Sim;
                c.spawn(spec, resume)?;
                tracing::info!(role = ?c.role, pid = c.pid, "restarted");
                changed = true;
            }
        }
        Ok(changed)
    }

    /// The pid of the simulator running now.
    pub(crate) fn sim_pid(&self) -> Option<u32> {
        self.list
            .iter()
            .find(|c| c.role == Role::Sim && c.child.is_some())
            .map(|c| c.pid)
    }

    /// Whether the run is over and every child gone.
    pub(crate) fn all_ended(&self) -> bool {
        self.sim_finished && self.list.iter().all(|c| c.done || c.child.is_none())
    }

    /// Ends the children still there once the simulator finished, or 10 s
    /// after a STOP: they got STOP, so they have a moment (5 s) to leave,
    /// then are killed. False while the run goes on.
    pub(crate) fn wind_down(&mut self) -> bool {
        let stop_overdue = self
            .stop_sent_at
            .is_some_and(|at| at.elapsed() > Duration::from_secs(10));
        if !self.sim_finished && !stop_overdue {
            return false;
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline
            && self
                .list
                .iter_mut()
                .any(|c| !c.done && c.child.is_some() && c.try_wait().ok().flatten().is_none())
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        kill_all(&mut self.list);
        true
    }
}
