//! A robot host's side of the link: greets the run, and relays between the
//! host's own iceoryx2 domain, where its robots' agents run, and the run.

use crate::greeting::{self, Ask, Greeting};
use crate::keys::{self, RunKeys};
use crate::pump::Pump;
use crate::route::{routes, Direction};
use crate::zerror::ZenohContext as _;
use anyhow::{anyhow, Result};
use imarl_core::isolation::RunIpc;
use imarl_schemas::SCHEMA_VERSION;
use std::sync::atomic::Ordering;
use std::time::Duration;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// How long a host waits for the run's answers.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);

/// Why a greeting failed.
#[derive(Debug)]
pub enum GreetError {
    /// The run refused this host (its words), or speaks another schema.
    Refused(String),
    /// No run answered.
    NoAnswer(anyhow::Error),
}

/// Asks the run at the other end of `session` for its greeting.
pub fn greet(session: &Session, robots: &[usize]) -> Result<Greeting, GreetError> {
    let ask = Ask {
        schema_version: SCHEMA_VERSION,
        robots: robots.to_vec(),
    };
    let payload = serde_json::to_vec(&ask).map_err(|e| GreetError::NoAnswer(e.into()))?;
    let replies = session
        .get(keys::ANY_GREETING)
        .payload(payload)
        .timeout(ANSWER_TIMEOUT)
        .wait()
        .zenoh_context("cannot ask the run")
        .map_err(GreetError::NoAnswer)?;
    let reply = replies
        .recv()
        .with_zenoh_context(|| format!("no run answered within {} s", ANSWER_TIMEOUT.as_secs()))
        .map_err(GreetError::NoAnswer)?;
    match reply.result() {
        Ok(sample) => {
            greeting::check_answer(&sample.payload().to_bytes()).map_err(GreetError::Refused)
        }
        Err(e) => Err(GreetError::Refused(
            e.payload()
                .try_to_string()
                .map(|s| s.into_owned())
                .unwrap_or_else(|_| "the run refused this host".to_string()),
        )),
    }
}

/// A host's side of the link, running.
pub struct HostLink {
    pump: Pump,
    _token: LivelinessToken,
    link: Subscriber<FifoChannelHandler<Sample>>,
    gone: std::cell::Cell<bool>,
    /// The key of this host's leaving token.
    leaving: String,
}

impl HostLink {
    /// Relays for `robots` between the host's domain `ipc` and the run, and
    /// returns once the run relays for them too (its link token is there).
    pub fn start(
        session: &Session,
        greeting: &Greeting,
        ipc: &RunIpc,
        robots: &[usize],
    ) -> Result<HostLink> {
        let keys = RunKeys::new(&greeting.run_id);
        let n = greeting.spec.agents;
        // The incoming subscriber is declared before the token that makes
        // the run send: nothing it sends finds no one.
        let pump = Pump::start(
            session,
            ipc,
            &keys.host_stream(robots),
            routes(n, robots, Direction::ToRun),
            routes(n, robots, Direction::ToHost),
            "relay",
        )?;
        let mut sorted = robots.to_vec();
        sorted.sort_unstable();
        let link = session
            .liveliness()
            .declare_subscriber(keys.link(&sorted))
            .history(true)
            .wait()
            .zenoh_context("cannot watch the run")?;
        let token = session
            .liveliness()
            .declare_token(keys.host(&sorted))
            .wait()
            .zenoh_context("cannot declare this host")?;
        match link.recv_timeout(ANSWER_TIMEOUT) {
            Ok(Some(s)) if s.kind() == SampleKind::Put => {}
            _ => {
                pump.stop().ok();
                return Err(anyhow!(
                    "the run did not take robots {sorted:?} within {} s (another host may have them)",
                    ANSWER_TIMEOUT.as_secs()
                ));
            }
        }
        Ok(HostLink {
            pump,
            _token: token,
            link,
            gone: std::cell::Cell::new(false),
            leaving: keys.host_leaving(&sorted),
        })
    }

    /// Whether the run still relays for this host.
    pub fn run_alive(&self) -> bool {
        while let Ok(Some(s)) = self.link.try_recv() {
            self.gone.set(s.kind() == SampleKind::Delete);
        }
        !self.gone.get() && self.pump.running()
    }

    /// Messages the run→host stream skipped so far.
    pub fn gaps(&self) -> u64 {
        self.pump.counters.gaps.load(Ordering::Relaxed)
    }

    /// Stops relaying (forwarding what is held first).
    pub fn stop(self) -> Result<()> {
        self.pump.stop()
    }

    /// Stops relaying because this host's agents ended: first tells the run
    /// so (a token declared before this host's own goes), so that the run
    /// counts the going as a leave, not as robots lost.
    pub fn leave(self, session: &Session) -> Result<()> {
        let _leaving = session
            .liveliness()
            .declare_token(self.leaving.as_str())
            .wait()
            .zenoh_context("cannot say this host leaves")?;
        // The host's token goes with `self`, while the leaving one stands.
        self.stop()
    }
}
