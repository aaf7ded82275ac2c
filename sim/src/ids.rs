//! Identifiers of the things in a town. Plain newtypes so a robot can never be
//! passed where a human is expected.

use serde::{Deserialize, Serialize};

/// The most robots one world (and one run) can hold. Robot sets are `u128`
/// bitmasks ([`RobotSet`]), and the wire messages size their arrays by this.
pub const MAX_ROBOTS: usize = 128;

/// A robot's slot in the world, `0..MAX_ROBOTS`. Stable for the whole run: a
/// restarted agent process drives the same `RobotId`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RobotId(pub u16);

/// A human, numbered in spawn order from 0. Never reused within a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct HumanId(pub u32);

/// A static target (building, entrance or crossroad): its index in
/// [`crate::Scene::targets`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TargetId(pub u16);

impl RobotId {
    /// The slot as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl TargetId {
    /// The target as an index into [`crate::Scene::targets`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A set of robots as a bitmask: bit `i` is robot `i`. Copy, no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct RobotSet(pub u128);

impl RobotSet {
    /// The empty set.
    pub const EMPTY: RobotSet = RobotSet(0);

    /// Adds `robot` to the set.
    pub fn insert(&mut self, robot: RobotId) {
        self.0 |= 1u128 << robot.0;
    }

    /// Removes `robot` from the set.
    pub fn remove(&mut self, robot: RobotId) {
        self.0 &= !(1u128 << robot.0);
    }

    /// Whether `robot` is in the set.
    pub fn contains(self, robot: RobotId) -> bool {
        self.0 & (1u128 << robot.0) != 0
    }

    /// How many robots are in the set.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The robots in ascending order.
    pub fn iter(self) -> impl Iterator<Item = RobotId> {
        let mut rest = self.0;
        std::iter::from_fn(move || {
            (rest != 0).then(|| {
                let i = rest.trailing_zeros();
                rest &= rest - 1;
                RobotId(i as u16)
            })
        })
    }

    /// The set as the wire's little-endian words (`words[0]`: robots 0–63).
    pub fn to_words(self) -> [u64; 2] {
        [self.0 as u64, (self.0 >> 64) as u64]
    }

    /// The set of the wire's words ([`RobotSet::to_words`]).
    pub fn from_words(words: [u64; 2]) -> RobotSet {
        RobotSet(u128::from(words[0]) | u128::from(words[1]) << 64)
    }
}
