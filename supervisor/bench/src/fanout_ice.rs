//! `fanout8_us.iceoryx2`: one [`BigFrame`] (64 robots, 200 humans) published
//! once and delivered to 8 subscriber processes, each asleep on its own
//! event (as the runtime wakes each agent), until the last one has read it.
//! Each subscriber stamps the time it finished reading with the machine-wide
//! monotonic clock; the latency of a frame is the latest stamp minus the
//! publisher's stamp before it wrote the frame. Frames are spaced so every
//! subscriber is asleep again when the next one comes, and alternate with
//! the Unix-socket baseline's ([`crate::fanout_uds`]) so both see the same
//! machine.

use crate::clock::monotonic_ns;
use crate::frame::{BigFrame, READY, STOP};
use crate::peer::{BenchIpc, Peer, Role, PEER_IDLE};
use crate::Size;
use anyhow::{bail, Context, Result};
use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, Qos, Svc};
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// Subscriber processes.
pub const SUBSCRIBERS: usize = 8;
const FRAMES: &str = "bench/big-frame";
const READY_SERVICE: &str = "bench/big-ready";

fn wake(index: usize) -> String {
    format!("bench/big-wake-{index}")
}

fn frame_qos() -> Qos {
    Qos {
        buffer: 4,
        history: 0,
        publishers: 2,
        subscribers: SUBSCRIBERS + 2,
    }
}

fn ready_qos() -> Qos {
    Qos {
        buffer: 2 * SUBSCRIBERS,
        history: 0,
        publishers: SUBSCRIBERS + 2,
        subscribers: 2,
    }
}

/// What one fan-out measurement saw.
#[derive(Debug, Clone)]
pub struct Fanout {
    /// Per frame that every subscriber read: publish to last read, µs.
    pub latencies_us: Vec<f64>,
    /// Frames some subscriber never read.
    pub lost: usize,
    /// Per frame, the publisher's own time from its stamp until its last
    /// send or notify returned, µs.
    pub publish_us: Vec<f64>,
}

/// Frames sent by each transport and the pause before each frame.
pub fn frames_and_gap(size: Size) -> (usize, Duration) {
    (size.pick(300, 1000), Duration::from_millis(4))
}

/// The iceoryx2 side of the fan-out: a publisher, one notifier per
/// subscriber, and the 8 subscriber processes.
pub struct IceFanout {
    // Ports before the run they live in (fields drop in order).
    publisher: Publisher<Svc, BigFrame, ()>,
    notifiers: Vec<Notifier<Svc>>,
    _node: Node<Svc>,
    peers: Vec<Peer>,
    sent: Vec<u64>,
    publish_us: Vec<f64>,
    _run: BenchIpc,
}

impl IceFanout {
    /// Starts the subscribers and waits until every one is up. With
    /// `blocking`, each sleeps in its event listener's own wait instead of a
    /// WaitSet (one syscall less per wake-up; the runtime uses WaitSets).
    pub fn start(blocking: bool) -> Result<IceFanout> {
        let run = BenchIpc::fresh(if blocking { "fb" } else { "fo" }, SUBSCRIBERS)?;
        let ipc = &run.ipc;
        let node = ipc.node("bench-publisher")?;
        let publisher = ipc::publisher::<BigFrame>(ipc, &node, FRAMES, frame_qos())?;
        let ready = ipc::subscriber::<u64>(ipc, &node, READY_SERVICE, ready_qos())?;
        let mut peers = Vec::with_capacity(SUBSCRIBERS);
        for i in 0..SUBSCRIBERS {
            let index = i.to_string();
            let mut args = vec!["--id", &run.id, "--index", &index];
            if blocking {
                args.push("--blocking");
            }
            peers.push(Peer::spawn(Role::IceFanoutSub, &args)?);
        }
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut up = [false; SUBSCRIBERS];
        while !up.iter().all(|&u| u) {
            while let Some(s) = ready.receive().context("receive")? {
                if let Some(u) = up.get_mut(*s.payload() as usize) {
                    *u = true;
                }
            }
            for p in peers.iter_mut() {
                p.check_running()?;
            }
            if Instant::now() > deadline {
                bail!(
                    "only {} of {SUBSCRIBERS} subscribers came up",
                    up.iter().filter(|&&u| u).count()
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let notifiers = (0..SUBSCRIBERS)
            .map(|i| ipc::notifier(ipc, &node, &wake(i)))
            .collect::<Result<Vec<_>>>()?;
        publisher
            .update_connections()
            .context("update connections")?;
        Ok(IceFanout {
            publisher,
            notifiers,
            _node: node,
            peers,
            sent: Vec::new(),
            publish_us: Vec::new(),
            _run: run,
        })
    }

    /// Publishes frame `seq` in place and wakes every subscriber.
    pub fn publish(&mut self, seq: u64) -> Result<()> {
        let now = monotonic_ns();
        let mut sample = self.publisher.loan().context("loan")?;
        sample.payload_mut().fill(seq, now);
        sample.send().context("send")?;
        for w in &self.notifiers {
            w.notify().context("notify")?;
        }
        if seq != STOP {
            self.sent.push(now);
            self.publish_us
                .push(monotonic_ns().saturating_sub(now) as f64 / 1000.0);
        }
        Ok(())
    }

    /// Stops the subscribers and collects what they read.
    pub fn finish(mut self) -> Result<Fanout> {
        self.publish(STOP)?;
        let mut receipts = Vec::with_capacity(SUBSCRIBERS);
        for p in std::mem::take(&mut self.peers) {
            receipts.push(parse_receipts(&p.finish(Duration::from_secs(10))?)?);
        }
        let mut out = latencies(&self.sent, &receipts);
        out.publish_us = std::mem::take(&mut self.publish_us);
        Ok(out)
    }
}

/// One subscriber: sleeps on its event, reads each frame, stamps it; prints
/// `seq stamp_ns` lines at the end.
pub fn subscriber(id: &str, index: usize, blocking: bool) -> Result<()> {
    let ipc = BenchIpc::join(id, SUBSCRIBERS);
    let node = ipc.node(&format!("bench-subscriber-{index}"))?;
    let frames = ipc::subscriber::<BigFrame>(&ipc, &node, FRAMES, frame_qos())?;
    let ready = ipc::publisher::<u64>(&ipc, &node, READY_SERVICE, ready_qos())?;
    let listener = ipc::listener(&ipc, &node, &wake(index))?;
    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let _guard = waitset
        .attach_notification(&listener)
        .context("waitset attach")?;
    ready.send_copy(index as u64).context("send")?;
    let mut got: Vec<(u64, u64)> = Vec::with_capacity(2048);
    let mut heard = Instant::now();
    loop {
        if blocking {
            listener
                .timed_wait(|_| {}, Duration::from_secs(1))
                .context("listener")?;
        } else {
            let r = waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    Duration::from_secs(1),
                )
                .context("waitset")?;
            listener.try_wait(|_| {}).ok();
            if matches!(
                r,
                WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
            ) {
                bail!("interrupted");
            }
        }
        while let Some(s) = frames.receive().context("receive")? {
            let frame = s.payload();
            if frame.seq == STOP || frame.seq == READY {
                print_receipts(&got);
                return Ok(());
            }
            std::hint::black_box(frame.checksum());
            got.push((frame.seq, monotonic_ns()));
            heard = Instant::now();
        }
        if heard.elapsed() > PEER_IDLE {
            bail!("no frame for {PEER_IDLE:?}");
        }
    }
}

/// Prints `seq stamp_ns` lines.
pub fn print_receipts(got: &[(u64, u64)]) {
    let mut text = String::with_capacity(got.len() * 24);
    for (seq, ns) in got {
        writeln!(text, "{seq} {ns}").ok();
    }
    print!("{text}");
}

/// Parses what [`print_receipts`] printed.
pub fn parse_receipts(text: &str) -> Result<Vec<(u64, u64)>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (seq, ns) = l
                .split_once(' ')
                .with_context(|| format!("bad receipt line {l:?}"))?;
            Ok((seq.parse()?, ns.parse()?))
        })
        .collect()
}

/// Publish-to-last-read latency of every frame all subscribers read.
pub fn latencies(sent: &[u64], receipts: &[Vec<(u64, u64)>]) -> Fanout {
    let mut last = vec![Some(0u64); sent.len()];
    for r in receipts {
        let mut seen = vec![false; sent.len()];
        for &(seq, ns) in r {
            if let Some(s) = seen.get_mut(seq as usize) {
                *s = true;
                if let Some(Some(l)) = last.get_mut(seq as usize) {
                    *l = (*l).max(ns);
                }
            }
        }
        for (l, s) in last.iter_mut().zip(seen) {
            if !s {
                *l = None;
            }
        }
    }
    let mut out = Fanout {
        latencies_us: Vec::with_capacity(sent.len()),
        lost: 0,
        publish_us: Vec::new(),
    };
    for (sent, last) in sent.iter().zip(last) {
        match last {
            Some(l) => out
                .latencies_us
                .push(l.saturating_sub(*sent) as f64 / 1000.0),
            None => out.lost += 1,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_counts_when_every_subscriber_read_it_and_takes_the_last_read() {
        let sent = [1_000, 2_000, 3_000];
        let a = vec![(0, 1_500), (1, 2_100), (2, 3_900)];
        let b = vec![(0, 1_200), (2, 3_100)];
        let f = latencies(&sent, &[a, b]);
        assert_eq!(f.latencies_us, vec![0.5, 0.9]);
        assert_eq!(f.lost, 1);
        let text = "0 1500\n1 2100\n";
        assert_eq!(parse_receipts(text).unwrap(), vec![(0, 1_500), (1, 2_100)]);
        assert!(parse_receipts("x").is_err());
    }
}
