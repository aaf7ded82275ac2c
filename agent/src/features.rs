//! The typed linear utility (eq. 5, 6, 10): `Q(h, g_ik) = ⟨θ, φ_ik(h)⟩`.
//!
//! For an own candidate goal `k` of type `K`, `φ_k(h)` has
//! * `φ[self][K][K] = 1`, the own value `θ_ik,ik` (eq. 5);
//! * for every other robot `j` and each of its candidate goals `l`:
//!   `φ[robot][K][type(l) + 4·same(k, l)] += p(g_jl | h)`;
//! * for every human `j` and goal `l`: `φ[human][K][type(l) + 4·same] += p_jl`,
//!   where "same" also holds for every `l` when `k = Track(j)`: all of the
//!   tracked human's goal mass goes to the +4 slots, so θ can learn that
//!   tracking a building-bound human pays.
//!
//! [`Aggregates`] sums the beliefs once per decision into per-type totals
//! `M[a][L]`, per-goal masses `S[a][goal]` and each human's per-type masses;
//! every candidate's φ then takes O(24) ([`Aggregates::features`]).

use crate::inference::{goal_type, Beliefs};
use crate::policy::{theta_index, AgentType, Theta, THETA_LEN};
use imarl_sim::{Goal, GoalType, Scene};

/// The non-zero part of one `φ_k(h)`: the own-goal type and the 8 robot and 8
/// human slots of that type's rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    /// `K`, the type of the own goal.
    pub own_type: GoalType,
    /// `φ[robot][K][s]`, `s = type(l) + 4·same`.
    pub robot: [f32; 8],
    /// `φ[human][K][s]`.
    pub human: [f32; 8],
}

impl Features {
    /// `Q = ⟨θ, φ⟩` (eq. 6), summed in θ's index order, so it equals
    /// [`Theta::dot`] of [`Features::to_phi`] bit for bit.
    pub fn q(&self, theta: &Theta) -> f32 {
        let k = self.own_type as usize;
        let mut q = 0.0f32;
        q += theta.own_value(self.own_type);
        for (t, p) in theta.0[32 + k * 8..32 + k * 8 + 8].iter().zip(&self.robot) {
            q += t * p;
        }
        for (t, p) in theta.0[64 + k * 8..64 + k * 8 + 8].iter().zip(&self.human) {
            q += t * p;
        }
        q
    }

    /// The full feature vector `φ_k(h)` (= ∇Q, eq. 8).
    pub fn to_phi(&self) -> [f32; THETA_LEN] {
        let mut phi = [0.0f32; THETA_LEN];
        let k = self.own_type;
        phi[theta_index(AgentType::Own, k, k, false)] = 1.0;
        let base = k as usize * 8;
        phi[32 + base..32 + base + 8].copy_from_slice(&self.robot);
        phi[64 + base..64 + base + 8].copy_from_slice(&self.human);
        phi
    }
}

/// The beliefs summed once per decision.
#[derive(Debug, Clone, Default)]
pub struct Aggregates {
    /// `M[a][L]`, a = robot (0), human (1): total mass on goals of type L.
    total: [[f32; 4]; 2],
    /// Robots' mass on each goal of [`Beliefs::robot_goals`].
    robot_mass: Vec<f32>,
    /// Humans' mass on each static target (by target index).
    human_mass: Vec<f32>,
    /// Each known human's mass per goal type (its whole distribution).
    tracked: Vec<[f32; 4]>,
    /// Goal type of each of [`Beliefs::robot_goals`].
    robot_goal_type: Vec<GoalType>,
}

impl Aggregates {
    /// Sums `beliefs` (reusing the buffers).
    pub fn update(&mut self, beliefs: &Beliefs, scene: &Scene) {
        self.total = [[0.0; 4]; 2];
        let goals = beliefs.robot_goals();
        self.robot_goal_type.clear();
        self.robot_goal_type
            .extend(goals.iter().map(|&g| goal_type(scene, g)));
        self.robot_mass.clear();
        self.robot_mass.resize(goals.len(), 0.0);
        for (_, belief) in beliefs.robots() {
            for (i, &p) in belief.iter().enumerate() {
                self.robot_mass[i] += p;
            }
        }
        for (i, &m) in self.robot_mass.iter().enumerate() {
            self.total[0][self.robot_goal_type[i] as usize] += m;
        }
        self.human_mass.clear();
        self.human_mass.resize(beliefs.n_targets(), 0.0);
        self.tracked.clear();
        let human_goals = beliefs.human_goals();
        for (_, belief) in beliefs.humans() {
            let mut types = [0.0f32; 4];
            for (j, &p) in belief.iter().enumerate() {
                let t = human_goals[j];
                self.human_mass[t.index()] += p;
                types[GoalType::from(scene.targets[t.index()].kind) as usize] += p;
            }
            for (total, m) in self.total[1].iter_mut().zip(types) {
                *total += m;
            }
            self.tracked.push(types);
        }
    }

    /// `φ_k(h)` for the own candidate goal `goal`, whose index in
    /// [`Beliefs::robot_goals`] is `index` (O(24)).
    pub fn features(&self, goal: Goal, index: usize) -> Features {
        let k = self.robot_goal_type[index];
        let ku = k as usize;
        let mut robot = [0.0f32; 8];
        let mut human = [0.0f32; 8];
        robot[..4].copy_from_slice(&self.total[0]);
        let same = self.robot_mass[index];
        robot[ku] -= same;
        robot[ku + 4] = same;
        human[..4].copy_from_slice(&self.total[1]);
        match goal {
            Goal::Monitor(t) => {
                let same = self.human_mass[t.index()];
                human[ku] -= same;
                human[ku + 4] = same;
            }
            Goal::Track(_) => {
                let n_targets = self.human_mass.len();
                let types = self.tracked[index - n_targets];
                for (h, m) in human[..4].iter_mut().zip(types) {
                    *h -= m;
                }
                human[4..].copy_from_slice(&types);
            }
        }
        Features {
            own_type: k,
            robot,
            human,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_equals_the_dot_product_of_the_full_phi() {
        let mut theta = Theta::zeros();
        for (i, t) in theta.0.iter_mut().enumerate() {
            *t = (i as f32 * 0.37).sin();
        }
        let f = Features {
            own_type: GoalType::Entrance,
            robot: [0.1, 0.2, 0.0, 0.3, 0.4, 0.0, 0.0, 0.0],
            human: [0.5, 0.0, 0.0, 0.0, 0.0, 0.25, 0.0, 0.0],
        };
        let phi = f.to_phi();
        assert_eq!(
            phi[theta_index(
                AgentType::Own,
                GoalType::Entrance,
                GoalType::Entrance,
                false
            )],
            1.0
        );
        assert_eq!(phi[32 + 8 + 4], 0.4);
        assert_eq!(phi[64 + 8 + 5], 0.25);
        assert_eq!(f.q(&theta).to_bits(), theta.dot(&phi).to_bits());
        // By hand: θ[0][1][1] + 0.1θ[1][1][0] + 0.2θ[1][1][1] + 0.3θ[1][1][3] + 0.4θ[1][1][4]
        //          + 0.5θ[2][1][0] + 0.25θ[2][1][5].
        let t = |i: usize| theta.0[i] as f64;
        let by_hand = t(9)
            + 0.1 * t(40)
            + 0.2 * t(41)
            + 0.3 * t(43)
            + 0.4 * t(44)
            + 0.5 * t(72)
            + 0.25 * t(77);
        assert!((f.q(&theta) as f64 - by_hand).abs() < 1e-6);
    }
}
