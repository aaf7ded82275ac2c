//! `ipc_one_way_us.iceoryx2_poll`: the same ping-pong as
//! [`crate::ipc_event`] with no event and no sleep: both processes busy-poll
//! `receive()`, pinned to cores 0 and 1. Only this measurement pins, and it
//! is bounded in time (the pins are lifted when it ends).

use crate::clock::Pinned;
use crate::frame::{frame_checksum, full_frame, READY, STOP};
use crate::ipc_event::{qos, PEERS};
use crate::peer::{BenchIpc, Peer, Role, PEER_IDLE};
use anyhow::{bail, Context, Result};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, Svc};
use imarl_schemas::Frame;
use std::time::{Duration, Instant};

const PING: &str = "bench/poll-ping";
const PONG: &str = "bench/poll-pong";

/// `n` round trips (after a warm-up), in microseconds.
pub fn measure(n: usize) -> Result<Vec<f64>> {
    let run = BenchIpc::fresh("po", PEERS)?;
    let ipc = &run.ipc;
    let node = ipc.node("bench-ping")?;
    let ping = ipc::publisher::<Frame>(ipc, &node, PING, qos())?;
    let pong = ipc::subscriber::<Frame>(ipc, &node, PONG, qos())?;
    let mut peer = Peer::spawn(Role::IcePollPong, &["--id", &run.id, "--core", "1"])?;
    spin_until(&pong, Some(READY), Duration::from_secs(15), Some(&mut peer))?;
    ping.update_connections().context("update connections")?;
    let warmup = 1000;
    let mut rtt = Vec::with_capacity(n);
    {
        let _pinned = Pinned::to(0)?;
        for i in 0..(warmup + n) as u64 {
            let frame = full_frame(i);
            let start = Instant::now();
            ping.loan_uninit()
                .context("loan")?
                .write_payload(frame)
                .send()
                .context("send")?;
            spin_until(&pong, Some(i), Duration::from_secs(2), None)?;
            if i >= warmup as u64 {
                rtt.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    ping.send_copy(full_frame(STOP)).context("send")?;
    peer.finish(Duration::from_secs(5))?;
    Ok(rtt)
}

/// Busy-polls until a frame of tick `want` (any frame for `None`) arrives, or `timeout`.
fn spin_until(
    sub: &Subscriber<Svc, Frame, ()>,
    want: Option<u64>,
    timeout: Duration,
    mut peer: Option<&mut Peer>,
) -> Result<Frame> {
    let start = Instant::now();
    let mut spins = 0u32;
    loop {
        if let Some(s) = sub.receive().context("receive")? {
            if want.is_none_or(|t| s.payload().tick == t) {
                return Ok(*s.payload());
            }
            continue;
        }
        std::hint::spin_loop();
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(4096) && start.elapsed() > timeout {
            if let Some(p) = peer.as_deref_mut() {
                p.check_running()?;
            }
            bail!("no frame {want:?} within {timeout:?}");
        }
    }
}

/// The peer: pinned to `core`, busy-polls pings and answers each at once.
pub fn pong(id: &str, core: usize) -> Result<()> {
    let ipc = BenchIpc::join(id, PEERS);
    let node = ipc.node("bench-pong")?;
    let ping = ipc::subscriber::<Frame>(&ipc, &node, PING, qos())?;
    let pong = ipc::publisher::<Frame>(&ipc, &node, PONG, qos())?;
    let _pinned = Pinned::to(core)?;
    pong.send_copy(full_frame(READY)).context("send")?;
    loop {
        let frame = spin_until(&ping, None, PEER_IDLE, None)?;
        if frame.tick == STOP {
            return Ok(());
        }
        std::hint::black_box(frame_checksum(&frame));
        pong.loan_uninit()
            .context("loan")?
            .write_payload(frame)
            .send()
            .context("send")?;
    }
}
