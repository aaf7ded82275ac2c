//! Running the `imarl` binary: one `imarl train` under a time cap, with its
//! wall time (spawn to exit), its `summary.json`, the warnings it printed and
//! a hook called every 10 ms while it runs.

use anyhow::{bail, Context, Result};
use imarl_core::spec::RunSpec;
use imarl_ipc::resources::remove_run_resources;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How often the hook runs.
pub const POLL: Duration = Duration::from_millis(10);
/// The warning an agent prints when it decided without a teammate's batch
/// (it waited for the batch until its timeout).
pub const BATCH_TIMEOUT_WARNING: &str = "deciding without a teammate's batch";

/// One `imarl train`.
#[derive(Debug, Clone)]
pub struct Train<'a> {
    /// The binary.
    pub imarl: &'a Path,
    /// `processes` or `inproc`.
    pub engine: &'a str,
    /// `--agents`.
    pub agents: u16,
    /// `--iterations` (`None`: the default, 1000).
    pub iterations: Option<u64>,
    /// `--record` (write DIR/run.mcap).
    pub record: bool,
    /// `--clock realtime --tick-hz F`; `None`: lockstep.
    pub realtime_hz: Option<f64>,
    /// `--ticks T` (stop after T ticks instead of the iterations).
    pub ticks: Option<u64>,
    /// Terminated (SIGTERM, then SIGKILL 10 s later) after this long.
    pub cap: Duration,
}

/// What one run gave.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Spawn to exit, seconds; the cap when it was terminated.
    pub wall_s: f64,
    /// Whether it hit the cap.
    pub timed_out: bool,
    /// Ticks simulated: `summary.json`'s (a terminated run stops cleanly and
    /// still writes it), else the last tick in `goals.jsonl` (a lower bound).
    pub ticks: Option<u64>,
    /// `summary.json`'s `wall_s`.
    pub summary_wall_s: Option<f64>,
    /// Lines of its stderr at level WARN.
    pub warnings: usize,
    /// Of them, agents' decisions taken after waiting out a teammate's batch.
    pub batch_timeouts: usize,
    /// `summary.json`'s `clock_s`: the ticks' time, start-up left out.
    pub clock_s: Option<f64>,
    /// `summary.json`'s `late_ticks` (realtime runs).
    pub late_ticks: Option<u64>,
    /// `summary.json`'s `max_lag_ms` (realtime runs).
    pub max_lag_ms: Option<f64>,
}

/// Runs `run` with its files in `out` (emptied first); `hook(out, pid)` runs
/// every [`POLL`] while it is alive.
pub fn train(run: &Train, out: &Path, hook: &mut dyn FnMut(&Path, u32)) -> Result<Outcome> {
    std::fs::remove_dir_all(out).ok();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut cmd = Command::new(run.imarl);
    cmd.arg("train")
        .args(["--engine", run.engine])
        .args(["--agents", &run.agents.to_string()])
        .arg("--out")
        .arg(out);
    if let Some(k) = run.iterations {
        cmd.args(["--iterations", &k.to_string()]);
    }
    if run.record {
        cmd.arg("--record");
    }
    if let Some(hz) = run.realtime_hz {
        cmd.args(["--clock", "realtime", "--tick-hz", &hz.to_string()]);
    }
    if let Some(t) = run.ticks {
        cmd.args(["--ticks", &t.to_string()]);
    }
    let start = Instant::now();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start {}", run.imarl.display()))?;
    let pid = child.id();
    let stderr = child.stderr.take().context("no stderr")?;
    let reader = std::thread::spawn(move || count_warnings(stderr));
    let (tx, rx) = mpsc::channel::<(std::io::Result<ExitStatus>, Instant)>();
    std::thread::spawn(move || {
        let status = child.wait();
        tx.send((status, Instant::now())).ok();
    });
    let mut terminated_at: Option<Instant> = None;
    let mut killed = false;
    let (status, ended) = loop {
        match rx.recv_timeout(POLL) {
            Ok(done) => break done,
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("lost the child's exit status"),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        hook(out, pid);
        let elapsed = start.elapsed();
        if terminated_at.is_none() && elapsed > run.cap {
            signal(pid, libc::SIGTERM);
            terminated_at = Some(Instant::now());
        }
        if !killed && terminated_at.is_some_and(|t| t.elapsed() > Duration::from_secs(10)) {
            signal(pid, libc::SIGKILL);
            killed = true;
        }
    };
    let status = status.context("waiting for imarl")?;
    let (warnings, batch_timeouts, tail) = reader.join().unwrap_or_default();
    if killed {
        // The supervisor could not clean up; its children die with it.
        std::thread::sleep(Duration::from_millis(200));
        if let Ok(spec) = RunSpec::load(out) {
            remove_run_resources(&spec.ipc);
        }
    }
    let timed_out = terminated_at.is_some();
    if !timed_out && !status.success() {
        bail!(
            "imarl train --engine {} --agents {} failed ({status}):\n{tail}",
            run.engine,
            run.agents
        );
    }
    let summary = read_json(&out.join("summary.json"));
    let ticks = summary
        .as_ref()
        .and_then(|s| s["ticks"].as_u64())
        .or_else(|| last_goal_tick(out));
    let wall = match terminated_at {
        Some(t) => t - start,
        None => ended - start,
    };
    Ok(Outcome {
        wall_s: wall.as_secs_f64(),
        timed_out,
        ticks,
        summary_wall_s: summary.as_ref().and_then(|s| s["wall_s"].as_f64()),
        warnings,
        batch_timeouts,
        clock_s: summary.as_ref().and_then(|s| s["clock_s"].as_f64()),
        late_ticks: summary.as_ref().and_then(|s| s["late_ticks"].as_u64()),
        max_lag_ms: summary.as_ref().and_then(|s| s["max_lag_ms"].as_f64()),
    })
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill has no memory preconditions; `pid` is our own child.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Counts WARN lines and batch timeouts; keeps the last 20 lines.
fn count_warnings(stderr: impl std::io::Read) -> (usize, usize, String) {
    let (mut warnings, mut batch) = (0, 0);
    let mut tail: Vec<String> = Vec::new();
    for line in BufReader::new(stderr).lines().map_while(Result::ok) {
        if line.contains("WARN") {
            warnings += 1;
        }
        if line.contains(BATCH_TIMEOUT_WARNING) {
            batch += 1;
        }
        tail.push(line);
        if tail.len() > 20 {
            tail.remove(0);
        }
    }
    (warnings, batch, tail.join("\n"))
}

/// A JSON file, if it exists and parses.
pub fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// The tick of the last goal change in `goals.jsonl`.
fn last_goal_tick(out: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(out.join("goals.jsonl")).ok()?;
    text.lines()
        .rev()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| v["tick"].as_u64())
}

/// A scratch directory for run directories, removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// `$TMPDIR/imarl-bench-<pid>-<kind>`.
    pub fn new(kind: &str) -> Result<Scratch> {
        let dir = std::env::temp_dir().join(format!("imarl-bench-{}-{kind}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Scratch(dir))
    }

    /// A run directory inside.
    pub fn run_dir(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}
