//! What one tick produced: entry events (the reward ledger) and each robot's
//! reward, paid by the paper's rule (section V-B): +1/m to each of the m robots
//! observing an entry, −1/n to each of the n present robots when none does.

use crate::ids::{HumanId, RobotId, RobotSet, TargetId};
use crate::reward::RewardRule;
use serde::{Deserialize, Serialize};

/// A human entered a building: the reward rule's input and the ledger's record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EntryEvent {
    /// The tick it happened on.
    pub tick: u64,
    /// Who entered.
    pub human: HumanId,
    /// Which building.
    pub building: TargetId,
    /// The robots observing it at that tick (camera disc or tracking).
    pub observers: RobotSet,
    /// The robots present in the world at that tick (the `n` of −1/n).
    pub present: RobotSet,
    /// Reward paid to each observer (+1/m) or, when no robot observed it, to each present robot (−1/n).
    /// `0.0` when no robot was present at all (nobody to pay).
    pub reward_each: f32,
    /// Paid to every present robot (the scene's [`RewardRule::Team`]).
    #[serde(default)]
    pub team: bool,
}

impl EntryEvent {
    /// The event for an entry seen by `observers` among `present`, with the
    /// paper's reward: `+1/m` for `m >= 1` observers, else `−1/n` for `n`
    /// present robots (`0` when `n = 0`).
    pub fn new(
        tick: u64,
        human: HumanId,
        building: TargetId,
        observers: RobotSet,
        present: RobotSet,
    ) -> EntryEvent {
        Self::with_rule(
            tick,
            human,
            building,
            observers,
            present,
            RewardRule::Observers,
        )
    }

    /// An entry event under a scene's reward rule.
    pub fn with_rule(
        tick: u64,
        human: HumanId,
        building: TargetId,
        observers: RobotSet,
        present: RobotSet,
        rule: RewardRule,
    ) -> EntryEvent {
        let n = present.len().max(1) as f32;
        let reward_each = match rule {
            RewardRule::Observers if !observers.is_empty() => 1.0 / observers.len() as f32,
            RewardRule::Team if !observers.is_empty() => 1.0 / n,
            _ if !present.is_empty() => -1.0 / n,
            _ => 0.0,
        };
        EntryEvent {
            team: rule == RewardRule::Team,
            tick,
            human,
            building,
            observers,
            present,
            reward_each,
        }
    }

    /// Whether at least one robot saw the entry.
    pub fn captured(&self) -> bool {
        !self.observers.is_empty()
    }

    /// The robots this event pays `reward_each` to: the observers, or every
    /// present robot when nobody observed it.
    pub fn paid(&self) -> RobotSet {
        if self.captured() && !self.team {
            self.observers
        } else {
            self.present
        }
    }
}

/// What one `step()` produced. Borrowed from the world; its buffers are reused.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepOutcome {
    /// The tick the world is now at.
    pub tick: u64,
    /// Entry events of this tick (usually none).
    pub entries: Vec<EntryEvent>,
    /// Reward of each robot slot this tick (0 when none), indexed by `RobotId`.
    pub rewards: Vec<f32>,
    /// Robots that received a reward this tick (a reward can sum to 0.0 exactly only in theory).
    pub rewarded: RobotSet,
    /// Robots whose goal ended this tick (their tracked human left the town).
    pub goal_ended: RobotSet,
}

impl StepOutcome {
    /// Empties the outcome for a new tick with `slots` robot slots, keeping
    /// the buffers' capacity (no allocation unless the slot count grew).
    pub(super) fn reset(&mut self, tick: u64, slots: usize) {
        self.tick = tick;
        self.entries.clear();
        self.rewards.clear();
        self.rewards.resize(slots, 0.0);
        self.rewarded = RobotSet::EMPTY;
        self.goal_ended = RobotSet::EMPTY;
    }

    /// Records an entry and adds its reward to every robot it pays.
    pub(super) fn pay(&mut self, event: EntryEvent) {
        for robot in event.paid().iter() {
            self.rewards[robot.index()] += event.reward_each;
            self.rewarded.insert(robot);
        }
        self.entries.push(event);
    }

    /// The reward of `robot` this tick (0 for a slot that does not exist).
    pub fn reward(&self, robot: RobotId) -> f32 {
        self.rewards.get(robot.index()).copied().unwrap_or(0.0)
    }
}
