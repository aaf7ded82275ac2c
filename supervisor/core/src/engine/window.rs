//! The history window of a call: which observations a call at tick `t` gives
//! its agent, and how they are given. The in-process engine and the agent
//! process both feed agents only through this type, so that a lockstep run of
//! processes and the in-process engine hand every agent the same history.
//!
//! The rule, for a belief window of `w` ticks:
//! - an observation of tick `o` is held by a call at `t` when `o <= t < o + w`;
//!   everything else is dropped before it reaches the agent, so what an agent
//!   knows never depends on how long a sample waited in a buffer;
//! - the robot's own samples (world frames, its camera) of ticks up to `t` are
//!   due at the call; later ones wait for a later call;
//! - teammates' shared sightings are due from batches shared before `t`; a
//!   batch of `t` itself is given by the decision's wait for its sharers.

use imarl_agent::{Agent, Sighting, Source};
use imarl_sim::{HumanId, Pos, RobotId};

/// The belief window of a run, in ticks, and the rule above.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    ticks: u64,
}

impl Window {
    /// A window of `ticks` ticks (the run's [`crate::spec::RunSpec::window`]).
    pub fn new(ticks: u64) -> Self {
        Window { ticks }
    }

    /// Its length in ticks.
    pub fn ticks(self) -> u64 {
        self.ticks
    }

    /// Whether an observation made at `obs_tick` can matter to a call at
    /// `call_tick`.
    pub fn holds(self, obs_tick: u64, call_tick: u64) -> bool {
        obs_tick <= call_tick && obs_tick + self.ticks > call_tick
    }

    /// Whether a staged observation of `obs_tick` is older than any call from
    /// `tick` on can use, so a buffer may forget it.
    pub fn expired(self, obs_tick: u64, tick: u64) -> bool {
        obs_tick + self.ticks <= tick
    }

    /// Whether the robot's own sample (a frame or its camera) of `tick` is
    /// due at a call at `call`; a later one waits for a later call.
    pub fn own_due(tick: u64, call: u64) -> bool {
        tick <= call
    }

    /// Whether a teammate's batch shared at `tick` is due, as history, at a
    /// call at `call`. The batch of the call's own tick is not: a decider
    /// receives it through [`Window::feed_shared`] once its sharers sent it.
    pub fn shared_due(tick: u64, call: u64) -> bool {
        tick < call
    }

    /// Gives `agent` the robots' positions of a frame of `tick`, if a call
    /// at `call` holds that tick.
    pub fn feed_frame(self, agent: &mut Agent, call: u64, tick: u64, poses: &[(RobotId, Pos)]) {
        if self.holds(tick, call) {
            for &(r, pos) in poses {
                agent.observe_robot(tick, r, pos);
            }
        }
    }

    /// Gives `agent` what its own camera saw at `tick`, if a call at `call`
    /// holds that tick.
    pub fn feed_camera(self, agent: &mut Agent, call: u64, tick: u64, seen: &[(HumanId, Pos)]) {
        if self.holds(tick, call) {
            for &(h, pos) in seen {
                agent.observe_human(tick, h, pos, Source::Own);
            }
        }
    }

    /// Gives `agent` the sightings of a teammate's batch that a call at
    /// `call` holds (a batch carries sightings of several ticks).
    pub fn feed_shared(self, agent: &mut Agent, call: u64, sightings: &[Sighting]) {
        for s in sightings.iter().filter(|s| self.holds(s.tick, call)) {
            agent.observe_human(s.tick, s.human, s.pos, Source::Teammate);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Window;

    #[test]
    fn a_call_holds_exactly_the_last_window_ticks() {
        let w = Window::new(3);
        let held: Vec<u64> = (0..10).filter(|&o| w.holds(o, 5)).collect();
        assert_eq!(held, vec![3, 4, 5]);
        assert!(w.expired(2, 5) && !w.expired(3, 5));
    }

    #[test]
    fn own_samples_of_the_call_tick_are_due_shared_ones_are_not() {
        assert!(Window::own_due(5, 5) && !Window::own_due(6, 5));
        assert!(Window::shared_due(4, 5) && !Window::shared_due(5, 5));
    }
}
