//! Messages from the simulator to the agents: the world frame every robot sees,
//! each robot's own camera, and the call that wakes one agent.

use iceoryx2::prelude::ZeroCopySend;

use crate::{RobotMask, MAX_ROBOTS, MAX_SEEN};

/// One robot's position in a frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.RobotPose.v1")]
pub struct RobotPose {
    /// Robot slot.
    pub robot: u16,
    /// 1 when the robot is in the world, 0 for an empty slot.
    pub present: u16,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// The world's frame of one tick: every robot's position (robots know each
/// other's positions, not their goals). Published every tick, without a wake-up.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.Frame.v2")]
pub struct Frame {
    /// Simulator incarnation: it grows when a restarted simulator resumes from a
    /// snapshot, and ticks may then go back.
    pub epoch: u32,
    /// Number of valid entries in `robots`.
    pub count: u32,
    /// The tick.
    pub tick: u64,
    /// Robot positions, `robots[..count]`.
    pub robots: [RobotPose; MAX_ROBOTS],
}

impl Default for Frame {
    fn default() -> Self {
        Frame {
            epoch: 0,
            count: 0,
            tick: 0,
            robots: [RobotPose::default(); MAX_ROBOTS],
        }
    }
}

/// A human seen by a camera.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.HumanSeen.v1")]
pub struct HumanSeen {
    /// Human id.
    pub human: u32,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// What one robot's camera sees at one tick. Published only on ticks where it
/// sees someone (most ticks it sees nobody).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.Camera.v1")]
pub struct Camera {
    /// Simulator incarnation (see [`Frame::epoch`]).
    pub epoch: u32,
    /// The robot whose camera this is.
    pub robot: u32,
    /// The tick.
    pub tick: u64,
    /// Number of valid entries in `humans`.
    pub count: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Humans seen, `humans[..count]`.
    pub humans: [HumanSeen; MAX_SEEN],
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            epoch: 0,
            robot: 0,
            tick: 0,
            count: 0,
            reserved: 0,
            humans: [HumanSeen::default(); MAX_SEEN],
        }
    }
}

/// Why an agent is called: a set of bits, as [`AgentCall::kind`] carries it.
/// Any bits may arrive (a hostile sample); [`CallKind::unknown`] names those
/// no simulator sends.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
pub struct CallKind(u32);

impl CallKind {
    /// Nothing asked.
    pub const NONE: CallKind = CallKind(0);
    /// Decide a goal at this tick and report it.
    pub const DECIDE: CallKind = CallKind(1);
    /// Publish your unshared sightings up to this tick (a teammate decides now).
    pub const SYNC: CallKind = CallKind(2);
    /// Drain your policy updates before the buffer would fill.
    pub const CATCH_UP: CallKind = CallKind(4);
    /// The run is over: exit cleanly.
    pub const STOP: CallKind = CallKind(8);
    /// Realtime clock: decide with what you have, wait for nobody.
    pub const REALTIME: CallKind = CallKind(16);
    /// Every bit a simulator sends.
    pub const ALL: CallKind = CallKind(31);

    /// The set of `bits`, as they came.
    pub const fn from_bits(bits: u32) -> CallKind {
        CallKind(bits)
    }

    /// The bits on the wire.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// Whether every bit of `other` is set.
    pub const fn contains(self, other: CallKind) -> bool {
        self.0 & other.0 == other.0
    }

    /// The bits no simulator sends.
    pub const fn unknown(self) -> CallKind {
        CallKind(self.0 & !CallKind::ALL.0)
    }
}

impl std::ops::BitOr for CallKind {
    type Output = CallKind;
    fn bitor(self, other: CallKind) -> CallKind {
        CallKind(self.0 | other.0)
    }
}

impl std::ops::BitOrAssign for CallKind {
    fn bitor_assign(&mut self, other: CallKind) {
        self.0 |= other.0;
    }
}

/// The simulator's call to one agent: the only message that wakes it. Rewards
/// ride on it (a reward always forces a decision, Algorithm 1 line 12).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.AgentCall.v3")]
pub struct AgentCall {
    /// Simulator incarnation.
    pub epoch: u32,
    /// What the call asks.
    pub kind: CallKind,
    /// The tick of the call.
    pub tick: u64,
    /// Teammates whose sightings batch for this tick a decider waits for.
    pub sync_with: RobotMask,
    /// Every agent deciding at this tick (a sharer wakes them when its batch is out).
    pub deciders: RobotMask,
    /// This robot's reward at this tick (valid when `rewarded` is 1).
    pub reward: f32,
    /// 1 when the robot got a reward event at this tick.
    pub rewarded: u32,
    /// 1 when the robot's goal ended at this tick (its tracked human left).
    pub goal_ended: u32,
    /// The robot called.
    pub robot: u32,
    /// Process id of the agent the simulator listens to for this robot (0:
    /// none yet). An agent with another pid was taken over and leaves.
    pub owner: u32,
    /// Reward iterations of the run so far, this tick's included (an RNN agent
    /// saves its W when the team passes a checkpoint, `imarl table1`).
    pub iterations: u32,
}
