//! When a simulator starts its clock: once the team it was launched with
//! has joined. Lockstep has nothing to decide without its agents; a realtime
//! clock started beside 64 agents that are still starting falls behind
//! before their first decision, and their start-up would count as lateness.
//! Pure: the simulator counts the robots and measures the wait.

use std::time::Duration;

/// How long a simulator waits for its team, and what it does then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamWait {
    /// Robots the run was launched with.
    pub team: usize,
    /// The longest wait.
    pub limit: Duration,
    /// Whether the clock starts anyway at the limit or on a stop (realtime:
    /// a robot that never comes must not hold a run that keeps time), or the
    /// simulator gives up (lockstep: it would wait on that robot every tick).
    pub start_anyway: bool,
}

/// What the simulator does after a look at its team.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// Not all there yet: look again.
    Wait,
    /// Every robot is accounted for: start the clock.
    Start,
    /// The limit passed (or a stop came) with robots missing: start anyway.
    StartShort,
    /// The limit passed (or a stop came) with robots missing: give up.
    GiveUp,
}

impl TeamWait {
    /// Lockstep: up to 60 s, then the run fails.
    pub fn lockstep(team: usize) -> Self {
        TeamWait {
            team,
            limit: Duration::from_secs(60),
            start_anyway: false,
        }
    }

    /// Realtime: up to 30 s (64 agents take 12 s to start on 2 loaded
    /// cores), then the clock starts with whoever is there.
    pub fn realtime(team: usize) -> Self {
        TeamWait {
            team,
            limit: Duration::from_secs(30),
            start_anyway: true,
        }
    }

    /// The gate after `waited`, with `present` robots accounted for and
    /// `stopped` whether a stop was asked for.
    pub fn gate(&self, present: usize, stopped: bool, waited: Duration) -> Gate {
        if stopped && !self.start_anyway {
            Gate::GiveUp
        } else if present >= self.team {
            Gate::Start
        } else if stopped || waited > self.limit {
            if self.start_anyway {
                Gate::StartShort
            } else {
                Gate::GiveUp
            }
        } else {
            Gate::Wait
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: fn(u64) -> Duration = Duration::from_secs;

    #[test]
    fn the_clock_starts_when_the_whole_team_is_there() {
        for w in [TeamWait::lockstep(64), TeamWait::realtime(64)] {
            assert_eq!(w.gate(63, false, S(1)), Gate::Wait);
            assert_eq!(w.gate(64, false, S(1)), Gate::Start);
            assert_eq!(w.gate(64, false, S(0)), Gate::Start);
        }
    }

    #[test]
    fn at_the_limit_realtime_starts_short_and_lockstep_gives_up() {
        let (rt, ls) = (TeamWait::realtime(3), TeamWait::lockstep(3));
        assert_eq!(rt.gate(2, false, S(30)), Gate::Wait);
        assert_eq!(rt.gate(2, false, S(31)), Gate::StartShort);
        assert_eq!(ls.gate(2, false, S(59)), Gate::Wait);
        assert_eq!(ls.gate(2, false, S(61)), Gate::GiveUp);
        // The whole team at the limit still starts normally.
        assert_eq!(rt.gate(3, false, S(31)), Gate::Start);
    }

    #[test]
    fn a_stop_ends_the_wait_at_once() {
        assert_eq!(TeamWait::realtime(3).gate(1, true, S(0)), Gate::StartShort);
        assert_eq!(TeamWait::lockstep(3).gate(1, true, S(0)), Gate::GiveUp);
        assert_eq!(TeamWait::lockstep(3).gate(3, true, S(0)), Gate::GiveUp);
        assert_eq!(TeamWait::realtime(3).gate(3, true, S(0)), Gate::Start);
    }
}
