//! The baselines of section V-C behind the same [`crate::Agent`] interface.
//!
//! * **Random** (V-C 1): a uniformly random candidate goal (every static
//!   target, and every human observed within `track_recent` ticks), kept for a
//!   random time `K ~ Geometric(1 − q)`, `q = keep_goal_probability` (0.998:
//!   the authors re-decided with probability 1/500 per step).
//! * **Greedy** (V-C 2): track a human whenever one is observed (the nearest
//!   one observed within `track_recent` ticks by the robot's camera or a
//!   teammate), otherwise a random candidate goal; same timer.
//!
//! Both re-decide only when their timer expires, as the authors' baselines did:
//! a `decide` on a reward tick before that keeps the current goal unless it is
//! no longer valid (a tracked human not observed any more). They never learn.

use crate::PolicyKind;
use imarl_sim::{Goal, HumanId, Rng};

/// A baseline's fresh choice among `candidates` (non-empty);
/// `nearest_human` is the nearest recently observed human, if any.
pub fn pick(
    kind: PolicyKind,
    candidates: &[Goal],
    nearest_human: Option<HumanId>,
    rng: &mut Rng,
) -> Goal {
    assert!(!candidates.is_empty(), "no candidate goal");
    match (kind, nearest_human) {
        (PolicyKind::Greedy, Some(h)) => Goal::Track(h),
        _ => candidates[rng.below(candidates.len() as u64) as usize],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use imarl_sim::TargetId;

    #[test]
    fn greedy_tracks_the_nearest_observed_human() {
        let mut rng = Rng::new(5);
        let c = [Goal::Monitor(TargetId(0)), Goal::Track(HumanId(3))];
        assert_eq!(
            pick(PolicyKind::Greedy, &c, Some(HumanId(3)), &mut rng),
            Goal::Track(HumanId(3))
        );
    }

    #[test]
    fn random_is_uniform_over_candidates() {
        let mut rng = Rng::new(6);
        let c = [
            Goal::Monitor(TargetId(0)),
            Goal::Monitor(TargetId(1)),
            Goal::Track(HumanId(3)),
        ];
        let mut seen = [0u32; 3];
        for _ in 0..3000 {
            let g = pick(PolicyKind::Random, &c, Some(HumanId(3)), &mut rng);
            seen[c.iter().position(|&x| x == g).unwrap()] += 1;
        }
        // 1000 each, sd ≈ 26: ±150 is > 5 sd.
        assert!(
            seen.iter().all(|&n| (n as i32 - 1000).abs() < 150),
            "{seen:?}"
        );
    }
}
