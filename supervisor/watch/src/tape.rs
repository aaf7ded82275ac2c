//! Tapes ([`imarl_schemas::Tape`]): how the simulator (and a replay) hands
//! what it publishes to recorders, many ticks to a sample, so that recording
//! costs the lockstep's critical path one delivery every [`TAPE_TICKS`] ticks
//! instead of three or more a tick: frames, cameras, truth, status and calls.
//!
//! `bytes[..len]` of a tape is a sequence of whole items, little-endian:
//!
//! | item   | header                                              | each entry                                  |
//! |--------|-----------------------------------------------------|---------------------------------------------|
//! | frame  | `1u32`, epoch u32, tick u64, count u32              | robot u16, present u16, x f32, y f32        |
//! | camera | `2u32`, epoch u32, tick u64, count u32, robot u32   | human u32, x f32, y f32                     |
//! | truth  | `3u32`, epoch u32, tick u64, count u32              | human u32, goal_target u32, x f32, y f32    |
//! | status | `4u32`, epoch u32, tick u64, robots u32, finished u32, entered u64, captured u64, iterations u64, live u64[2] | goal kind u32, goal id u32 |
//! | call   | `5u32`, epoch u32, tick u64, `0u32`, kind u32, sync_with u64[2], deciders u64[2], reward f32, rewarded u32, goal_ended u32, robot u32, owner u32, iterations u32 | none |
//!
//! Only the valid entries travel (`[..count]`), and a reader rebuilds the
//! message the per-tick service carried, so a recording is the same either way.

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use imarl_ipc::{self as ipc, qos, RunIpc, Svc};
use imarl_schemas::{
    services, AgentCall, CallKind, Camera, Frame, HumanSeen, HumanTruthWire, RobotMask, RobotPose,
    Status, Tape, Truth, WireGoal, MAX_HUMANS, MAX_ROBOTS, MAX_SEEN, TAPE_BYTES, TAPE_TICKS,
};

const FRAME: u32 = 1;
const CAMERA: u32 = 2;
const TRUTH: u32 = 3;
const STATUS: u32 = 4;
const CALL: u32 = 5;

/// One message unpacked from a tape (valid entries `[..count]`, as on the wire).
#[derive(Debug, Clone, Copy)]
pub enum Item<'a> {
    /// A world frame.
    Frame(&'a Frame),
    /// One robot's camera.
    Camera(&'a Camera),
    /// The ground truth (EVALUATION SIDE).
    Truth(&'a Truth),
    /// The simulator's status.
    Status(&'a Status),
    /// A call to one agent.
    Call(&'a AgentCall),
}

/// Packs items into tape-sized pieces.
#[derive(Debug, Default)]
pub struct Packer {
    bytes: Vec<u8>,
}

impl Packer {
    fn put(&mut self, words: &[u32]) {
        for w in words {
            self.bytes.extend_from_slice(&w.to_le_bytes());
        }
    }

    fn put64(&mut self, v: u64) {
        self.put(&[v as u32, (v >> 32) as u32]);
    }

    fn put_mask(&mut self, mask: RobotMask) {
        for word in mask {
            self.put64(word);
        }
    }

    fn header(&mut self, kind: u32, epoch: u32, tick: u64, count: u32) {
        self.put(&[kind, epoch]);
        self.put64(tick);
        self.put(&[count]);
    }

    /// Appends a status (its valid goals).
    pub fn status(&mut self, s: &Status) {
        let count = (s.robots as usize).min(MAX_ROBOTS);
        self.header(STATUS, s.epoch, s.tick, count as u32);
        self.put(&[s.finished]);
        for v in [s.entered, s.captured, s.iterations] {
            self.put64(v);
        }
        self.put_mask(s.live);
        for g in &s.goals[..count] {
            self.put(&[g.kind, g.id]);
        }
    }

    /// Appends a call.
    pub fn call(&mut self, c: &AgentCall) {
        self.header(CALL, c.epoch, c.tick, 0);
        self.put(&[c.kind.bits()]);
        self.put_mask(c.sync_with);
        self.put_mask(c.deciders);
        self.put(&[
            c.reward.to_bits(),
            c.rewarded,
            c.goal_ended,
            c.robot,
            c.owner,
            c.iterations,
        ]);
    }

    /// Appends a frame (its valid robots).
    pub fn frame(&mut self, f: &Frame) {
        let count = (f.count as usize).min(MAX_ROBOTS);
        self.header(FRAME, f.epoch, f.tick, count as u32);
        for r in &f.robots[..count] {
            self.put(&[
                r.robot as u32 | (r.present as u32) << 16,
                r.x.to_bits(),
                r.y.to_bits(),
            ]);
        }
    }

    /// Appends a camera sample (its valid sightings).
    pub fn camera(&mut self, c: &Camera) {
        let count = (c.count as usize).min(MAX_SEEN);
        self.header(CAMERA, c.epoch, c.tick, count as u32);
        self.put(&[c.robot]);
        for h in &c.humans[..count] {
            self.put(&[h.human, h.x.to_bits(), h.y.to_bits()]);
        }
    }

    /// Appends the ground truth of one tick, written straight from the
    /// world's humans (at most [`MAX_HUMANS`]).
    pub fn truth(&mut self, epoch: u32, tick: u64, humans: impl Iterator<Item = HumanTruthWire>) {
        let at = self.bytes.len();
        self.header(TRUTH, epoch, tick, 0);
        let mut count = 0u32;
        for h in humans.take(MAX_HUMANS) {
            self.put(&[h.human, h.goal_target, h.x.to_bits(), h.y.to_bits()]);
            count += 1;
        }
        self.bytes[at + 16..at + 20].copy_from_slice(&count.to_le_bytes());
    }

    /// Bytes packed so far.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether nothing is packed.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}

/// The most bytes one item takes (a full truth), so a tape always has room for one.
const MAX_ITEM: usize = 20 + MAX_HUMANS * 16;
const _: () = assert!(MAX_ITEM <= TAPE_BYTES && 24 + MAX_SEEN * 12 <= MAX_ITEM);

/// Reads items into messages it reuses (a tape holds hundreds; entries past
/// `count` keep an earlier item's values, which no reader looks at).
#[derive(Debug, Default)]
pub struct Unpacker {
    frame: Box<Frame>,
    camera: Box<Camera>,
    truth: Box<Truth>,
    status: Box<Status>,
    call: AgentCall,
}

impl Unpacker {
    /// The next item of `r`, `None` at its end, or what is wrong with it.
    pub fn next(&mut self, r: &mut Reader) -> Result<Option<Item<'_>>> {
        if r.at >= r.bytes.len() {
            return Ok(None);
        }
        let kind = r.u32()?;
        let epoch = r.u32()?;
        let tick = r.u64()?;
        let count = r.u32()? as usize;
        Ok(Some(match kind {
            FRAME => {
                let f = &mut *self.frame;
                (f.epoch, f.tick, f.count) =
                    (epoch, tick, r.count(count, MAX_ROBOTS, "frame robots")?);
                for slot in &mut f.robots[..count] {
                    let id = r.u32()?;
                    *slot = RobotPose {
                        robot: id as u16,
                        present: (id >> 16) as u16,
                        x: r.f32()?,
                        y: r.f32()?,
                    };
                }
                Item::Frame(f)
            }
            CAMERA => {
                let c = &mut *self.camera;
                (c.epoch, c.tick, c.count) =
                    (epoch, tick, r.count(count, MAX_SEEN, "camera sightings")?);
                c.robot = r.u32()?;
                for slot in &mut c.humans[..count] {
                    *slot = HumanSeen {
                        human: r.u32()?,
                        x: r.f32()?,
                        y: r.f32()?,
                    };
                }
                Item::Camera(c)
            }
            TRUTH => {
                let t = &mut *self.truth;
                (t.epoch, t.tick, t.count) =
                    (epoch, tick, r.count(count, MAX_HUMANS, "truth humans")?);
                for slot in &mut t.humans[..count] {
                    *slot = HumanTruthWire {
                        human: r.u32()?,
                        goal_target: r.u32()?,
                        x: r.f32()?,
                        y: r.f32()?,
                    };
                }
                Item::Truth(t)
            }
            STATUS => {
                let s = &mut *self.status;
                (s.epoch, s.tick, s.robots) =
                    (epoch, tick, r.count(count, MAX_ROBOTS, "status goals")?);
                s.finished = r.u32()?;
                s.entered = r.u64()?;
                s.captured = r.u64()?;
                s.iterations = r.u64()?;
                s.live = r.mask()?;
                for slot in &mut s.goals[..count] {
                    *slot = WireGoal {
                        kind: r.u32()?,
                        id: r.u32()?,
                    };
                }
                Item::Status(s)
            }
            CALL => {
                r.count(count, 0, "call entries")?;
                self.call = AgentCall {
                    epoch,
                    tick,
                    kind: CallKind::from_bits(r.u32()?),
                    sync_with: r.mask()?,
                    deciders: r.mask()?,
                    reward: r.f32()?,
                    rewarded: r.u32()?,
                    goal_ended: r.u32()?,
                    robot: r.u32()?,
                    owner: r.u32()?,
                    iterations: r.u32()?,
                };
                Item::Call(&self.call)
            }
            other => bail!("tape: unknown item kind {other} at byte {}", r.at - 20),
        }))
    }
}

/// A read position in a tape's `bytes[..len]`.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Reads `bytes` from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }
}

impl Reader<'_> {
    fn u32(&mut self) -> Result<u32> {
        let b = self
            .bytes
            .get(self.at..self.at + 4)
            .ok_or_else(|| anyhow!("tape: item cut short at byte {}", self.at))?;
        self.at += 4;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(self.u32()? as u64 | (self.u32()? as u64) << 32)
    }
    fn mask(&mut self) -> Result<RobotMask> {
        Ok([self.u64()?, self.u64()?])
    }
    fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn count(&self, count: usize, max: usize, what: &str) -> Result<u32> {
        if count > max {
            bail!("tape: {count} {what} (at most {max})");
        }
        Ok(count as u32)
    }
}

/// The tape publisher of a simulator or a replay: packs items and sends a
/// tape when it is full or [`TapePort::end_tick`] says so. Packs nothing
/// while no recorder subscribes.
pub struct TapePort {
    service: PortFactory<Svc, Tape, ()>,
    publisher: Publisher<Svc, Tape, ()>,
    packer: Packer,
    epoch: u32,
    /// Tapes sent by this publisher (the next tape's `seq`).
    pub sent: u64,
}

impl TapePort {
    /// Opens the run's tape service and a publisher on it.
    pub fn open(ipc: &RunIpc, node: &Node<Svc>) -> Result<TapePort> {
        let service = ipc::pubsub::<Tape>(ipc, node, services::TAPE, qos::tape())?;
        let publisher = service
            .publisher_builder()
            .set_degradation_handler(imarl_ipc::on_degradation)
            .max_loaned_samples(2)
            .create()
            .with_context(|| format!("cannot create publisher on {}", services::TAPE))?;
        Ok(TapePort {
            service,
            publisher,
            packer: Packer::default(),
            epoch: 0,
            sent: 0,
        })
    }

    /// Whether a recorder listens (one shared-memory read).
    pub fn watched(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }

    /// The packer for one more item of `epoch` of at most [`MAX_ITEM`]
    /// bytes: sends what is packed first when the item might not fit.
    pub fn packer(&mut self, epoch: u32) -> Result<&mut Packer> {
        if epoch != self.epoch || self.packer.len() + MAX_ITEM > TAPE_BYTES {
            self.flush()?;
            self.epoch = epoch;
        }
        Ok(&mut self.packer)
    }

    /// Packs `m` when a recorder listens.
    pub fn offer<T: Taped>(&mut self, m: &T) -> Result<()> {
        if self.watched() {
            m.pack(self)?;
        }
        Ok(())
    }

    /// After the items of `tick`: sends the tape every [`TAPE_TICKS`]
    /// ticks, or at once with `now` (realtime runs, replays).
    pub fn end_tick(&mut self, tick: u64, now: bool) -> Result<()> {
        if now || (tick + 1).is_multiple_of(TAPE_TICKS) {
            self.flush()?;
        }
        Ok(())
    }

    /// Sends what is packed (nothing when empty).
    pub fn flush(&mut self) -> Result<()> {
        if self.packer.is_empty() {
            return Ok(());
        }
        let bytes = &self.packer.bytes;
        let mut sample = self.publisher.loan_uninit().context("tape")?;
        let tape = sample.payload_mut().as_mut_ptr();
        // SAFETY: `tape` points to the loaned chunk; `bytes.len()` ≤
        // TAPE_BYTES (`packer` keeps room for one item below it).
        unsafe {
            std::ptr::addr_of_mut!((*tape).epoch).write(self.epoch);
            std::ptr::addr_of_mut!((*tape).len).write(bytes.len() as u32);
            std::ptr::addr_of_mut!((*tape).seq).write(self.sent);
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                std::ptr::addr_of_mut!((*tape).bytes).cast::<u8>(),
                bytes.len(),
            );
        }
        // SAFETY: every field is written but `bytes[len..]`, which holds an
        // earlier tape's bytes or fresh shared memory's zeros (plain bytes,
        // never read: readers take `bytes[..len]`).
        let sample = unsafe { sample.assume_init() };
        sample.send().context("tape")?;
        self.sent += 1;
        self.packer.bytes.clear();
        Ok(())
    }
}

/// A message that travels on tapes too (a replay packs what it republishes).
pub trait Taped {
    /// Packs this message into `tape`.
    fn pack(&self, tape: &mut TapePort) -> Result<()>;
}

/// [`Taped`] for the messages a [`Packer`] method takes whole.
macro_rules! taped {
    ($($t:ty => $pack:ident),*) => {$(
        impl Taped for $t {
            fn pack(&self, tape: &mut TapePort) -> Result<()> {
                tape.packer(self.epoch)?.$pack(self);
                Ok(())
            }
        }
    )*};
}

taped!(Frame => frame, Camera => camera, Status => status, AgentCall => call);

impl Taped for Truth {
    fn pack(&self, tape: &mut TapePort) -> Result<()> {
        let humans = self.humans[..(self.count as usize).min(MAX_HUMANS)].iter();
        tape.packer(self.epoch)?
            .truth(self.epoch, self.tick, humans.copied());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        let mut f = Frame {
            epoch: 2,
            tick: (7u64 << 32) + 5,
            count: 2,
            ..Frame::default()
        };
        f.robots[0] = RobotPose {
            robot: 0,
            present: 1,
            x: 1.5,
            y: -2.0,
        };
        f.robots[1] = RobotPose {
            robot: 1,
            present: 1,
            x: 3.25,
            y: 4.0,
        };
        f
    }

    #[test]
    fn items_come_back_as_they_were_packed() {
        let mut camera = Camera {
            epoch: 2,
            robot: 1,
            tick: 9,
            count: 1,
            ..Camera::default()
        };
        camera.humans[0] = HumanSeen {
            human: 4,
            x: 0.5,
            y: 0.25,
        };
        let human = HumanTruthWire {
            human: 4,
            goal_target: 3,
            x: 0.5,
            y: 0.25,
        };
        let mut p = Packer::default();
        p.frame(&frame());
        p.camera(&camera);
        p.truth(2, 9, std::iter::repeat_n(human, 3));
        let mut status = Status {
            epoch: 2,
            tick: 9,
            entered: 5,
            captured: u64::MAX - 1,
            iterations: 7,
            live: [3, 1 << 63],
            robots: 2,
            finished: 1,
            ..Status::default()
        };
        status.goals[1] = WireGoal { kind: 3, id: 4 };
        p.status(&status);
        let call = AgentCall {
            epoch: 2,
            kind: CallKind::DECIDE | CallKind::SYNC,
            tick: 9,
            sync_with: [1 << 40, 2],
            deciders: [6, 0],
            reward: -0.5,
            rewarded: 1,
            goal_ended: 1,
            robot: 1,
            owner: 4242,
            iterations: 12,
        };
        p.call(&call);
        let mut truth = Truth {
            epoch: 2,
            tick: 9,
            count: 3,
            ..Truth::default()
        };
        truth.humans[..3].fill(human);
        let mut u = Unpacker::default();
        let mut r = Reader::new(&p.bytes);
        let mut got = Vec::new();
        while let Some(item) = u.next(&mut r).unwrap() {
            got.push(format!("{item:?}"));
        }
        let (f, c) = (frame(), camera);
        let expected = [
            Item::Frame(&f),
            Item::Camera(&c),
            Item::Truth(&truth),
            Item::Status(&status),
            Item::Call(&call),
        ];
        assert_eq!(got, expected.map(|i| format!("{i:?}")));
    }

    #[test]
    fn a_malformed_tape_is_an_error_not_a_panic() {
        let mut p = Packer::default();
        p.frame(&frame());
        let first = |bytes: &[u8]| {
            let mut u = Unpacker::default();
            u.next(&mut Reader::new(bytes)).map(|i| i.is_some())
        };
        let good = p.bytes.clone();
        assert!(first(&good).unwrap());
        for cut in 1..good.len() {
            assert!(first(&good[..cut]).is_err(), "cut at {cut}");
        }
        let mut kind = good.clone();
        kind[0] = 9;
        let e = first(&kind).unwrap_err().to_string();
        assert!(e.contains("unknown item kind 9"), "{e}");
        let mut count = good;
        count[16] = 129;
        let e = first(&count).unwrap_err().to_string();
        assert!(e.contains("129 frame robots"), "{e}");
    }
}
