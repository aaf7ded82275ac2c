//! The arguments of `imarl train`, `eval`, `chaos` and `sim`, as parsed.

use clap::{Args, ValueEnum};
use imarl_core::spec::{EngineKind, Restart};
use std::path::PathBuf;

/// Which clock the world runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum ClockKind {
    /// As fast as the agents allow, deterministic for a seed.
    Lockstep,
    /// A fixed tick rate (`--tick-hz`).
    Realtime,
}

/// Which decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum PolicyArg {
    /// The paper's intent-aware agent.
    Intent,
    /// A random goal kept for a random time.
    Random,
    /// Track a human whenever one is observed, else random.
    Greedy,
    /// The RNN-POMDP baseline (LSTM Q-network, Sarsa).
    Rnn,
    /// Not in the paper: hover over road-graph posts, track whoever passes, return.
    Patrol,
    /// Not in the paper: the intent-aware agent extended to scout and intercept (learned).
    Anticipate,
}

#[derive(Debug, Args)]
pub(super) struct CommonArgs {
    /// A shipped scene (training, testing) or a path to a scene TOML file.
    #[arg(long, default_value = "training")]
    pub(super) scene: String,
    /// Number of robots (one agent process each).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=imarl_schemas::MAX_ROBOTS as i64))]
    pub(super) agents: u16,
    /// Seed of the world and of every agent.
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// Decision rule.
    #[arg(long, value_enum, default_value_t = PolicyArg::Intent)]
    pub(super) policy: PolicyArg,
    /// The world's clock.
    #[arg(long, value_enum, default_value_t = ClockKind::Lockstep)]
    pub(super) clock: ClockKind,
    /// Ticks per second with `--clock realtime`.
    #[arg(long, default_value_t = 200.0)]
    pub(super) tick_hz: f64,
    /// Processes (the runtime) or inproc (the same libraries in one process).
    #[arg(long, value_enum, default_value_t = EngineKind::Processes)]
    pub(super) engine: EngineKind,
    /// Keep-goal probability on a tick without reward: one value for all
    /// agents, or one per agent separated by commas. Default: the policy's.
    #[arg(long, value_delimiter = ',')]
    pub(super) keep_goal: Vec<f64>,
    /// An agent config file (TOML, keys of AgentConfig) overriding the defaults.
    #[arg(long)]
    pub(super) config: Option<PathBuf>,
    /// Restart policy for dead children.
    #[arg(long, value_enum, default_value_t = Restart::OnFailure)]
    pub(super) restart: Restart,
    /// At most this many restarts of one child per restart window.
    #[arg(long, default_value_t = 5)]
    pub(super) max_restarts: u32,
    /// The restart window, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub(super) restart_window: f64,
    /// Delay before a restart, seconds (doubles with each restart in a row of a
    /// process that died within 1 s of starting, up to 2 s).
    #[arg(long, default_value_t = 0.05)]
    pub(super) restart_delay: f64,
    /// The simulator snapshots its state every this many ticks (a restarted
    /// simulator resumes from the latest; each snapshot costs a file write).
    #[arg(long, default_value_t = 2000)]
    pub(super) snapshot_every: u64,
    /// Stop after this many ticks instead (for scenes without humans, drills).
    #[arg(long)]
    pub(super) ticks: Option<u64>,
    /// The stall guard: a run that waits for reward iterations (train) or
    /// entries (eval) and sees none for this many ticks ends with exit code 1
    /// (its summary written, `stalled: true`). Not used with `--ticks`.
    #[arg(long, default_value_t = imarl_core::town::DEFAULT_STALL_TICKS,
          value_parser = clap::value_parser!(u64).range(1..))]
    pub(super) stall_ticks: u64,
    /// Record every message of the run into DIR/run.mcap.
    #[arg(long)]
    pub(super) record: bool,
    /// The recorder's CPU priority: `idle` costs the run least on a quiet
    /// machine; `normal` keeps a run from crawling when other work fills
    /// every core (an idle recorder then gets almost no CPU, and the
    /// simulator waits for it).
    #[arg(long, value_enum, default_value_t = imarl_watch::Priority::Idle)]
    pub(super) record_priority: imarl_watch::Priority,
    /// With --record: a recording that lost messages (or whose recorder
    /// died) is a warning, not a failed run (exit 1).
    #[arg(long, requires = "record")]
    pub(super) record_best_effort: bool,
    #[command(flatten)]
    pub(super) hosts: HostsArgs,
}

/// Robots on other hosts (`imarl join` runs their agents there).
#[derive(Debug, Args)]
pub(super) struct HostsArgs {
    /// Listen here for the hosts of the remote robots: `tcp/ADDR:PORT`, this
    /// address only (needs --remote-robots).
    #[arg(long, requires = "remote_robots")]
    pub(super) listen: Option<String>,
    /// The robots whose agents run on another host, comma-separated: the
    /// run starts none of them and waits for `imarl join --robots` to, on
    /// one host or several (each some of them).
    #[arg(long, value_delimiter = ',', requires = "listen")]
    pub(super) remote_robots: Vec<usize>,
    /// How long to wait for those hosts, seconds (at most 50: the simulator
    /// waits 60 s for every agent to join).
    #[arg(long, default_value_t = 30.0)]
    pub(super) join_timeout: f64,
}

impl CommonArgs {
    /// What `--record` and its options ask for.
    pub(super) fn record_options(&self) -> Option<imarl_watch::record::RecordOptions> {
        self.record.then_some(imarl_watch::record::RecordOptions {
            priority: self.record_priority,
            best_effort: self.record_best_effort,
        })
    }
}

#[derive(Debug, Args)]
pub(super) struct TrainArgs {
    #[command(flatten)]
    pub(super) common: CommonArgs,
    /// Stop after this many reward iterations (ticks on which a reward occurred).
    #[arg(long, default_value_t = 1000)]
    pub(super) iterations: u64,
    /// The run directory.
    #[arg(long, default_value = "runs/train")]
    pub(super) out: PathBuf,
    /// Continue from this θ checkpoint instead of θ = 0 (`rnn`: an rnn-weights
    /// file every robot starts from instead of the seeded W).
    #[arg(long)]
    pub(super) theta: Option<PathBuf>,
    /// Train this many teams, from seeds `seed + i·2³²`, each in DIR/tries/i,
    /// and keep the one whose training capture rate is highest (its files
    /// are copied into DIR). Default: 8 for `anticipate` (a team can lock
    /// into the gates early, and its own training shows it), else 1.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=64))]
    pub(super) tries: Option<u64>,
}

#[derive(Debug, Args)]
pub(super) struct EvalArgs {
    #[command(flatten)]
    pub(super) common: CommonArgs,
    /// Stop after this many humans entered buildings.
    #[arg(long, default_value_t = 200)]
    pub(super) entries: u64,
    /// The run directory.
    #[arg(long, default_value = "runs/eval")]
    pub(super) out: PathBuf,
    /// The θ checkpoint (needed for `intent`; default runs/train/theta.bin;
    /// `rnn`: the W every robot uses, default runs/train/rnn-0.bin).
    #[arg(long)]
    pub(super) theta: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub(super) struct ChaosArgs {
    /// θ to evaluate (default runs/train/theta.bin if present, else the random policy).
    #[arg(long)]
    pub(super) theta: Option<PathBuf>,
    /// Length of the drill, seconds.
    #[arg(long, default_value_t = 20.0)]
    pub(super) seconds: f64,
    /// Number of kills.
    #[arg(long, default_value_t = 5)]
    pub(super) kills: u32,
    /// Kill the simulator too, now and then.
    #[arg(long)]
    pub(super) sim: bool,
    /// Seed of the run and of the drill.
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// World ticks per second.
    #[arg(long, default_value_t = 1000.0)]
    pub(super) tick_hz: f64,
    /// The run directory.
    #[arg(long, default_value = "runs/chaos")]
    pub(super) out: PathBuf,
}

#[derive(Debug, Args)]
pub(super) struct SimArgs {
    #[arg(long)]
    pub(super) run: PathBuf,
    #[arg(long)]
    pub(super) resume: bool,
    #[arg(long)]
    pub(super) child: bool,
}
