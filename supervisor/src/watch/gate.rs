//! Back-pressure from the recorder to the simulator of a recorded run.
//!
//! The recorder of `--record` runs at idle priority: it only gets CPU the run
//! leaves free, instead of being a fourth busy process on two cores. Alone,
//! that would lose samples whenever the run keeps both cores busy for long.
//! So after each complete drain the recorder publishes the newest frame it
//! wrote ([`RecorderProgress`]), and the simulator, every [`CHECK_EVERY`]
//! ticks, naps while it is more than [`LAG`] ticks ahead. Every buffer the
//! recorder reads holds more than that lead (`ipc::RECORD_BUFFER`), so
//! nothing is overwritten before the recorder has read it. The simulator
//! waits on nothing but a short sleep (the recorder wakes nobody); an
//! unrecorded run has no gate.

use crate::ipc::{self, qos, RunIpc, Svc};
use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use imarl_schemas::{services, RecorderProgress};
use std::time::{Duration, Instant};
use tracing::warn;

/// The most ticks the simulator runs ahead of the recorder's last drain.
pub const LAG: u64 = 448;
/// The simulator looks at the recorder's progress every this many ticks.
pub const CHECK_EVERY: u64 = 16;
/// One nap of a held-back simulator.
const NAP: Duration = Duration::from_micros(200);
/// A recorder that makes no progress for this long is taken for gone.
const GIVE_UP: Duration = Duration::from_secs(5);

/// The simulator's side: holds it back while the recorder lags.
pub struct Gate {
    progress: Subscriber<Svc, RecorderProgress, ()>,
    latest: Option<RecorderProgress>,
    /// The epoch and first tick this simulator published: what counts as
    /// written before the recorder reports a frame of the epoch.
    start: Option<(u32, u64)>,
    given_up: bool,
    /// Times the simulator was held back, and for how long in all.
    pub holds: u64,
    /// See [`Gate::holds`].
    pub held: Duration,
}

impl Gate {
    /// The gate of a recorded run; `None` for a run nobody records.
    pub fn open(ipc: &RunIpc, node: &Node<Svc>) -> Result<Option<Gate>> {
        if !ipc.recorded {
            return Ok(None);
        }
        let progress = ipc::subscriber(
            ipc,
            node,
            services::RECORDER_PROGRESS,
            qos::recorder_progress(),
        )?;
        Ok(Some(Gate {
            progress,
            latest: None,
            start: None,
            given_up: false,
            holds: 0,
            held: Duration::ZERO,
        }))
    }

    /// Before publishing `tick` of `epoch`: naps while the recorder is more
    /// than [`LAG`] ticks behind (at most [`GIVE_UP`] without progress).
    pub fn hold(&mut self, epoch: u32, tick: u64) -> Result<()> {
        if self.start.is_none_or(|(e, _)| e != epoch) {
            self.start = Some((epoch, tick));
        }
        if self.given_up || !tick.is_multiple_of(CHECK_EVERY) {
            return Ok(());
        }
        let lead = self.lead(epoch, tick)?;
        if lead <= LAG {
            return Ok(());
        }
        let began = Instant::now();
        let mut last_progress = (began, lead);
        self.holds += 1;
        loop {
            std::thread::sleep(NAP);
            let lead = self.lead(epoch, tick)?;
            if lead <= LAG {
                break;
            }
            if lead < last_progress.1 {
                last_progress = (Instant::now(), lead);
            } else if last_progress.0.elapsed() > GIVE_UP {
                warn!(
                    tick,
                    lead, "the recorder made no progress for 5 s: no longer waiting for it"
                );
                self.given_up = true;
                break;
            }
        }
        self.held += began.elapsed();
        Ok(())
    }

    /// Ticks between `tick` and the newest frame the recorder has written.
    fn lead(&mut self, epoch: u32, tick: u64) -> Result<u64> {
        while let Some(sample) = self.progress.receive().map_err(|e| anyhow!("{e:?}"))? {
            self.latest = Some(*sample.payload());
        }
        let written = match (self.latest, self.start) {
            (Some(p), _) if p.epoch == epoch => p.tick,
            (_, Some((_, first))) => first,
            (_, None) => tick,
        };
        Ok(tick.saturating_sub(written))
    }
}

/// The recorder's side: says how far it has written.
pub struct ProgressPort {
    publisher: Publisher<Svc, RecorderProgress, ()>,
    last: Option<(u32, u64)>,
}

impl ProgressPort {
    /// A publisher on the run's progress service.
    pub fn open(ipc: &RunIpc, node: &Node<Svc>) -> Result<ProgressPort> {
        let publisher = ipc::publisher(
            ipc,
            node,
            services::RECORDER_PROGRESS,
            qos::recorder_progress(),
        )?;
        Ok(ProgressPort {
            publisher,
            last: None,
        })
    }

    /// Publishes `(epoch, tick)` of the newest frame written, when it moved.
    pub fn publish(&mut self, written: Option<(u32, u64)>) -> Result<()> {
        let Some((epoch, tick)) = written else {
            return Ok(());
        };
        if self.last == Some((epoch, tick)) {
            return Ok(());
        }
        self.last = Some((epoch, tick));
        self.publisher
            .send_copy(RecorderProgress {
                epoch,
                reserved: 0,
                tick,
            })
            .map_err(|e| anyhow!("recorder progress: {e:?}"))?;
        Ok(())
    }
}
