//! The run's side of the link: listens on the one address given, answers
//! greetings, and while a host that brings the remote robots is there (its
//! liveliness token), relays for it: the remote robots' stand-in on the
//! simulator's iceoryx2 domain.

use crate::greeting::{self, Ask, Greeting};
use crate::keys::{self, RunKeys};
use crate::pump::Pump;
use crate::route::{routes, Direction};
use crate::session;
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
    /// How long to wait for the host, seconds.
    pub join_timeout_s: f64,
}

/// What happened to the host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkEvent {
    /// A host brought these robots; the run relays for them.
    Joined(Vec<usize>),
    /// The host of these robots is gone (left, killed or cut off).
    Lost(Vec<usize>),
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
    /// Writes a fresh join secret, listens, and waits for hosts in a thread.
    pub fn listen(hosts: &RunHosts, spec: &RunSpec, run_id: &str) -> Result<RunLink> {
        let users = spec.ipc.root.join("zenoh-users");
        std::fs::create_dir_all(&spec.ipc.root)
            .with_context(|| format!("cannot create {}", spec.ipc.root.display()))?;
        session::make_secret(&token_path(spec), &users)?;
        let session = session::listen(&hosts.listen, &users)?;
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

    /// Waits up to `timeout` for the host to leave (after the run's end it
    /// stops its agents and goes); true when it did.
    pub fn await_leave(&mut self, timeout: Duration) -> bool {
        let deadline = std::time::Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
            match self.events.recv_timeout(left) {
                Ok(LinkEvent::Lost(_)) => return true,
                Ok(_) => {}
                Err(_) => return false,
            }
        }
        false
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
    let answer = serde_json::to_vec(greeting)?;
    let queryable = session
        .declare_queryable(keys::greeting(&greeting.run_id))
        .wait()
        .map_err(|e| anyhow!("cannot declare the run's greeting: {e}"))?;
    let hosts = session
        .liveliness()
        .declare_subscriber(keys.any_host())
        .history(true)
        .wait()
        .map_err(|e| anyhow!("cannot watch for hosts: {e}"))?;
    let robots = greeting.spec.agents;
    let mut hosted: Option<Hosted> = None;
    let mut gaps_before = 0;
    let mut bytes_before = 0;
    while !stop.load(Ordering::Relaxed) {
        while let Ok(Some(query)) = queryable.try_recv() {
            let ask = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .and_then(|b| serde_json::from_slice::<Ask>(&b).ok());
            let verdict = match &ask {
                Some(ask) => greeting::judge(ask, remote),
                None => Err("a host must say its schema version and robots".to_string()),
            };
            match verdict {
                Ok(()) => query
                    .reply(keys::greeting(&greeting.run_id), answer.clone())
                    .wait(),
                Err(why) => {
                    warn!("refused a host: {why}");
                    query.reply_err(why).wait()
                }
            }
            .map_err(|e| anyhow!("cannot answer a greeting: {e}"))?;
        }
        if let Some(h) = &hosted {
            gaps.store(
                gaps_before + h.pump.counters.gaps.load(Ordering::Relaxed),
                Ordering::Relaxed,
            );
            bytes.store(bytes_before + link_bytes(&h.pump), Ordering::Relaxed);
        }
        let Some(sample) = hosts
            .recv_timeout(Duration::from_millis(10))
            .map_err(|e| anyhow!("the host watch closed: {e}"))?
        else {
            continue;
        };
        let Some(mut theirs) = keys.robots_of(sample.key_expr().as_str()) else {
            continue;
        };
        theirs.sort_unstable();
        let mut wanted = remote.to_vec();
        wanted.sort_unstable();
        match sample.kind() {
            SampleKind::Put if hosted.is_none() && theirs == wanted => {
                let pump = Pump::start(
                    session,
                    ipc,
                    &keys,
                    routes(robots, remote, Direction::ToHost),
                    routes(robots, remote, Direction::ToRun),
                    "relay",
                )?;
                let token = session
                    .liveliness()
                    .declare_token(keys.link(&theirs))
                    .wait()
                    .map_err(|e| anyhow!("cannot declare the link: {e}"))?;
                info!(robots = ?theirs, "a host joined");
                hosted = Some(Hosted {
                    robots: theirs.clone(),
                    pump,
                    _token: token,
                });
                events.send(LinkEvent::Joined(theirs)).ok();
            }
            SampleKind::Put => {
                warn!(robots = ?theirs, "a host joined for robots this run does not wait for; ignored")
            }
            SampleKind::Delete if hosted.as_ref().is_some_and(|h| h.robots == theirs) => {
                if let Some(h) = hosted.take() {
                    gaps_before += h.pump.counters.gaps.load(Ordering::Relaxed);
                    bytes_before += link_bytes(&h.pump);
                    gaps.store(gaps_before, Ordering::Relaxed);
                    bytes.store(bytes_before, Ordering::Relaxed);
                    if let Err(e) = h.pump.stop() {
                        warn!("the relay for robots {theirs:?} ended: {e:#}");
                    }
                }
                info!(robots = ?theirs, "the host left");
                events.send(LinkEvent::Lost(theirs)).ok();
            }
            SampleKind::Delete => {}
        }
    }
    if let Some(h) = hosted.take() {
        h.pump.stop()?;
    }
    Ok(())
}
