//! The two halves of one side of a link, each a thread with its own iceoryx2
//! node. Out: wakes on the events that cross, then forwards every sample
//! received so far and only then those events, all on one zenoh stream
//! (Reliable, `CongestionControl::Block`, one priority: FIFO end to end).
//! In: writes each sample into the local service, and fires an event only
//! when it comes, so a reader woken here finds every sample its writer
//! published before the wake, as on one host.

use crate::keys::RunKeys;
use crate::route::Routes;
use crate::wire::{self, GapCounter};
use anyhow::{anyhow, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use imarl_ipc::{self as ipc, Isolation as _, RunIpc, Svc};
use std::collections::HashMap;
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;
use zenoh::{Session, Wait};

/// How long a half sleeps when nothing happens: frames (published without a
/// wake) cross at least this often, and a stop is seen within it.
const IDLE: Duration = Duration::from_millis(5);

/// What one side of a link counted.
#[derive(Debug, Default)]
pub struct Counters {
    /// Messages sent.
    pub sent: AtomicU64,
    /// Bytes sent (sequence numbers included).
    pub bytes_sent: AtomicU64,
    /// Messages received.
    pub received: AtomicU64,
    /// Bytes received (sequence numbers included).
    pub bytes_received: AtomicU64,
    /// Messages the incoming stream skipped (by sequence number).
    pub gaps: AtomicU64,
    /// Received messages of the wrong size for their service (dropped).
    pub malformed: AtomicU64,
}

/// A relayed service's subscriber, any message type.
trait Source {
    /// Sends every sample received since, but those of `skip`'s publishers.
    fn drain(&self, skip: &[u128], send: &mut dyn FnMut(&[u8]) -> Result<()>) -> Result<()>;
}

struct Sub<T: Debug + ZeroCopySend + Copy + 'static>(Subscriber<Svc, T, ()>);

impl<T: Debug + ZeroCopySend + Copy + 'static> Source for Sub<T> {
    fn drain(&self, skip: &[u128], send: &mut dyn FnMut(&[u8]) -> Result<()>) -> Result<()> {
        while let Some(s) = self.0.receive().context("receive")? {
            if skip.contains(&s.header().publisher_id().value()) {
                continue;
            }
            send(wire::bytes_of(s.payload()))?;
        }
        Ok(())
    }
}

/// A relayed service's publisher, any message type.
trait Sink {
    /// Publishes a message; false when its size is not the type's.
    fn write(&self, body: &[u8]) -> Result<bool>;
    /// Delivers the history to subscribers that came since.
    fn update_connections(&self);
    /// The publisher's id (its own samples do not go back).
    fn id(&self) -> u128;
}

struct Pub<T: Debug + ZeroCopySend + Copy + 'static>(Publisher<Svc, T, ()>);

impl<T: Debug + ZeroCopySend + Copy + 'static> Sink for Pub<T> {
    fn write(&self, body: &[u8]) -> Result<bool> {
        let Some(value) = wire::value_of::<T>(body) else {
            return Ok(false);
        };
        self.0.send_copy(value).context("publish")?;
        Ok(true)
    }
    fn update_connections(&self) {
        self.0.update_connections().ok();
    }
    fn id(&self) -> u128 {
        self.0.id().value()
    }
}

fn source(
    ipc: &RunIpc,
    node: &Node<Svc>,
    r: &crate::route::SampleRoute,
) -> Result<Box<dyn Source>> {
    imarl_ipc::with_wire_type!(r.kind, T => {
        let s: Box<dyn Source> = Box::new(Sub::<T>(ipc::subscriber::<T>(ipc, node, &r.topic, r.qos)?));
        Ok(s)
    })
}

fn sink(ipc: &RunIpc, node: &Node<Svc>, r: &crate::route::SampleRoute) -> Result<Box<dyn Sink>> {
    imarl_ipc::with_wire_type!(r.kind, T => {
        let s: Box<dyn Sink> = Box::new(Pub::<T>(ipc::publisher::<T>(ipc, node, &r.topic, r.qos)?));
        Ok(s)
    })
}

/// One side of a running link: its two threads.
pub struct Pump {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<Result<()>>>,
    /// What this side counted.
    pub counters: Arc<Counters>,
}

impl Pump {
    /// Starts relaying: `incoming` from zenoh into the local domain `ipc`,
    /// then `outgoing` from it to zenoh. Returns once both halves have their
    /// ports (the incoming subscriber is declared).
    pub fn start(
        session: &Session,
        ipc: &RunIpc,
        keys: &RunKeys,
        outgoing: Routes,
        incoming: Routes,
        name: &str,
    ) -> Result<Pump> {
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Counters::default());
        let (ids_tx, ids_rx) = mpsc::channel::<Result<Vec<u128>>>();
        let inbound = {
            let (session, ipc, keys) = (session.clone(), ipc.clone(), keys.clone());
            let (stop, counters) = (stop.clone(), counters.clone());
            let node_name = format!("{name}-in");
            std::thread::Builder::new()
                .name(node_name.clone())
                .spawn(move || {
                    inbound(
                        &session, &ipc, &keys, &incoming, &node_name, &stop, &counters, ids_tx,
                    )
                })?
        };
        let skip = match ids_rx.recv() {
            Ok(Ok(ids)) => ids,
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                return Err(inbound
                    .join()
                    .map_err(|_| anyhow!("the relay's incoming half panicked"))?
                    .err()
                    .unwrap_or_else(|| anyhow!("the relay's incoming half ended")))
            }
        };
        let (ready_tx, ready_rx) = mpsc::channel::<Result<()>>();
        let outbound = {
            let (session, ipc, keys) = (session.clone(), ipc.clone(), keys.clone());
            let (stop, counters) = (stop.clone(), counters.clone());
            let node_name = format!("{name}-out");
            std::thread::Builder::new()
                .name(node_name.clone())
                .spawn(move || {
                    outbound(
                        &session, &ipc, &keys, &outgoing, &node_name, &skip, &stop, &counters,
                        ready_tx,
                    )
                })?
        };
        let pump = Pump {
            stop,
            threads: vec![inbound, outbound],
            counters,
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(pump),
            Ok(Err(e)) => {
                pump.stop().ok();
                Err(e)
            }
            Err(_) => Err(pump
                .stop()
                .err()
                .unwrap_or_else(|| anyhow!("the relay's outgoing half ended"))),
        }
    }

    /// Whether both halves still run.
    pub fn running(&self) -> bool {
        self.threads.iter().all(|t| !t.is_finished())
    }

    /// Stops both halves (the outgoing one forwards what it holds first).
    pub fn stop(self) -> Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        let mut first = Ok(());
        for t in self.threads {
            let r = t
                .join()
                .map_err(|_| anyhow!("a relay thread panicked"))
                .and_then(|r| r);
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

#[allow(clippy::too_many_arguments)]
fn inbound(
    session: &Session,
    ipc: &RunIpc,
    keys: &RunKeys,
    routes: &Routes,
    name: &str,
    stop: &AtomicBool,
    counters: &Counters,
    ids: mpsc::Sender<Result<Vec<u128>>>,
) -> Result<()> {
    let setup = || -> Result<_> {
        let node = ipc.node(name)?;
        let mut sinks: HashMap<String, Box<dyn Sink>> = HashMap::new();
        for r in &routes.samples {
            sinks.insert(r.topic.clone(), sink(ipc, &node, r)?);
        }
        let mut notifiers: HashMap<String, Notifier<Svc>> = HashMap::new();
        for e in &routes.events {
            notifiers.insert(e.clone(), ipc::notifier(ipc, &node, e)?);
        }
        let subscriber = session
            .declare_subscriber(keys.all_services())
            .allowed_origin(Locality::Remote)
            .wait()
            .map_err(|e| anyhow!("cannot subscribe to {}: {e}", keys.all_services()))?;
        Ok((node, sinks, notifiers, subscriber))
    };
    let (_node, sinks, notifiers, subscriber) = match setup() {
        Ok(ports) => ports,
        Err(e) => {
            ids.send(Err(anyhow!("{e:#}"))).ok();
            return Err(e);
        }
    };
    ids.send(Ok(sinks.values().map(|s| s.id()).collect())).ok();
    let mut gaps = GapCounter::default();
    let mut connected_at = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        // Late subscribers (a restarted agent) get their history.
        if connected_at.elapsed() >= IDLE {
            sinks.values().for_each(|s| s.update_connections());
            connected_at = Instant::now();
        }
        let Some(sample) = subscriber
            .recv_timeout(IDLE)
            .map_err(|e| anyhow!("the relay's zenoh subscriber closed: {e}"))?
        else {
            continue;
        };
        counters.received.fetch_add(1, Ordering::Relaxed);
        let bytes = sample.payload().to_bytes();
        counters
            .bytes_received
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        let Some((seq, body)) = wire::unframe(&bytes) else {
            counters.malformed.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        gaps.see(seq);
        counters.gaps.store(gaps.gaps, Ordering::Relaxed);
        let Some(service) = keys.service_of(sample.key_expr().as_str()) else {
            counters.malformed.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        if let Some(sink) = sinks.get(&service) {
            if !sink.write(body)? {
                counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
        } else if let Some(notifier) = notifiers.get(&service) {
            notifier
                .notify()
                .with_context(|| format!("notify {service}"))?;
        } else {
            // A service that does not cross this way: not ours to write.
            counters.malformed.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn outbound(
    session: &Session,
    ipc: &RunIpc,
    keys: &RunKeys,
    routes: &Routes,
    name: &str,
    skip: &[u128],
    stop: &AtomicBool,
    counters: &Counters,
    ready: mpsc::Sender<Result<()>>,
) -> Result<()> {
    let declare = |service: &str| {
        session
            .declare_publisher(keys.service(service))
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| anyhow!("cannot declare {}: {e}", keys.service(service)))
    };
    let setup = || -> Result<_> {
        let node = ipc.node(name)?;
        let mut sources = Vec::new();
        for r in &routes.samples {
            sources.push((source(ipc, &node, r)?, declare(&r.topic)?));
        }
        let mut events: Vec<(Listener<Svc>, _)> = Vec::new();
        for e in &routes.events {
            events.push((ipc::listener(ipc, &node, e)?, declare(e)?));
        }
        let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
        Ok((node, sources, events, waitset))
    };
    let (_node, sources, events, waitset) = match setup() {
        Ok(ports) => ports,
        Err(e) => {
            ready.send(Err(anyhow!("{e:#}"))).ok();
            return Err(e);
        }
    };
    let mut guards = Vec::new();
    for (listener, _) in &events {
        guards.push(
            waitset
                .attach_notification(listener)
                .context("waitset attach")?,
        );
    }
    ready.send(Ok(())).ok();
    let mut seq = 0u64;
    let mut put = |publisher: &zenoh::pubsub::Publisher<'_>, body: &[u8]| -> Result<()> {
        let framed = wire::frame(seq, body);
        seq += 1;
        counters.sent.fetch_add(1, Ordering::Relaxed);
        counters
            .bytes_sent
            .fetch_add(framed.len() as u64, Ordering::Relaxed);
        publisher
            .put(framed)
            .wait()
            .map_err(|e| anyhow!("relay put on {}: {e}", publisher.key_expr()))
    };
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        if !stopping {
            // A termination signal is the supervisor's to handle: it stops us.
            waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, IDLE)
                .context("waitset")?;
        }
        // Events first, then samples: every sample published before a wake
        // collected here is in its subscriber now, and crosses before it.
        let fired: Vec<bool> = events
            .iter()
            .map(|(l, _)| l.try_wait(|_| {}).map(|n| n > 0).unwrap_or(false))
            .collect();
        for (source, publisher) in &sources {
            source.drain(skip, &mut |body| put(publisher, body))?;
        }
        for ((_, publisher), fired) in events.iter().zip(fired) {
            if fired {
                put(publisher, &[])?;
            }
        }
        if stopping {
            break;
        }
    }
    drop(guards);
    Ok(())
}
