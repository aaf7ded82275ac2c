//! The resolved description of one run, written to `DIR/run.json` by the
//! supervisor and read by every child process, so all of them agree on it.

use crate::ipc::RunIpc;
use crate::town::{EndRule, StopAt};
use anyhow::{Context, Result};
use imarl_agent::{AgentConfig, PolicyKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the world's clock runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// As fast as the agents allow; deterministic for a seed.
    Lockstep,
    /// A fixed tick rate (ticks per second); agents decide asynchronously.
    Realtime {
        /// Ticks per second.
        tick_hz: f64,
    },
}

/// What a restart policy does when a child exits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// Never restart.
    Never,
    /// Restart after a failure (non-zero exit or a signal).
    OnFailure,
    /// Restart whenever a child exits before the run ends.
    Always,
}

/// The supervisor's restart policy (dora-rs / ROS 2 respawn style).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RestartPolicy {
    /// When to restart.
    pub restart: Restart,
    /// At most this many restarts of one child within `window_s`.
    pub max_restarts: u32,
    /// The window of `max_restarts`, seconds.
    pub window_s: f64,
    /// Delay before a restart, seconds; doubles with each restart in a row of
    /// a process that died within a second of starting (a crash loop).
    pub delay_s: f64,
    /// Upper bound of the delay, seconds.
    pub max_delay_s: f64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy {
            restart: Restart::OnFailure,
            max_restarts: 5,
            window_s: 60.0,
            delay_s: 0.05,
            max_delay_s: 2.0,
        }
    }
}

/// Which command made the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Learning on; writes `theta.bin`.
    Train,
    /// Learning off.
    Eval,
}

/// Everything a run's processes need to agree on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Train or eval.
    pub mode: Mode,
    /// The scene: a shipped name or an absolute path.
    pub scene: String,
    /// Number of robots (one agent process each).
    pub agents: usize,
    /// The run's seed: the world's and (mixed with the robot id) each agent's.
    pub seed: u64,
    /// Decision rule.
    pub policy: PolicyKind,
    /// End condition.
    pub stop: StopAt,
    /// The stall guard: ticks without progress toward `stop` that end the run
    /// (see [`crate::town::EndRule`]).
    #[serde(default = "default_stall_ticks")]
    pub stall_ticks: u64,
    /// The clock.
    pub clock: Clock,
    /// Each agent's configuration (keep-goal probability may differ per agent).
    pub agent_configs: Vec<AgentConfig>,
    /// θ to start from (`None`: zeros).
    pub theta_in: Option<PathBuf>,
    /// The run directory.
    pub out: PathBuf,
    /// iceoryx2 isolation.
    pub ipc: RunIpc,
    /// Restart policy for children.
    pub restart: RestartPolicy,
    /// The simulator snapshots its state every this many ticks.
    pub snapshot_every: u64,
    /// The supervisor's process id (children die with it).
    pub supervisor_pid: u32,
}

impl RunSpec {
    /// Where a run directory keeps its spec.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("run.json")
    }

    /// Reads a run's spec from its directory.
    pub fn load(dir: &Path) -> Result<RunSpec> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read run spec {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("malformed run spec {}", path.display()))
    }

    /// How the run ends: the stop rule and the stall guard.
    pub fn end_rule(&self) -> EndRule {
        EndRule {
            stop: self.stop,
            stall_ticks: self.stall_ticks,
        }
    }

    /// The belief window of the agents (all agents of a run share it).
    pub fn window(&self) -> u64 {
        self.agent_configs.first().map(|c| c.window).unwrap_or(16)
    }
}

fn default_stall_ticks() -> u64 {
    crate::town::DEFAULT_STALL_TICKS
}

/// Writes `bytes` to `path` atomically: a temp file in the same directory, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file"),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}
