//! The recorder: takes every message of a run, drains on a timer (never
//! adding a wake-up to the simulator or the agents) and writes every sample
//! to `DIR/run.mcap`, one channel per service, CDR messages with a ros2msg
//! schema per type ([`super::cdr`]). What the simulator publishes arrives on its tapes (one
//! sample per 16 ticks, [`super::tape`]); every other service it subscribes
//! to with the deepest buffer the service allows ([`super::taps`]). Started
//! by `--record`, it runs at idle priority and tells the simulator how far it
//! has written, which holds a run that gets too far ahead ([`gate`]).
//!
//! Subscribers keep only `buffer` samples per publisher and a full buffer
//! overwrites the oldest: losses are counted where they can be seen (frames
//! and truth, one per tick: gaps in the tick; tapes: gaps in their sequence)
//! and written, with every channel's count and buffer, into the recording's
//! `imarl.recording` metadata, which also says whether the recording is
//! complete ([`Completeness`]): nothing lost, and the run's end recorded. A
//! recorder that died leaves no such record, which counts as incomplete too.

use super::cdr::{self, MESSAGE_ENCODING, SCHEMA_ENCODING};
use super::gate;
use super::taps::{self, Sink, Tap, TapeTap};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::Node;
use imarl_core::spec::{EngineKind, RunSpec};
use imarl_ipc::channels::{self, Kind};
use imarl_ipc::with_wire_type;
use imarl_ipc::Isolation as _;
use imarl_ipc::Svc;
use imarl_schemas::services;
use mcap::records::Metadata;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// MCAP metadata record holding the run's `run.json`.
pub const RUN_METADATA: &str = "imarl.run";
/// MCAP metadata record holding the recorder's counts and losses.
pub const STATS_METADATA: &str = "imarl.recording";

/// Where a run's recording goes.
pub fn recording_path(dir: &Path) -> PathBuf {
    dir.join("run.mcap")
}

pub use super::taps::ChannelStats;

/// The recorder's counts in a recording (its [`STATS_METADATA`] record).
pub fn read_stats(path: &Path) -> Result<BTreeMap<String, String>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    stats_of(&bytes)?.ok_or_else(|| anyhow!("{} has no {STATS_METADATA} metadata", path.display()))
}

/// The [`STATS_METADATA`] record of a recording's bytes, `None` when it has
/// none (a recorder that did not finish). Looks it up through the summary's
/// index when the file has one (a finished file), else reads every record.
fn stats_of(bytes: &[u8]) -> Result<Option<BTreeMap<String, String>>> {
    if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
        let index = summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == STATS_METADATA);
        return match index {
            Some(index) => Ok(Some(mcap::read::metadata(bytes, index)?.metadata)),
            None => Ok(None),
        };
    }
    for record in mcap::read::LinearReader::new(bytes)? {
        match record {
            Ok(mcap::records::Record::Metadata(m)) if m.name == STATS_METADATA => {
                return Ok(Some(m.metadata))
            }
            Ok(_) => {}
            // A file cut short ends in a partial record.
            Err(_) => break,
        }
    }
    Ok(None)
}

/// Whether a recording holds every message of its run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Completeness {
    /// Nothing lost, and the run's last status is in it.
    Complete,
    /// What is known to be missing, in words.
    Incomplete(String),
}

/// Reads a recording's [`Completeness`]; a file that cannot be read at all is an error.
pub fn completeness(path: &Path) -> Result<Completeness> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    completeness_of(&bytes)
}

/// [`completeness`] of a recording's bytes.
pub fn completeness_of(bytes: &[u8]) -> Result<Completeness> {
    let Some(stats) = stats_of(bytes)? else {
        return Ok(Completeness::Incomplete(
            "its recorder did not finish it (no imarl.recording record): \
             it ends wherever the recorder stopped"
                .into(),
        ));
    };
    Ok(match stats.get("complete").map(String::as_str) {
        Some("true") => Completeness::Complete,
        _ => Completeness::Incomplete(
            stats
                .get("incomplete")
                .cloned()
                .unwrap_or_else(|| "it does not say it is complete".into()),
        ),
    })
}

/// A recording in progress: one subscriber per service of a run.
pub struct Recorder {
    /// The services it subscribes to itself.
    taps: Vec<Box<dyn Tap>>,
    /// Everything the simulator publishes.
    tapes: TapeTap,
    sink: Sink,
    path: PathBuf,
    started: Instant,
    drains: u64,
    node: Node<Svc>,
}

impl Recorder {
    /// Subscribes to every service of the run `spec` and starts writing
    /// `path`; `from_start`: the run has not started yet (frames before the
    /// first one received count as lost).
    pub fn open(
        spec: &RunSpec,
        path: &Path,
        node_name: &str,
        from_start: bool,
    ) -> Result<Recorder> {
        let node = spec.ipc.node(node_name)?;
        let file = File::create(path)
            .with_context(|| format!("cannot create recording {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .profile("imarl")
            .library(format!("imarl {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .context("cannot start the MCAP file")?;
        let mut schema_ids = BTreeMap::new();
        for kind in Kind::ALL {
            let name = cdr::schema_name(kind);
            let id = writer.add_schema(name, SCHEMA_ENCODING, cdr::schema_of(kind).as_bytes())?;
            schema_ids.insert(name, id);
        }
        writer.write_metadata(&Metadata {
            name: RUN_METADATA.into(),
            metadata: BTreeMap::from([("run.json".to_string(), serde_json::to_string(spec)?)]),
        })?;
        let mut taps = Vec::new();
        // What the simulator publishes comes on its tapes (one subscriber
        // for all), everything else from its own service.
        let mut tapes = TapeTap::open(spec, &node, spec.agents)?;
        for channel in channels::of_run(spec.agents) {
            let meta = BTreeMap::from([
                ("buffer".to_string(), channel.qos.buffer.to_string()),
                ("history".to_string(), channel.qos.history.to_string()),
            ]);
            let id = writer.add_channel(
                schema_ids[cdr::schema_name(channel.kind)],
                &channel.topic,
                MESSAGE_ENCODING,
                &meta,
            )?;
            if channel.kind.taped() {
                tapes.add(&channel, id, from_start)?;
            } else {
                taps.push(with_wire_type!(channel.kind, T => taps::typed::<T>(spec, &node, &channel, id, from_start)?));
            }
        }
        Ok(Recorder {
            taps,
            tapes,
            sink: Sink {
                writer,
                finished_seen: false,
                buffer: Vec::with_capacity(4096),
            },
            path: path.to_path_buf(),
            started: Instant::now(),
            drains: 0,
            node,
        })
    }

    /// Writes everything waiting in every subscriber; returns how many samples.
    pub fn drain_all(&mut self) -> Result<u64> {
        self.drains += 1;
        self.drain_where(|_| true)
    }

    /// Writes what waits on one topic.
    pub fn drain_topic(&mut self, topic: &str) -> Result<u64> {
        self.drain_where(|t| t.outs().iter().any(|o| o.topic == topic))
    }

    fn drain_where(&mut self, mut which: impl FnMut(&dyn Tap) -> bool) -> Result<u64> {
        let tapes: &mut dyn Tap = &mut self.tapes;
        let mut n = 0;
        for t in self.taps.iter_mut().map(|t| &mut **t).chain([tapes]) {
            if which(t) {
                n += t.drain(&mut self.sink)?;
            }
        }
        Ok(n)
    }

    /// Every channel being written.
    fn outs(&self) -> impl Iterator<Item = &taps::ChannelOut> {
        let tapes: &dyn Tap = &self.tapes;
        self.taps
            .iter()
            .map(|t| &**t)
            .chain([tapes])
            .flat_map(|t| t.outs())
    }

    /// `(epoch, tick)` of the newest frame written.
    pub fn frames_written(&self) -> Option<(u32, u64)> {
        self.outs().find(|o| o.topic == services::FRAME)?.last
    }

    /// Tapes read of the simulator of `epoch`.
    pub fn tapes_read(&self, epoch: u32) -> u64 {
        self.tapes.read_in(epoch)
    }

    /// Whether the simulator's last status (finished) was recorded.
    pub fn finished_seen(&self) -> bool {
        self.sink.finished_seen
    }

    /// Every channel's counts.
    pub fn stats(&self) -> BTreeMap<String, ChannelStats> {
        self.outs()
            .map(|o| (o.topic.clone(), o.stats.clone()))
            .collect()
    }

    /// Drains once more, writes the counts as metadata and closes the file.
    pub fn finish(mut self) -> Result<BTreeMap<String, ChannelStats>> {
        self.drain_all()?;
        let stats = self.stats();
        let (tapes_lost, tapes_malformed) = (self.tapes.lost, self.tapes.malformed);
        // Leave the run before writing: a `--record` supervisor waits for
        // that to remove the run's shared memory, and the supervisor of a
        // run recorded by hand removes it soon after the last status.
        let Recorder {
            taps,
            tapes,
            mut sink,
            path,
            started,
            drains,
            node,
        } = self;
        drop((taps, tapes));
        drop(node);
        let dropped: u64 = stats.values().filter_map(|s| s.dropped).sum();
        let recorded: u64 = stats.values().map(|s| s.recorded).sum();
        let mut missing = Vec::new();
        if dropped > 0 {
            missing.push(format!("{dropped} messages lost to full buffers"));
        }
        if tapes_lost > 0 {
            missing.push(format!("{tapes_lost} tapes of the simulator lost"));
        }
        if tapes_malformed > 0 {
            missing.push(format!("{tapes_malformed} malformed tapes refused"));
        }
        let failed = imarl_ipc::connection_failures();
        if failed > 0 {
            missing.push(format!(
                "{failed} connections to publishers could not be established (their messages never arrived)"
            ));
        }
        if !sink.finished_seen {
            missing.push("the run's last status is not in it (it ended before the run did)".into());
        }
        let mut meta = BTreeMap::from([
            ("complete".to_string(), missing.is_empty().to_string()),
            ("recorded".to_string(), recorded.to_string()),
            ("dropped_detected".to_string(), dropped.to_string()),
            (
                "dropped_note".to_string(),
                "losses are detected on per-tick channels (frame, truth) from tick gaps \
                 and on tapes (what the simulator publishes) from their sequence; on the \
                 others they cannot be seen: their counts are what reached the recorder \
                 through a buffer of the given size"
                    .to_string(),
            ),
            ("tapes_lost".to_string(), tapes_lost.to_string()),
            ("tapes_malformed".to_string(), tapes_malformed.to_string()),
            ("drains".to_string(), drains.to_string()),
            (
                "wall_s".to_string(),
                format!("{:.3}", started.elapsed().as_secs_f64()),
            ),
        ]);
        // What recording cost in CPU, which its cost to a run follows
        // (WATCHING.md): the recorder process's (for `replay --record`, the
        // replay's, which records in process).
        let cpu_s = imarl_core::report::cpu_seconds(false).unwrap_or(f64::NAN);
        meta.insert("cpu_s".to_string(), format!("{cpu_s:.3}"));
        if !missing.is_empty() {
            meta.insert("incomplete".to_string(), missing.join("; "));
        }
        for (topic, s) in &stats {
            meta.insert(format!("channel {topic}"), serde_json::to_string(s)?);
        }
        sink.writer.write_metadata(&Metadata {
            name: STATS_METADATA.into(),
            metadata: meta,
        })?;
        sink.writer
            .finish()
            .with_context(|| format!("cannot finish {}", path.display()))?;
        if dropped > 0 || tapes_lost > 0 {
            warn!(
                dropped,
                tapes_lost, "the recorder lost samples to full buffers"
            );
        }
        if tapes_malformed > 0 {
            warn!(tapes_malformed, "the recorder refused malformed tapes");
        }
        info!(recorded, dropped, cpu_s, path = %path.display(), "recording written");
        Ok(stats)
    }
}

/// Name of the file a recorder process creates once it is subscribed.
fn ready_path(dir: &Path) -> PathBuf {
    dir.join(".recorder.ready")
}

/// `imarl record --run DIR`: records the run in `dir` into `out` (default
/// `DIR/run.mcap`) until SIGINT/SIGTERM, or shortly after the simulator's last status.
pub fn run(
    dir: &Path,
    out: Option<PathBuf>,
    drain_ms: u64,
    child: bool,
    priority: super::Priority,
) -> Result<()> {
    let spec = RunSpec::load(dir)?;
    if child && !imarl_ipc::lifeline::tie_to_parent(spec.supervisor_pid) {
        bail!("supervisor {} is gone", spec.supervisor_pid);
    }
    if !child {
        // Started by `--record`, the recorder comes first and creates the root.
        super::check_running(&spec, dir)?;
    }
    let _span = tracing::info_span!("recorder").entered();
    let path = out.unwrap_or_else(|| recording_path(dir));
    let name = format!("recorder-{}", std::process::id());
    let mut recorder = Recorder::open(&spec, &path, &name, child)?;
    // Started by `--record`, the recorder (by default) uses only CPU the run
    // leaves free, and the simulator waits for it when it lags (`gate`):
    // lossless without taking a busy core from the run. When other work
    // fills every core it gets almost nothing and the run crawls with it;
    // `--record-priority normal` is for that.
    if priority == super::Priority::Idle {
        idle_priority();
    }
    let mut progress = if child {
        Some(gate::ProgressPort::open(&spec.ipc, &recorder.node)?)
    } else {
        None
    };
    std::fs::write(ready_path(dir), std::process::id().to_string())?;
    let period = Duration::from_millis(drain_ms.clamp(1, 100));
    let mut interrupted_at: Option<Instant> = None;
    loop {
        // Sleep on the node (signals end it), not on any service: the
        // recorder adds no wake-up to anyone.
        if interrupted_at.is_some() {
            // The node's wait returns at once after a signal.
            std::thread::sleep(period);
        } else if recorder.node.wait(period).is_err() {
            interrupted_at = Some(Instant::now());
        }
        // Looked at before the drain: once the run's processes have all
        // left, this drain gets the last of what they sent.
        let left = child && interrupted_at.is_some() && !run_processes_alive(&spec.ipc);
        recorder.drain_all()?;
        if let Some(progress) = &mut progress {
            let written = recorder.frames_written();
            let tapes = written.map_or(0, |(epoch, _)| recorder.tapes_read(epoch));
            progress.publish(written, tapes)?;
        }
        let done = match (child, interrupted_at) {
            // Started by hand: the simulator's last status or a signal ends
            // it (the run's supervisor removes its shared memory soon after).
            (false, at) => recorder.finished_seen() || at.is_some(),
            // Started by `--record`, it leaves the run last: the supervisor
            // asks it (SIGTERM) once every other process of the run is gone,
            // so nobody leaves the run's services at the same moment as the
            // recorder (iceoryx2 then warned that their storage was already
            // removed), and it has what the agents said while leaving too. A
            // Ctrl-C at the terminal reaches it with the supervisor, which
            // stops the run cleanly. Either way it ends with a drain after
            // the simulator and the agents have left, however long an idle
            // recorder on a busy machine takes to get there (a deadline in
            // wall time cut recordings short before the run's last status).
            (true, Some(_)) => left,
            (true, None) => false,
        };
        if done || (child && !imarl_ipc::lifeline::parent_alive(spec.supervisor_pid)) {
            break;
        }
    }
    drop(progress);
    recorder.finish()?;
    std::fs::remove_file(ready_path(dir)).ok();
    Ok(())
}

/// Whether the simulator or an agent of the run still has a live node
/// (viewers and other recorders do not count: they may stay).
fn run_processes_alive(ipc: &imarl_ipc::RunIpc) -> bool {
    use iceoryx2::node::{NodeState, NodeView};
    let Ok(config) = ipc.config() else {
        return false;
    };
    let mut alive = false;
    let _ = iceoryx2::node::Node::<Svc>::list(&config, |state| {
        if let NodeState::Alive(view) = state {
            let name = view.details().as_ref().map(|d| d.name().as_str());
            if name.is_some_and(|n| n == "sim" || n.starts_with("agent-")) {
                alive = true;
                return iceoryx2::prelude::CallbackProgression::Stop;
            }
        }
        iceoryx2::prelude::CallbackProgression::Continue
    });
    alive
}

/// Moves this process to `SCHED_IDLE`: it runs only on a core nothing else wants.
fn idle_priority() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: changes this process's own scheduling policy; `param` outlives the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } != 0 {
        warn!(
            error = %std::io::Error::last_os_error(),
            "cannot lower the recorder to idle priority; it competes with the run"
        );
    }
}

/// How long a recorder asked to stop may take to finish its file (its last
/// drain and the MCAP summary: well under a second on a quiet machine, more
/// for an idle-priority recorder on a busy one).
const FINISH_WITHIN: Duration = Duration::from_secs(60);

/// What `--record` asks for.
#[derive(Debug, Clone, Copy)]
pub struct RecordOptions {
    /// The recorder's CPU priority.
    pub priority: super::Priority,
    /// An incomplete recording is a warning, not a failed run.
    pub best_effort: bool,
}

/// A recorder child process started next to a run (`--record`).
pub struct RecorderChild {
    child: Child,
    dir: PathBuf,
}

impl RecorderChild {
    /// Writes the run's spec and starts `imarl record --run DIR --child`;
    /// returns once it is subscribed to every service. (Starting the run
    /// meanwhile, the simulator waiting for the recorder, saved 0.07 s, but
    /// twice in a dozen test runs the recording then held no call to one
    /// robot at all: ports created concurrently with the recorder's did not
    /// always connect.)
    pub fn start(spec: &RunSpec, priority: super::Priority) -> Result<RecorderChild> {
        imarl_core::spec::write_json(&RunSpec::path(&spec.out), spec)?;
        std::fs::remove_file(ready_path(&spec.out)).ok();
        let exe = std::env::current_exe().context("cannot find the imarl binary")?;
        let child = std::process::Command::new(exe)
            .arg("record")
            .arg("--run")
            .arg(&spec.out)
            .arg("--child")
            .arg("--priority")
            .arg(match priority {
                super::Priority::Idle => "idle",
                super::Priority::Normal => "normal",
            })
            .spawn()
            .context("cannot start the recorder")?;
        let mut me = RecorderChild {
            child,
            dir: spec.out.clone(),
        };
        let deadline = Instant::now() + Duration::from_secs(20);
        while !ready_path(&me.dir).exists() {
            if let Some(status) = me.child.try_wait()? {
                bail!("the recorder exited before it was ready ({status})");
            }
            if Instant::now() > deadline {
                me.stop();
                bail!("the recorder was not ready within 20 s");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(me)
    }

    /// The recorder's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Asks the recorder to finish (SIGTERM; every other process of the run
    /// has left) and reaps it; returns whether it exited successfully. One
    /// that has not finished its file after [`FINISH_WITHIN`] is killed.
    pub fn stop(&mut self) -> bool {
        // SAFETY: signalling our own child, not yet reaped, by its pid.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        let deadline = Instant::now() + FINISH_WITHIN;
        let ok = loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    if !status.success() {
                        warn!(%status, "the recorder failed");
                    }
                    break status.success();
                }
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                _ => {
                    warn!("the recorder did not finish its file within {FINISH_WITHIN:?}: killed");
                    self.child.kill().ok();
                    self.child.wait().ok();
                    break false;
                }
            }
        };
        std::fs::remove_file(ready_path(&self.dir)).ok();
        ok
    }
}

/// Runs `execute(spec)` with a recorder next to it when `record` is set, and
/// removes the run's shared memory again once the recorder is gone. A
/// recording that does not hold every message of the run fails the run
/// (unless `best_effort`), saying what is missing.
pub fn around(
    spec: RunSpec,
    record: Option<RecordOptions>,
    engine: EngineKind,
    execute: impl FnOnce(RunSpec, EngineKind) -> Result<()>,
) -> Result<()> {
    let Some(RecordOptions {
        priority,
        best_effort,
    }) = record
    else {
        // A run directory holds one run: an earlier run's recording goes.
        std::fs::remove_file(recording_path(&spec.out)).ok();
        return execute(spec, engine);
    };
    if engine == EngineKind::Inproc {
        return Err(imarl_core::errors::bad_input(anyhow!(
            "--record needs --engine processes (the in-process engine has no messages)"
        )));
    }
    let mut spec = spec;
    spec.ipc.recorded = true;
    let ipc = spec.ipc.clone();
    let mut recorder = match RecorderChild::start(&spec, priority) {
        Ok(recorder) => recorder,
        Err(e) => {
            imarl_ipc::resources::remove_run_resources(&ipc);
            return Err(e);
        }
    };
    spec.ipc.recorder_pid = Some(recorder.pid());
    let path = recording_path(&spec.out);
    let result = execute(spec, engine);
    let finished = recorder.stop();
    imarl_ipc::resources::remove_run_resources(&ipc);
    result?;
    let verdict = match completeness(&path) {
        Ok(Completeness::Complete) if finished => return Ok(()),
        Ok(Completeness::Complete) => "its recorder failed".to_string(),
        Ok(Completeness::Incomplete(why)) => why,
        Err(e) => format!("{e:#}"),
    };
    let message = format!("the recording {} is incomplete: {verdict}", path.display());
    if best_effort {
        warn!("{message} (--record-best-effort)");
        Ok(())
    } else {
        bail!("{message} (--record-best-effort accepts such a recording)")
    }
}
