//! imarl's iceoryx2 plumbing, shared by every process of a run: the run's
//! isolated config (own prefix and root), nodes, services opened with the
//! run's quality of service and the schema version as a required attribute,
//! the one table of a run's channels, the janitor of dead processes'
//! half-made files, and what a run leaves behind.
//!
//! Knows the run core only for a run's isolation; it may not use the process
//! shells, the view, plotting or recording (they depend on it).
#![warn(missing_docs)]

pub mod channels;
pub mod janitor;
pub mod lifeline;
mod logging;
pub mod resources;

pub use logging::init_process;

use anyhow::{Context, Result};
use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{DegradationAction, DegradationCause, DegradationInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
pub use imarl_core::isolation::RunIpc;
use imarl_schemas::{services, SCHEMA_VERSION};
use std::fmt::Debug;
use std::sync::atomic::{AtomicU64, Ordering};

/// Frames, cameras and shared batches a subscriber keeps: more than the belief
/// window, so nothing inside the window is ever overwritten (older samples are,
/// harmlessly: safe overflow drops the oldest).
pub const WINDOW_BUFFER: usize = 24;
/// Policy updates an agent keeps unread; the simulator calls a sleeper to catch
/// up at half of it, so none is ever lost.
pub use imarl_core::town::UPDATE_BUFFER;
/// Policy updates the supervisor's replica keeps between two drains.
pub const REPLICA_BUFFER: usize = 1024;
/// Calls an agent keeps unread.
pub const CALL_BUFFER: usize = 16;
/// Reports the simulator keeps unread (one per robot per tick at most).
pub const REPORT_BUFFER: usize = 256;
/// Tapes a recorder keeps unread (`watch::tape`): 16 ticks each in lockstep,
/// and the simulator of a recorded run stays `watch::gate::TAPE_LAG` tapes
/// ahead at most.
pub const TAPE_BUFFER: usize = 256;
/// Departed publishers whose unread samples a subscriber still delivers.
pub const EXPIRED_CONNECTIONS: usize = 16;
/// How long a process waits for another to finish creating a resource they
/// share (a service, a port's connection or data segment). iceoryx2's 1 s
/// default is shorter than a live process can be descheduled on a loaded
/// machine, and a connection that timed out is never tried again (the port
/// connects to each peer once, when it appears): its messages would never
/// arrive, with one warning. A creator that died stays half-made, and the
/// janitor removes what it left after about a second.
pub const CREATION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// Connections to peers this process's ports could not establish. iceoryx2
/// connects a port to each peer once, when the peer appears; one that fails
/// is not tried again, so its messages never arrive. Counted so that what
/// depends on every message (a recording) can say so instead of going on.
static FAILED_CONNECTIONS: AtomicU64 = AtomicU64::new(0);

/// The degradation handler of every port of a run: counts failed connections
/// ([`connection_failures`]) and lets iceoryx2 warn.
pub fn on_degradation(cause: DegradationCause, _: &DegradationInfo) -> DegradationAction {
    if matches!(cause, DegradationCause::FailedToEstablishConnection) {
        FAILED_CONNECTIONS.fetch_add(1, Ordering::Relaxed);
    }
    DegradationAction::Warn
}

/// Connections this process's ports failed to establish so far.
pub fn connection_failures() -> u64 {
    FAILED_CONNECTIONS.load(Ordering::Relaxed)
}

/// Samples a recorder's subscriber keeps on every service of a recorded run
/// it subscribes to (what the simulator publishes reaches it on tapes,
/// [`TAPE_BUFFER`]). Each publisher sends at most one message a tick (a
/// report or a policy update per decision, a batch per sync), so twice the
/// simulator's lead over the recorder (`watch::gate`) is room to spare.
/// Costs shared memory: subscribers × this × sample size per service, only
/// in recorded runs.
pub const RECORD_BUFFER: usize = 1024;

/// Ports come in sets of this service type.
pub type Svc = ipc::Service;

/// The iceoryx2 side of a run's isolation: its config and nodes.
pub trait Isolation {
    /// The iceoryx2 config of this run.
    fn config(&self) -> Result<Config>;
    /// A node of this run, named for logs (`sim`, `agent-2`, `supervisor`).
    fn node(&self, name: &str) -> Result<Node<Svc>> {
        self.node_of::<Svc>(name)
    }
    /// A node of this run whose ports are of service type `S`: the relay's
    /// incoming half writes from zenoh's threads, so its ports are
    /// `ipc_threadsafe` (the same shared memory as [`Svc`]'s, other locks).
    fn node_of<S: Service>(&self, name: &str) -> Result<Node<S>>;
    /// Nodes at most on any service: every robot, the simulator, the
    /// supervisor, and a few viewers or recorders.
    fn max_nodes(&self) -> usize;
}

impl Isolation for RunIpc {
    fn config(&self) -> Result<Config> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .with_context(|| format!("invalid iceoryx2 prefix {:?}", self.prefix))?;
        let mut root = self.root.to_string_lossy().into_owned();
        if !root.ends_with('/') {
            root.push('/');
        }
        let path = Path::new(root.as_bytes())
            .with_context(|| format!("invalid iceoryx2 root {root:?}"))?;
        config.global.set_root_path(&path);
        // One process (the supervisor) cleans dead nodes; children do not race
        // it on creation (iceoryx2 issue #1880), nor each other on exit: at a
        // run's end every process leaves at once, and cleanups of each other's
        // half-removed nodes race with the last owner removing a service (the
        // likely source of a rare "static storage was already removed" under
        // load). The run's end removes whatever is left.
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        config.global.creation_timeout = CREATION_TIMEOUT;
        // A subscriber keeps the unread samples of this many departed
        // publishers (iceoryx2's default, 128, costs every subscriber 0.46 MB
        // of slot map, most of an agent's heap; a run sees a few departures
        // between two reads at most: a killed agent or simulator).
        config
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = EXPIRED_CONNECTIONS;
        Ok(config)
    }

    fn node_of<S: Service>(&self, name: &str) -> Result<Node<S>> {
        let config = self.config()?;
        std::fs::create_dir_all(&self.root)
            .with_context(|| format!("cannot create iceoryx2 root {}", self.root.display()))?;
        NodeBuilder::new()
            .name(&NodeName::new(name).with_context(|| format!("node name {name}"))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>()
            .with_context(|| format!("cannot create iceoryx2 node {name}"))
    }

    fn max_nodes(&self) -> usize {
        self.robots + 8
    }
}

/// The schema attribute every service of a run carries and requires.
fn schema_verifier() -> Result<AttributeVerifier> {
    let key = AttributeKey::try_from(services::SCHEMA_ATTRIBUTE).context("attribute key")?;
    let value =
        AttributeValue::try_from(SCHEMA_VERSION.to_string().as_str()).context("attribute value")?;
    AttributeVerifier::new()
        .require(&key, &value)
        .context("attribute")
}

/// Quality of service of one publish-subscribe service.
#[derive(Debug, Clone, Copy)]
pub struct Qos {
    /// Samples each subscriber keeps.
    pub buffer: usize,
    /// Samples a late subscriber receives at once.
    pub history: usize,
    /// Publishers at most.
    pub publishers: usize,
    /// Subscribers at most.
    pub subscribers: usize,
}

/// The subscriber buffer a service of the run allows at most: its QoS
/// buffer, or in a recorded run, on a service the recorder subscribes to,
/// the recorder's [`RECORD_BUFFER`] (frames, cameras and truth reach it on
/// tapes instead, `watch::tape`).
pub fn max_buffer(ipc: &RunIpc, name: &str, qos: Qos) -> usize {
    // The recorder subscribes to the run's channels that are not taped.
    let recorder_reads = crate::channels::Kind::of_topic(name).is_some_and(|k| !k.taped());
    if ipc.recorded && recorder_reads {
        qos.buffer.max(RECORD_BUFFER)
    } else {
        qos.buffer
    }
}

/// A publish-subscribe service of the run, opened or created.
pub fn pubsub<T: Debug + ZeroCopySend + 'static>(
    ipc: &RunIpc,
    node: &Node<Svc>,
    name: &str,
    qos: Qos,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>> {
    pubsub_in::<Svc, T>(ipc, node, name, qos)
}

/// [`pubsub`] for ports of any service type `S` (see [`Isolation::node_of`]).
pub fn pubsub_in<S: Service, T: Debug + ZeroCopySend + 'static>(
    ipc: &RunIpc,
    node: &Node<S>,
    name: &str,
    qos: Qos,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>> {
    let service_name = ServiceName::new(name).with_context(|| format!("service name {name}"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(max_buffer(ipc, name, qos))
        .history_size(qos.history)
        .max_publishers(qos.publishers)
        .max_subscribers(qos.subscribers)
        .max_nodes(ipc.max_nodes())
        .open_or_create_with_attributes(&schema_verifier()?)
        .with_context(|| format!("cannot open service {name} (schema {SCHEMA_VERSION})"))
}

/// An event service of the run, opened or created.
pub fn event<S: Service>(
    ipc: &RunIpc,
    node: &Node<S>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>> {
    let service_name = ServiceName::new(name).with_context(|| format!("service name {name}"))?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(ipc.max_nodes())
        .max_listeners(4)
        .max_nodes(ipc.max_nodes())
        .open_or_create_with_attributes(&schema_verifier()?)
        .with_context(|| format!("cannot open event service {name}"))
}

/// A publisher on a run's service.
pub fn publisher<T: Debug + ZeroCopySend + 'static>(
    ipc: &RunIpc,
    node: &Node<Svc>,
    name: &str,
    qos: Qos,
) -> Result<Publisher<Svc, T, ()>> {
    publisher_in::<Svc, T>(ipc, node, name, qos)
}

/// [`publisher`] for ports of any service type `S`.
pub fn publisher_in<S: Service, T: Debug + ZeroCopySend + 'static>(
    ipc: &RunIpc,
    node: &Node<S>,
    name: &str,
    qos: Qos,
) -> Result<Publisher<S, T, ()>> {
    pubsub_in::<S, T>(ipc, node, name, qos)?
        .publisher_builder()
        .set_degradation_handler(on_degradation)
        .max_loaned_samples(2)
        .create()
        .with_context(|| format!("cannot create publisher on {name}"))
}

/// A subscriber on a run's service.
pub fn subscriber<T: Debug + ZeroCopySend + 'static>(
    ipc: &RunIpc,
    node: &Node<Svc>,
    name: &str,
    qos: Qos,
) -> Result<Subscriber<Svc, T, ()>> {
    pubsub::<T>(ipc, node, name, qos)?
        .subscriber_builder()
        .set_degradation_handler(on_degradation)
        .buffer_size(qos.buffer)
        .create()
        .with_context(|| format!("cannot create subscriber on {name}"))
}

/// A notifier on a run's event service.
pub fn notifier<S: Service>(ipc: &RunIpc, node: &Node<S>, name: &str) -> Result<Notifier<S>> {
    event(ipc, node, name)?
        .notifier_builder()
        .create()
        .with_context(|| format!("cannot create notifier on {name}"))
}

/// A listener on a run's event service.
pub fn listener(ipc: &RunIpc, node: &Node<Svc>, name: &str) -> Result<Listener<Svc>> {
    event(ipc, node, name)?
        .listener_builder()
        .create()
        .with_context(|| format!("cannot create listener on {name}"))
}

/// Quality of service of each service of a run.
pub mod qos {
    use super::*;

    /// The viewers' ground truth ([`services::TRUTH`], EVALUATION SIDE):
    /// the latest tick for a late viewer.
    pub fn truth() -> Qos {
        Qos {
            buffer: WINDOW_BUFFER,
            history: 1,
            publishers: 2,
            subscribers: 6,
        }
    }
    /// World frames: one publisher (the simulator), history = the window so a
    /// restarted agent rebuilds its beliefs at once.
    pub fn frame(robots: usize) -> Qos {
        Qos {
            buffer: WINDOW_BUFFER,
            history: WINDOW_BUFFER,
            publishers: 2,
            subscribers: robots + 6,
        }
    }
    /// One robot's camera.
    pub fn camera() -> Qos {
        Qos {
            buffer: WINDOW_BUFFER,
            history: WINDOW_BUFFER,
            publishers: 2,
            subscribers: 6,
        }
    }
    /// Calls to one agent.
    pub fn call() -> Qos {
        Qos {
            buffer: CALL_BUFFER,
            history: 0,
            publishers: 2,
            subscribers: 6,
        }
    }
    /// Reports to the simulator.
    pub fn report(robots: usize) -> Qos {
        Qos {
            buffer: REPORT_BUFFER,
            // An agent's JOIN reaches a simulator that subscribes after it.
            history: 4,
            publishers: robots + 4,
            subscribers: 6,
        }
    }
    /// Shared sightings.
    pub fn sightings(robots: usize) -> Qos {
        Qos {
            buffer: WINDOW_BUFFER,
            history: 2,
            publishers: robots + 4,
            subscribers: robots + 6,
        }
    }
    /// Policy updates: the replica in the supervisor needs the deepest buffer.
    pub fn policy_update(robots: usize) -> Qos {
        Qos {
            buffer: REPLICA_BUFFER,
            // A restarted agent gets the updates its snapshot may not hold yet.
            history: 64,
            publishers: robots + 4,
            subscribers: robots + 6,
        }
    }
    /// Policy snapshot (history 1).
    pub fn policy_snapshot(robots: usize) -> Qos {
        Qos {
            buffer: 2,
            history: 1,
            publishers: 2,
            subscribers: robots + 6,
        }
    }
    /// Control messages to the simulator: the supervisor's, and on a run
    /// with robots on other hosts one relay per host (at most one a robot).
    pub fn control(robots: usize) -> Qos {
        Qos {
            buffer: 64,
            history: 0,
            publishers: robots + 2,
            subscribers: 6,
        }
    }
    /// Tapes (no history: a recorder records from when it joins): the
    /// simulator (and a restarted one), a recorder and one more.
    pub fn tape() -> Qos {
        Qos {
            buffer: TAPE_BUFFER,
            history: 0,
            publishers: 2,
            subscribers: 3,
        }
    }
    /// The recorder's progress (history 1): one recorder, the simulator and viewers.
    pub fn recorder_progress() -> Qos {
        Qos {
            buffer: 2,
            history: 1,
            publishers: 2,
            subscribers: 4,
        }
    }
    /// Simulator status (history 1).
    pub fn status(robots: usize) -> Qos {
        Qos {
            buffer: 4,
            history: 1,
            publishers: 2,
            subscribers: robots + 6,
        }
    }
}

/// Sleeps on `waitset` until an event, a termination request or `timeout`,
/// then consumes the listener's pending events (left unconsumed, they would
/// wake the next wait at once).
pub fn sleep_on(
    waitset: &WaitSet<Svc>,
    listener: &Listener<Svc>,
    timeout: std::time::Duration,
) -> Result<iceoryx2::waitset::WaitSetRunResult> {
    let result = waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        .context("waitset")?;
    listener.try_wait(|_| {}).ok();
    Ok(result)
}
