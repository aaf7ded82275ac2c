//! `imarl chaos`: a bounded fault drill. It runs an evaluation in realtime,
//! SIGKILLs random agents (and, with `--sim`, the simulator) at random times,
//! then stops the run and reports restarts, downtime, lost ledger entries
//! (must be 0) and whether the equilibrium re-formed after the last kill.

use crate::report::{read_ledger, WorldEnd};
use anyhow::{bail, Context, Result};
use imarl_sim::Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What the drill does.
#[derive(Debug, Clone)]
pub struct Drill {
    /// θ to evaluate (`None`: random policy).
    pub theta: Option<PathBuf>,
    /// Length of the drill.
    pub seconds: f64,
    /// Number of kills.
    pub kills: u32,
    /// Also kill the simulator now and then.
    pub sim: bool,
    /// Seed of the run and of the drill's choices.
    pub seed: u64,
    /// World ticks per second.
    pub tick_hz: f64,
    /// The run directory.
    pub out: PathBuf,
}

/// The drill's report (`DIR/chaos.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ChaosReport {
    /// Kills sent: (role, robot, seconds into the drill).
    pub kills: Vec<(String, Option<usize>, f64)>,
    /// Restarts the supervisor counted.
    pub restarts: u64,
    /// Seconds from each kill until the new process was up.
    pub downtime_s: Vec<f64>,
    /// Entries the world counted that the ledger lacks (must be 0).
    pub lost_ledger_entries: i64,
    /// Whether the robots held pairwise different buildings for a window after the last kill.
    pub equilibrium_reformed: bool,
    /// Capture rate over the drill.
    pub capture_rate: f64,
}

fn children(dir: &Path) -> Vec<(String, Option<usize>, u32)> {
    let Ok(text) = std::fs::read_to_string(dir.join("processes.json")) else {
        return Vec::new();
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    v["children"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|c| {
                    (
                        c["role"].as_str().unwrap_or("").to_string(),
                        c["robot"].as_u64().map(|r| r as usize),
                        c["pid"].as_u64().unwrap_or(0) as u32,
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Runs the drill and prints its report.
pub fn run(drill: &Drill) -> Result<ChaosReport> {
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.arg("eval")
        .args([
            "--clock",
            "realtime",
            "--tick-hz",
            &drill.tick_hz.to_string(),
        ])
        .args(["--entries", "100000000", "--seed", &drill.seed.to_string()])
        .arg("--max-restarts")
        .arg((drill.kills + 1).to_string())
        .arg("--out")
        .arg(&drill.out)
        .stdout(Stdio::null());
    match &drill.theta {
        Some(theta) => cmd.arg("--theta").arg(theta),
        None => cmd.args(["--policy", "random"]),
    };
    let mut supervisor = cmd.spawn().context("cannot start the run")?;
    let started = Instant::now();
    let mut rng = Rng::new(drill.seed ^ 0xC4A05);
    let mut report = ChaosReport {
        kills: Vec::new(),
        restarts: 0,
        downtime_s: Vec::new(),
        lost_ledger_entries: 0,
        equilibrium_reformed: false,
        capture_rate: 0.0,
    };
    let deadline = Duration::from_secs_f64(drill.seconds);
    let gap = drill.seconds / (drill.kills as f64 + 2.0);
    while children(&drill.out).len() < 2 {
        if started.elapsed() > Duration::from_secs(30) {
            bail!("the run did not start");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut last_kill_tick = 0;
    for _ in 0..drill.kills {
        std::thread::sleep(Duration::from_secs_f64(gap * (0.5 + rng.next_f64())));
        if started.elapsed() > deadline {
            break;
        }
        let procs = children(&drill.out);
        let pick_sim = drill.sim && rng.chance(0.25);
        let candidates: Vec<_> = procs
            .iter()
            .filter(|(role, _, _)| {
                if pick_sim {
                    role == "sim"
                } else {
                    role == "agent"
                }
            })
            .collect();
        if candidates.is_empty() {
            continue;
        }
        let (role, robot, pid) = candidates[rng.below(candidates.len() as u64) as usize].clone();
        last_kill_tick = read_ledger(&drill.out)?.last().map(|l| l.tick).unwrap_or(0);
        let at = started.elapsed().as_secs_f64();
        // SAFETY: sending a signal to a child pid read from processes.json.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        report.kills.push((role.clone(), robot, at));
        let killed = Instant::now();
        while children(&drill.out)
            .iter()
            .any(|(r, rb, p)| *r == role && *rb == robot && *p == pid)
        {
            if killed.elapsed() > Duration::from_secs(20) {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        report.downtime_s.push(killed.elapsed().as_secs_f64());
    }
    let left = deadline.saturating_sub(started.elapsed());
    std::thread::sleep(left);
    // SAFETY: our own child.
    unsafe { libc::kill(supervisor.id() as libc::pid_t, libc::SIGTERM) };
    supervisor.wait()?;
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(drill.out.join("summary.json")).context("no summary.json")?,
    )?;
    let world: WorldEnd =
        serde_json::from_str(&std::fs::read_to_string(WorldEnd::path(&drill.out))?)?;
    let ledger = read_ledger(&drill.out)?;
    report.restarts = summary["restarts"].as_u64().unwrap_or(0);
    report.lost_ledger_entries = world.entered as i64 - ledger.len() as i64;
    report.capture_rate = summary["capture_rate"].as_f64().unwrap_or(0.0);
    report.equilibrium_reformed = summary["equilibrium_tick"]
        .as_u64()
        .is_some_and(|t| t >= last_kill_tick)
        || reformed_after(&drill.out, last_kill_tick)?;
    crate::spec::write_json(&drill.out.join("chaos.json"), &report)?;
    Ok(report)
}

/// Whether the goal timeline shows every robot on its own building for a
/// whole equilibrium window after `tick` (goal-based: positions are not logged).
pub fn reformed_after(dir: &Path, tick: u64) -> Result<bool> {
    let text = std::fs::read_to_string(dir.join("goals.jsonl")).unwrap_or_default();
    let agents = children(dir).iter().filter(|c| c.0 == "agent").count();
    let mut goals: Vec<String> = vec![String::new(); agents];
    let mut since: Option<u64> = None;
    let window = crate::town::EQUILIBRIUM_WINDOW;
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)?;
        let t = v["tick"].as_u64().unwrap_or(0);
        let r = v["robot"].as_u64().unwrap_or(0) as usize;
        if let (Some(s), true) = (since, t > tick) {
            if t.saturating_sub(s.max(tick)) >= window {
                return Ok(true);
            }
        }
        if r < goals.len() {
            goals[r] = v["goal"].as_str().unwrap_or("").to_string();
        }
        let mut distinct = goals.clone();
        distinct.sort();
        distinct.dedup();
        let ok = goals.iter().all(|g| g.starts_with("building:")) && distinct.len() == goals.len();
        since = if ok { since.or(Some(t)) } else { None };
    }
    // The last assignment lasts until the end of the run.
    let end = std::fs::read_to_string(WorldEnd::path(dir))
        .ok()
        .and_then(|t| serde_json::from_str::<WorldEnd>(&t).ok())
        .map_or(0, |w| w.ticks);
    Ok(since.is_some_and(|s| end.saturating_sub(s.max(tick)) >= window))
}

/// Prints a report as a short table.
pub fn print(report: &ChaosReport) {
    println!("chaos drill");
    println!("  kills                 {}", report.kills.len());
    println!("  restarts              {}", report.restarts);
    let mean = report.downtime_s.iter().sum::<f64>() / report.downtime_s.len().max(1) as f64;
    let max = report.downtime_s.iter().cloned().fold(0.0, f64::max);
    println!("  downtime mean / max   {:.3} s / {:.3} s", mean, max);
    println!("  lost ledger entries   {}", report.lost_ledger_entries);
    println!("  equilibrium re-formed {}", report.equilibrium_reformed);
    println!(
        "  capture rate          {:.1} %",
        100.0 * report.capture_rate
    );
}
