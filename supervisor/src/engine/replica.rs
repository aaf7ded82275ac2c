//! The team's policy as one more copy: every update applied in (tick, robot)
//! order, exactly as each agent applies them, so it equals every agent's θ.
//! The supervisor keeps one (to write `theta.bin` and to restart agents); the
//! in-process engine keeps one too.

use imarl_agent::{Policy, PolicyUpdate};

/// A policy copy with the updates of the newest tick held back until that tick
/// is complete (a later tick appears, or the run ends).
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

    /// Takes one update. Updates arrive in tick order (the lockstep barrier
    /// guarantees it); within a tick in any order.
    pub fn push(&mut self, update: PolicyUpdate) {
        if self.held.first().is_some_and(|h| h.tick < update.tick) {
            self.flush();
        }
        self.held.push(update);
    }

    /// Applies every held update (the run ended or the tick is complete).
    pub fn flush(&mut self) {
        self.held.sort_by_key(|u| (u.tick, u.robot));
        for u in self.held.drain(..) {
            self.through_tick = self.through_tick.max(u.tick);
            self.policy.apply(&u);
        }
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
