//! `imarl chaos`: a bounded fault drill. It runs an evaluation in realtime,
//! SIGKILLs random agents (and, with `--sim`, the simulator) exactly `kills`
//! times, each after the previous restart is back, then waits (bounded) for
//! the team to settle on pairwise different buildings again and reports
//! restart downtime, lost ledger entries (must be 0) and how long the team
//! took to settle.

use anyhow::{bail, Context, Result};
use imarl_core::errors::bad_input;
use imarl_core::report::{read_goals, read_ledger, ProcessRole, Processes, WorldEnd};
use imarl_core::spec::RestartPolicy;
use imarl_sim::Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Kills closer together than this would kill processes still starting up
/// (a restart takes about 0.1 s here): the drill refuses such a schedule.
pub const MIN_KILL_GAP_S: f64 = 0.25;

/// How long a killed process may take to be back before the drill fails.
const RESTART_LIMIT: Duration = Duration::from_secs(20);

/// How long the drill waits after its last kill for the team to settle.
pub const SETTLE_LIMIT_S: f64 = 30.0;

/// What the drill does.
#[derive(Debug, Clone)]
pub struct Drill {
    /// θ to evaluate (`None`: random policy).
    pub theta: Option<PathBuf>,
    /// The kill phase: `kills` kills spread over this many seconds.
    pub seconds: f64,
    /// Number of kills, all performed.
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

/// One kill and what it took to be back.
#[derive(Debug, Clone, Serialize)]
pub struct Kill {
    /// `agent` or `sim`.
    pub role: ProcessRole,
    /// The agent's robot.
    pub robot: Option<usize>,
    /// Seconds into the drill.
    pub at_s: f64,
    /// Kill → the supervisor started a new process (detection + restart delay).
    pub respawn_s: f64,
    /// Kill → the new process is back: an agent joined with the team's
    /// policy (`joins.jsonl`), a simulator resumed from its snapshot.
    pub downtime_s: f64,
}

/// The drill's report (`DIR/chaos.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ChaosReport {
    /// Every kill, in order.
    pub kills: Vec<Kill>,
    /// Restarts the supervisor counted.
    pub restarts: u64,
    /// Median of the kills' downtime, seconds.
    pub downtime_p50_s: f64,
    /// Largest downtime, seconds.
    pub downtime_max_s: f64,
    /// Median of kill → respawn, seconds (the rest of the downtime is start-up).
    pub respawn_p50_s: f64,
    /// The restart settings the drill gave the run, when it changed the
    /// defaults (which would have stopped restarting before the last kill).
    pub restart_settings: Option<String>,
    /// Entries the world counted that the ledger lacks (must be 0).
    pub lost_ledger_entries: i64,
    /// Whether the robots held pairwise different buildings for an
    /// equilibrium window after the last kill.
    pub equilibrium_reformed: bool,
    /// World seconds (ticks / tick rate) from the last kill until the team
    /// held pairwise different buildings, then kept for a window; `None`:
    /// not within the bound.
    pub settled_after_s: Option<f64>,
    /// Capture rate over the drill.
    pub capture_rate: f64,
}

/// Refuses, before anything starts, a drill that cannot do what it is asked.
pub fn check(drill: &Drill) -> Result<()> {
    if drill.kills == 0 {
        return Err(bad_input(anyhow::anyhow!(
            "--kills 0: a drill needs a kill"
        )));
    }
    if !(drill.seconds.is_finite() && drill.seconds > 0.0) {
        return Err(bad_input(anyhow::anyhow!(
            "--seconds {}: must be a positive number",
            drill.seconds
        )));
    }
    let gap = drill.seconds / drill.kills as f64;
    if gap < MIN_KILL_GAP_S {
        return Err(bad_input(anyhow::anyhow!(
            "--kills {} in --seconds {}: {gap:.3} s apart, but each kill waits for the previous restart \
             (at least {MIN_KILL_GAP_S} s apart); give --seconds {} or more",
            drill.kills,
            drill.seconds,
            (drill.kills as f64 * MIN_KILL_GAP_S).ceil()
        )));
    }
    if !(drill.tick_hz.is_finite() && drill.tick_hz > 0.0 && drill.tick_hz <= 100_000.0) {
        return Err(bad_input(anyhow::anyhow!(
            "--tick-hz {}: must be in (0, 100000]",
            drill.tick_hz
        )));
    }
    Ok(())
}

/// The pids that joined as agents (`joins.jsonl`).
fn joined(dir: &Path) -> Vec<u32> {
    std::fs::read_to_string(dir.join("joins.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["pid"].as_u64().map(|p| p as u32))
        .collect()
}

/// The epoch of the simulator's latest snapshot (a resumed one writes its
/// own before its first tick).
fn sim_epoch(dir: &Path) -> Option<u32> {
    let text = std::fs::read_to_string(imarl_nodes::sim::snapshot_path(dir)).ok()?;
    let snap: imarl_nodes::sim::SimSnapshot = serde_json::from_str(&text).ok()?;
    Some(snap.epoch)
}

/// The restart settings the drill needs: the defaults, unless their limit
/// would stop restarts before `kills` kills (any one process may be picked
/// every time).
fn restart_settings(kills: u32) -> Option<u32> {
    (kills > RestartPolicy::default().max_restarts).then_some(kills + 1)
}

/// Runs the drill.
pub fn run(drill: &Drill) -> Result<ChaosReport> {
    check(drill)?;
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
        .arg("--out")
        .arg(&drill.out)
        .stdout(Stdio::null());
    let max_restarts = restart_settings(drill.kills);
    if let Some(m) = max_restarts {
        cmd.arg("--max-restarts").arg(m.to_string());
    }
    match &drill.theta {
        Some(theta) => cmd.arg("--theta").arg(theta),
        None => cmd.args(["--policy", "random"]),
    };
    // A drill's run directory holds one drill.
    std::fs::remove_file(drill.out.join("processes.json")).ok();
    std::fs::remove_file(drill.out.join("joins.jsonl")).ok();
    let mut supervisor = cmd.spawn().context("cannot start the run")?;
    let result = kill_and_watch(drill, max_restarts);
    // SAFETY: our own child.
    unsafe { libc::kill(supervisor.id() as libc::pid_t, libc::SIGTERM) };
    supervisor.wait()?;
    let (kills, settled_after_s) = result?;
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(drill.out.join("summary.json")).context("no summary.json")?,
    )?;
    let world = WorldEnd::read(&drill.out)?;
    let ledger = read_ledger(&drill.out)?;
    let last_kill_tick = kills.last().map_or(0, |k| k.1);
    let kills: Vec<Kill> = kills.into_iter().map(|k| k.0).collect();
    let downtimes: Vec<f64> = kills.iter().map(|k| k.downtime_s).collect();
    let respawns: Vec<f64> = kills.iter().map(|k| k.respawn_s).collect();
    let report = ChaosReport {
        restarts: summary["restarts"].as_u64().unwrap_or(0),
        downtime_p50_s: median(&downtimes),
        downtime_max_s: downtimes.iter().cloned().fold(0.0, f64::max),
        respawn_p50_s: median(&respawns),
        restart_settings: max_restarts.map(|m| {
            format!(
                "--max-restarts {m} (the default {} per {:.0} s would stop restarting before kill {})",
                RestartPolicy::default().max_restarts,
                RestartPolicy::default().window_s,
                drill.kills
            )
        }),
        lost_ledger_entries: world.entered as i64 - ledger.len() as i64,
        equilibrium_reformed: summary["equilibrium_tick"]
            .as_u64()
            .is_some_and(|t| t >= last_kill_tick)
            || reformed_after(&drill.out, last_kill_tick)?,
        settled_after_s,
        capture_rate: summary["capture_rate"].as_f64().unwrap_or(0.0),
        kills,
    };
    imarl_core::spec::write_json(&drill.out.join("chaos.json"), &report)?;
    Ok(report)
}

/// The kills, each with the last ledger tick before it, and the seconds the
/// team took to settle after the last one.
type Watched = (Vec<(Kill, u64)>, Option<f64>);

/// Performs the kills and waits for the team to settle (see [`Watched`]).
fn kill_and_watch(drill: &Drill, max_restarts: Option<u32>) -> Result<Watched> {
    let started = Instant::now();
    let mut rng = Rng::new(drill.seed ^ 0xC4A05);
    while Processes::children_of(&drill.out).len() < 2 || joined(&drill.out).is_empty() {
        if started.elapsed() > Duration::from_secs(30) {
            bail!("the run did not start within 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let gap = drill.seconds / drill.kills as f64;
    let mut kills = Vec::with_capacity(drill.kills as usize);
    let mut next_at = started.elapsed().as_secs_f64();
    for k in 0..drill.kills {
        // Kill k at a random point of its slot, never before the previous
        // restart is back (the loop below waited for it).
        next_at += gap * (0.5 + rng.next_f64());
        let wait = next_at - started.elapsed().as_secs_f64();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait));
        }
        let procs = Processes::children_of(&drill.out);
        let pick_sim = drill.sim && rng.chance(0.25);
        let role = if pick_sim {
            ProcessRole::Sim
        } else {
            ProcessRole::Agent
        };
        let candidates: Vec<_> = procs.iter().filter(|c| c.role == role).collect();
        let pick = rng.below(candidates.len().max(1) as u64) as usize;
        let Some((robot, pid)) = candidates.get(pick).map(|c| (c.robot, c.pid)) else {
            bail!("kill {}: no {role} process to kill", k + 1);
        };
        let tick = world_tick(&drill.out);
        let epoch = sim_epoch(&drill.out);
        let at_s = started.elapsed().as_secs_f64();
        // SAFETY: sending a signal to a child pid read from processes.json.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        let killed = Instant::now();
        let mut respawn_s = None;
        let downtime_s = loop {
            if killed.elapsed() > RESTART_LIMIT {
                bail!(
                    "kill {} ({role} {robot:?}): not back within {} s{}",
                    k + 1,
                    RESTART_LIMIT.as_secs(),
                    if max_restarts.is_none() {
                        ""
                    } else {
                        " (restart limit raised)"
                    }
                );
            }
            let new_pid = Processes::children_of(&drill.out)
                .iter()
                .find(|c| c.role == role && c.robot == robot && c.pid != pid)
                .map(|c| c.pid);
            if let Some(new_pid) = new_pid {
                respawn_s.get_or_insert(killed.elapsed().as_secs_f64());
                let back = match role {
                    ProcessRole::Sim => sim_epoch(&drill.out) > epoch,
                    ProcessRole::Agent => joined(&drill.out).contains(&new_pid),
                };
                if back {
                    break killed.elapsed().as_secs_f64();
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        kills.push((
            Kill {
                role,
                robot,
                at_s,
                respawn_s: respawn_s.unwrap_or(downtime_s),
                downtime_s,
            },
            tick,
        ));
    }
    let last_tick = kills.last().map_or(0, |k: &(Kill, u64)| k.1);
    Ok((kills, settle(drill, last_tick)?))
}

/// Waits (at most [`SETTLE_LIMIT_S`]) until the team has held pairwise
/// different buildings for an equilibrium window of world ticks after the
/// last kill (at world tick `kill_tick`), by the rule the report's
/// `equilibrium_reformed` applies at the end; returns the world seconds from
/// the last kill to the start of that window (polled every 50 ms).
fn settle(drill: &Drill, kill_tick: u64) -> Result<Option<f64>> {
    let last_kill = Instant::now();
    while last_kill.elapsed().as_secs_f64() < SETTLE_LIMIT_S {
        if let Some(start) = settled_after(&drill.out, kill_tick)? {
            return Ok(Some((start - kill_tick) as f64 / drill.tick_hz));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(None)
}

fn distinct_buildings(goals: &[String]) -> bool {
    let mut distinct = goals.to_vec();
    distinct.sort();
    distinct.dedup();
    goals.iter().all(|g| g.starts_with("building:")) && distinct.len() == goals.len()
}

fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Whether the goal timeline shows every robot on its own building for a
/// whole equilibrium window after `tick` by the run's end.
pub fn reformed_after(dir: &Path, tick: u64) -> Result<bool> {
    let end = WorldEnd::read(dir).map_or(0, |w| w.ticks);
    Ok(settled_since(dir, tick, end)?.is_some())
}

/// While a run goes on: the tick from which the goal timeline shows every
/// robot on its own building for a whole equilibrium window after `tick`, by
/// the world's tick as far as the run's files tell.
pub fn settled_after(dir: &Path, tick: u64) -> Result<Option<u64>> {
    settled_since(dir, tick, world_tick(dir))
}

/// The tick from which the goal timeline shows every robot on its own
/// building for a whole equilibrium window after `tick`, by world tick
/// `now`; `None` when it does not (yet). Goal-based: positions are not logged.
fn settled_since(dir: &Path, tick: u64, now: u64) -> Result<Option<u64>> {
    let lines = read_goals(dir)?;
    let agents = Processes::children_of(dir)
        .iter()
        .filter(|c| c.role == ProcessRole::Agent)
        .count();
    let mut goals: Vec<String> = vec![String::new(); agents];
    let mut since: Option<u64> = None;
    let window = imarl_core::town::EQUILIBRIUM_WINDOW;
    let held = |since: Option<u64>, until: u64| {
        since
            .map(|s| s.max(tick))
            .filter(|&start| until.saturating_sub(start) >= window)
    };
    for line in lines {
        let (t, r) = (line.tick, line.robot as usize);
        if t > tick {
            if let Some(start) = held(since, t) {
                return Ok(Some(start));
            }
        }
        if r < goals.len() {
            goals[r] = line.goal;
        }
        since = if distinct_buildings(&goals) {
            since.or(Some(t))
        } else {
            None
        };
    }
    // The last assignment lasts until now.
    Ok(held(since, now))
}

/// A lower bound of the world's tick now, from what the run has written:
/// the simulator's snapshot, the ledger and the goal timeline.
fn world_tick(dir: &Path) -> u64 {
    let snapshot = std::fs::read_to_string(imarl_nodes::sim::snapshot_path(dir))
        .ok()
        .and_then(|t| serde_json::from_str::<imarl_nodes::sim::SimSnapshot>(&t).ok())
        .map_or(0, |s| s.town.world.tick);
    let ledger = read_ledger(dir)
        .ok()
        .and_then(|l| l.last().map(|e| e.tick))
        .unwrap_or(0);
    let goals = read_goals(dir)
        .ok()
        .and_then(|g| g.iter().map(|l| l.tick).max())
        .unwrap_or(0);
    snapshot.max(ledger).max(goals)
}

/// The report as a short table (the command's output).
pub fn table(report: &ChaosReport) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(t, "chaos drill");
    let _ = writeln!(t, "  kills                  {}", report.kills.len());
    let _ = writeln!(t, "  restarts               {}", report.restarts);
    if let Some(s) = &report.restart_settings {
        let _ = writeln!(t, "  restart settings       {s}");
    }
    let _ = writeln!(
        t,
        "  downtime p50 / max     {:.3} s / {:.3} s (respawn p50 {:.3} s, the rest is start-up)",
        report.downtime_p50_s, report.downtime_max_s, report.respawn_p50_s
    );
    let _ = writeln!(t, "  lost ledger entries    {}", report.lost_ledger_entries);
    let _ = writeln!(
        t,
        "  equilibrium re-formed  {}",
        report.equilibrium_reformed
    );
    let settled = report.settled_after_s.map_or_else(
        || format!("not within {SETTLE_LIMIT_S:.0} s"),
        |s| format!("{s:.2} s of world time after the last kill"),
    );
    let _ = writeln!(t, "  team settled again     {settled}");
    let _ = writeln!(
        t,
        "  capture rate           {:.1} %",
        100.0 * report.capture_rate
    );
    t
}
