//! `ipc_one_way_us.uds`: the baseline. The same world frame as a serde struct,
//! bincode-encoded and length-prefixed over a blocking Unix stream socket;
//! the peer decodes it, encodes it again and answers. One way is half the
//! round trip. Also the table rows of all three one-way figures.

use crate::frame::{encode, full_frame, receive, send, WireFrame};
use crate::peer::{Peer, Role, SocketPath};
use crate::results::{number, Results};
use crate::stats::{median, quantile};
use anyhow::{bail, Context, Result};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

/// `n` round trips (after a warm-up), in microseconds.
pub fn measure(n: usize) -> Result<Vec<f64>> {
    let path = SocketPath::fresh("pp");
    let listener =
        UnixListener::bind(&path.0).with_context(|| format!("cannot bind {}", path.0.display()))?;
    let mut peer = Peer::spawn(Role::UdsPong, &["--socket", path.arg()?])?;
    let mut streams = accept(&listener, 1, &mut peer)?;
    let mut stream = streams.pop().context("no connection")?;
    let warmup = 200;
    let mut rtt = Vec::with_capacity(n);
    let mut buf = Vec::new();
    let mut inbox = Vec::new();
    for i in 0..(warmup + n) as u64 {
        let wire = WireFrame::of(&full_frame(i));
        let start = Instant::now();
        encode(&wire, &mut buf)?;
        send(&mut stream, &buf)?;
        let back: WireFrame =
            receive(&mut stream, &mut inbox)?.context("peer closed the socket")?;
        if back.tick != i {
            bail!("answer for tick {} instead of {i}", back.tick);
        }
        if i >= warmup as u64 {
            rtt.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    drop(stream);
    peer.finish(Duration::from_secs(5))?;
    Ok(rtt)
}

/// Accepts `n` connections within 15 s, failing early if the peer died.
pub fn accept(listener: &UnixListener, n: usize, peer: &mut Peer) -> Result<Vec<UnixStream>> {
    accept_from(listener, n, &mut |_| peer.check_running())
}

/// Accepts `n` connections within 15 s; `check` runs while waiting.
pub fn accept_from(
    listener: &UnixListener,
    n: usize,
    check: &mut dyn FnMut(usize) -> Result<()>,
) -> Result<Vec<UnixStream>> {
    listener.set_nonblocking(true)?;
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut streams = Vec::with_capacity(n);
    while streams.len() < n {
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false)?;
                streams.push(s);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                check(streams.len())?;
                if Instant::now() > deadline {
                    bail!("only {} of {n} peers connected within 15 s", streams.len());
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(e).context("accept"),
        }
    }
    Ok(streams)
}

/// Connects to `path`, retrying for up to 15 s (the listener is up before the
/// peer starts, so this rarely waits).
pub fn connect(path: &Path) -> Result<UnixStream> {
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() > deadline => {
                return Err(e).with_context(|| format!("cannot connect to {}", path.display()))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// The peer: answers every frame until the socket closes.
pub fn pong(path: &Path) -> Result<()> {
    let mut stream = connect(path)?;
    stream.set_read_timeout(Some(crate::peer::PEER_IDLE))?;
    let (mut inbox, mut buf) = (Vec::new(), Vec::new());
    while let Some(frame) = receive::<WireFrame>(&mut stream, &mut inbox)? {
        std::hint::black_box(frame.checksum());
        encode(&frame, &mut buf)?;
        send(&mut stream, &buf)?;
    }
    Ok(())
}

/// Records `ipc_one_way_us.*` (median round trip / 2) and the ratios.
pub fn report(results: &mut Results, event: &[f64], poll: &[f64], uds: &[f64]) {
    let one_way = |rtt: &[f64]| median(rtt).map_or(f64::NAN, |m| m / 2.0);
    let p99 = |rtt: &[f64]| quantile(rtt, 0.99).map_or(f64::NAN, |m| m / 2.0);
    let (e, p, u) = (one_way(event), one_way(poll), one_way(uds));
    results.figure("ipc_one_way_us.iceoryx2_event", e, 2, "report vs uds", None);
    let uds_over_poll = u / p;
    results.figure(
        "ipc_one_way_us.iceoryx2_poll",
        p,
        2,
        &format!("≥ 10× faster than uds (is {uds_over_poll:.1}×)"),
        Some(uds_over_poll >= 10.0),
    );
    results.figure(
        "ipc_one_way_us.uds",
        u,
        2,
        &format!("baseline (event is {:.2}× uds)", e / u),
        None,
    );
    results.set("ipc_one_way_us.uds_over_poll", number(uds_over_poll));
    results.set("ipc_one_way_us.uds_over_event", number(u / e));
    results.set("ipc_one_way_p99_us.iceoryx2_event", number(p99(event)));
    results.set("ipc_one_way_p99_us.iceoryx2_poll", number(p99(poll)));
    results.set("ipc_one_way_p99_us.uds", number(p99(uds)));
    results.set("ipc_round_trips.iceoryx2_event", event.len());
    results.set("ipc_round_trips.iceoryx2_poll", poll.len());
    results.set("ipc_round_trips.uds", uds.len());
}
