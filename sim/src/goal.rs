//! What a robot can pursue (section V: monitor a static target or track a human)
//! and the four goal types that index θ.

use crate::ids::{HumanId, TargetId};
use serde::{Deserialize, Serialize};

/// The three kinds of static target of Fig. 4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetKind {
    /// A building of interest: humans enter it at its door point.
    Building,
    /// A point on the town's border where humans come in and leave.
    Entrance,
    /// A road junction.
    Crossroad,
}

/// A robot's goal: hover over a static target, or follow a human.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Goal {
    /// Fly to the target and hover over it.
    Monitor(TargetId),
    /// Follow the human (it stays in the camera while tracked).
    Track(HumanId),
}

/// The type of a goal, the axis θ is indexed by (section V-A b).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum GoalType {
    /// Monitor a building.
    Building = 0,
    /// Monitor an entrance.
    Entrance = 1,
    /// Monitor a crossroad.
    Crossroad = 2,
    /// Track a human.
    Track = 3,
}

impl GoalType {
    /// Every goal type, in θ's index order.
    pub const ALL: [GoalType; 4] = [
        GoalType::Building,
        GoalType::Entrance,
        GoalType::Crossroad,
        GoalType::Track,
    ];

    /// The index of this type on θ's goal axes.
    pub fn index(self) -> usize {
        self as usize
    }

    /// A short lowercase label for tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            GoalType::Building => "building",
            GoalType::Entrance => "entrance",
            GoalType::Crossroad => "crossroad",
            GoalType::Track => "track",
        }
    }
}

impl From<TargetKind> for GoalType {
    fn from(kind: TargetKind) -> Self {
        match kind {
            TargetKind::Building => GoalType::Building,
            TargetKind::Entrance => GoalType::Entrance,
            TargetKind::Crossroad => GoalType::Crossroad,
        }
    }
}
