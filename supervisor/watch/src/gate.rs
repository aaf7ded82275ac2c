//! Back-pressure from the recorder to the simulator of a recorded run.
//!
//! The recorder of `--record` runs at idle priority: it only gets CPU the run
//! leaves free, instead of being a fourth busy process on two cores. Alone,
//! that would lose samples whenever the run keeps both cores busy for long.
//! So after each complete drain the recorder publishes the newest frame it
//! wrote and the tapes it read ([`RecorderProgress`]), and the simulator,
//! every [`CHECK_EVERY`] ticks, naps while it is more than [`LAG`] ticks or
//! [`TAPE_LAG`] tapes ahead. Every buffer the recorder reads holds more than
//! that lead (`ipc::RECORD_BUFFER`, `ipc::TAPE_BUFFER`), so nothing is
//! overwritten before the recorder has read it. The simulator
//! waits on nothing but a short sleep (the recorder wakes nobody); an
//! unrecorded run has no gate.
//!
//! The simulator waits for a live recorder however long it takes: on a
//! machine whose cores are busy with other work an idle-priority recorder
//! gets almost no CPU, and a run that went on without it would lose messages
//! (a recording must hold every message, or say loudly that it does not).
//! Only a recorder that is gone is given up: the run goes on, and the
//! supervisor fails the run's recording ([`super::record::around`]).

use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use imarl_ipc::lifeline::process_alive;
use imarl_ipc::{self as ipc, qos, RunIpc, Svc};
use imarl_schemas::{services, RecorderProgress};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// The most ticks the simulator runs ahead of the recorder's last drain.
pub const LAG: u64 = 448;
/// The most tapes the simulator sends ahead of the recorder's last drain
/// (half of `ipc::TAPE_BUFFER`; at 16 ticks a tape, [`LAG`] is 28).
pub const TAPE_LAG: u64 = 128;
/// The simulator looks at the recorder's progress every this many ticks.
pub const CHECK_EVERY: u64 = 16;
/// One nap of a held-back simulator.
const NAP: Duration = Duration::from_micros(200);
/// A recorder that made no progress for this long is checked for life.
const PROBE: Duration = Duration::from_secs(1);
/// A held simulator says it still waits this often.
const REMIND: Duration = Duration::from_secs(10);

/// The simulator's side: holds it back while the recorder lags.
pub struct Gate {
    progress: Subscriber<Svc, RecorderProgress, ()>,
    /// The recorder process; `None`: not known, wait for it forever.
    recorder: Option<u32>,
    latest: Option<RecorderProgress>,
    /// The epoch and first tick this simulator published: what counts as
    /// written before the recorder reports a frame of the epoch.
    start: Option<(u32, u64)>,
    /// The recorder died (or a connection failed): the simulator no longer
    /// waits for it.
    pub given_up: bool,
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
            recorder: ipc.recorder_pid,
            latest: None,
            start: None,
            given_up: false,
            holds: 0,
            held: Duration::ZERO,
        }))
    }

    /// Before publishing `tick` of `epoch`, with `tapes` tapes sent in this
    /// epoch: naps while the recorder is more than [`LAG`] ticks or
    /// [`TAPE_LAG`] tapes behind, for as long as the recorder lives.
    pub fn hold(&mut self, epoch: u32, tick: u64, tapes: u64) -> Result<()> {
        if self.start.is_none_or(|(e, _)| e != epoch) {
            self.start = Some((epoch, tick));
        }
        if !tick.is_multiple_of(CHECK_EVERY) {
            return Ok(());
        }
        self.wait_while_behind(epoch, tick, tapes, (LAG, TAPE_LAG))
    }

    /// Before the run's end is announced (tick `tick`, its tapes handed
    /// over): naps until the recorder has written every frame and read every
    /// tape, for as long as it lives. A short run never got [`LAG`] ahead,
    /// so an idle recorder on a busy machine may not have run at all yet;
    /// its drain now, while every process of the run still lives, connects
    /// it to every publisher (one that has left by then cannot be connected
    /// to, and its messages would be lost).
    pub fn settle(&mut self, epoch: u32, tick: u64, tapes: u64) -> Result<()> {
        self.wait_while_behind(epoch, tick, tapes, (0, 0))
    }

    fn wait_while_behind(
        &mut self,
        epoch: u32,
        tick: u64,
        tapes: u64,
        lag: (u64, u64),
    ) -> Result<()> {
        if self.given_up || !self.behind(epoch, tick, tapes, lag)? {
            return Ok(());
        }
        let began = Instant::now();
        let mut last_progress = (began, self.latest);
        let mut reminded = began;
        self.holds += 1;
        loop {
            std::thread::sleep(NAP);
            if !self.behind(epoch, tick, tapes, lag)? {
                break;
            }
            if self.latest != last_progress.1 {
                last_progress = (Instant::now(), self.latest);
            } else if last_progress.0.elapsed() > PROBE {
                last_progress.0 = Instant::now();
                if let Some(pid) = self.recorder.filter(|&pid| !process_alive(pid)) {
                    warn!(
                        tick,
                        pid, "the recorder died: the recording is incomplete, the run goes on"
                    );
                    self.given_up = true;
                    break;
                }
                // A port that failed to connect never will (`ipc::on_degradation`):
                // the recorder may never see what it waits for.
                if ipc::connection_failures() > 0 {
                    warn!(
                        tick,
                        "a connection of the simulator failed: no longer waiting for the recorder"
                    );
                    self.given_up = true;
                    break;
                }
            }
            if reminded.elapsed() > REMIND {
                reminded = Instant::now();
                info!(
                    tick,
                    waited_s = began.elapsed().as_secs(),
                    "waiting for the recorder (it gets little CPU on this busy machine; \
                     --record-priority normal gives it more)"
                );
            }
        }
        self.held += began.elapsed();
        Ok(())
    }

    /// Whether the recorder's newest written frame is more than `lag.0`
    /// ticks before `tick`, or its tapes more than `lag.1` behind `tapes`.
    fn behind(&mut self, epoch: u32, tick: u64, tapes: u64, lag: (u64, u64)) -> Result<bool> {
        while let Some(sample) = self.progress.receive().map_err(|e| anyhow!("{e:?}"))? {
            self.latest = Some(*sample.payload());
        }
        let (written, tapes_written) = match (self.latest, self.start) {
            (Some(p), _) if p.epoch == epoch => (p.tick, p.tapes),
            (_, Some((_, first))) => (first, 0),
            (_, None) => (tick, tapes),
        };
        Ok(tick.saturating_sub(written) > lag.0 || tapes.saturating_sub(tapes_written) > lag.1)
    }
}

/// The recorder's side: says how far it has written.
pub struct ProgressPort {
    publisher: Publisher<Svc, RecorderProgress, ()>,
    last: Option<(u32, u64, u64)>,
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

    /// Publishes `(epoch, tick)` of the newest frame written and the tapes
    /// of that epoch written, when they moved.
    pub fn publish(&mut self, written: Option<(u32, u64)>, tapes: u64) -> Result<()> {
        let Some((epoch, tick)) = written else {
            return Ok(());
        };
        if self.last == Some((epoch, tick, tapes)) {
            return Ok(());
        }
        self.last = Some((epoch, tick, tapes));
        self.publisher
            .send_copy(RecorderProgress {
                epoch,
                reserved: 0,
                tick,
                tapes,
            })
            .map_err(|e| anyhow!("recorder progress: {e:?}"))?;
        Ok(())
    }
}
