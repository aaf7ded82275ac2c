//! Replay: republishes a recording on iceoryx2 under a fresh isolation, with
//! a run directory (`run.json`) so `imarl view --run DIR` or `imarl record
//! --run DIR` can attach to it, at the recording's pace times `--speed`.

use super::cdr::{self, Wire};
use super::record::{completeness_of, Completeness, Recorder, RUN_METADATA};
use super::tape::{TapePort, Taped};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use imarl_core::spec::{write_json, RunSpec};
use imarl_ipc::channels::{self, Kind};
use imarl_ipc::with_wire_type;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, RunIpc, Svc};
use mcap::records::Record;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// What `imarl replay` does.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The recording.
    pub file: PathBuf,
    /// Pace: 1 as recorded, 2 twice as fast; 0 as fast as possible.
    pub speed: f64,
    /// The replay's run directory (gets `run.json`).
    pub run: PathBuf,
    /// Record what is replayed, in this process, into this file (lossless:
    /// drained after every sample).
    pub record: Option<PathBuf>,
    /// Wait this long after writing `run.json` before publishing (time to attach a viewer).
    pub wait_s: f64,
    /// Replay an incomplete recording (with a warning) instead of refusing it.
    pub allow_incomplete: bool,
}

/// What a replay published.
#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    /// Messages published per topic.
    pub published: BTreeMap<String, u64>,
}

/// The run spec stored in a recording (its `imarl.run` metadata).
pub fn recorded_spec(bytes: &[u8]) -> Result<RunSpec> {
    for record in mcap::read::LinearReader::new(bytes)? {
        if let Record::Metadata(m) = record? {
            if m.name == RUN_METADATA {
                let text = m
                    .metadata
                    .get("run.json")
                    .ok_or_else(|| anyhow!("{RUN_METADATA} has no run.json"))?;
                return serde_json::from_str(text).context("malformed run spec in the recording");
            }
        }
    }
    bail!("the recording has no {RUN_METADATA} metadata (not an imarl recording?)")
}

trait Pub {
    /// Republishes one recorded message; what the simulator publishes also
    /// on `tape` for recorders of the replay, as the simulator would.
    fn publish(&self, data: &[u8], tape: &mut TapePort) -> Result<()>;
}

struct TypedPub<T: Wire>(Publisher<Svc, T, ()>);

impl<T: Wire> TypedPub<T> {
    fn send(&self, data: &[u8]) -> Result<T> {
        let m: T = cdr::decode(data)?;
        self.0
            .send_copy(m)
            .with_context(|| format!("send {}", T::schema()))?;
        Ok(m)
    }
}

impl<T: Wire> Pub for TypedPub<T> {
    fn publish(&self, data: &[u8], _: &mut TapePort) -> Result<()> {
        self.send(data).map(drop)
    }
}

struct TapedPub<T: Wire + Taped>(TypedPub<T>);

impl<T: Wire + Taped> Pub for TapedPub<T> {
    fn publish(&self, data: &[u8], tape: &mut TapePort) -> Result<()> {
        tape.offer(&self.0.send(data)?)?;
        tape.flush()
    }
}

fn typed<T: Wire>(
    ipc: &RunIpc,
    node: &Node<Svc>,
    channel: &channels::Channel,
) -> Result<TypedPub<T>> {
    Ok(TypedPub(ipc::publisher::<T>(
        ipc,
        node,
        &channel.topic,
        channel.qos,
    )?))
}

fn publisher(ipc: &RunIpc, node: &Node<Svc>, channel: &channels::Channel) -> Result<Box<dyn Pub>> {
    use imarl_schemas::{AgentCall, Camera, Frame, Status, Truth};
    // What the simulator publishes goes out on tapes as well ([`Kind::taped`]).
    Ok(match channel.kind {
        Kind::Frame => Box::new(TapedPub(typed::<Frame>(ipc, node, channel)?)),
        Kind::Camera => Box::new(TapedPub(typed::<Camera>(ipc, node, channel)?)),
        Kind::Truth => Box::new(TapedPub(typed::<Truth>(ipc, node, channel)?)),
        Kind::Status => Box::new(TapedPub(typed::<Status>(ipc, node, channel)?)),
        Kind::Call => Box::new(TapedPub(typed::<AgentCall>(ipc, node, channel)?)),
        kind if kind.taped() => bail!("replay cannot put {kind:?} messages on tapes"),
        kind => with_wire_type!(kind, T => Box::new(typed::<T>(ipc, node, channel)?)),
    })
}

/// Replays a recording (see [`ReplayOptions`]); cleans the replay's shared
/// memory when done.
pub fn run(opts: &ReplayOptions) -> Result<ReplayReport> {
    // The recording is the replay's input: what is wrong with it is bad input.
    let bad = |e: anyhow::Error| {
        imarl_core::errors::bad_input(e.context(format!("recording {}", opts.file.display())))
    };
    let bytes = std::fs::read(&opts.file)
        .with_context(|| format!("cannot read recording {}", opts.file.display()))
        .map_err(imarl_core::errors::bad_input)?;
    let recorded = recorded_spec(&bytes).map_err(bad)?;
    if let Completeness::Incomplete(why) = completeness_of(&bytes).map_err(bad)? {
        let what = format!("the recording {} is incomplete: {why}", opts.file.display());
        if !opts.allow_incomplete {
            return Err(imarl_core::errors::bad_input(anyhow!(
                "{what} (--allow-incomplete replays what it holds)"
            )));
        }
        warn!("{what}: replaying what it holds");
    }
    std::fs::create_dir_all(&opts.run)
        .with_context(|| format!("cannot create {}", opts.run.display()))?;
    let run_dir = std::fs::canonicalize(&opts.run)?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64 & 0xffff_ffff)
        .unwrap_or(0);
    let run_id = format!("rp{:x}{nanos:x}", std::process::id());
    let spec = RunSpec {
        out: run_dir.clone(),
        ipc: RunIpc::fresh(&run_id, recorded.agents),
        supervisor_pid: std::process::id(),
        ..recorded
    };
    write_json(&RunSpec::path(&run_dir), &spec)?;
    let result = replay(&spec, &bytes, opts);
    imarl_ipc::resources::remove_run_resources(&spec.ipc);
    result
}

fn replay(spec: &RunSpec, bytes: &[u8], opts: &ReplayOptions) -> Result<ReplayReport> {
    let mut recorder = match &opts.record {
        Some(path) => Some(Recorder::open(spec, path, "replay-recorder", true)?),
        None => None,
    };
    let node = spec.ipc.node("replay")?;
    let known: BTreeMap<String, channels::Channel> = channels::of_run(spec.agents)
        .into_iter()
        .map(|c| (c.topic.clone(), c))
        .collect();
    let mut pubs: BTreeMap<u16, (String, Box<dyn Pub>)> = BTreeMap::new();
    let mut tape = TapePort::open(&spec.ipc, &node)?;
    if opts.wait_s > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(opts.wait_s));
    }
    let mut report = ReplayReport::default();
    let started = Instant::now();
    let mut first_log: Option<u64> = None;
    for message in mcap::MessageStream::new(bytes)? {
        let message = match message {
            Ok(m) => m,
            // An incomplete recording may end in a record cut short.
            Err(e) if opts.allow_incomplete => {
                warn!("the recording ends in an unreadable record ({e}): replay stops there");
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let id = message.channel.id;
        if let std::collections::btree_map::Entry::Vacant(slot) = pubs.entry(id) {
            let topic = message.channel.topic.clone();
            let kind =
                cdr::kind_of_channel(&message.channel).map_err(imarl_core::errors::bad_input)?;
            let channel = known
                .get(&topic)
                .ok_or_else(|| anyhow!("channel {topic} is not a service of this run"))?;
            if channel.kind != kind {
                bail!(
                    "channel {topic}: schema {} does not match the service",
                    cdr::schema_name(kind)
                );
            }
            let p = publisher(&spec.ipc, &node, channel)?;
            slot.insert((topic, p));
        }
        if opts.speed > 0.0 {
            let first = *first_log.get_or_insert(message.log_time);
            let due = Duration::from_nanos(
                (message.log_time.saturating_sub(first) as f64 / opts.speed) as u64,
            );
            let wait = due.saturating_sub(started.elapsed());
            if !wait.is_zero() && node.wait(wait).is_err() {
                info!("replay interrupted");
                break;
            }
        }
        let (topic, p) = &pubs[&id];
        p.publish(&message.data, &mut tape)?;
        *report.published.entry(topic.clone()).or_default() += 1;
        if let Some(r) = recorder.as_mut() {
            r.drain_topic(topic)?;
        }
    }
    if let Some(r) = recorder {
        r.finish()?;
    }
    drop(pubs);
    Ok(report)
}

/// The run directory `imarl replay` uses by default.
pub fn default_run_dir() -> &'static Path {
    Path::new("runs/replay")
}
