//! θ explained (section IV-B, Fig. 7): every entry read as one of the five
//! pair-wise relations, printed as markdown tables.
//!
//! ```
//! use imarl_agent::{explain, Theta};
//! let table = explain::markdown(&Theta::zeros(), 1e-3);
//! assert!(table.contains("| robot | building | building |"));
//! ```

use crate::policy::{AgentType, Theta};
use imarl_sim::GoalType;
use std::fmt::Write;

/// `|θ|` below this reads as negligible in [`Theta`]'s `Display`.
pub const DEFAULT_EPSILON: f32 = 1e-3;

impl std::fmt::Display for Theta {
    /// [`markdown`] with [`DEFAULT_EPSILON`].
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&markdown(self, DEFAULT_EPSILON))
    }
}

/// The five pair-wise relations of section IV-B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Relation {
    /// 1) `θ_ik,jk > 0`: cooperation by achieving the same goal.
    CooperationSameGoal,
    /// 2) `θ_ik,jl > 0, k ≠ l`: cooperation by achieving different goals.
    CooperationDifferentGoals,
    /// 3) `θ_ik,jk < 0`: competition on the same goal.
    CompetitionSameGoal,
    /// 4) `θ_ik,jl < 0, k ≠ l`: competition by pursuing different goals.
    CompetitionDifferentGoals,
    /// 5) `|θ| < ε`: the other agent's intent has no effect.
    Negligible,
}

impl Relation {
    /// The relation a value `v` of a same-target or different-target entry expresses.
    pub fn of(v: f32, same_target: bool, epsilon: f32) -> Relation {
        match (v.abs() < epsilon, v > 0.0, same_target) {
            (true, _, _) => Relation::Negligible,
            (false, true, true) => Relation::CooperationSameGoal,
            (false, true, false) => Relation::CooperationDifferentGoals,
            (false, false, true) => Relation::CompetitionSameGoal,
            (false, false, false) => Relation::CompetitionDifferentGoals,
        }
    }

    /// A lowercase label.
    pub fn label(self) -> &'static str {
        match self {
            Relation::CooperationSameGoal => "cooperation on the same goal",
            Relation::CooperationDifferentGoals => "cooperation by different goals",
            Relation::CompetitionSameGoal => "competition on the same goal",
            Relation::CompetitionDifferentGoals => "competition by different goals",
            Relation::Negligible => "negligible",
        }
    }
}

/// Whether the same-target slot `θ[a][k][l + 4]` can ever be non-zero: for a
/// robot the same target has the same type; a human's goals are buildings and
/// entrances, and every one of them counts as "same" when `k` tracks that human.
pub fn same_slot_used(a: AgentType, k: GoalType, l: GoalType) -> bool {
    match a {
        AgentType::Own => false,
        AgentType::Robot => k == l,
        AgentType::Human => {
            matches!(l, GoalType::Building | GoalType::Entrance) && (k == GoalType::Track || k == l)
        }
    }
}

/// One row of the explanation: agent type, own goal type `k`, other goal type `l`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The other agent's type (robot or human).
    pub agent: AgentType,
    /// The own goal type.
    pub own: GoalType,
    /// The other agent's goal type.
    pub other: GoalType,
    /// `θ[a][k][l + 4]`, when that slot can be non-zero.
    pub same_target: Option<f32>,
    /// `θ[a][k][l]`.
    pub different_target: f32,
}

impl Row {
    /// The relations this row shows (the same-target one first), negligible ones left out.
    pub fn relations(&self, epsilon: f32) -> Vec<Relation> {
        let mut out = Vec::new();
        if let Some(v) = self.same_target {
            out.push(Relation::of(v, true, epsilon));
        }
        out.push(Relation::of(self.different_target, false, epsilon));
        out.retain(|&r| r != Relation::Negligible);
        out
    }
}

/// Every (robot | human) × k × l row, in θ's index order.
pub fn rows(theta: &Theta) -> Vec<Row> {
    let mut out = Vec::with_capacity(32);
    for agent in [AgentType::Robot, AgentType::Human] {
        for own in GoalType::ALL {
            for other in GoalType::ALL {
                out.push(Row {
                    agent,
                    own,
                    other,
                    same_target: same_slot_used(agent, own, other)
                        .then(|| theta.get(agent, own, other, true)),
                    different_target: theta.get(agent, own, other, false),
                });
            }
        }
    }
    out
}

/// θ as markdown: the own values `θ[self][k][k]`, then one row per
/// (agent type, own goal type k, other goal type l) with the same-target and
/// different-target values and the relation kinds (`|θ| < epsilon`: negligible).
pub fn markdown(theta: &Theta, epsilon: f32) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### Own values θ[self][k][k] (eq. 5)\n");
    let _ = writeln!(s, "| own goal k | value |");
    let _ = writeln!(s, "|---|---:|");
    for k in GoalType::ALL {
        let _ = writeln!(s, "| {} | {:+.4} |", k.label(), theta.own_value(k));
    }
    let _ = writeln!(
        s,
        "\n### Influence of other agents' intents θ[a][k][l] (section IV-B)\n"
    );
    let _ = writeln!(
        s,
        "| agent | own goal k | other goal l | same target | different target | relation |"
    );
    let _ = writeln!(s, "|---|---|---|---:|---:|---|");
    for row in rows(theta) {
        let same = row
            .same_target
            .map_or("—".to_owned(), |v| format!("{v:+.4}"));
        let relations = row.relations(epsilon);
        let relation = if relations.is_empty() {
            Relation::Negligible.label().to_owned()
        } else {
            relations
                .iter()
                .map(|r| r.label())
                .collect::<Vec<_>>()
                .join("; ")
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:+.4} | {} |",
            row.agent.label(),
            row.own.label(),
            row.other.label(),
            same,
            row.different_target,
            relation
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::theta_index;

    #[test]
    fn the_table_labels_each_relation_kind() {
        let mut theta = Theta::zeros();
        theta.0[theta_index(
            AgentType::Own,
            GoalType::Building,
            GoalType::Building,
            false,
        )] = 0.8;
        theta.0[theta_index(
            AgentType::Robot,
            GoalType::Building,
            GoalType::Building,
            true,
        )] = -0.5;
        theta.0[theta_index(
            AgentType::Robot,
            GoalType::Building,
            GoalType::Building,
            false,
        )] = 0.2;
        theta.0[theta_index(
            AgentType::Human,
            GoalType::Building,
            GoalType::Building,
            true,
        )] = 0.3;
        let md = markdown(&theta, 1e-3);
        assert!(md.contains("| building | +0.8000 |"), "{md}");
        assert!(md.contains(
            "| robot | building | building | -0.5000 | +0.2000 | competition on the same goal; cooperation by different goals |"
        ));
        assert!(md.contains(
            "| human | building | building | +0.3000 | +0.0000 | cooperation on the same goal |"
        ));
        assert!(md.contains("| robot | building | entrance | — | +0.0000 | negligible |"));
        assert_eq!(rows(&theta).len(), 32);
        assert_eq!(theta.to_string(), markdown(&theta, DEFAULT_EPSILON));
    }

    #[test]
    fn relation_follows_section_iv_b() {
        assert_eq!(Relation::of(0.5, true, 0.01), Relation::CooperationSameGoal);
        assert_eq!(
            Relation::of(-0.5, false, 0.01),
            Relation::CompetitionDifferentGoals
        );
        assert_eq!(Relation::of(0.005, true, 0.01), Relation::Negligible);
    }
}
