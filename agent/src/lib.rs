//! imarl's intent-aware agent as a pure library (no IPC, no threads; files
//! only in [`checkpoint`]): it keeps the observed history of every other agent,
//! infers their intents by Bayesian inference over DTW distances (eq. 11–12),
//! values each goal with the typed linear utility θ (eq. 5, 6, 10), chooses
//! ε-greedily with its own keep-goal probability (Algorithm 1) and learns θ
//! with differential semi-gradient Sarsa (eq. 7–9), one θ for the whole team.
//!
//! ```no_run
//! use std::sync::Arc;
//! use imarl_agent::{Agent, AgentConfig, PolicyKind};
//! use imarl_sim::{Pos, RobotId, Scene};
//! let scene = Arc::new(Scene::builtin("training").unwrap());
//! let mut agent = Agent::new(RobotId(0), scene, AgentConfig::training(PolicyKind::Intent), 42);
//! agent.observe_robot(0, RobotId(0), Pos::new(1.0, 1.0));
//! let decision = agent.decide(0);
//! if let Some(update) = decision.update {
//!     agent.receive_update(update); // and to every teammate
//! }
//! ```
#![warn(missing_docs)]

mod agent;
pub mod anticipation;
pub mod baselines;
pub mod checkpoint;
pub mod choice;
pub mod config;
pub mod dtw;
pub mod explain;
pub mod features;
pub mod history;
pub mod inference;
pub mod learning;
pub mod patrol;
pub mod policy;
pub mod rnn;
mod simd;
pub mod synthetic;

pub use agent::{Agent, AgentCreateError};
pub use checkpoint::{CheckpointLoadError, CheckpointSaveError};
pub use config::{
    AgentConfig, ConfigValidateError, PolicyKind, Prior, RnnConfig, EVAL_MOVEMENT_COST,
};
pub use inference::Beliefs;
pub use policy::{AgentType, Policy, PolicyUpdate, Theta, THETA_LAYOUT_ID, THETA_LEN};

use imarl_sim::{Goal, HumanId, Pos};

/// Where an observation of a human came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// This robot's own camera (to be shared with teammates).
    Own,
    /// A teammate's shared sighting.
    Teammate,
}

/// One human observation, as shared between teammates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// Tick of the observation.
    pub tick: u64,
    /// Who was seen.
    pub human: HumanId,
    /// Where.
    pub pos: Pos,
}

/// The outcome of a decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Tick decided at.
    pub tick: u64,
    /// The chosen goal (eq. 4).
    pub goal: Goal,
    /// The next tick this agent decides at unless a reward or an ended goal comes first.
    pub next_decision_tick: u64,
    /// The learning step taken at this decision (eq. 7–9), to apply to every copy of θ.
    pub update: Option<PolicyUpdate>,
}

#[cfg(test)]
mod tests;
