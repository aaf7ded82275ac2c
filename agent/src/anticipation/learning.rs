//! Credit for decisions whose reward comes later: n-step differential
//! semi-gradient Sarsa over decisions of any duration (Sutton & Barto §10.5,
//! with the average reward per tick of a semi-Markov decision process).
//!
//! Algorithm 1 learns only at a decision that brought a reward, so a post
//! from which a robot later tracks a human to its door is never credited:
//! the reward falls to the tracking decision. Here every decision is updated
//! `n` decisions later from what followed it,
//!
//! ```text
//! G = Σ_{i ∈ (τ, k]} (R_i − r̄·(t_i − t_{i−1})) + Q(φ_k)      δ = G − Q(φ_τ)
//! θ ← θ + α δ φ_τ                       r̄ ← r̄ + β (Σ_{i ∈ (τ, k]} R_i / (t_k − t_τ) − r̄)
//! ```
//!
//! with `R_i` the rewards in `(t_{i−1}, t_i]` and r̄ the team's average reward
//! per tick, so a decision held long is charged for the time it took. r̄ is a
//! running mean of the reward per tick actually earned, not moved by δ: with
//! a bias per goal type in θ, δ's mean is driven to zero by the biases as much
//! as by r̄, and a δ-driven r̄ drifted (it went below the true mean and made
//! long holds look better than short ones).

use crate::policy::{Policy, PolicyUpdate, THETA_LEN};
use crate::AgentConfig;
use imarl_sim::RobotId;
use std::collections::VecDeque;

/// One decision of the chain.
#[derive(Debug, Clone, PartialEq)]
struct Point {
    tick: u64,
    reward: f64,
    phi: [f32; THETA_LEN],
}

/// The last `n` decisions.
#[derive(Debug, Clone, Default)]
pub struct Chain {
    points: VecDeque<Point>,
}

impl Chain {
    /// Forgets the chain (the simulator restarted: ticks may go back).
    pub fn reset(&mut self) {
        self.points.clear();
    }

    /// Records decision `k` at `tick` (`reward`: `R_k`; `phi`: `φ_k`, with
    /// `Q(φ_k) = q`) and returns the step for the decision `n` back, once the
    /// chain holds `n` decisions (none when not learning). `learners` (asked
    /// only for a step) counts the robots whose steps may coincide
    /// ([`crate::learning::step_size`]).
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
        let update = match self.points.front() {
            Some(tau) if learn && self.points.len() >= n && tick > tau.tick => {
                let r_bar = policy.average_reward as f64;
                let mut g = 0.0;
                let mut previous = tau.tick;
                for p in self.points.iter().skip(1) {
                    g += p.reward - r_bar * (p.tick - previous) as f64;
                    previous = p.tick;
                }
                g += reward - r_bar * (tick - previous) as f64 + q as f64;
                let delta = g - policy.theta.dot(&tau.phi) as f64;
                let alpha = crate::learning::step_size(config, tick, &tau.phi, learners());
                let beta = config.decayed(config.beta, tick);
                let span = (tick - tau.tick) as f64;
                let earned = self.points.iter().skip(1).map(|p| p.reward).sum::<f64>() + reward;
                Some(PolicyUpdate {
                    tick,
                    robot,
                    alpha_delta: (alpha * delta) as f32,
                    beta_delta: (beta * (earned / span - r_bar)) as f32,
                    phi: tau.phi,
                })
            }
            _ => None,
        };
        self.points.push_back(Point { tick, reward, phi });
        while self.points.len() > n {
            self.points.pop_front();
        }
        update
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phi(i: usize) -> [f32; THETA_LEN] {
        let mut p = [0.0; THETA_LEN];
        p[i] = 1.0;
        p
    }

    #[test]
    fn the_step_charges_the_average_reward_per_tick_and_credits_the_decision_n_back() {
        let mut theta = crate::Theta::zeros();
        theta.0[0] = 0.5; // Q(φ_τ)
        theta.0[9] = 0.25; // Q(φ_k)
        let policy = Policy {
            theta,
            average_reward: 0.01,
            ..Policy::default()
        };
        let config = AgentConfig {
            n_step: 3,
            alpha: 0.1,
            beta: 0.2,
            ..AgentConfig::default()
        };
        let mut chain = Chain::default();
        let r = RobotId(0);
        // Decisions at ticks 10, 12, 20 (R = 0, 0, 1), then 30 (R = 0).
        assert!(chain
            .decide(r, 10, 0.0, phi(0), 0.5, &policy, &config, true, || 1)
            .is_none());
        assert!(chain
            .decide(r, 12, 0.0, phi(1), 0.0, &policy, &config, true, || 1)
            .is_none());
        assert!(chain
            .decide(r, 20, 1.0, phi(2), 0.0, &policy, &config, true, || 1)
            .is_none());
        let u = chain
            .decide(r, 30, 0.0, phi(9), 0.25, &policy, &config, true, || 1)
            .unwrap();
        // τ = tick 10 (3 decisions back). G = (0 − 0.02) + (1 − 0.08) + (0 − 0.1) + 0.25 = 1.05,
        // δ = 1.05 − 0.5 = 0.55; r̄ moves towards the 1 reward of 20 ticks: β·(1/20 − 0.01).
        assert_eq!(u.phi, phi(0));
        assert!(
            (u.alpha_delta - 0.1 * 0.55).abs() < 1e-6,
            "{}",
            u.alpha_delta
        );
        assert!((u.beta_delta - 0.2 * (1.0 / 20.0 - 0.01)).abs() < 1e-7);
        // The next step credits tick 12.
        let u = chain
            .decide(r, 31, 0.0, phi(9), 0.25, &policy, &config, true, || 1)
            .unwrap();
        assert_eq!(u.phi, phi(1));
    }

    #[test]
    fn no_step_when_not_learning_or_before_n_decisions() {
        let policy = Policy::default();
        let config = AgentConfig {
            n_step: 2,
            ..AgentConfig::default()
        };
        let mut chain = Chain::default();
        let r = RobotId(1);
        assert!(chain
            .decide(r, 1, 1.0, phi(0), 0.0, &policy, &config, true, || 1)
            .is_none());
        assert!(chain
            .decide(r, 2, 1.0, phi(0), 0.0, &policy, &config, false, || 1)
            .is_none());
        assert!(chain
            .decide(r, 3, 1.0, phi(0), 0.0, &policy, &config, true, || 1)
            .is_some());
    }
}
