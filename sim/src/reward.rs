//! Who a building entry pays: the paper's rule, and the team-wide variant its
//! section V-D compares it with.

use serde::{Deserialize, Serialize};

/// The reward rule of a scene (`[rewards] pay = ...`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardRule {
    /// The paper's rule: the m observers of an entry get +1/m each; when
    /// nobody observed it, each of the n robots gets −1/n.
    #[default]
    Observers,
    /// Every robot is paid for the team: +1/n each when anyone observed the
    /// entry, −1/n each when nobody did (section V-D: "cooperation might not
    /// emerge if a reward is distributed to every robot").
    Team,
}
