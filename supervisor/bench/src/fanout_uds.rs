//! `fanout8_us.uds`: the baseline of [`crate::fanout_ice`]. The same frame as
//! a serde struct, bincode-encoded once and written to 8 Unix stream sockets,
//! one per subscriber process, each blocked in `read` (asleep) until it
//! comes; each decodes and reads it, then stamps it. Also the run of both,
//! interleaved, and the table rows of both fan-out figures.

use crate::clock::monotonic_ns;
use crate::fanout_ice::{
    frames_and_gap, latencies, parse_receipts, print_receipts, Fanout, IceFanout, SUBSCRIBERS,
};
use crate::frame::{encode, receive, send, WireBigFrame};
use crate::ipc_uds::{accept_from, connect};
use crate::peer::{Peer, Role, SocketPath, PEER_IDLE};
use crate::results::{number, Results};
use crate::stats::{median, quantile};
use crate::Size;
use anyhow::Result;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::Duration;

/// The Unix-socket side of the fan-out: one connection per subscriber process.
pub struct UdsFanout {
    streams: Vec<UnixStream>,
    peers: Vec<Peer>,
    sent: Vec<u64>,
    publish_us: Vec<f64>,
    wire: WireBigFrame,
    buf: Vec<u8>,
    _path: SocketPath,
}

impl UdsFanout {
    /// Starts the subscribers and accepts their connections.
    pub fn start() -> Result<UdsFanout> {
        let path = SocketPath::fresh("fo");
        let listener = UnixListener::bind(&path.0)?;
        let mut peers = Vec::with_capacity(SUBSCRIBERS);
        for _ in 0..SUBSCRIBERS {
            peers.push(Peer::spawn(Role::UdsFanoutSub, &["--socket", path.arg()?])?);
        }
        let streams = accept_from(&listener, SUBSCRIBERS, &mut |_| {
            peers.iter_mut().try_for_each(|p| p.check_running())
        })?;
        Ok(UdsFanout {
            streams,
            peers,
            sent: Vec::new(),
            publish_us: Vec::new(),
            wire: WireBigFrame::default(),
            buf: Vec::new(),
            _path: path,
        })
    }

    /// Encodes frame `seq` once and writes it to every subscriber.
    pub fn publish(&mut self, seq: u64) -> Result<()> {
        let now = monotonic_ns();
        self.wire.fill(seq, now);
        encode(&self.wire, &mut self.buf)?;
        for s in self.streams.iter_mut() {
            send(s, &self.buf)?;
        }
        self.sent.push(now);
        self.publish_us
            .push(monotonic_ns().saturating_sub(now) as f64 / 1000.0);
        Ok(())
    }

    /// Closes the sockets (the subscribers then exit) and collects what they read.
    pub fn finish(mut self) -> Result<Fanout> {
        self.streams.clear();
        let mut receipts = Vec::with_capacity(SUBSCRIBERS);
        for p in std::mem::take(&mut self.peers) {
            receipts.push(parse_receipts(&p.finish(Duration::from_secs(10))?)?);
        }
        let mut out = latencies(&self.sent, &receipts);
        out.publish_us = std::mem::take(&mut self.publish_us);
        Ok(out)
    }
}

/// The fan-outs of one run.
pub struct Fanouts {
    /// iceoryx2, subscribers on WaitSets (as the runtime's agents).
    pub ice: Fanout,
    /// iceoryx2, subscribers blocked in their event listener.
    pub ice_listener: Fanout,
    /// The Unix-socket baseline.
    pub uds: Fanout,
}

/// All fan-outs, frame by frame in turn, so the machine's noise falls on
/// each alike.
pub fn measure(size: Size) -> Result<Fanouts> {
    let mut ice = IceFanout::start(false)?;
    let mut ice_listener = IceFanout::start(true)?;
    let mut uds = UdsFanout::start()?;
    let (n, gap) = frames_and_gap(size);
    for seq in 0..n as u64 {
        std::thread::sleep(gap);
        ice.publish(seq)?;
        std::thread::sleep(gap);
        ice_listener.publish(seq)?;
        std::thread::sleep(gap);
        uds.publish(seq)?;
    }
    Ok(Fanouts {
        ice: ice.finish()?,
        ice_listener: ice_listener.finish()?,
        uds: uds.finish()?,
    })
}

/// One subscriber: blocks in `read`, decodes and reads each frame, stamps it;
/// prints `seq stamp_ns` lines when the socket closes.
pub fn subscriber(path: &Path) -> Result<()> {
    let mut stream = connect(path)?;
    stream.set_read_timeout(Some(PEER_IDLE))?;
    let mut inbox = Vec::new();
    let mut got: Vec<(u64, u64)> = Vec::with_capacity(2048);
    while let Some(frame) = receive::<WireBigFrame>(&mut stream, &mut inbox)? {
        std::hint::black_box(frame.checksum());
        got.push((frame.seq, monotonic_ns()));
    }
    print_receipts(&got);
    Ok(())
}

/// Records `fanout8_us.*` (medians) and their p99s.
pub fn report(results: &mut Results, f: &Fanouts) {
    let (ice, uds) = (&f.ice, &f.uds);
    let m = |f: &Fanout| median(&f.latencies_us).unwrap_or(f64::NAN);
    let (i, u) = (m(ice), m(uds));
    results.figure(
        "fanout8_us.iceoryx2",
        i,
        1,
        &format!("≤ uds (is {:.2}× uds)", i / u),
        Some(i <= u),
    );
    let l = m(&f.ice_listener);
    results.figure(
        "fanout8_us.iceoryx2_listener",
        l,
        1,
        &format!("report: no WaitSet (is {:.2}× uds)", l / u),
        None,
    );
    results.figure("fanout8_us.uds", u, 1, "baseline", None);
    let p99 = |f: &Fanout| quantile(&f.latencies_us, 0.99).map_or(serde_json::Value::Null, number);
    results.set("fanout8_p99_us.iceoryx2", p99(ice));
    results.set("fanout8_p99_us.uds", p99(uds));
    results.set("fanout8_frames.iceoryx2", ice.latencies_us.len());
    results.set("fanout8_frames.uds", uds.latencies_us.len());
    results.set("fanout8_lost.iceoryx2", ice.lost);
    results.set("fanout8_lost.uds", uds.lost);
    results.set("fanout8_p99_us.iceoryx2_listener", p99(&f.ice_listener));
    results.set("fanout8_lost.iceoryx2_listener", f.ice_listener.lost);
    let publish = |f: &Fanout| median(&f.publish_us).map_or(serde_json::Value::Null, number);
    results.set("fanout8_publish_us.iceoryx2", publish(&f.ice));
    results.set(
        "fanout8_publish_us.iceoryx2_listener",
        publish(&f.ice_listener),
    );
    results.set("fanout8_publish_us.uds", publish(&f.uds));
}
