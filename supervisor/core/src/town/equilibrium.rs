//! When did the team settle? The paper's equilibrium (section V-D): the robots
//! monitor pairwise different buildings, and stay so.

use imarl_sim::{Goal, TargetKind, World};
use serde::{Deserialize, Serialize};

/// How many consecutive ticks of pairwise different buildings make an
/// equilibrium: 500 ticks, about five building entries at the default spawn
/// rates, long enough that no robot is merely passing through.
pub const EQUILIBRIUM_WINDOW: u64 = 500;

/// Tracks, tick by tick, whether every present robot hovers over its own building.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EquilibriumTracker {
    /// Start of the current run of distinct ticks.
    run_start: Option<u64>,
    /// First tick of the first run that lasted [`EQUILIBRIUM_WINDOW`] ticks.
    pub equilibrium_tick: Option<u64>,
    /// Distinct ticks since `equilibrium_tick`.
    distinct_after: u64,
    /// Ticks observed since `equilibrium_tick`.
    total_after: u64,
}

/// Whether every present robot monitors a building, the buildings are pairwise
/// different, and each robot is over its building (door inside its camera).
pub fn distinct_buildings(world: &World) -> bool {
    let scene = world.scene();
    let mut used = 0u128;
    let mut any = false;
    for (robot, pos) in world.robots() {
        any = true;
        let Some(Goal::Monitor(target)) = world.goal(robot) else {
            return false;
        };
        let t = &scene.targets[target.index()];
        if t.kind != TargetKind::Building || (t.pos - pos).norm() > scene.camera_radius {
            return false;
        }
        let bit = 1u128 << (target.index() % 128);
        if used & bit != 0 {
            return false;
        }
        used |= bit;
    }
    any
}

impl EquilibriumTracker {
    /// Records whether the robots sat on pairwise different buildings at `tick`.
    pub fn record(&mut self, tick: u64, distinct: bool) {
        if self.equilibrium_tick.is_some() {
            self.total_after += 1;
            self.distinct_after += distinct as u64;
            return;
        }
        if !distinct {
            self.run_start = None;
            return;
        }
        let start = *self.run_start.get_or_insert(tick);
        if tick + 1 - start >= EQUILIBRIUM_WINDOW {
            self.equilibrium_tick = Some(start);
            self.total_after = EQUILIBRIUM_WINDOW;
            self.distinct_after = EQUILIBRIUM_WINDOW;
        }
    }

    /// Share of ticks from the equilibrium on with pairwise different buildings.
    pub fn distinct_fraction(&self) -> Option<f64> {
        self.equilibrium_tick
            .map(|_| self.distinct_after as f64 / self.total_after.max(1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_equilibrium_needs_a_full_window() {
        let mut e = EquilibriumTracker::default();
        for t in 0..EQUILIBRIUM_WINDOW - 1 {
            e.record(t, true);
        }
        assert_eq!(e.equilibrium_tick, None);
        e.record(EQUILIBRIUM_WINDOW - 1, true);
        assert_eq!(e.equilibrium_tick, Some(0));
    }

    #[test]
    fn a_broken_run_starts_over_and_the_fraction_counts_after() {
        let mut e = EquilibriumTracker::default();
        e.record(0, true);
        e.record(1, false);
        for t in 2..2 + EQUILIBRIUM_WINDOW {
            e.record(t, true);
        }
        assert_eq!(e.equilibrium_tick, Some(2));
        for t in 0..EQUILIBRIUM_WINDOW {
            e.record(1000 + t, t % 2 == 0);
        }
        assert_eq!(e.distinct_fraction(), Some(0.75));
    }
}
