//! Who wakes at a tick, and why: the schedule both the simulator process and the
//! in-process engine follow, so a lockstep run and the engine see the same calls.
//!
//! A world steps freely through ticks on which no live agent has anything to
//! decide. At a *decision tick* the deciders are the agents whose keep-goal time
//! ran out, that got a reward, whose goal ended or that just joined. Before they
//! decide, every live agent holding sightings it has not shared yet (inside the
//! belief window) is called to share them, so a decision at tick t uses exactly
//! the team's sightings up to t, whoever slept. An agent that slept long enough
//! for its policy-update buffer to fill halfway is called to catch up.

use imarl_sim::{RobotId, RobotSet, MAX_ROBOTS};

/// What one robot's agent owes the schedule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Slot {
    live: bool,
    /// It decides at this tick unless called earlier.
    next_decision: u64,
    /// Last tick it was called for anything (it shares everything unshared then).
    last_call: Option<u64>,
    /// Last tick its camera saw someone.
    last_sighting: Option<u64>,
    /// Policy updates published since its last call.
    pending_updates: usize,
    /// Joined and not yet decided.
    joined: bool,
}

/// The calls of one decision tick.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Calls {
    /// The tick.
    pub tick: u64,
    /// Agents that decide now.
    pub deciders: RobotSet,
    /// Agents that share their sightings now (deciders wait for these batches).
    pub sharers: RobotSet,
    /// Agents that only drain their policy updates.
    pub catch_up: RobotSet,
}

impl Calls {
    /// Every agent called.
    pub fn called(&self) -> RobotSet {
        RobotSet(self.deciders.0 | self.sharers.0 | self.catch_up.0)
    }

    /// Whether anybody is called.
    pub fn is_empty(&self) -> bool {
        self.called().is_empty()
    }
}

/// The lockstep schedule of a team.
#[derive(Debug, Clone)]
pub struct Schedule {
    slots: [Slot; MAX_ROBOTS],
    window: u64,
    catch_up_after: usize,
}

impl Schedule {
    /// A schedule with no live agent. `window`: the agents' belief window in
    /// ticks (older sightings matter to nobody); `catch_up_after`: how many
    /// unread policy updates trigger a catch-up call (half the buffer).
    pub fn new(window: u64, catch_up_after: usize) -> Self {
        Schedule {
            slots: [Slot::default(); MAX_ROBOTS],
            window,
            catch_up_after,
        }
    }

    /// The robots whose agents are live.
    pub fn live(&self) -> RobotSet {
        let mut set = RobotSet::EMPTY;
        for (i, s) in self.slots.iter().enumerate() {
            if s.live {
                set.insert(RobotId(i as u16));
            }
        }
        set
    }

    /// An agent took over `robot`: it decides at the next decision check.
    pub fn join(&mut self, robot: RobotId) {
        let s = &mut self.slots[robot.index()];
        s.live = true;
        s.joined = true;
        s.pending_updates = 0;
    }

    /// `robot`'s agent is gone: nobody waits for it; its robot keeps its goal.
    pub fn leave(&mut self, robot: RobotId) {
        self.slots[robot.index()].live = false;
    }

    /// `robot`'s camera saw someone at `tick` (it then holds unshared sightings).
    pub fn saw(&mut self, robot: RobotId, tick: u64) {
        self.slots[robot.index()].last_sighting = Some(tick);
    }

    /// `robot` decided at its call and will decide next at `next_decision`.
    pub fn decided(&mut self, robot: RobotId, next_decision: u64) {
        self.slots[robot.index()].next_decision = next_decision;
    }

    /// `count` policy updates were published (every live agent will read them).
    pub fn published_updates(&mut self, count: usize) {
        for s in self.slots.iter_mut().filter(|s| s.live) {
            s.pending_updates += count;
        }
    }

    /// The calls of `tick`, given the robots rewarded and those whose goal ended
    /// at this tick. Marks every called agent as called.
    pub fn plan(&mut self, tick: u64, rewarded: RobotSet, goal_ended: RobotSet) -> Calls {
        let mut calls = Calls {
            tick,
            ..Calls::default()
        };
        for (i, s) in self.slots.iter().enumerate() {
            let robot = RobotId(i as u16);
            if s.live
                && (s.joined
                    || s.next_decision <= tick
                    || rewarded.contains(robot)
                    || goal_ended.contains(robot))
            {
                calls.deciders.insert(robot);
            }
        }
        for (i, s) in self.slots.iter().enumerate() {
            if !s.live {
                continue;
            }
            let robot = RobotId(i as u16);
            let unshared = match (s.last_sighting, s.last_call) {
                (Some(seen), Some(called)) => seen > called,
                (Some(_), None) => true,
                (None, _) => false,
            };
            let recent = s
                .last_sighting
                .is_some_and(|seen| seen + self.window > tick);
            if !calls.deciders.is_empty() && unshared && recent {
                calls.sharers.insert(robot);
            } else if !calls.deciders.contains(robot) && s.pending_updates >= self.catch_up_after {
                calls.catch_up.insert(robot);
            }
        }
        for robot in calls.called().iter() {
            let s = &mut self.slots[robot.index()];
            s.last_call = Some(tick);
            s.pending_updates = 0;
            if calls.deciders.contains(robot) {
                s.joined = false;
            }
        }
        calls
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(robots: &[u16]) -> RobotSet {
        let mut s = RobotSet::EMPTY;
        for &r in robots {
            s.insert(RobotId(r));
        }
        s
    }

    fn team(n: u16) -> Schedule {
        let mut s = Schedule::new(16, 64);
        for r in 0..n {
            s.join(RobotId(r));
        }
        s
    }

    #[test]
    fn joined_agents_decide_first() {
        let mut s = team(3);
        let calls = s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        assert_eq!(calls.deciders, set(&[0, 1, 2]));
    }

    #[test]
    fn quiet_ticks_call_nobody() {
        let mut s = team(2);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        s.decided(RobotId(0), 10);
        s.decided(RobotId(1), 20);
        for t in 1..10 {
            assert!(s.plan(t, RobotSet::EMPTY, RobotSet::EMPTY).is_empty());
        }
        assert_eq!(
            s.plan(10, RobotSet::EMPTY, RobotSet::EMPTY).deciders,
            set(&[0])
        );
    }

    #[test]
    fn rewards_and_ended_goals_force_a_decision() {
        let mut s = team(3);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        for r in 0..3 {
            s.decided(RobotId(r), 100);
        }
        let calls = s.plan(5, set(&[1]), set(&[2]));
        assert_eq!(calls.deciders, set(&[1, 2]));
    }

    #[test]
    fn unshared_recent_sightings_are_shared_before_a_decision() {
        let mut s = team(3);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        for r in 0..3 {
            s.decided(RobotId(r), 100);
        }
        s.saw(RobotId(2), 3);
        // No decision at tick 4: nobody is called, the sighting stays unshared.
        assert!(s.plan(4, RobotSet::EMPTY, RobotSet::EMPTY).is_empty());
        let calls = s.plan(6, set(&[0]), RobotSet::EMPTY);
        assert_eq!(calls.deciders, set(&[0]));
        assert_eq!(calls.sharers, set(&[2]));
        // Shared now: the next decision does not call it again.
        let calls = s.plan(7, set(&[0]), RobotSet::EMPTY);
        assert!(calls.sharers.is_empty());
    }

    #[test]
    fn sightings_older_than_the_window_are_not_worth_a_call() {
        let mut s = team(2);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        s.decided(RobotId(0), 100);
        s.decided(RobotId(1), 100);
        s.saw(RobotId(1), 3);
        let calls = s.plan(3 + 16, set(&[0]), RobotSet::EMPTY);
        assert!(calls.sharers.is_empty());
    }

    #[test]
    fn dead_agents_are_never_called() {
        let mut s = team(2);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        s.leave(RobotId(1));
        s.saw(RobotId(1), 1);
        let calls = s.plan(1, set(&[0, 1]), RobotSet::EMPTY);
        assert_eq!(calls.called(), set(&[0]));
    }

    #[test]
    fn sleepers_catch_up_before_their_update_buffer_fills() {
        let mut s = team(2);
        s.plan(0, RobotSet::EMPTY, RobotSet::EMPTY);
        s.decided(RobotId(0), 1_000);
        s.decided(RobotId(1), 1_000);
        s.published_updates(63);
        assert!(s.plan(1, RobotSet::EMPTY, RobotSet::EMPTY).is_empty());
        s.published_updates(1);
        let calls = s.plan(2, RobotSet::EMPTY, RobotSet::EMPTY);
        assert_eq!(calls.catch_up, set(&[0, 1]));
        assert!(calls.deciders.is_empty());
    }
}
