//! The run's side of the links: listens on the one address given, answers
//! greetings, and while a host that brings some of the remote robots is
//! there (its liveliness token), relays for it, one relay per host: those
//! robots' stand-in on the simulator's iceoryx2 domain. A robot's samples
//! from one host reach the others through the run's domain, as they reach
//! the run's own agents.

use crate::greeting::{self, Ask, Greeting};
use crate::keys::{self, RunKeys};
use crate::pump::Pump;
use crate::route::{routes, Direction};
use crate::session;
use crate::zerror::ZenohContext as _;
use anyhow::{anyhow, Context, Result};
use imarl_core::spec::RunSpec;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;
use tracing::{info, warn};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// What the run is asked to do.
#[derive(Debug, Clone)]
pub struct RunHosts {
    /// The one endpoint to listen on (`tcp/ADDR:PORT`).
    pub listen: String,
    /// The robots whose agents run on another host.
    pub remote: Vec<usize>,
    /// How long to wait for the hosts, seconds.
    pub join_timeout_s: f64,
}

/// What happened to a host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkEvent {
    /// A host brought these robots; the run relays for them.
    Joined(Vec<usize>),
    /// The host of these robots is gone without a word (killed, stopped
    /// by hand, or cut off): its robots are down.
    Lost(Vec<usize>),
    /// The host of these robots went because their agents ended (the run's
    /// stop reached them): nothing is down.
    Left(Vec<usize>),
}

/// The run's side of the link, running.
pub struct RunLink {
    session: Session,
    stop: Arc<AtomicBool>,
    manager: Option<JoinHandle<Result<()>>>,
    events: mpsc::Receiver<LinkEvent>,
    gaps: Arc<AtomicU64>,
    bytes: Arc<AtomicU64>,
}

/// Where a run writes its join secret: `DIR/join.token`.
pub fn token_path(spec: &RunSpec) -> PathBuf {
    spec.out.join("join.token")
}

impl RunLink {
    /// Makes a fresh join secret, listens, writes the secret to
    /// `DIR/join.token`, and waits for hosts in a thread.
    pub fn listen(hosts: &RunHosts, spec: &RunSpec, run_id: &str) -> Result<RunLink> {
        let users = spec.ipc.root.join("zenoh-users");
        std::fs::create_dir_all(&spec.ipc.root)
            .with_context(|| format!("cannot create {}", spec.ipc.root.display()))?;
        let token = token_path(spec);
        let pending = token.with_extension("pending");
        session::make_secret(&pending, &users)?;
        let session = session::listen(&hosts.listen, &users)
            .inspect_err(|_| drop(std::fs::remove_file(&pending)))?;
        // The token appears only once the run listens: a host started on
        // seeing it (a script, a test) finds the run there, never a refusal.
        std::fs::rename(&pending, &token)
            .with_context(|| format!("cannot write {}", token.display()))?;
        let scene_text = std::path::Path::new(&spec.scene)
            .is_file()
            .then(|| std::fs::read_to_string(&spec.scene))
            .transpose()
            .with_context(|| format!("cannot read scene {}", spec.scene))?;
        let greeting = Greeting {
            schema_version: imarl_schemas::SCHEMA_VERSION,
            run_id: run_id.to_string(),
            spec: spec.clone(),
            scene_text,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let gaps = Arc::new(AtomicU64::new(0));
        let bytes = Arc::new(AtomicU64::new(0));
        let (tx, events) = mpsc::channel();
        let manager = {
            let (session, stop, gaps, bytes) =
                (session.clone(), stop.clone(), gaps.clone(), bytes.clone());
            let (remote, ipc) = (hosts.remote.clone(), spec.ipc.clone());
            std::thread::Builder::new()
                .name("relay".into())
                .spawn(move || {
                    manage(
                        &session, &greeting, &remote, &ipc, &stop, &gaps, &bytes, &tx,
                    )
                })?
        };
        info!(listen = %hosts.listen, remote = ?hosts.remote, "waiting for a host to join");
        Ok(RunLink {
            session,
            stop,
            manager: Some(manager),
            events,
            gaps,
            bytes,
        })
    }

    /// What happened since the last call.
    pub fn poll(&mut self) -> Result<Vec<LinkEvent>> {
        let events: Vec<LinkEvent> = self.events.try_iter().collect();
        if self.manager.as_ref().is_some_and(|m| m.is_finished()) {
            if let Some(m) = self.manager.take() {
                m.join()
                    .map_err(|_| anyhow!("the relay thread panicked"))??;
            }
            return Err(anyhow!("the relay thread ended"));
        }
        Ok(events)
    }

    /// Waits up to `timeout` for the hosts of `robots` to leave (after the
    /// run's end each stops its agents and goes); true when all did.
    pub fn await_leave(&mut self, timeout: Duration, mut robots: Vec<usize>) -> bool {
        let deadline = std::time::Instant::now() + timeout;
        while !robots.is_empty() {
            let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) else {
                return false;
            };
            match self.events.recv_timeout(left) {
                Ok(LinkEvent::Lost(gone) | LinkEvent::Left(gone)) => {
                    robots.retain(|r| !gone.contains(r))
                }
                Ok(_) => {}
                Err(_) => return false,
            }
        }
        true
    }

    /// Messages the host→run streams skipped so far.
    pub fn gaps(&self) -> u64 {
        self.gaps.load(Ordering::Relaxed)
    }

    /// Bytes the run sent to hosts and received from them so far (relayed
    /// messages with their sequence numbers, not zenoh's own framing).
    pub fn bytes(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }

    /// Stops relaying and closes the session.
    pub fn close(mut self) -> Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        let r = match self.manager.take() {
            Some(m) => m.join().map_err(|_| anyhow!("the relay thread panicked"))?,
            None => Ok(()),
        };
        self.session.close().wait().ok();
        r
    }
}

impl Drop for RunLink {
    fn drop(&mut self) {
        // A run that failed still stops its relay thread.
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Bytes one relay sent and received.
fn link_bytes(pump: &Pump) -> u64 {
    pump.counters.bytes_sent.load(Ordering::Relaxed)
        + pump.counters.bytes_received.load(Ordering::Relaxed)
}

/// One host the run relays for.
struct Hosted {
    robots: Vec<usize>,
    pump: Pump,
    _token: zenoh::liveliness::LivelinessToken,
}

/// The robots of every host the run relays for.
fn taken(hosted: &[Hosted]) -> Vec<usize> {
    hosted
        .iter()
        .flat_map(|h| h.robots.iter().copied())
        .collect()
}

/// Answers the greetings that came.
fn answer(
    queryable: &zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    greeting: &Greeting,
    answer: &[u8],
    remote: &[usize],
    hosted: &[Hosted],
) -> Result<()> {
    while let Ok(Some(query)) = queryable.try_recv() {
        let ask = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .and_then(|b| serde_json::from_slice::<Ask>(&b).ok());
        let verdict = match &ask {
            Some(ask) => greeting::judge(ask, remote, &taken(hosted)),
            None => Err("a host must say its schema version and robots".to_string()),
        };
        match verdict {
            Ok(()) => query
                .reply(keys::greeting(&greeting.run_id), answer.to_vec())
                .wait(),
            Err(why) => {
                warn!("refused a host: {why}");
                query.reply_err(why).wait()
            }
        }
        .zenoh_context("cannot answer a greeting")?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn manage(
    session: &Session,
    greeting: &Greeting,
    remote: &[usize],
    ipc: &imarl_core::isolation::RunIpc,
    stop: &AtomicBool,
    gaps: &AtomicU64,
    bytes: &AtomicU64,
    events: &mpsc::Sender<LinkEvent>,
) -> Result<()> {
    let keys = RunKeys::new(&greeting.run_id);
    let answer_bytes = serde_json::to_vec(greeting)?;
    let queryable = session
        .declare_queryable(keys::greeting(&greeting.run_id))
        .wait()
        .zenoh_context("cannot declare the run's greeting")?;
    let hosts = session
        .liveliness()
        .declare_subscriber(keys.any_host())
        .history(true)
        .wait()
        .zenoh_context("cannot watch for hosts")?;
    let robots = greeting.spec.agents;
    let mut hosted: Vec<Hosted> = Vec::new();
    // The hosts that said they are leaving, by their sorted robots.
    let mut leaving: Vec<Vec<usize>> = Vec::new();
    // What the hosts that left had counted.
    let mut gaps_before = 0;
    let mut bytes_before = 0;
    while !stop.load(Ordering::Relaxed) {
        answer(&queryable, greeting, &answer_bytes, remote, &hosted)?;
        let count = |hosted: &[Hosted], gaps_before: u64, bytes_before: u64| {
            let live_gaps: u64 = hosted
                .iter()
                .map(|h| h.pump.counters.gaps.load(Ordering::Relaxed))
                .sum();
            gaps.store(gaps_before + live_gaps, Ordering::Relaxed);
            let live_bytes: u64 = hosted.iter().map(|h| link_bytes(&h.pump)).sum();
            bytes.store(bytes_before + live_bytes, Ordering::Relaxed);
        };
        count(&hosted, gaps_before, bytes_before);
        let Some(sample) = hosts
            .recv_timeout(Duration::from_millis(10))
            .zenoh_context("the host watch closed")?
        else {
            continue;
        };
        if let Some(mut theirs) = keys.leaving_of(sample.key_expr().as_str()) {
            theirs.sort_unstable();
            if sample.kind() == SampleKind::Put {
                leaving.push(theirs);
            }
            continue;
        }
        let Some(mut theirs) = keys.robots_of(sample.key_expr().as_str()) else {
            continue;
        };
        theirs.sort_unstable();
        let taken = taken(&hosted);
        let ours = !theirs.is_empty()
            && theirs
                .iter()
                .all(|r| remote.contains(r) && !taken.contains(r));
        match sample.kind() {
            SampleKind::Put if ours => {
                // A leave said by an earlier host of these robots is not this one's.
                leaving.retain(|l| *l != theirs);
                let pump = Pump::start(
                    session,
                    ipc,
                    &keys.run_stream(&theirs),
                    routes(robots, &theirs, Direction::ToHost),
                    routes(robots, &theirs, Direction::ToRun),
                    "relay",
                )?;
                let token = session
                    .liveliness()
                    .declare_token(keys.link(&theirs))
                    .wait()
                    .zenoh_context("cannot declare the link")?;
                info!(robots = ?theirs, "a host joined");
                hosted.push(Hosted {
                    robots: theirs.clone(),
                    pump,
                    _token: token,
                });
                events.send(LinkEvent::Joined(theirs)).ok();
            }
            SampleKind::Put => {
                warn!(robots = ?theirs, "a host joined for robots this run does not wait for or another host has; ignored")
            }
            SampleKind::Delete => {
                let Some(i) = hosted.iter().position(|h| h.robots == theirs) else {
                    continue;
                };
                let h = hosted.remove(i);
                let counters = h.pump.counters.clone();
                if let Err(e) = h.pump.stop() {
                    warn!("the relay for robots {theirs:?} ended: {e:#}");
                }
                gaps_before += counters.gaps.load(Ordering::Relaxed);
                bytes_before += counters.bytes_sent.load(Ordering::Relaxed)
                    + counters.bytes_received.load(Ordering::Relaxed);
                // Counted before the run hears of it: its summary is whole.
                count(&hosted, gaps_before, bytes_before);
                let event = match leaving.iter().position(|l| *l == theirs) {
                    Some(j) => {
                        leaving.remove(j);
                        info!(robots = ?theirs, "the host left: its agents ended");
                        LinkEvent::Left(theirs)
                    }
                    None => {
                        info!(robots = ?theirs, "the host is gone");
                        LinkEvent::Lost(theirs)
                    }
                };
                events.send(event).ok();
            }
        }
    }
    let mut first = Ok(());
    for h in hosted {
        let r = h.pump.stop();
        if first.is_ok() {
            first = r;
        }
    }
    first
}
