//! The files a run writes: the reward ledger, the goal timeline, `summary.json`
//! and `processes.json`.

use crate::errors::bad_input;
use crate::spec::{write_json, ClockKind, EngineKind, Mode, RunSpec};
use crate::town::{GoalChange, Town};
use anyhow::{Context, Result};
use imarl_agent::PolicyKind;
use imarl_sim::{EntryEvent, Goal, RobotSet, Scene};
use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// The ledger file of a run directory.
pub fn ledger_path(dir: &Path) -> PathBuf {
    dir.join(LedgerLine::FILE)
}

/// One ledger line: every building entry of the run, with who saw it and what
/// each robot was paid.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct LedgerLine {
    /// Tick of the entry.
    pub tick: u64,
    /// Human id.
    pub human: u32,
    /// Building name.
    pub building: String,
    /// Robots observing it.
    pub observers: Vec<u16>,
    /// Robots present (the n of −1/n).
    pub present: Vec<u16>,
    /// Reward paid to each observer, or to each present robot when none observed.
    pub reward_each: f32,
    /// Whether a robot saw it.
    pub captured: bool,
}

fn ids(set: RobotSet) -> Vec<u16> {
    set.iter().map(|r| r.0).collect()
}

impl LedgerLine {
    /// The line of an entry event.
    pub fn of(scene: &Scene, e: &EntryEvent) -> Self {
        LedgerLine {
            tick: e.tick,
            human: e.human.0,
            building: scene.targets[e.building.index()].name.clone(),
            observers: ids(e.observers),
            present: ids(e.present),
            reward_each: e.reward_each,
            captured: e.captured(),
        }
    }
}

/// A line of one of the run's JSONL files, made from what the town reports.
pub trait RunLine: Serialize + serde::de::DeserializeOwned {
    /// What a line is made from.
    type Event;
    /// The file's name in a run directory.
    const FILE: &'static str;
    /// What a line is, in messages ("malformed {WHAT} line").
    const WHAT: &'static str;
    /// The simulator snapshot's count of these lines.
    const SNAPSHOT_FIELD: &'static str;
    /// The line of `event`.
    fn of(scene: &Scene, event: &Self::Event) -> Self;
}

impl RunLine for LedgerLine {
    type Event = EntryEvent;
    const FILE: &'static str = "ledger.jsonl";
    const WHAT: &'static str = "ledger";
    const SNAPSHOT_FIELD: &'static str = "ledger_len";
    fn of(scene: &Scene, e: &EntryEvent) -> Self {
        LedgerLine::of(scene, e)
    }
}

/// One line of `goals.jsonl`: a robot's goal changed.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct GoalLine {
    /// Tick of the change.
    pub tick: u64,
    /// Robot.
    pub robot: u16,
    /// The new goal as users read it ([`goal_label`]).
    pub goal: String,
}

impl RunLine for GoalLine {
    type Event = GoalChange;
    const FILE: &'static str = "goals.jsonl";
    const WHAT: &'static str = "goal timeline";
    const SNAPSHOT_FIELD: &'static str = "goals_len";
    fn of(scene: &Scene, change: &GoalChange) -> Self {
        GoalLine {
            tick: change.tick,
            robot: change.robot.0,
            goal: goal_label(scene, Some(change.goal)),
        }
    }
}

/// Appends lines to one of a run's JSONL files, each written whole at once,
/// so a crash loses nothing that was written.
pub struct RunLog<L: RunLine> {
    file: File,
    len: u64,
    line: PhantomData<L>,
}

/// The reward ledger: every building entry, who saw it, what each was paid.
pub type LedgerWriter = RunLog<LedgerLine>;
/// The goal timeline (the Fig. 8 timeline).
pub type GoalLog = RunLog<GoalLine>;

impl<L: RunLine> RunLog<L> {
    /// Creates (truncates) the file of a fresh run.
    pub fn create(dir: &Path) -> Result<Self> {
        let path = dir.join(L::FILE);
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(RunLog {
            file,
            len: 0,
            line: PhantomData,
        })
    }

    /// Reopens the file keeping its first `keep` lines: a simulator resuming
    /// from a snapshot replays the ticks since, so what they wrote is dropped
    /// (and the file's ticks never go back). The kept lines must all be there
    /// and parse: a file cut or corrupted before them is bad input (exit 2)
    /// naming the file, the line and the snapshot's field; what follows them
    /// is dropped unread (a line cut by the kill included). Rewritten by
    /// rename, so a second kill loses nothing kept.
    pub fn resume(dir: &Path, keep: u64) -> Result<Self> {
        let path = dir.join(L::FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && keep == 0 => String::new(),
            Err(e) => {
                return Err(bad_input(
                    anyhow::Error::new(e).context(format!("cannot read {}", path.display())),
                ))
            }
        };
        let mut kept = String::new();
        let mut len = 0u64;
        for (i, line) in text.lines().enumerate() {
            if len == keep {
                break;
            }
            if line.trim().is_empty() {
                continue;
            }
            let parsed: L = serde_json::from_str(line)
                .with_context(|| {
                    format!("{}:{}: malformed {} line", path.display(), i + 1, L::WHAT)
                })
                .map_err(bad_input)?;
            kept.push_str(&serde_json::to_string(&parsed)?);
            kept.push('\n');
            len += 1;
        }
        if len < keep {
            return Err(bad_input(anyhow::anyhow!(
                "{}: {len} lines, the simulator snapshot's {} is {keep} (the file was cut)",
                path.display(),
                L::SNAPSHOT_FIELD
            )));
        }
        crate::spec::write_atomic(&path, kept.as_bytes())?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(RunLog {
            file,
            len,
            line: PhantomData,
        })
    }

    /// Appends the line of `event`.
    pub fn append(&mut self, scene: &Scene, event: &L::Event) -> Result<()> {
        let mut line = serde_json::to_string(&L::of(scene, event))?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .with_context(|| format!("cannot append to {}", L::FILE))?;
        self.len += 1;
        Ok(())
    }

    /// Lines written.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether nothing was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Reads a run's ledger.
pub fn read_ledger(dir: &Path) -> Result<Vec<LedgerLine>> {
    read_lines(dir)
}

/// Reads a run's goal timeline.
pub fn read_goals(dir: &Path) -> Result<Vec<GoalLine>> {
    read_lines(dir)
}

/// The lines of a run's file of `L` (none when it does not exist yet). A
/// last line without its newline is being appended (or was cut by a kill)
/// and is left out, so a live run's file can be read at any moment.
pub fn read_lines<L: RunLine>(dir: &Path) -> Result<Vec<L>> {
    let path = dir.join(L::FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let whole = text.rfind('\n').map_or("", |end| &text[..end]);
    let mut lines = Vec::new();
    for (i, line) in whole.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        lines.push(serde_json::from_str(line).with_context(|| {
            format!("{}:{}: malformed {} line", path.display(), i + 1, L::WHAT)
        })?);
    }
    Ok(lines)
}

/// The goal timeline file of a run directory.
pub fn goals_path(dir: &Path) -> PathBuf {
    dir.join(GoalLine::FILE)
}

/// A goal as users read it: `building:library`, `track:17`, `none`.
pub fn goal_label(scene: &Scene, goal: Option<Goal>) -> String {
    match goal {
        None => "none".into(),
        Some(Goal::Monitor(t)) => {
            let target = &scene.targets[t.index()];
            let kind = match target.kind {
                imarl_sim::TargetKind::Building => "building",
                imarl_sim::TargetKind::Entrance => "entrance",
                imarl_sim::TargetKind::Crossroad => "crossroad",
            };
            format!("{kind}:{}", target.name)
        }
        Some(Goal::Track(h)) => format!("track:{}", h.0),
    }
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// Policy.
    pub policy: PolicyKind,
    /// `train` or `eval`.
    pub mode: Mode,
    /// Number of robots.
    pub agents: usize,
    /// Seed.
    pub seed: u64,
    /// `lockstep` or `realtime`.
    pub clock: ClockKind,
    /// `processes` or `inproc`.
    pub engine: EngineKind,
    /// Ticks simulated.
    pub ticks: u64,
    /// Reward iterations (ticks with a reward).
    pub iterations: u64,
    /// Humans that entered buildings (from the ledger).
    pub entered: u64,
    /// Entries observed (from the ledger).
    pub captured: u64,
    /// captured / entered.
    pub capture_rate: f64,
    /// The capture rate of the run's robots hovering from tick 0 over the best
    /// fixed set of distinct buildings, on this run's entries
    /// ([`crate::town::bounds::monitor_bound`]; `None` without entries).
    #[serde(default)]
    pub monitor_bound: Option<f64>,
    /// The most of this run's entries its robots could have seen knowing them
    /// in advance, as a rate ([`crate::town::bounds::clairvoyant_bound`]).
    #[serde(default)]
    pub clairvoyant_bound: Option<f64>,
    /// Agent and simulator restarts.
    pub restarts: u64,
    /// First tick of [`crate::town::EQUILIBRIUM_WINDOW`] ticks on pairwise different buildings.
    pub equilibrium_tick: Option<u64>,
    /// Share of ticks from `equilibrium_tick` on with pairwise different buildings.
    pub distinct_fraction: Option<f64>,
    /// Each robot's goal at the end.
    pub final_goals: Vec<String>,
    /// The learned average reward r̄ (training).
    pub average_reward: Option<f32>,
    /// Received samples dropped as invalid.
    pub rejected_samples: u64,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
    /// Whether the run ended on its stall guard, short of its goal: no
    /// reward iteration (train) or entry (eval) for `stall_ticks` ticks.
    #[serde(default)]
    pub stalled: bool,
    /// The stall guard's bound, ticks.
    #[serde(default)]
    pub stall_ticks: u64,
    /// CPU seconds of the run's simulator and agents, every incarnation (a
    /// recorder or viewer is not counted); inproc: of the one process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_cpu_s: Option<f64>,
    /// Processes: seconds from the simulator's clock start (the whole team
    /// there) to the run's end, of its last incarnation; `wall_s` without
    /// the start-up, what a run's ticks cost. Absent in-process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_s: Option<f64>,
    /// Realtime runs of the processes: ticks that started after their
    /// deadline ([`crate::lateness::Lateness`] says what the deadline is),
    /// every simulator incarnation. Absent in lockstep, where no tick has a
    /// deadline, and in-process, whose engine runs as fast as it can.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_ticks: Option<u64>,
    /// Realtime runs of the processes: the most a tick started after it was
    /// due, milliseconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_lag_ms: Option<f64>,
    /// Runs with robots on other hosts: messages the host→run streams
    /// skipped, by their sequence numbers (0 while the link is up). Absent
    /// when every robot ran on the run's host.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relay_gaps: Option<u64>,
    /// Runs with robots on other hosts: bytes of relayed messages the run
    /// sent to and received from them (sequence numbers included, zenoh's
    /// own framing not). Absent when every robot ran on the run's host.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relay_bytes: Option<u64>,
}

/// The simulator's account of a run's end (written by the simulator process
/// as `world.json`, so the supervisor can summarise without the world).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct WorldEnd {
    /// Scene name.
    pub scene: String,
    /// Ticks simulated.
    pub ticks: u64,
    /// Reward iterations.
    pub iterations: u64,
    /// See [`Summary::equilibrium_tick`].
    pub equilibrium_tick: Option<u64>,
    /// See [`Summary::distinct_fraction`].
    pub distinct_fraction: Option<f64>,
    /// Each robot's goal at the end.
    pub final_goals: Vec<String>,
    /// Samples the simulator rejected.
    pub rejected: u64,
    /// The world's own count of building entries (equals the ledger's).
    pub entered: u64,
    /// Whether the stall guard ended the run (see [`crate::town::EndRule`]).
    #[serde(default)]
    pub stalled: bool,
    /// The world's own count of captured entries.
    pub captured: u64,
    /// Recorded runs: times the simulator waited for the recorder
    /// (`watch::gate`) and the seconds it waited in all.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorder_holds: Option<u64>,
    /// See [`WorldEnd::recorder_holds`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorder_held_s: Option<f64>,
    /// Recorded runs: the simulator stopped waiting for the recorder during
    /// the run (it died, or a connection to it failed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorder_gone: Option<bool>,
    /// CPU seconds (user + system) of the simulator process, the lockstep's
    /// critical path (`None` in-process). A steadier figure than wall time
    /// on a shared machine (`record_overhead.sim_cpu_ratio`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_cpu_s: Option<f64>,
    /// Processes: see [`Summary::clock_s`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_s: Option<f64>,
    /// Realtime runs of the processes: see [`Summary::late_ticks`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_ticks: Option<u64>,
    /// Realtime runs of the processes: see [`Summary::max_lag_ms`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_lag_ms: Option<f64>,
}

impl WorldEnd {
    /// The account of a town.
    pub fn of(town: &Town, robots: usize, rejected: u64) -> Self {
        let world = town.world();
        let scene = world.scene();
        let stats = town.stats();
        WorldEnd {
            scene: scene.name.clone(),
            ticks: world.tick(),
            iterations: stats.iterations,
            equilibrium_tick: stats.equilibrium.equilibrium_tick,
            distinct_fraction: stats.equilibrium.distinct_fraction(),
            final_goals: (0..robots)
                .map(|i| goal_label(scene, world.goal(imarl_sim::RobotId(i as u16))))
                .collect(),
            rejected,
            entered: world.entered(),
            stalled: town.stalled(),
            captured: world.captured(),
            recorder_holds: None,
            recorder_held_s: None,
            recorder_gone: None,
            sim_cpu_s: None,
            clock_s: None,
            late_ticks: None,
            max_lag_ms: None,
        }
    }

    /// Where the simulator writes it.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("world.json")
    }

    /// The account the simulator of the run in `dir` left.
    pub fn read(dir: &Path) -> Result<WorldEnd> {
        crate::spec::read_json(&WorldEnd::path(dir))
    }
}

/// What the engine knows at the end of a run, beyond the ledger.
pub struct RunEnd {
    /// The world's account.
    pub world: WorldEnd,
    /// Restarts.
    pub restarts: u64,
    /// r̄ of the final policy.
    pub average_reward: Option<f32>,
    /// Rejected samples.
    pub rejected: u64,
    /// Wall time.
    pub wall_s: f64,
    /// See [`Summary::run_cpu_s`].
    pub run_cpu_s: Option<f64>,
}

/// CPU seconds (user + system) of this process, or with `children` of its
/// children that ended and were waited for.
pub fn cpu_seconds(children: bool) -> Option<f64> {
    let who = if children {
        libc::RUSAGE_CHILDREN
    } else {
        libc::RUSAGE_SELF
    };
    // SAFETY: getrusage fills the zeroed struct we own.
    let usage = unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        (libc::getrusage(who, &mut usage) == 0).then_some(usage)
    }?;
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(secs(usage.ru_utime) + secs(usage.ru_stime))
}

/// CPU seconds spent from a starting point on: of this process, or of its
/// waited-for children. Both counters survive `exec`, so without the baseline
/// a run under `cargo run` (which execs the binary in its own place) would
/// count cargo's own time and, in its children's, the whole compile.
#[derive(Debug, Clone, Copy)]
pub struct CpuSince {
    children: bool,
    base: Option<f64>,
}

impl CpuSince {
    /// Starts counting now.
    pub fn now(children: bool) -> Self {
        CpuSince {
            children,
            base: cpu_seconds(children),
        }
    }

    /// CPU seconds since [`CpuSince::now`].
    pub fn seconds(&self) -> Option<f64> {
        Some((cpu_seconds(self.children)? - self.base?).max(0.0))
    }
}

impl Summary {
    /// The summary of a finished run; counts come from the ledger file, so the
    /// summary and the ledger always agree.
    pub fn of(spec: &RunSpec, engine: EngineKind, end: &RunEnd) -> Result<Summary> {
        let ledger = read_ledger(&spec.out)?;
        let entered = ledger.len() as u64;
        let captured = ledger.iter().filter(|l| l.captured).count() as u64;
        let scene = Scene::load(&spec.scene)?;
        let bounds = RunBounds::of(&scene, spec.agents, &ledger)
            .with_context(|| format!("{}", ledger_path(&spec.out).display()))?;
        let rate = |seen: u64| (entered > 0).then(|| seen as f64 / entered as f64);
        let world = &end.world;
        Ok(Summary {
            scene: world.scene.clone(),
            policy: spec.policy,
            mode: spec.mode,
            agents: spec.agents,
            seed: spec.seed,
            clock: spec.clock.kind(),
            engine,
            ticks: world.ticks,
            iterations: world.iterations,
            entered,
            captured,
            capture_rate: if entered == 0 {
                0.0
            } else {
                captured as f64 / entered as f64
            },
            monitor_bound: rate(bounds.monitor),
            clairvoyant_bound: rate(bounds.clairvoyant),
            restarts: end.restarts,
            equilibrium_tick: world.equilibrium_tick,
            distinct_fraction: world.distinct_fraction,
            final_goals: world.final_goals.clone(),
            average_reward: end.average_reward,
            rejected_samples: end.rejected + world.rejected,
            wall_s: end.wall_s,
            stalled: world.stalled,
            stall_ticks: spec.stall_ticks,
            run_cpu_s: end.run_cpu_s,
            clock_s: world.clock_s,
            late_ticks: world.late_ticks,
            max_lag_ms: world.max_lag_ms,
            relay_gaps: None,
            relay_bytes: None,
        })
    }

    /// Writes `DIR/summary.json`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join("summary.json"), self)
    }

    /// Reads `DIR/summary.json`.
    pub fn load(dir: &Path) -> Result<Summary> {
        crate::spec::read_json(&dir.join("summary.json"))
    }

    /// The short human summary printed at the end of a run.
    pub fn human(&self) -> String {
        let eq = match self.equilibrium_tick {
            Some(t) => format!(
                "equilibrium from tick {t} ({:.0} % of the rest on distinct buildings)",
                100.0 * self.distinct_fraction.unwrap_or(0.0)
            ),
            None => "no equilibrium".into(),
        };
        let percent = |b: Option<f64>| b.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v));
        format!(
            "{} {} on {}: {} agents, {} ticks, {} iterations, captured {}/{} = {:.1} % \
             (fixed posts {}, clairvoyant {}), {} restarts, {}",
            self.mode,
            self.policy,
            self.scene,
            self.agents,
            self.ticks,
            self.iterations,
            self.captured,
            self.entered,
            100.0 * self.capture_rate,
            percent(self.monitor_bound),
            percent(self.clairvoyant_bound),
            self.restarts,
            eq
        )
    }
}

/// A run's two bounds, in entries (see [`crate::town::bounds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunBounds {
    /// Entries the best fixed posts would have seen.
    pub monitor: u64,
    /// Entries clairvoyant robots could have seen.
    pub clairvoyant: u64,
}

impl RunBounds {
    /// The bounds of a ledger of `scene` for `robots` robots (robot `i`
    /// launches from `robot_start[i % len]`, as in the world).
    pub fn of(scene: &Scene, robots: usize, ledger: &[LedgerLine]) -> Result<RunBounds> {
        use crate::town::bounds::{clairvoyant_bound, monitor_bound, Entry};
        let buildings: Vec<&imarl_sim::Target> = scene.buildings().collect();
        let doors: Vec<imarl_sim::Pos> = buildings.iter().map(|b| b.pos).collect();
        let mut entries = Vec::with_capacity(ledger.len());
        for (i, line) in ledger.iter().enumerate() {
            let building = buildings
                .iter()
                .position(|b| b.name == line.building)
                .with_context(|| {
                    format!(
                        "line {}: building `{}` is not in scene {}",
                        i + 1,
                        line.building,
                        scene.name
                    )
                })?;
            entries.push(Entry {
                tick: line.tick,
                building,
                door: doors[building],
            });
        }
        let starts: Vec<imarl_sim::Pos> = (0..robots)
            .map(|i| scene.robot_start[i % scene.robot_start.len()])
            .collect();
        Ok(RunBounds {
            monitor: monitor_bound(&doors, scene.camera_radius, &entries, robots),
            clairvoyant: clairvoyant_bound(
                &entries,
                &starts,
                scene.robot_speed,
                scene.camera_radius,
            ),
        })
    }
}

/// What a child process of a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProcessRole {
    /// The simulator.
    Sim,
    /// One robot's agent.
    Agent,
}

impl std::fmt::Display for ProcessRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ProcessRole::Sim => "sim",
            ProcessRole::Agent => "agent",
        })
    }
}

/// One child in `processes.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ProcessEntry {
    /// Simulator or agent.
    pub role: ProcessRole,
    /// Robot slot (agents).
    pub robot: Option<usize>,
    /// Current pid.
    pub pid: u32,
    /// Times restarted.
    pub restarts: u32,
}

/// `DIR/processes.json`: the supervisor and its children, rewritten when a
/// child restarts (the chaos drill, the view and `kill -9` by hand read it).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Processes {
    /// The supervisor's pid.
    pub supervisor: u32,
    /// Its children.
    pub children: Vec<ProcessEntry>,
}

impl Processes {
    /// Where a run keeps it.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("processes.json")
    }

    /// Writes it atomically: readers never see half a file.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_json(&Self::path(dir), self)
    }

    /// Reads it.
    pub fn load(dir: &Path) -> Result<Processes> {
        crate::spec::read_json(&Self::path(dir))
    }

    /// The children of the run in `dir`, none if it has no readable file
    /// (not started yet, or being rewritten).
    pub fn children_of(dir: &Path) -> Vec<ProcessEntry> {
        Self::load(dir).map(|p| p.children).unwrap_or_default()
    }
}

/// Where child processes append the samples they rejected (one line per
/// process at its exit), for the summary's `rejected_samples`.
pub fn rejects_path(dir: &Path) -> PathBuf {
    dir.join("rejects.jsonl")
}

/// One line of [`rejects_path`]: what one process dropped as invalid.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RejectsLine {
    /// `agent-R`.
    pub process: String,
    /// Its process id.
    pub pid: u32,
    /// Samples dropped.
    pub rejected: u64,
    /// The same by reason.
    pub by_reason: crate::codec::Rejects,
}

/// Appends a process's rejected samples to [`rejects_path`] (nothing when it
/// rejected none). One short line per write: appends of it never interleave.
pub fn record_rejects(dir: &Path, process: &str, rejects: &crate::codec::Rejects) {
    if rejects.total() == 0 {
        return;
    }
    let line = RejectsLine {
        process: process.into(),
        pid: std::process::id(),
        rejected: rejects.total(),
        by_reason: *rejects,
    };
    let Ok(mut text) = serde_json::to_string(&line) else {
        return;
    };
    text.push('\n');
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(rejects_path(dir));
    if let Ok(mut f) = file {
        f.write_all(text.as_bytes()).ok();
    }
}

/// The samples the run's agent processes recorded as rejected (one killed
/// with SIGKILL records nothing: its count is lost with it).
pub fn recorded_rejects(dir: &Path) -> u64 {
    std::fs::read_to_string(rejects_path(dir))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<RejectsLine>(l).ok())
        .map(|l| l.rejected)
        .sum()
}
