//! The recorder's taps: what takes a run's messages off iceoryx2 and writes
//! them into the recording's channels. A [`TypedTap`] subscribes to one
//! service; the [`TapeTap`] subscribes to the simulator's tapes and writes the
//! channels of everything the simulator publishes from them ([`super::tape`]).

use super::cdr::{self, Wire};
use super::tape::{Item, Reader, Unpacker};
use anyhow::{anyhow, Context, Result};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use imarl_core::spec::RunSpec;
use imarl_ipc::channels::Channel;
use imarl_ipc::{self as ipc, qos, Svc};
use imarl_schemas::{services, Tape, TAPE_BYTES};
use mcap::records::MessageHeader;
use serde::Serialize;
use std::fs::File;
use std::io::BufWriter;
use std::time::{SystemTime, UNIX_EPOCH};
use tracing::warn;

/// What one channel's recording saw.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ChannelStats {
    /// Samples written.
    pub recorded: u64,
    /// Samples known lost to a full buffer (tick gaps); `None`: not detectable
    /// for this message type.
    pub dropped: Option<u64>,
    /// The recorder's subscriber buffer (the service's maximum; for a
    /// channel that arrives on tapes, the tape buffer).
    pub buffer: usize,
    /// The channel arrives on tapes ([`super::tape`]).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub taped: bool,
}

/// Where every channel writes: the MCAP writer.
pub struct Sink {
    /// The recording.
    pub writer: mcap::Writer<BufWriter<File>>,
    /// The simulator's last status was written.
    pub finished_seen: bool,
    /// The CDR bytes of the sample being written (one buffer for all).
    pub buffer: Vec<u8>,
}

/// One channel of the recording: its MCAP id, sequence and counts.
pub struct ChannelOut {
    channel_id: u16,
    /// The channel's topic (its iceoryx2 service name).
    pub topic: String,
    sequence: u32,
    /// What it saw.
    pub stats: ChannelStats,
    /// `(epoch, tick)` of the newest per-tick message written.
    pub last: Option<(u32, u64)>,
    from_start: bool,
}

impl ChannelOut {
    fn new<T: Wire>(channel: &Channel, channel_id: u16, buffer: usize, from_start: bool) -> Self {
        ChannelOut {
            channel_id,
            topic: channel.topic.clone(),
            sequence: 0,
            stats: ChannelStats {
                recorded: 0,
                dropped: T::default().clock().map(|_| 0),
                buffer,
                taped: false,
            },
            last: None,
            from_start,
        }
    }

    /// Writes one message, counting the ticks it shows were lost.
    fn write<T: Wire>(&mut self, m: &T, sink: &mut Sink) -> Result<()> {
        if let Some((epoch, tick)) = m.clock() {
            match self.last {
                Some((e0, t0)) if e0 == epoch && tick > t0 + 1 => {
                    *self.stats.dropped.get_or_insert(0) += tick - t0 - 1;
                }
                // Recording from the run's start: ticks before the first seen were lost.
                None if self.from_start && epoch == 0 => {
                    *self.stats.dropped.get_or_insert(0) += tick;
                }
                _ => {}
            }
            self.last = Some((epoch, tick));
        }
        sink.finished_seen |= m.finished();
        let t = now_ns();
        cdr::encode_into(m, &mut sink.buffer);
        sink.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: self.channel_id,
                    sequence: self.sequence,
                    log_time: t,
                    publish_time: t,
                },
                &sink.buffer,
            )
            .with_context(|| format!("cannot write a {} message", T::schema()))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.stats.recorded += 1;
        Ok(())
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// A source of recorded messages.
pub trait Tap {
    /// Writes everything waiting; returns how many samples it took.
    fn drain(&mut self, sink: &mut Sink) -> Result<u64>;
    /// The channels it writes.
    fn outs(&self) -> Vec<&ChannelOut>;
}

/// A subscriber on one service of the run.
pub struct TypedTap<T: Wire> {
    subscriber: Subscriber<Svc, T, ()>,
    out: ChannelOut,
}

impl<T: Wire> Tap for TypedTap<T> {
    fn drain(&mut self, sink: &mut Sink) -> Result<u64> {
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .with_context(|| format!("receive on {}", self.out.topic))?
        {
            self.out.write(sample.payload(), sink)?;
            n += 1;
        }
        Ok(n)
    }
    fn outs(&self) -> Vec<&ChannelOut> {
        vec![&self.out]
    }
}

/// Subscribes to `channel` for the recorder.
pub fn typed<T: Wire>(
    spec: &RunSpec,
    node: &Node<Svc>,
    channel: &Channel,
    channel_id: u16,
    from_start: bool,
) -> Result<Box<dyn Tap>> {
    // A recorded run's services keep more samples for the recorder than for
    // the agents (ipc::RECORD_BUFFER), so nothing is lost between drains.
    let buffer = ipc::max_buffer(&spec.ipc, &channel.topic, channel.qos);
    let subscriber = ipc::pubsub::<T>(&spec.ipc, node, &channel.topic, channel.qos)?
        .subscriber_builder()
        .set_degradation_handler(imarl_ipc::on_degradation)
        .buffer_size(buffer)
        .create()
        .with_context(|| format!("cannot subscribe to {}", channel.topic))?;
    Ok(Box::new(TypedTap::<T> {
        subscriber,
        out: ChannelOut::new::<T>(channel, channel_id, buffer, from_start),
    }))
}

/// The channels of everything the simulator publishes (frames, cameras,
/// truth, status, calls), written from its tapes.
pub struct TapeTap {
    subscriber: Subscriber<Svc, Tape, ()>,
    unpacker: Unpacker,
    outs: TapedOuts,
    /// `(epoch, next seq)` of the last tape read.
    read: Option<(u32, u64)>,
    /// Tapes missing between two read (a full buffer).
    pub lost: u64,
    /// Tapes (or items of them) refused as malformed.
    pub malformed: u64,
}

/// The channels a [`TapeTap`] writes.
struct TapedOuts {
    frame: Option<ChannelOut>,
    truth: Option<ChannelOut>,
    status: Option<ChannelOut>,
    /// Camera channels by robot.
    cameras: Vec<Option<ChannelOut>>,
    /// Call channels by robot.
    calls: Vec<Option<ChannelOut>>,
}

impl TapedOuts {
    /// Writes `item` to its channel; `false` when the run has no such channel.
    fn write(&mut self, item: Item, sink: &mut Sink) -> Result<bool> {
        match item {
            Item::Frame(f) => self.frame.as_mut().map(|o| o.write(f, sink)),
            Item::Truth(t) => self.truth.as_mut().map(|o| o.write(t, sink)),
            Item::Status(st) => self.status.as_mut().map(|o| o.write(st, sink)),
            Item::Camera(c) => by_robot(&mut self.cameras, c.robot).map(|o| o.write(c, sink)),
            Item::Call(c) => by_robot(&mut self.calls, c.robot).map(|o| o.write(c, sink)),
        }
        .transpose()
        .map(|w| w.is_some())
    }
}

fn by_robot(outs: &mut [Option<ChannelOut>], robot: u32) -> Option<&mut ChannelOut> {
    outs.get_mut(robot as usize).and_then(Option::as_mut)
}

impl TapeTap {
    /// Subscribes to the run's tapes; channels are added with [`TapeTap::add`].
    pub fn open(spec: &RunSpec, node: &Node<Svc>, robots: usize) -> Result<TapeTap> {
        let subscriber = ipc::subscriber::<Tape>(&spec.ipc, node, services::TAPE, qos::tape())?;
        Ok(TapeTap {
            subscriber,
            unpacker: Unpacker::default(),
            outs: TapedOuts {
                frame: None,
                truth: None,
                status: None,
                cameras: (0..robots).map(|_| None).collect(),
                calls: (0..robots).map(|_| None).collect(),
            },
            read: None,
            lost: 0,
            malformed: 0,
        })
    }

    /// Tapes read of the simulator of `epoch`.
    pub fn read_in(&self, epoch: u32) -> u64 {
        self.read.filter(|&(e, _)| e == epoch).map_or(0, |(_, n)| n)
    }

    /// Writes `channel` (one the simulator publishes) from tapes.
    pub fn add(&mut self, channel: &Channel, channel_id: u16, from_start: bool) -> Result<()> {
        use imarl_ipc::channels::Kind;
        use imarl_schemas as w;
        let out = |new: fn(&Channel, u16, usize, bool) -> ChannelOut| {
            let mut out = new(channel, channel_id, ipc::TAPE_BUFFER, from_start);
            out.stats.taped = true;
            Some(out)
        };
        let outs = &mut self.outs;
        let robot = || {
            (channel.topic.parse::<w::Topic>().ok())
                .and_then(w::Topic::robot)
                .filter(|&r| r < outs.cameras.len())
                .ok_or_else(|| anyhow!("not a service of a robot of this run: {}", channel.topic))
        };
        match channel.kind {
            Kind::Frame => outs.frame = out(ChannelOut::new::<w::Frame>),
            Kind::Truth => outs.truth = out(ChannelOut::new::<w::Truth>),
            Kind::Status => outs.status = out(ChannelOut::new::<w::Status>),
            Kind::Camera => {
                let r = robot()?;
                outs.cameras[r] = out(ChannelOut::new::<w::Camera>);
            }
            Kind::Call => {
                let r = robot()?;
                outs.calls[r] = out(ChannelOut::new::<w::AgentCall>);
            }
            other => anyhow::bail!("{:?} messages do not travel on tapes", other),
        }
        Ok(())
    }
}

impl Tap for TapeTap {
    fn drain(&mut self, sink: &mut Sink) -> Result<u64> {
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .with_context(|| format!("receive on {}", services::TAPE))?
        {
            let tape = sample.payload();
            n += 1;
            if let Some((epoch, next)) = self.read {
                if epoch == tape.epoch && tape.seq > next {
                    self.lost += tape.seq - next;
                }
            }
            self.read = Some((tape.epoch, tape.seq + 1));
            let len = tape.len as usize;
            if len > TAPE_BYTES {
                self.malformed += 1;
                warn!(
                    seq = tape.seq,
                    len, "refused a tape longer than {TAPE_BYTES} bytes"
                );
                continue;
            }
            let mut r = Reader::new(&tape.bytes[..len]);
            loop {
                match self.unpacker.next(&mut r) {
                    Ok(Some(item)) => {
                        if !self.outs.write(item, sink)? {
                            self.malformed += 1;
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        self.malformed += 1;
                        warn!(
                            seq = tape.seq,
                            "refused the rest of a malformed tape: {e:#}"
                        );
                        break;
                    }
                }
            }
        }
        Ok(n)
    }
    fn outs(&self) -> Vec<&ChannelOut> {
        let o = &self.outs;
        let robots = o.cameras.iter().chain(&o.calls).flatten();
        let world = o.frame.iter().chain(&o.truth).chain(&o.status);
        world.chain(robots).collect()
    }
}
