//! The two halves of one side of a link. Out, a thread with its own
//! iceoryx2 node: wakes on the events that cross, then forwards every sample
//! received so far and only then those events, as one batch ([`wire`]; a
//! drain past [`wire::MAX_BATCH_BYTES`] as several, the events in the last)
//! on one zenoh key per direction and host (Reliable, `CongestionControl::Block`,
//! one priority: FIFO end to end). In, zenoh's subscriber callback on
//! zenoh's own receiving thread (no hand-off to a thread of ours: one wake
//! less per batch): writes each sample into the local service in the
//! batch's order, and fires an event only where the batch has it, so a
//! reader woken here finds every sample its writer published before the
//! wake, as on one host.

use crate::route::Routes;
use crate::wire::{self, Batch, GapCounter};
use crate::zerror::ZenohContext as _;
use anyhow::{anyhow, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use imarl_ipc::{self as ipc, Isolation as _, RunIpc, Svc};
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;
use zenoh::{Session, Wait};

/// How long the outgoing half sleeps when nothing happens: frames
/// (published without a wake) cross at least this often, late subscribers
/// get the incoming half's history within it, and a stop is seen within it.
const IDLE: Duration = Duration::from_millis(5);

/// The incoming half's ports: zenoh calls it from its own threads.
type InSvc = ipc_threadsafe::Service;

/// What one side of a link counted.
#[derive(Debug, Default)]
pub struct Counters {
    /// Batches sent (zenoh puts).
    pub sent: AtomicU64,
    /// Records sent (samples and events, in those batches).
    pub records_sent: AtomicU64,
    /// Bytes sent (sequence numbers included).
    pub bytes_sent: AtomicU64,
    /// Batches received.
    pub received: AtomicU64,
    /// Bytes received (sequence numbers included).
    pub bytes_received: AtomicU64,
    /// Batches the incoming stream skipped (by sequence number).
    pub gaps: AtomicU64,
    /// Received records longer than their type or of no route, and batches
    /// cut short (dropped).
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
            send(wire::trimmed(wire::bytes_of(s.payload())))?;
        }
        Ok(())
    }
}

/// A relayed service's publisher, any message type.
trait Sink: Send + Sync {
    /// Publishes a message; false when it is longer than the type.
    fn write(&self, body: &[u8]) -> Result<bool>;
    /// Delivers the history to subscribers that came since.
    fn update_connections(&self);
    /// The publisher's id (its own samples do not go back).
    fn id(&self) -> u128;
}

struct Pub<T: Debug + ZeroCopySend + Copy + 'static>(Publisher<InSvc, T, ()>);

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

fn sink(ipc: &RunIpc, node: &Node<InSvc>, r: &crate::route::SampleRoute) -> Result<Box<dyn Sink>> {
    imarl_ipc::with_wire_type!(r.kind, T => {
        let s: Box<dyn Sink> = Box::new(Pub::<T>(ipc::publisher_in::<InSvc, T>(ipc, node, &r.topic, r.qos)?));
        Ok(s)
    })
}

/// The zenoh keys of one side of a link: where its batches go, where the
/// other side's come from.
#[derive(Debug, Clone)]
pub struct Stream {
    /// The key this side puts on.
    pub out: String,
    /// The key this side subscribes to.
    pub into: String,
}

/// The incoming half: the local ports a batch is written into, by zenoh's
/// subscriber callback.
struct Inbound {
    sinks: Vec<Box<dyn Sink>>,
    notifiers: Vec<Notifier<InSvc>>,
    events: Vec<String>,
    counters: Arc<Counters>,
    /// Held for a whole batch: batches are written one at a time, in the
    /// order they came.
    state: Mutex<InState>,
    /// Set once a batch could not be written: this half has stopped.
    failed: AtomicBool,
}

#[derive(Default)]
struct InState {
    gaps: GapCounter,
    /// Why this half stopped.
    error: Option<anyhow::Error>,
}

impl Inbound {
    fn new(
        ipc: &RunIpc,
        node: &Node<InSvc>,
        routes: &Routes,
        counters: Arc<Counters>,
    ) -> Result<Self> {
        let sinks = routes
            .samples
            .iter()
            .map(|r| sink(ipc, node, r))
            .collect::<Result<Vec<_>>>()?;
        let notifiers = routes
            .events
            .iter()
            .map(|e| ipc::notifier(ipc, node, e))
            .collect::<Result<Vec<_>>>()?;
        Ok(Inbound {
            sinks,
            notifiers,
            events: routes.events.clone(),
            counters,
            state: Mutex::new(InState::default()),
            failed: AtomicBool::new(false),
        })
    }

    /// Takes one batch from the other side. After a failure, nothing more
    /// (as a stopped reader would).
    fn take(&self, bytes: &[u8]) {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if state.error.is_some() {
            return;
        }
        if let Err(e) = self.write(&mut state.gaps, bytes) {
            state.error = Some(e);
            self.failed.store(true, Ordering::Relaxed);
        }
    }

    fn write(&self, gaps: &mut GapCounter, bytes: &[u8]) -> Result<()> {
        let counters = &self.counters;
        counters.received.fetch_add(1, Ordering::Relaxed);
        counters
            .bytes_received
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        let Some((seq, records)) = wire::unbatch(bytes) else {
            counters.malformed.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        };
        gaps.see(seq);
        counters.gaps.store(gaps.gaps, Ordering::Relaxed);
        for (index, body) in records {
            let index = usize::from(index);
            if let Some(sink) = self.sinks.get(index) {
                if !sink.write(body)? {
                    counters.malformed.fetch_add(1, Ordering::Relaxed);
                }
            } else if let Some(notifier) = self.notifiers.get(index - self.sinks.len()) {
                notifier
                    .notify()
                    .with_context(|| format!("notify {}", self.events[index - self.sinks.len()]))?;
            } else {
                // A service that does not cross this way: not ours to write.
                counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }

    /// Late subscribers (a restarted agent) get their history.
    fn update_connections(&self) {
        self.sinks.iter().for_each(|s| s.update_connections());
    }
}

/// One side of a running link.
pub struct Pump {
    stop: Arc<AtomicBool>,
    outbound: Option<JoinHandle<Result<()>>>,
    subscriber: Option<zenoh::pubsub::Subscriber<()>>,
    inbound: Arc<Inbound>,
    _node: Node<InSvc>,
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
        stream: &Stream,
        outgoing: Routes,
        incoming: Routes,
        name: &str,
    ) -> Result<Pump> {
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Counters::default());
        let node = ipc.node_of::<InSvc>(&format!("{name}-in"))?;
        let inbound = Arc::new(Inbound::new(ipc, &node, &incoming, counters.clone())?);
        let key = &stream.into;
        let subscriber = {
            let inbound = inbound.clone();
            session
                .declare_subscriber(key)
                .allowed_origin(Locality::Remote)
                .callback(move |sample| inbound.take(&sample.payload().to_bytes()))
                .wait()
                .with_zenoh_context(|| format!("cannot subscribe to {key}"))?
        };
        let skip: Vec<u128> = inbound.sinks.iter().map(|s| s.id()).collect();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<()>>();
        let outbound = {
            let (session, ipc, key) = (session.clone(), ipc.clone(), stream.out.clone());
            let (stop, counters, inbound) = (stop.clone(), counters.clone(), inbound.clone());
            let node_name = format!("{name}-out");
            std::thread::Builder::new()
                .name(node_name.clone())
                .spawn(move || {
                    let out = Out {
                        key: &key,
                        routes: &outgoing,
                        skip: &skip,
                        stop: &stop,
                        counters: &counters,
                        inbound: &inbound,
                    };
                    out.run(&session, &ipc, &node_name, ready_tx)
                })?
        };
        let pump = Pump {
            stop,
            outbound: Some(outbound),
            subscriber: Some(subscriber),
            inbound,
            _node: node,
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
        !self.inbound.failed.load(Ordering::Relaxed)
            && self.outbound.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops both halves (the outgoing one forwards what it holds first).
    pub fn stop(mut self) -> Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        let mut first = Ok(());
        if let Some(subscriber) = self.subscriber.take() {
            if let Err(e) = subscriber.undeclare().wait() {
                first =
                    Err(anyhow::Error::from_boxed(e)
                        .context("cannot undeclare the relay's subscriber"));
            }
        }
        let taken = self
            .inbound
            .state
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .error
            .take();
        if let Some(e) = taken {
            first = Err(e.context("the relay's incoming half stopped"));
        }
        if let Some(t) = self.outbound.take() {
            let r = t
                .join()
                .map_err(|_| anyhow!("the relay's outgoing thread panicked"))
                .and_then(|r| r);
            if first.is_ok() {
                first = r;
            }
        }
        // What a profile of the link starts from: puts per record.
        let c = &self.counters;
        tracing::debug!(
            batches_sent = c.sent.load(Ordering::Relaxed),
            records_sent = c.records_sent.load(Ordering::Relaxed),
            bytes_sent = c.bytes_sent.load(Ordering::Relaxed),
            batches_received = c.received.load(Ordering::Relaxed),
            "relay stopped"
        );
        first
    }
}

impl Drop for Pump {
    fn drop(&mut self) {
        // A pump dropped unstopped (a failed start) still ends its thread.
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The outgoing half, in its own thread.
struct Out<'a> {
    key: &'a str,
    routes: &'a Routes,
    skip: &'a [u128],
    stop: &'a AtomicBool,
    counters: &'a Counters,
    inbound: &'a Inbound,
}

impl Out<'_> {
    /// Puts one batch; returns the next sequence number.
    fn send(&self, publisher: &zenoh::pubsub::Publisher<'_>, batch: Batch) -> Result<u64> {
        let next = batch.seq() + 1;
        let c = self.counters;
        c.sent.fetch_add(1, Ordering::Relaxed);
        c.records_sent
            .fetch_add(batch.records() as u64, Ordering::Relaxed);
        c.bytes_sent
            .fetch_add(batch.byte_len() as u64, Ordering::Relaxed);
        publisher
            .put(batch.into_bytes())
            .wait()
            .with_zenoh_context(|| format!("relay put on {}", self.key))?;
        Ok(next)
    }

    /// Makes the ports, says so on `ready` (or why not), then relays until
    /// stopped.
    fn run(
        &self,
        session: &Session,
        ipc: &RunIpc,
        name: &str,
        ready: mpsc::Sender<Result<()>>,
    ) -> Result<()> {
        let setup = || -> Result<_> {
            let node = ipc.node(name)?;
            let mut sources = Vec::new();
            for r in &self.routes.samples {
                sources.push(source(ipc, &node, r)?);
            }
            let mut events: Vec<Listener<Svc>> = Vec::new();
            for e in &self.routes.events {
                events.push(ipc::listener(ipc, &node, e)?);
            }
            let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
            // Express: a batch is a whole drain already, so zenoh sends it at
            // once instead of holding it for more.
            let publisher = session
                .declare_publisher(self.key.to_string())
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .with_zenoh_context(|| format!("cannot declare {}", self.key))?;
            Ok((node, sources, events, waitset, publisher))
        };
        let (_node, sources, events, waitset, publisher) = match setup() {
            Ok(ports) => ports,
            Err(e) => {
                // The starter reports it; this thread has nothing more to say.
                ready.send(Err(e)).ok();
                return Ok(());
            }
        };
        let mut guards = Vec::new();
        for listener in &events {
            guards.push(
                waitset
                    .attach_notification(listener)
                    .context("waitset attach")?,
            );
        }
        ready.send(Ok(())).ok();
        let mut seq = 0u64;
        let mut connected_at = Instant::now();
        loop {
            let stopping = self.stop.load(Ordering::Relaxed);
            if !stopping {
                // A termination signal is the supervisor's to handle: it stops us.
                waitset
                    .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, IDLE)
                    .context("waitset")?;
            }
            if connected_at.elapsed() >= IDLE {
                self.inbound.update_connections();
                connected_at = Instant::now();
            }
            // Events first, then samples: every sample published before a wake
            // collected here is in its subscriber now, and goes in the batch
            // before it.
            let fired: Vec<bool> = events
                .iter()
                .map(|l| l.try_wait(|_| {}).map(|n| n > 0).unwrap_or(false))
                .collect();
            let mut batch = Batch::new(seq);
            for (index, source) in sources.iter().enumerate() {
                source.drain(self.skip, &mut |body| {
                    batch.push(index as u16, body);
                    if batch.full() {
                        // Samples before events: a batch sent early has no wake in it.
                        seq = self.send(
                            &publisher,
                            std::mem::replace(&mut batch, Batch::new(seq + 1)),
                        )?;
                    }
                    Ok(())
                })?;
            }
            for (index, fired) in fired.into_iter().enumerate() {
                if fired {
                    batch.push((sources.len() + index) as u16, &[]);
                }
            }
            if batch.records() > 0 {
                seq = self.send(&publisher, batch)?;
            }
            if stopping {
                break;
            }
        }
        drop(guards);
        Ok(())
    }
}
