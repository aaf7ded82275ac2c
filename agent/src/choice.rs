//! The choice of a goal from its utilities (eq. 4, Algorithm 1 line 11):
//! ε-greedy with a tie rule.
//!
//! **Ties.** Goals whose utility is within `switch_margin` of the best are
//! ties. The current goal is kept if it is among them, otherwise one of them is
//! drawn uniformly. Buildings that nobody else intends have exactly equal
//! utility (their φ are identical), so a plain argmax would either always pick
//! the first one (every robot the same building) or, breaking ties at random
//! each time, make the robot hop between equivalent buildings forever, paying
//! the flight each time. The authors broke ties with a movement cost instead;
//! that is available as an explicit option (`movement_cost`, off by default),
//! subtracted here before the comparison, never in learning.

use imarl_sim::Rng;

/// Picks an index into `utilities` (non-empty): with probability `epsilon` a
/// uniformly random one, else the best one with the tie rule above
/// (`current`: the index of the current goal among them, if it is a candidate).
pub fn choose(
    utilities: &[f64],
    current: Option<usize>,
    epsilon: f64,
    switch_margin: f64,
    rng: &mut Rng,
) -> usize {
    assert!(!utilities.is_empty(), "no candidate goal to choose from");
    if epsilon > 0.0 && rng.chance(epsilon) {
        return rng.below(utilities.len() as u64) as usize;
    }
    let best = utilities.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let is_tie = |u: f64| u >= best - switch_margin;
    if let Some(c) = current {
        if is_tie(utilities[c]) {
            return c;
        }
    }
    let ties = utilities.iter().filter(|&&u| is_tie(u)).count();
    let pick = if ties > 1 {
        rng.below(ties as u64) as usize
    } else {
        0
    };
    utilities
        .iter()
        .enumerate()
        .filter(|&(_, &u)| is_tie(u))
        .nth(pick)
        .map(|(i, _)| i)
        // Only when no utility is a number (a diverged θ): keep the goal.
        .unwrap_or(current.unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_picks_the_best() {
        let mut rng = Rng::new(1);
        assert_eq!(choose(&[0.1, 0.9, 0.3], None, 0.0, 1e-4, &mut rng), 1);
    }

    #[test]
    fn the_current_goal_is_kept_among_ties() {
        let mut rng = Rng::new(1);
        for _ in 0..100 {
            assert_eq!(
                choose(&[1.0, 0.2, 1.0, 0.99995], Some(3), 0.0, 1e-4, &mut rng),
                3
            );
        }
    }

    #[test]
    fn ties_without_the_current_goal_are_drawn_uniformly() {
        let mut rng = Rng::new(2);
        let mut seen = [0u32; 4];
        for _ in 0..4000 {
            seen[choose(&[1.0, 0.2, 1.0, 1.0], Some(1), 0.0, 1e-4, &mut rng)] += 1;
        }
        assert_eq!(seen[1], 0);
        // Each of 3 ties ~1333 (binomial sd ≈ 30): ±200 is > 6 sd.
        for i in [0, 2, 3] {
            assert!((seen[i] as i32 - 1333).abs() < 200, "{seen:?}");
        }
    }

    #[test]
    fn epsilon_explores_uniformly() {
        let mut rng = Rng::new(3);
        let n = 20_000;
        let worse = (0..n)
            .filter(|_| choose(&[1.0, 0.0], None, 0.2, 1e-4, &mut rng) == 1)
            .count();
        // P(worse) = ε/2 = 0.1, sd = sqrt(n·0.09) ≈ 42: ±300 is > 7 sd.
        assert!((worse as i64 - 2000).abs() < 300, "{worse}");
    }
}
