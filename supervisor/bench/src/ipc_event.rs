//! `ipc_one_way_us.iceoryx2_event`: a world frame to one subscriber that
//! sleeps on a WaitSet attached to an event listener. The publisher sends the
//! sample, then notifies; the peer answers the same way; one way is half the
//! round trip. This is how the runtime wakes an agent.

use crate::frame::{frame_checksum, full_frame, READY, STOP};
use crate::peer::{BenchIpc, Peer, Role, PEER_IDLE};
use anyhow::{bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, Qos, Svc};
use imarl_schemas::Frame;
use std::time::{Duration, Instant};

const PING: &str = "bench/ping";
const PONG: &str = "bench/pong";
const PING_EVENT: &str = "bench/ping-event";
const PONG_EVENT: &str = "bench/pong-event";
/// Processes on the measurement's services.
pub const PEERS: usize = 2;

/// The ping and pong services' quality of service.
pub fn qos() -> Qos {
    Qos {
        buffer: 4,
        history: 0,
        publishers: 2,
        subscribers: 2,
    }
}

/// `n` round trips (after a warm-up), in microseconds.
pub fn measure(n: usize) -> Result<Vec<f64>> {
    let run = BenchIpc::fresh("ev", PEERS)?;
    let ipc = &run.ipc;
    let node = ipc.node("bench-ping")?;
    let ping = ipc::publisher::<Frame>(ipc, &node, PING, qos())?;
    let pong = ipc::subscriber::<Frame>(ipc, &node, PONG, qos())?;
    let ping_event = ipc::notifier(ipc, &node, PING_EVENT)?;
    let pong_event = ipc::listener(ipc, &node, PONG_EVENT)?;
    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let _guard = waitset
        .attach_notification(&pong_event)
        .context("waitset attach")?;
    let mut peer = Peer::spawn(Role::IceEventPong, &["--id", &run.id])?;
    let mut wait = Waiter {
        waitset: &waitset,
        listener: &pong_event,
        subscriber: &pong,
    };
    wait.until(READY, Duration::from_secs(15), &mut peer)?;
    ping.update_connections().context("update connections")?;
    let warmup = 200;
    let mut rtt = Vec::with_capacity(n);
    for i in 0..(warmup + n) as u64 {
        let frame = full_frame(i);
        let start = Instant::now();
        ping.loan_uninit()
            .context("loan")?
            .write_payload(frame)
            .send()
            .context("send")?;
        ping_event.notify().context("notify")?;
        wait.until(i, Duration::from_secs(2), &mut peer)?;
        if i >= warmup as u64 {
            rtt.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    ping.send_copy(full_frame(STOP)).context("send")?;
    ping_event.notify().context("notify")?;
    peer.finish(Duration::from_secs(5))?;
    Ok(rtt)
}

/// Sleeps until the pong of a given tick arrives.
struct Waiter<'a> {
    waitset: &'a WaitSet<Svc>,
    listener: &'a Listener<Svc>,
    subscriber: &'a Subscriber<Svc, Frame, ()>,
}

impl Waiter<'_> {
    fn until(&mut self, tick: u64, timeout: Duration, peer: &mut Peer) -> Result<()> {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(s) = self.subscriber.receive().context("receive")? {
                if s.payload().tick == tick {
                    return Ok(());
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                peer.check_running()?;
                bail!("no answer for tick {tick} within {timeout:?}");
            }
            let r = self
                .waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    left.min(Duration::from_millis(200)),
                )
                .context("waitset")?;
            self.listener.try_wait(|_| {}).ok();
            if matches!(
                r,
                WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
            ) {
                bail!("interrupted");
            }
        }
    }
}

/// The peer: answers every ping with the same frame and a notification.
pub fn pong(id: &str) -> Result<()> {
    let ipc = BenchIpc::join(id, PEERS);
    let node = ipc.node("bench-pong")?;
    let ping = ipc::subscriber::<Frame>(&ipc, &node, PING, qos())?;
    let pong = ipc::publisher::<Frame>(&ipc, &node, PONG, qos())?;
    let ping_event = ipc::listener(&ipc, &node, PING_EVENT)?;
    let pong_event = ipc::notifier(&ipc, &node, PONG_EVENT)?;
    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let _guard = waitset
        .attach_notification(&ping_event)
        .context("waitset attach")?;
    pong.send_copy(full_frame(READY)).context("send")?;
    pong_event.notify().context("notify")?;
    let mut heard = Instant::now();
    loop {
        let r = waitset
            .wait_and_process_once_with_timeout(
                |_| CallbackProgression::Continue,
                Duration::from_secs(1),
            )
            .context("waitset")?;
        ping_event.try_wait(|_| {}).ok();
        if matches!(
            r,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            return Ok(());
        }
        while let Some(s) = ping.receive().context("receive")? {
            let frame = *s.payload();
            drop(s);
            if frame.tick == STOP {
                return Ok(());
            }
            std::hint::black_box(frame_checksum(&frame));
            pong.loan_uninit()
                .context("loan")?
                .write_payload(frame)
                .send()
                .context("send")?;
            pong_event.notify().context("notify")?;
            heard = Instant::now();
        }
        if heard.elapsed() > PEER_IDLE {
            bail!("no ping for {PEER_IDLE:?}");
        }
    }
}
