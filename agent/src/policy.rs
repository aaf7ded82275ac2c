//! θ, the average reward r̄ and the updates every copy applies.
//!
//! θ's layout (section V-A b, eq. 10): `index = a·32 + k·8 + s` where `a` is the
//! other agent's [`AgentType`] (0 self, 1 robot, 2 human), `k` the type of the
//! agent's own goal ([`GoalType`] index: building, entrance, crossroad, track)
//! and the slot `s = type(l) + 4·same(k, l)` the type of the other agent's goal
//! `l`, plus 4 when `l` is the same target as `k`.

use imarl_sim::{GoalType, RobotId};
use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Length of θ: 3 agent types × 4 own-goal types × 8 other-goal slots.
pub const THETA_LEN: usize = 96;

/// The description [`THETA_LAYOUT_ID`] hashes: change it whenever the meaning
/// of an index changes, so old checkpoints are refused.
pub const THETA_LAYOUT: &str = "theta v1: index = agent_type*32 + own_goal_type*8 + slot; \
agent_type = self,robot,human; goal types = building,entrance,crossroad,track; \
slot = other_goal_type + 4*same_target";

/// The layout id of θ checkpoints: `THETA_LEN << 24` xor the low 24 bits of
/// the FNV-1a hash of [`THETA_LAYOUT`].
pub const THETA_LAYOUT_ID: u32 = ((THETA_LEN as u32) << 24)
    ^ (crate::checkpoint::fnv1a64(THETA_LAYOUT.as_bytes()) as u32 & 0x00FF_FFFF);

/// The type of the agent whose intent a θ entry weighs (θ's first axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AgentType {
    /// The deciding robot itself: `θ_ik,ik`, its own value of goal type k (eq. 5).
    Own = 0,
    /// Another robot.
    Robot = 1,
    /// A human.
    Human = 2,
}

impl AgentType {
    /// Every agent type in θ's index order.
    pub const ALL: [AgentType; 3] = [AgentType::Own, AgentType::Robot, AgentType::Human];

    /// A short lowercase label.
    pub fn label(self) -> &'static str {
        match self {
            AgentType::Own => "self",
            AgentType::Robot => "robot",
            AgentType::Human => "human",
        }
    }
}

/// θ's index of (agent type `a`, own goal type `k`, other goal type `l`, same target).
pub const fn theta_index(a: AgentType, k: GoalType, l: GoalType, same_target: bool) -> usize {
    a as usize * 32 + k as usize * 8 + l as usize + 4 * same_target as usize
}

/// The typed intrinsic value θ (eq. 5, 10), `θ[a][k][s]` flattened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theta(pub [f32; THETA_LEN]);

impl Default for Theta {
    fn default() -> Self {
        Theta([0.0; THETA_LEN])
    }
}

impl Theta {
    /// θ = 0 (Algorithm 1 line 1).
    pub fn zeros() -> Theta {
        Theta::default()
    }

    /// `θ[a][k][type(l) + 4·same]`: the value influence on pursuing a goal of type
    /// `k` of an agent of type `a` intending a goal of type `l` (eq. 10).
    pub fn get(&self, a: AgentType, k: GoalType, l: GoalType, same_target: bool) -> f32 {
        self.0[theta_index(a, k, l, same_target)]
    }

    /// The agent's own value of goal type `k`, `θ_ik,ik = θ[self][k][k]` (eq. 5).
    pub fn own_value(&self, k: GoalType) -> f32 {
        self.get(AgentType::Own, k, k, false)
    }

    /// `⟨θ, φ⟩` (eq. 6), summed in index order (so every copy agrees bit for bit).
    pub fn dot(&self, phi: &[f32; THETA_LEN]) -> f32 {
        let mut q = 0.0f32;
        for (t, p) in self.0.iter().zip(phi.iter()) {
            q += t * p;
        }
        q
    }
}

impl Serialize for Theta {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serialize_array(&self.0, serializer)
    }
}

impl<'de> Deserialize<'de> for Theta {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserialize_array(deserializer).map(Theta)
    }
}

fn serialize_array<S: Serializer>(a: &[f32; THETA_LEN], serializer: S) -> Result<S::Ok, S::Error> {
    let mut t = serializer.serialize_tuple(THETA_LEN)?;
    for v in a {
        t.serialize_element(v)?;
    }
    t.end()
}

fn deserialize_array<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<[f32; THETA_LEN], D::Error> {
    struct ArrayVisitor;
    impl<'de> Visitor<'de> for ArrayVisitor {
        type Value = [f32; THETA_LEN];
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "{THETA_LEN} floats")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = [0.0f32; THETA_LEN];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(i, &self))?;
            }
            Ok(out)
        }
    }
    deserializer.deserialize_tuple(THETA_LEN, ArrayVisitor)
}

/// The shared learning state: everything a restarted agent needs to resume
/// from the team's snapshot.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Policy {
    /// θ, the intrinsic value (eq. 5).
    pub theta: Theta,
    /// r̄, the average reward estimate (eq. 9).
    pub average_reward: f32,
    /// How many updates have been applied.
    pub updates_applied: u64,
    /// The `(tick, robot)` key of the last update applied (updates are applied
    /// in key order). An update arriving with a key at or below it is already
    /// in θ (or too late to be applied in order) and is dropped. `None`: none yet.
    pub last_applied: Option<(u64, RobotId)>,
}

impl Policy {
    /// A policy that includes every update with tick ≤ `through_tick` (the
    /// supervisor's snapshot); `through_tick = 0` means none (updates always
    /// carry a tick ≥ 1: the first decision makes none).
    pub fn from_snapshot(
        theta: Theta,
        average_reward: f32,
        updates_applied: u64,
        through_tick: u64,
    ) -> Policy {
        Policy {
            theta,
            average_reward,
            updates_applied,
            last_applied: (through_tick > 0).then_some((through_tick, RobotId(u16::MAX))),
        }
    }

    /// Every update with tick ≤ this is included (0 when none).
    pub fn through_tick(&self) -> u64 {
        match self.last_applied {
            Some((tick, RobotId(u16::MAX))) => tick,
            Some((tick, _)) => tick.saturating_sub(1),
            None => 0,
        }
    }

    /// Applies one update: θ += alpha_delta·φ, r̄ += beta_delta (eq. 8–9).
    pub fn apply(&mut self, update: &PolicyUpdate) {
        for (t, p) in self.theta.0.iter_mut().zip(update.phi.iter()) {
            *t += update.alpha_delta * p;
        }
        self.average_reward += update.beta_delta;
        self.updates_applied += 1;
        self.last_applied = Some(update.key());
    }
}

/// One learning step: θ += alpha_delta·φ, r̄ += beta_delta (eq. 8–9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyUpdate {
    /// Tick of the decision that made it.
    pub tick: u64,
    /// The robot that made it.
    pub robot: RobotId,
    /// α·δ (eq. 7–8).
    pub alpha_delta: f32,
    /// β·δ (eq. 9).
    pub beta_delta: f32,
    /// ∇Q = φ(h, g) of the updated decision (eq. 6).
    pub phi: [f32; THETA_LEN],
}

impl PolicyUpdate {
    /// The order every copy applies updates in: `(tick, robot)`.
    pub fn key(&self) -> (u64, RobotId) {
        (self.tick, self.robot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_index_follows_the_documented_layout() {
        assert_eq!(
            theta_index(
                AgentType::Own,
                GoalType::Building,
                GoalType::Building,
                false
            ),
            0
        );
        assert_eq!(
            theta_index(AgentType::Robot, GoalType::Entrance, GoalType::Track, true),
            32 + 8 + 3 + 4
        );
        assert_eq!(
            theta_index(AgentType::Human, GoalType::Track, GoalType::Track, true),
            THETA_LEN - 1
        );
    }

    #[test]
    fn apply_adds_alpha_delta_phi_and_records_the_key() {
        let mut p = Policy::default();
        let mut phi = [0.0; THETA_LEN];
        phi[3] = 2.0;
        p.apply(&PolicyUpdate {
            tick: 7,
            robot: RobotId(1),
            alpha_delta: 0.5,
            beta_delta: 0.25,
            phi,
        });
        assert_eq!(p.theta.0[3], 1.0);
        assert_eq!(p.average_reward, 0.25);
        assert_eq!(p.updates_applied, 1);
        assert_eq!(p.last_applied, Some((7, RobotId(1))));
        assert_eq!(p.through_tick(), 6);
        let s = Policy::from_snapshot(p.theta, 0.25, 1, 7);
        assert_eq!(s.through_tick(), 7);
    }
}
