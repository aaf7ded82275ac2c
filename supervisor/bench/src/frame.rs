//! What the IPC benchmarks carry: the runtime's world [`Frame`] (64 robot
//! slots) for one-way latency, a bench-local [`BigFrame`] of 64 robots and 200
//! humans for the fan-out, and their serde twins for the Unix-socket baseline
//! (bincode 2, length-prefixed).

use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ZeroCopySend;
use imarl_schemas::{Frame, HumanSeen, RobotPose, MAX_ROBOTS};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};

/// Robots in a [`BigFrame`].
pub const BIG_ROBOTS: usize = 64;
/// Humans in a [`BigFrame`].
pub const BIG_HUMANS: usize = 200;
/// A `seq`/`tick` that tells the peer to stop.
pub const STOP: u64 = u64::MAX;
/// A `seq`/`tick` a peer sends once its ports are up.
pub const READY: u64 = u64::MAX - 1;
/// The largest bincode message the baseline accepts.
const MAX_MESSAGE: usize = 1 << 20;

/// A world frame of 64 robots and 200 humans (≈ 3.2 kB), for the fan-out.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.bench.BigFrame.v1")]
pub struct BigFrame {
    /// Frame number ([`STOP`] ends the measurement).
    pub seq: u64,
    /// The publisher's [`crate::clock::monotonic_ns`] before it wrote the frame.
    pub sent_ns: u64,
    /// Valid entries of `robots`.
    pub robot_count: u32,
    /// Valid entries of `humans`.
    pub human_count: u32,
    /// Robot positions.
    pub robots: [RobotPose; BIG_ROBOTS],
    /// Human positions.
    pub humans: [HumanSeen; BIG_HUMANS],
}

impl BigFrame {
    /// Frame `seq`, every slot filled.
    pub fn fill(&mut self, seq: u64, sent_ns: u64) {
        self.seq = seq;
        self.sent_ns = sent_ns;
        self.robot_count = BIG_ROBOTS as u32;
        self.human_count = BIG_HUMANS as u32;
        for (i, r) in self.robots.iter_mut().enumerate() {
            let (x, y) = robot_at(i, seq);
            *r = RobotPose {
                robot: i as u16,
                present: 1,
                x,
                y,
            };
        }
        for (i, h) in self.humans.iter_mut().enumerate() {
            let (x, y) = human_at(i, seq);
            *h = HumanSeen {
                human: i as u32,
                x,
                y,
            };
        }
    }

    /// Reads every valid position (what a subscriber does with a frame).
    pub fn checksum(&self) -> f32 {
        let r: f32 = self.robots[..(self.robot_count as usize).min(BIG_ROBOTS)]
            .iter()
            .map(|p| p.x + p.y)
            .sum();
        let h: f32 = self.humans[..(self.human_count as usize).min(BIG_HUMANS)]
            .iter()
            .map(|p| p.x + p.y)
            .sum();
        r + h
    }
}

impl Default for BigFrame {
    fn default() -> Self {
        BigFrame {
            seq: 0,
            sent_ns: 0,
            robot_count: 0,
            human_count: 0,
            robots: [RobotPose::default(); BIG_ROBOTS],
            humans: [HumanSeen::default(); BIG_HUMANS],
        }
    }
}

/// Robot `i`'s position in frame `seq`.
fn robot_at(i: usize, seq: u64) -> (f32, f32) {
    let s = seq as f32 * 0.01;
    (i as f32 + s, 2.0 * i as f32 - s)
}

/// Human `i`'s position in frame `seq`.
fn human_at(i: usize, seq: u64) -> (f32, f32) {
    (0.5 * i as f32 + seq as f32 * 0.01, 100.0 - 0.5 * i as f32)
}

/// Robots in [`full_frame`]: 64, as since the first measurement (a frame
/// holds up to `MAX_ROBOTS`), so the figures stay comparable.
pub const FRAME_ROBOTS: usize = 64;

/// A world frame with [`FRAME_ROBOTS`] robots in use.
pub fn full_frame(tick: u64) -> Frame {
    let mut f = Frame {
        tick,
        count: FRAME_ROBOTS as u32,
        ..Frame::default()
    };
    for (i, r) in f.robots[..FRAME_ROBOTS].iter_mut().enumerate() {
        *r = RobotPose {
            robot: i as u16,
            present: 1,
            x: i as f32,
            y: tick as f32 * 0.01,
        };
    }
    f
}

/// Reads every valid robot of a world frame.
pub fn frame_checksum(f: &Frame) -> f32 {
    f.robots[..(f.count as usize).min(MAX_ROBOTS)]
        .iter()
        .map(|p| p.x + p.y)
        .sum()
}

/// One robot, for serde.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WirePose {
    /// Robot slot.
    pub robot: u16,
    /// 1 when present.
    pub present: u16,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// One human, for serde.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WireHuman {
    /// Human id.
    pub human: u32,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// [`Frame`]'s twin for the socket baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireFrame {
    /// Simulator incarnation.
    pub epoch: u32,
    /// The tick.
    pub tick: u64,
    /// Robot positions.
    pub robots: Vec<WirePose>,
}

impl WireFrame {
    /// The twin of `f`.
    pub fn of(f: &Frame) -> WireFrame {
        WireFrame {
            epoch: f.epoch,
            tick: f.tick,
            robots: f.robots[..(f.count as usize).min(MAX_ROBOTS)]
                .iter()
                .map(|r| WirePose {
                    robot: r.robot,
                    present: r.present,
                    x: r.x,
                    y: r.y,
                })
                .collect(),
        }
    }

    /// Reads every robot.
    pub fn checksum(&self) -> f32 {
        self.robots.iter().map(|p| p.x + p.y).sum()
    }
}

/// [`BigFrame`]'s twin for the socket baseline.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WireBigFrame {
    /// Frame number.
    pub seq: u64,
    /// The publisher's clock before it encoded the frame.
    pub sent_ns: u64,
    /// Robot positions.
    pub robots: Vec<WirePose>,
    /// Human positions.
    pub humans: Vec<WireHuman>,
}

impl WireBigFrame {
    /// The same content as [`BigFrame::fill`].
    pub fn fill(&mut self, seq: u64, sent_ns: u64) {
        self.seq = seq;
        self.sent_ns = sent_ns;
        self.robots.clear();
        self.robots.extend((0..BIG_ROBOTS).map(|i| {
            let (x, y) = robot_at(i, seq);
            WirePose {
                robot: i as u16,
                present: 1,
                x,
                y,
            }
        }));
        self.humans.clear();
        self.humans.extend((0..BIG_HUMANS).map(|i| {
            let (x, y) = human_at(i, seq);
            WireHuman {
                human: i as u32,
                x,
                y,
            }
        }));
    }

    /// Reads every position.
    pub fn checksum(&self) -> f32 {
        let r: f32 = self.robots.iter().map(|p| p.x + p.y).sum();
        let h: f32 = self.humans.iter().map(|p| p.x + p.y).sum();
        r + h
    }
}

/// Encodes `value` with bincode into `buf` behind a 4-byte length.
pub fn encode<T: Serialize>(value: &T, buf: &mut Vec<u8>) -> Result<()> {
    buf.clear();
    buf.extend_from_slice(&[0; 4]);
    let written = bincode::serde::encode_into_std_write(value, buf, bincode::config::standard())
        .context("bincode encode")?;
    let len = u32::try_from(written).context("message too long")?;
    buf[..4].copy_from_slice(&len.to_le_bytes());
    Ok(())
}

/// Writes one length-prefixed message (one `write` call).
pub fn send(stream: &mut impl Write, buf: &[u8]) -> Result<()> {
    stream.write_all(buf).context("socket write")
}

/// Reads one length-prefixed message into `buf` and decodes it; `Ok(None)`
/// at end of stream.
pub fn receive<T: for<'de> Deserialize<'de>>(
    stream: &mut impl Read,
    buf: &mut Vec<u8>,
) -> Result<Option<T>> {
    let mut len = [0u8; 4];
    match stream.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e).context("socket read"),
    }
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_MESSAGE {
        bail!("message of {len} bytes refused (at most {MAX_MESSAGE})");
    }
    buf.resize(len, 0);
    stream.read_exact(buf).context("socket read")?;
    let (value, _) = bincode::serde::decode_from_slice(buf, bincode::config::standard())
        .context("bincode decode")?;
    Ok(Some(value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_twins_carry_the_same_content() {
        let mut big = BigFrame::default();
        big.fill(7, 11);
        let mut wire = WireBigFrame::default();
        wire.fill(7, 11);
        assert_eq!(big.checksum(), wire.checksum());
        let f = full_frame(3);
        assert_eq!(frame_checksum(&f), WireFrame::of(&f).checksum());
    }

    #[test]
    fn a_message_round_trips_and_a_huge_length_is_refused() {
        let mut wire = WireBigFrame::default();
        wire.fill(1, 2);
        let mut buf = Vec::new();
        encode(&wire, &mut buf).unwrap();
        let mut read = &buf[..];
        let back: WireBigFrame = receive(&mut read, &mut Vec::new()).unwrap().unwrap();
        assert_eq!(back, wire);
        let mut empty: &[u8] = &[];
        assert!(receive::<WireBigFrame>(&mut empty, &mut Vec::new())
            .unwrap()
            .is_none());
        let mut huge: &[u8] = &[0xff, 0xff, 0xff, 0x7f];
        assert!(receive::<WireBigFrame>(&mut huge, &mut Vec::new()).is_err());
    }
}
