//! Messages between agents: shared human sightings and policy updates.

use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_SHARED;

/// Entries of θ one update touches: φ(h, g_k) is non-zero only on the rows of
/// the own-goal type of k, i.e. 3 agent types × 8 slots.
pub const PHI_BLOCK: usize = 24;

/// One shared human observation.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.SharedSighting.v1")]
pub struct SharedSighting {
    /// Human id.
    pub human: u32,
    /// Tick of the observation.
    pub tick: u64,
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
}

/// Shared human positions: the humans one agent's camera saw since its last
/// batch, published at each of its wake-ups so teammates know them too.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.SightingBatch.v1")]
pub struct SightingBatch {
    /// Simulator epoch.
    pub epoch: u32,
    /// The sharing robot.
    pub robot: u32,
    /// The wake-up tick this batch was published at (covers observations up to it).
    pub tick: u64,
    /// Number of valid entries.
    pub count: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Observations, `entries[..count]`, oldest first.
    pub entries: [SharedSighting; MAX_SHARED],
}

impl Default for SightingBatch {
    fn default() -> Self {
        SightingBatch {
            epoch: 0,
            robot: 0,
            tick: 0,
            count: 0,
            reserved: 0,
            entries: [SharedSighting::default(); MAX_SHARED],
        }
    }
}

/// One differential-Sarsa step (eq. 8–9), applied by every copy of the shared
/// policy in (tick, robot) order: θ += alpha_delta·φ, r̄ += beta_delta.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("imarl.PolicyUpdate.v1")]
pub struct PolicyUpdateMsg {
    /// Decision tick.
    pub tick: u64,
    /// The robot that made it.
    pub robot: u32,
    /// Simulator epoch.
    pub epoch: u32,
    /// α·δ.
    pub alpha_delta: f32,
    /// β·δ.
    pub beta_delta: f32,
    /// The own-goal type k of the updated decision (θ's second axis).
    pub own_type: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// ∇Q = φ(h, g_k) on k's rows: `phi[a * 8 + s]` is θ index `a*32 + k*8 + s`.
    pub phi: [f32; PHI_BLOCK],
}

impl Default for PolicyUpdateMsg {
    fn default() -> Self {
        PolicyUpdateMsg {
            tick: 0,
            robot: 0,
            epoch: 0,
            alpha_delta: 0.0,
            beta_delta: 0.0,
            own_type: 0,
            reserved: 0,
            phi: [0.0; PHI_BLOCK],
        }
    }
}
