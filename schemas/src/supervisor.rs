//! Messages of the supervisor: control of the simulator, the team's policy
//! snapshot for (re)starting agents, and the simulator's status.

use iceoryx2::prelude::ZeroCopySend;

use crate::{RobotMask, MAX_ROBOTS, THETA_LEN};

/// A goal on the wire: a [`GoalKind`] and the target or human it names.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("imarl.WireGoal.v1")]
pub struct WireGoal {
    /// [`GoalKind`].
    pub kind: u32,
    /// Target or human id.
    pub id: u32,
}

wire_enum! {
    /// What a [`Control`] message asks (its `kind`).
    pub enum ControlKind {
        /// The agent of `robot` died: stop waiting for it; its robot keeps its goal.
        RobotDown = 1,
        /// Stop the run now (SIGINT/SIGTERM on the supervisor): finish and write files.
        Stop = 2,
    }
}

wire_enum! {
    /// What a [`WireGoal`] is (its `kind`).
    pub enum GoalKind {
        /// No goal: hover.
        None = 0,
        /// Monitor the target `id`.
        Monitor = 1,
        /// Track the human `id`.
        Track = 2,
    }
}

/// Supervisor → simulator.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.Control.v1")]
pub struct Control {
    /// [`ControlKind`].
    pub kind: u32,
    /// Robot slot (ROBOT_DOWN).
    pub robot: u32,
}

/// The team's policy as the supervisor's replica holds it; history 1, so a
/// (re)started agent resumes learning where the team is instead of from zero.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.PolicySnapshot.v1")]
pub struct PolicySnapshot {
    /// Every update with tick ≤ this has been applied.
    pub through_tick: u64,
    /// Updates applied in all.
    pub updates_applied: u64,
    /// r̄.
    pub average_reward: f32,
    /// Padding, zero.
    pub reserved: u32,
    /// θ.
    pub theta: [f32; THETA_LEN],
}

impl Default for PolicySnapshot {
    fn default() -> Self {
        PolicySnapshot {
            through_tick: 0,
            updates_applied: 0,
            average_reward: 0.0,
            reserved: 0,
            theta: [0.0; THETA_LEN],
        }
    }
}

/// The simulator's status, for the supervisor and viewers (history 1).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.Status.v2")]
pub struct Status {
    /// Simulator epoch.
    pub epoch: u32,
    /// 1 once the run's end condition was met.
    pub finished: u32,
    /// Current tick.
    pub tick: u64,
    /// Humans that entered buildings.
    pub entered: u64,
    /// Entries observed by a robot.
    pub captured: u64,
    /// Reward iterations (ticks with a reward).
    pub iterations: u64,
    /// Robots whose agent is live.
    pub live: RobotMask,
    /// Number of valid entries in `goals`.
    pub robots: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Each robot's current goal.
    pub goals: [WireGoal; MAX_ROBOTS],
}

impl Default for Status {
    fn default() -> Self {
        Status {
            epoch: 0,
            finished: 0,
            tick: 0,
            entered: 0,
            captured: 0,
            iterations: 0,
            live: [0; 2],
            robots: 0,
            reserved: 0,
            goals: [WireGoal::default(); MAX_ROBOTS],
        }
    }
}
