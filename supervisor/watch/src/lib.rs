//! imarl's watching: record every message of a run to MCAP
//! (`imarl record`, `--record`), replay a recording on iceoryx2 under a fresh
//! isolation (`imarl replay`), and attach a terminal view to a running town
//! (`imarl view`). Everything here is a subscriber of a run: attaching or
//! detaching never disturbs the simulator or the agents.
//!
//! Recordings use CDR message encoding with a ros2msg schema per message
//! type ([`cdr`]), which Foxglove and other MCAP tools decode as they are.
//!
//! Depends on the run core, the ports and the process shells (it implements
//! the simulator's [`imarl_nodes::tap::Tap`]); nothing but the command line
//! depends on it, so the agent binary never links MCAP or the terminal UI.
#![warn(missing_docs)]

pub mod cdr;
#[cfg(test)]
mod cdr_tests;
pub mod gate;
pub mod messages;
pub mod record;
pub mod replay;
pub mod sim_tap;
pub mod tape;
pub mod taps;
pub mod top;
pub mod truth;
pub mod view;

/// Refuses to attach to a run that is not running: its iceoryx2 root is
/// gone (attaching would create it again and leave it behind).
pub fn check_running(
    spec: &imarl_core::spec::RunSpec,
    dir: &std::path::Path,
) -> anyhow::Result<()> {
    if !spec.ipc.root.exists() {
        anyhow::bail!(
            "the run in {} is not running (no iceoryx2 root {})",
            dir.display(),
            spec.ipc.root.display()
        );
    }
    Ok(())
}

use clap::Args;
use std::path::PathBuf;

/// `imarl record`: record a running town.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The run directory of a running town.
    #[arg(long)]
    pub run: PathBuf,
    /// The recording (default DIR/run.mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Drain the subscribers every this many milliseconds.
    #[arg(long, default_value_t = 2)]
    pub drain_ms: u64,
    /// Started by `--record`: exit when the supervisor dies.
    #[arg(long, hide = true)]
    pub child: bool,
    /// CPU priority (default: idle when started by `--record`, else normal).
    #[arg(long, value_enum)]
    pub priority: Option<Priority>,
}

/// A recorder's CPU priority.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Priority {
    /// `SCHED_IDLE`: only CPU nothing else wants.
    Idle,
    /// The default scheduling, like the run's processes.
    Normal,
}

/// `imarl replay`: republish a recording.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (an MCAP file written by `--record` or `imarl record`).
    pub file: PathBuf,
    /// Pace: 1 as recorded, 2 twice as fast, 0 as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The replay's run directory (gets run.json, for `imarl view --run DIR`).
    #[arg(long, default_value = "runs/replay")]
    pub run: PathBuf,
    /// Record what is replayed into this MCAP file (in this process, lossless).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Seconds to wait after writing run.json before publishing (attach a viewer).
    #[arg(long, default_value_t = 0.0)]
    pub wait: f64,
    /// Replay a recording that does not hold every message of its run (one
    /// whose recorder died or lost messages) instead of refusing it.
    #[arg(long)]
    pub allow_incomplete: bool,
}

/// `imarl view`: a terminal view of a running town.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The run directory of a running town (default runs/train).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Show the end of a recording instead of a live run.
    #[arg(long)]
    pub recording: Option<PathBuf>,
    /// Render one frame as text into FILE (`-`: stdout) and exit.
    #[arg(long)]
    pub snapshot: Option<PathBuf>,
    /// Width of a snapshot, cells.
    #[arg(long, default_value_t = 120)]
    pub width: u16,
    /// Height of a snapshot, cells.
    #[arg(long, default_value_t = 36)]
    pub height: u16,
}

/// Runs `imarl record`.
pub fn record_cmd(a: RecordArgs) -> anyhow::Result<()> {
    let priority = a.priority.unwrap_or(if a.child {
        Priority::Idle
    } else {
        Priority::Normal
    });
    record::run(&a.run, a.out, a.drain_ms, a.child, priority)
}

/// Runs `imarl replay`.
pub fn replay_cmd(a: ReplayArgs) -> anyhow::Result<()> {
    if !(a.speed.is_finite() && a.speed >= 0.0) {
        return Err(imarl_core::errors::bad_input(anyhow::anyhow!(
            "--speed {}: must be 0 (as fast as possible) or positive",
            a.speed
        )));
    }
    let report = replay::run(&replay::ReplayOptions {
        file: a.file,
        speed: a.speed,
        run: a.run,
        record: a.record,
        wait_s: a.wait,
        allow_incomplete: a.allow_incomplete,
    })?;
    let total: u64 = report.published.values().sum();
    println!(
        "replayed {total} messages on {} channels",
        report.published.len()
    );
    Ok(())
}

/// Runs `imarl view`.
pub fn view_cmd(a: ViewArgs) -> anyhow::Result<()> {
    view::run(
        a.run.as_deref(),
        a.recording.as_deref(),
        a.snapshot.as_deref(),
        (a.width, a.height),
    )
}

/// `imarl top`: message rates, tick rate, restarts and memory of a running town.
#[derive(Debug, Args)]
pub struct TopArgs {
    /// The run directory of a running town.
    #[arg(long)]
    pub run: PathBuf,
    /// Measure one second, print one table and exit.
    #[arg(long)]
    pub once: bool,
    /// Drain the subscribers every this many milliseconds.
    #[arg(long, default_value_t = 2)]
    pub drain_ms: u64,
}

/// Runs `imarl top`.
pub fn top_cmd(a: TopArgs) -> anyhow::Result<()> {
    top::run(&a.run, a.once, a.drain_ms)
}
