//! Differential semi-gradient Sarsa with an average reward (eq. 7–9,
//! Algorithm 1; Sutton & Barto §10.3, n-step §10.5).
//!
//! Decision points `k` carry `φ_k` of the chosen goal and `R_k`, the sum of the
//! rewards with tick in `(previous decision, k]`. Following Algorithm 1 the
//! agent learns only at decisions with `R_k ≠ 0`: with `τ` the decision `n`
//! points back (or the oldest one kept),
//!
//! ```text
//! G = Σ_{i ∈ (τ, k]} (R_i − r̄) + Q(φ_k)      δ = G − Q(φ_τ)
//! θ ← θ + α δ φ_τ                             r̄ ← r̄ + β δ
//! ```
//!
//! `n = 1` is exactly Algorithm 1 lines 12–15, with one bound on α
//! ([`step_size`]). The step is not applied here:
//! it is returned as a [`PolicyUpdate`] that every copy of the team's θ applies
//! in the same order.

use crate::policy::{Policy, PolicyUpdate, THETA_LEN};
use crate::AgentConfig;
use imarl_sim::RobotId;
use std::collections::VecDeque;

/// α for a step on `phi` at `tick` by one of `learners` robots sharing θ:
/// the decayed α, but at most `1/(learners·‖φ‖²)`.
///
/// A step moves `Q(φ)` by `α‖φ‖²δ`, and the steps of robots rewarded at the
/// same tick add up (over one building they decide on nearly the same φ);
/// the bound keeps their sum from passing the target `G` (normalised least
/// mean squares), which is what keeps semi-gradient Sarsa stable. φ's
/// aggregates are sums over the other agents, so `‖φ‖²` grows with the
/// square of the team: α = 0.05 made θ diverge with 16 robots (to 1e10
/// within 20 reward iterations), where with three robots the bound never
/// binds (θ bit for bit the same on the shipped scenes).
pub fn step_size(config: &AgentConfig, tick: u64, phi: &[f32; THETA_LEN], learners: usize) -> f64 {
    let alpha = config.decayed(config.alpha, tick);
    let norm2: f64 = phi.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
    let most = 1.0 / (learners.max(1) as f64 * norm2);
    alpha.min(most)
}

/// One decision point of the Sarsa chain.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionPoint {
    /// The decision tick.
    pub tick: u64,
    /// `R_k`: rewards with tick in `(previous decision, tick]`.
    pub reward: f64,
    /// `φ_k` of the chosen goal.
    pub phi: [f32; THETA_LEN],
}

/// The learner's own state: the last `n` decision points and the rewards not
/// yet assigned to a decision.
#[derive(Debug, Clone, Default)]
pub struct Learner {
    points: VecDeque<DecisionPoint>,
    pending: Vec<(u64, f32)>,
}

impl Learner {
    /// An empty chain.
    pub fn new(n_step: usize) -> Learner {
        Learner {
            points: VecDeque::with_capacity(n_step + 1),
            pending: Vec::new(),
        }
    }

    /// Records a reward received at `tick` (zeros are ignored).
    pub fn receive_reward(&mut self, tick: u64, reward: f32) {
        if reward != 0.0 {
            self.pending.push((tick, reward));
        }
    }

    /// Whether a reward with tick ≤ `tick` is waiting (a reward forces a decision).
    pub fn has_reward_through(&self, tick: u64) -> bool {
        self.pending.iter().any(|&(t, _)| t <= tick)
    }

    /// Forgets the chain and pending rewards (the simulator restarted).
    pub fn reset(&mut self) {
        self.points.clear();
        self.pending.clear();
    }

    /// The decision points kept, oldest first.
    pub fn points(&self) -> impl Iterator<Item = &DecisionPoint> {
        self.points.iter()
    }

    /// `R_k`: removes and sums the pending rewards with tick ≤ `tick`, in
    /// (tick, value) order so the sum does not depend on arrival order. A late
    /// reward (tick at or before the previous decision) is counted here rather
    /// than lost.
    pub fn take_rewards(&mut self, tick: u64) -> f64 {
        self.pending
            .sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let n = self.pending.partition_point(|&(t, _)| t <= tick);
        let r = self.pending[..n].iter().map(|&(_, r)| r as f64).sum();
        self.pending.drain(..n);
        r
    }

    /// Records decision `k` (tick, `R_k`, `φ_k` with `Q(φ_k) = q`) and returns
    /// the Sarsa step it triggers, if any: none at the first decision, when
    /// `R_k = 0`, or when not learning. `learners` (asked only for a step)
    /// counts the robots whose steps may coincide ([`step_size`]).
    #[allow(clippy::too_many_arguments)]
    pub fn decide(
        &mut self,
        robot: RobotId,
        tick: u64,
        reward: f64,
        phi: [f32; THETA_LEN],
        q: f32,
        policy: &Policy,
        config: &AgentConfig,
        learn: bool,
        learners: impl FnOnce() -> usize,
    ) -> Option<PolicyUpdate> {
        let n = config.n_step.max(1);
        let update = if learn && reward != 0.0 && !self.points.is_empty() {
            // τ = the decision n points back (or the oldest kept).
            let tau = self.points.len().saturating_sub(n);
            let r_bar = policy.average_reward as f64;
            let mut g = reward - r_bar;
            for p in self.points.iter().skip(tau + 1) {
                g += p.reward - r_bar;
            }
            g += q as f64;
            let phi_tau = &self.points[tau].phi;
            let delta = g - policy.theta.dot(phi_tau) as f64;
            let alpha = step_size(config, tick, phi_tau, learners());
            let beta = config.decayed(config.beta, tick);
            Some(PolicyUpdate {
                tick,
                robot,
                alpha_delta: (alpha * delta) as f32,
                beta_delta: (beta * delta) as f32,
                phi: *phi_tau,
            })
        } else {
            None
        };
        self.points.push_back(DecisionPoint { tick, reward, phi });
        while self.points.len() > n {
            self.points.pop_front();
        }
        update
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::Theta;

    fn phi(entries: &[(usize, f32)]) -> [f32; THETA_LEN] {
        let mut p = [0.0; THETA_LEN];
        for &(i, v) in entries {
            p[i] = v;
        }
        p
    }

    /// α = β = 0.05, the figures the hand computations below use.
    fn config(n: usize) -> AgentConfig {
        AgentConfig {
            n_step: n,
            alpha: 0.05,
            beta: 0.05,
            ..AgentConfig::default()
        }
    }

    #[test]
    fn a_step_never_moves_q_past_its_target_even_when_the_learners_coincide() {
        let c = config(1);
        // ‖φ‖² = 1 + 4 = 5: α‖φ‖² = 0.25, below 1: α itself.
        let small = phi(&[(0, 1.0), (9, 2.0)]);
        assert_eq!(step_size(&c, 0, &small, 1), 0.05);
        // Four learners on it could move Q by 4 · 0.25 = 1 · δ: still α.
        assert_eq!(step_size(&c, 0, &small, 4), 0.05);
        // Five would pass the target: 1 / (5 · 5).
        assert!((step_size(&c, 0, &small, 5) - 0.04).abs() < 1e-12);
        // A φ summed over 63 teammates: ‖φ‖² = 1 + 63² = 3970.
        let big = phi(&[(0, 1.0), (9, 63.0)]);
        let a = step_size(&c, 0, &big, 1);
        assert!((a * 3970.0 - 1.0).abs() < 1e-9, "{a}");
        // No learners is one (the robot itself).
        assert_eq!(step_size(&c, 0, &big, 0), a);
    }

    #[test]
    fn one_step_sarsa_matches_hand_computation() {
        // θ[0] = 0.5, θ[40] = −1, θ[72] = 2; r̄ = 0.1.
        let mut theta = Theta::zeros();
        theta.0[0] = 0.5;
        theta.0[40] = -1.0;
        theta.0[72] = 2.0;
        let mut policy = Policy {
            theta,
            average_reward: 0.1,
            ..Policy::default()
        };
        let phi_a = phi(&[(0, 1.0), (40, 0.5), (72, 0.25)]); // Q = 0.5 − 0.5 + 0.5 = 0.5
        let phi_b = phi(&[(9, 1.0), (72, 0.5)]); // Q = 0 + 1.0 = 1.0
        assert!((policy.theta.dot(&phi_a) - 0.5).abs() < 1e-7);
        let c = config(1);
        let mut l = Learner::new(1);
        assert_eq!(
            l.decide(RobotId(0), 10, 0.0, phi_a, 0.5, &policy, &c, true, || 1),
            None
        );
        l.receive_reward(12, 1.0);
        l.receive_reward(11, 0.5);
        let r = l.take_rewards(15);
        assert_eq!(r, 1.5);
        let u = l
            .decide(RobotId(0), 15, r, phi_b, 1.0, &policy, &c, true, || 1)
            .unwrap();
        // δ = R − r̄ + Q(φ_b) − Q(φ_a) = 1.5 − 0.1 + 1.0 − 0.5 = 1.9
        assert!((u.alpha_delta - 0.05 * 1.9).abs() < 1e-6);
        assert!((u.beta_delta - 0.05 * 1.9).abs() < 1e-6);
        assert_eq!(u.phi, phi_a);
        policy.apply(&u);
        // θ ← θ + αδφ_a: θ[0] = 0.5 + 0.095, θ[40] = −1 + 0.0475, θ[72] = 2 + 0.02375
        assert!((policy.theta.0[0] - 0.595).abs() < 1e-6);
        assert!((policy.theta.0[40] - -0.9525).abs() < 1e-6);
        assert!((policy.theta.0[72] - 2.02375).abs() < 1e-6);
        assert!((policy.average_reward - 0.195).abs() < 1e-6);
    }

    #[test]
    fn n_step_sums_the_rewards_after_tau_and_bootstraps_from_now() {
        let policy = Policy {
            average_reward: 0.25,
            ..Policy::default()
        };
        let c = config(3);
        let mut l = Learner::new(3);
        // Decisions at ticks 1..=4 with R = 0, 1, 0, then 2 at tick 5.
        let rewards = [0.0, 1.0, 0.0, 0.0];
        for (i, &r) in rewards.iter().enumerate() {
            let _ = l.decide(
                RobotId(1),
                i as u64 + 1,
                r,
                phi(&[(i, 1.0)]),
                0.0,
                &policy,
                &c,
                false,
                || 1,
            );
        }
        // Kept: ticks 2, 3, 4. τ = tick 2 (3 points back from tick 5).
        let u = l
            .decide(
                RobotId(1),
                5,
                2.0,
                phi(&[(7, 1.0)]),
                0.5,
                &policy,
                &c,
                true,
                || 1,
            )
            .unwrap();
        // G = (0 − .25) + (0 − .25) + (2 − .25) + 0.5 = 1.75; Q(φ_τ) = 0 → δ = 1.75
        assert!((u.alpha_delta - 0.05 * 1.75).abs() < 1e-6);
        assert_eq!(u.phi, phi(&[(1, 1.0)]));
        assert_eq!(
            l.points().map(|p| p.tick).collect::<Vec<_>>(),
            vec![3, 4, 5]
        );
    }

    #[test]
    fn no_update_without_reward_or_when_not_learning() {
        let policy = Policy::default();
        let c = config(1);
        let mut l = Learner::new(1);
        let p = phi(&[(0, 1.0)]);
        assert!(l
            .decide(RobotId(0), 1, 1.0, p, 0.0, &policy, &c, true, || 1)
            .is_none()); // first
        assert!(l
            .decide(RobotId(0), 2, 0.0, p, 0.0, &policy, &c, true, || 1)
            .is_none()); // R = 0
        assert!(l
            .decide(RobotId(0), 3, 1.0, p, 0.0, &policy, &c, false, || 1)
            .is_none()); // frozen
        assert!(l
            .decide(RobotId(0), 4, 1.0, p, 0.0, &policy, &c, true, || 1)
            .is_some());
    }

    #[test]
    fn step_sizes_decay_with_the_tick() {
        let policy = Policy::default();
        let c = config(1);
        let mut l = Learner::new(1);
        let p = phi(&[(0, 1.0)]);
        let _ = l.decide(RobotId(0), 2999, 0.0, p, 0.0, &policy, &c, true, || 1);
        let u = l
            .decide(RobotId(0), 3000, 1.0, p, 0.0, &policy, &c, true, || 1)
            .unwrap();
        assert!((u.alpha_delta as f64 - 0.05 * 0.97f64.powi(3)).abs() < 1e-7);
    }
}
