//! Messages for viewers and recorders only: the simulator's ground truth and
//! the tapes that carry a tick's messages to recorders.
//!
//! EVALUATION SIDE ONLY. No agent subscribes to these services, and no agent
//! may ever read them: the paper's robots infer the humans' intents from
//! observed trajectories, and a true goal in an agent's hands would void every
//! result. Viewers (`imarl view`) and recorders (`imarl record`) show it,
//! clearly labelled as ground truth.

use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_HUMANS;

/// One human as the world knows it, true goal included (EVALUATION SIDE).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.HumanTruth.v1")]
pub struct HumanTruthWire {
    /// Human id.
    pub human: u32,
    /// The target it is heading for (its true intent): a scene target index.
    pub goal_target: u32,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// Every human in town with its true goal at one tick, published by the
/// simulator every tick without a notification, for viewers and recorders.
///
/// EVALUATION SIDE ONLY: agents must never subscribe to this (they must not
/// read true goals; see the module documentation).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.Truth.v1")]
pub struct Truth {
    /// Simulator epoch.
    pub epoch: u32,
    /// Number of valid entries in `humans`.
    pub count: u32,
    /// The tick.
    pub tick: u64,
    /// Humans, `humans[..count]`.
    pub humans: [HumanTruthWire; MAX_HUMANS],
}

impl Default for Truth {
    fn default() -> Self {
        Truth {
            epoch: 0,
            count: 0,
            tick: 0,
            humans: [HumanTruthWire::default(); MAX_HUMANS],
        }
    }
}

/// Bytes one [`Tape`] carries at most.
pub const TAPE_BYTES: usize = 32 * 1024;

/// What the simulator publishes (frames, cameras, ground truth, status,
/// calls), packed for recorders: one sample per [`TAPE_TICKS`] ticks in
/// lockstep (every tick in realtime), only while a recorder subscribes.
///
/// Why: a recorder subscribed to the simulator's services themselves made the
/// simulator, the lockstep's critical path, deliver three or more samples a
/// tick more across cores (≈ 0.5 µs each, measured); one tape every 16 ticks
/// is a few percent of that. The recorder unpacks a tape into the channels of
/// those services, so the recording is the same.
///
/// `bytes[..len]` holds whole items, each a little-endian `u32` kind followed
/// by that message's fields and its valid entries (the layout is documented
/// in the supervisor's `watch::tape`). EVALUATION SIDE ONLY (it carries true
/// goals): no agent subscribes.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.Tape.v1")]
pub struct Tape {
    /// Simulator epoch.
    pub epoch: u32,
    /// Valid bytes in `bytes`.
    pub len: u32,
    /// Tapes this simulator published before this one in this epoch.
    pub seq: u64,
    /// The packed items, `bytes[..len]`.
    pub bytes: [u8; TAPE_BYTES],
}

impl Default for Tape {
    fn default() -> Self {
        Tape {
            epoch: 0,
            len: 0,
            seq: 0,
            bytes: [0; TAPE_BYTES],
        }
    }
}

/// In lockstep, the simulator sends a tape every this many ticks (or sooner
/// when it is full).
pub const TAPE_TICKS: u64 = 16;

/// How far a run's recorder has written (`imarl record` started by
/// `--record`): the newest frame of its last complete drain. The simulator
/// of a recorded run holds back when it runs too far ahead, so a recorder at
/// idle priority loses nothing (`watch::gate`). Carries no world state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.RecorderProgress.v2")]
pub struct RecorderProgress {
    /// Simulator epoch of that frame.
    pub epoch: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Tick of that frame.
    pub tick: u64,
    /// Tapes of that epoch written ([`Tape::seq`] of the newest + 1).
    pub tapes: u64,
}
