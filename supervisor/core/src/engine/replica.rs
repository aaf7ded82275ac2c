//! The team's policy as one more copy: every update applied in (tick, robot)
//! order, exactly as each agent applies them, so it equals every agent's θ.
//! The supervisor keeps one (to write `theta.bin` and to restart agents); the
//! in-process engine keeps one too.

use imarl_agent::{Policy, PolicyUpdate};

/// A policy copy with updates held until every update before a tick is known.
///
/// Updates from different agents do not arrive in tick order (a subscriber
/// drains its publishers one after the other), so the replica applies only
/// updates older than a watermark its owner knows to be complete: in lockstep,
/// every update of a tick is published before the simulator moves past it.
#[derive(Debug, Clone)]
pub struct Replica {
    policy: Policy,
    held: Vec<PolicyUpdate>,
    through_tick: u64,
}

impl Replica {
    /// A replica starting from `policy`.
    pub fn new(policy: Policy) -> Self {
        Replica {
            policy,
            held: Vec::new(),
            through_tick: 0,
        }
    }

    /// Takes one update, in any order.
    pub fn push(&mut self, update: PolicyUpdate) {
        self.held.push(update);
    }

    /// Applies every held update with tick < `tick`, in (tick, robot) order.
    pub fn apply_before(&mut self, tick: u64) {
        if self.held.iter().all(|u| u.tick >= tick) {
            return;
        }
        self.held.sort_by_key(|u| (u.tick, u.robot));
        let n = self.held.partition_point(|u| u.tick < tick);
        for u in self.held.drain(..n) {
            self.through_tick = self.through_tick.max(u.tick);
            self.policy.apply(&u);
        }
    }

    /// Applies every held update (the run ended).
    pub fn flush(&mut self) {
        self.apply_before(u64::MAX);
    }

    /// The policy with every complete tick applied.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Every update with tick ≤ this is applied.
    pub fn through_tick(&self) -> u64 {
        self.through_tick
    }
}
