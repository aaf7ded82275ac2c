//! The resolved description of one run, written to `DIR/run.json` by the
//! supervisor and read by every child process, so all of them agree on it.

use crate::errors::bad_input;
use crate::isolation::RunIpc;
use crate::town::{EndRule, StopAt};
use anyhow::{anyhow, Context, Result};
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

/// The longest restart window or delay a spec may ask for (a day): far
/// beyond any useful value, far below what a `Duration` holds.
const MAX_SECONDS: f64 = 86_400.0;

/// Which engine runs the town.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    /// One simulator process and one agent process per robot, over iceoryx2.
    Processes,
    /// The same libraries in one process, no IPC (the reference and tests).
    Inproc,
}

impl EngineKind {
    /// The `--engine` value.
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Processes => "processes",
            EngineKind::Inproc => "inproc",
        }
    }
}

impl std::fmt::Display for EngineKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the clock ran, without its rate (`summary.json`'s `clock`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockKind {
    /// [`Clock::Lockstep`].
    Lockstep,
    /// [`Clock::Realtime`].
    Realtime,
}

impl Clock {
    /// The clock's kind.
    pub fn kind(self) -> ClockKind {
        match self {
            Clock::Lockstep => ClockKind::Lockstep,
            Clock::Realtime { .. } => ClockKind::Realtime,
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

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Train => "train",
            Mode::Eval => "eval",
        })
    }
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

    /// Reads a run's spec from its directory. Every child process starts
    /// from this file, so it is checked whole: a truncated, mistyped or
    /// out-of-range spec is bad input (exit 2) naming the file and the field.
    pub fn load(dir: &Path) -> Result<RunSpec> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read run spec {}", path.display()))
            .map_err(bad_input)?;
        let spec: RunSpec = parse_json(&path, "run spec", &text)?;
        spec.validate()
            .map_err(|problem| bad_input(anyhow!("run spec {}: {problem}", path.display())))?;
        Ok(spec)
    }

    /// What a process cannot run with, named by field: robot counts beyond
    /// the wire's robot masks ([`imarl_schemas::MAX_ROBOTS`]), one config per
    /// robot that validates, clock and restart durations a `Duration` can
    /// hold, a prefix iceoryx2 can name files with.
    pub fn validate(&self) -> std::result::Result<(), RunSpecError> {
        let robots = imarl_schemas::MAX_ROBOTS;
        if !(1..=robots).contains(&self.agents) {
            return Err(RunSpecError::Agents(self.agents));
        }
        if self.agent_configs.len() != self.agents {
            return Err(RunSpecError::Configs {
                configs: self.agent_configs.len(),
                agents: self.agents,
            });
        }
        for (index, c) in self.agent_configs.iter().enumerate() {
            c.validate()
                .map_err(|problem| RunSpecError::AgentConfig { index, problem })?;
        }
        if let Clock::Realtime { tick_hz } = self.clock {
            if !(tick_hz.is_finite() && tick_hz > 0.0 && tick_hz <= 100_000.0) {
                return Err(RunSpecError::TickHz(tick_hz));
            }
        }
        let r = &self.restart;
        for (key, value) in [
            ("restart.window_s", r.window_s),
            ("restart.delay_s", r.delay_s),
            ("restart.max_delay_s", r.max_delay_s),
        ] {
            if !(value.is_finite() && (0.0..=MAX_SECONDS).contains(&value)) {
                return Err(RunSpecError::Seconds { key, value });
            }
        }
        if self.ipc.robots < self.agents {
            return Err(RunSpecError::IpcRobots {
                robots: self.ipc.robots,
                agents: self.agents,
            });
        }
        let name_ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if self.ipc.prefix.is_empty() || !self.ipc.prefix.chars().all(name_ok) {
            return Err(RunSpecError::Prefix(self.ipc.prefix.clone()));
        }
        Ok(())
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

/// Why [`RunSpec::validate`] refused a spec; each names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunSpecError {
    /// More robots than θ's masks hold, or none.
    #[error("agents: {0}, must be in 1..={max}", max = imarl_schemas::MAX_ROBOTS)]
    Agents(usize),
    /// Not one agent config per robot.
    #[error("agent_configs: {configs} configs for {agents} agents")]
    Configs {
        /// Configs given.
        configs: usize,
        /// Robots of the run.
        agents: usize,
    },
    /// One robot's config fails [`AgentConfig::validate`].
    #[error("agent_configs[{index}]: {problem}")]
    AgentConfig {
        /// The robot.
        index: usize,
        /// What is wrong with its config.
        problem: imarl_agent::ConfigValidateError,
    },
    /// A real-time tick rate a `Duration` cannot hold.
    #[error("clock.realtime.tick_hz: {0}, must be in (0, 100000]")]
    TickHz(f64),
    /// A restart duration beyond a day or not finite.
    #[error("{key}: {value}, must be in [0, {max}]", max = MAX_SECONDS)]
    Seconds {
        /// The field.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// Fewer IPC robot slots than agents.
    #[error("ipc.robots: {robots}, fewer than the {agents} agents")]
    IpcRobots {
        /// Slots.
        robots: usize,
        /// Agents.
        agents: usize,
    },
    /// A prefix iceoryx2 cannot name files with.
    #[error("ipc.prefix: {0:?}, must be letters, digits, '_' or '-'")]
    Prefix(String),
}

fn default_stall_ticks() -> u64 {
    crate::town::DEFAULT_STALL_TICKS
}

/// Parses a run file; bad input naming the file, the line and its text
/// (run files are pretty JSON, one field a line: the text names the field
/// serde's message leaves out, as in "invalid type: string, expected u32").
pub fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &str,
    text: &str,
) -> Result<T> {
    serde_json::from_str(text).map_err(|e| {
        let line = text.lines().nth(e.line().saturating_sub(1)).unwrap_or("");
        let line: String = line.trim().chars().take(120).collect();
        let at = if line.is_empty() {
            String::new()
        } else {
            format!(" at `{line}`")
        };
        bad_input(anyhow::Error::new(e).context(format!("malformed {what} {}{at}", path.display())))
    })
}

/// Writes `bytes` to `path` atomically: a temp file in the same directory,
/// then rename (a run file is rewritten often and need only survive a crash
/// of its writer: [`imarl_agent::checkpoint::Durability::Rename`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use imarl_agent::checkpoint::{write_atomic, Durability};
    write_atomic(path, bytes, Durability::Rename)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Reads a JSON file, naming it in the error when it is missing or malformed.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("malformed {}", path.display()))
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}
