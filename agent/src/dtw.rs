//! Dynamic time warping, the distance `d(Γ_o, Γ_p)` of the Gibbs likelihood
//! (eq. 12; ref. 36 of the paper).
//!
//! **Band.** We constrain the warping path to a Sakoe–Chiba band of radius
//! `band` around the diagonal (default 3 ticks, `AgentConfig::dtw_band`).
//! `Γ_o` and `Γ_p` are sampled at the *same* ticks (the prediction is
//! evaluated at the observation ticks), so the right alignment is close to the
//! diagonal: a few ticks of slack absorb a speed misestimate or a pause, while
//! the band (i) bounds the cost to `O(W · (2·band + 1))` instead of `O(W²)`
//! and (ii) forbids the pathological warps of unconstrained DTW, which could
//! match a whole walked trajectory against the single first predicted point
//! of a "stay here" prediction and call a walker stationary. Band 0 is the
//! lock-step (Euclidean) sum. When the lengths differ the band is widened to
//! `|n − m|` so a path always exists.
//!
//! The point cost is the Euclidean distance in metres; the result is the
//! summed cost of the best path (the caller divides by `len(Γ_o)`).

use imarl_sim::Pos;

/// Reusable buffers for [`dtw`]: no allocation once sized.
#[derive(Debug, Clone, Default)]
pub struct DtwScratch {
    prev: Vec<f32>,
    cur: Vec<f32>,
}

/// The banded DTW cost between `a` and `b`: the minimum, over monotone
/// warping paths from `(0, 0)` to `(n−1, m−1)` with `|i − j| ≤ band`, of the
/// summed Euclidean distances. 0 when either is empty.
pub fn dtw(a: &[Pos], b: &[Pos], band: usize, scratch: &mut DtwScratch) -> f32 {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return 0.0;
    }
    let band = band.max(n.abs_diff(m));
    let DtwScratch { prev, cur } = scratch;
    prev.clear();
    prev.resize(m, f32::INFINITY);
    cur.clear();
    cur.resize(m, f32::INFINITY);
    for (i, &ai) in a.iter().enumerate() {
        let lo = i.saturating_sub(band);
        let hi = (i + band).min(m - 1);
        // Cells outside the band stay infinite; only reset the band of `cur`
        // plus its left neighbour (read by the next cell on the left edge).
        if lo > 0 {
            cur[lo - 1] = f32::INFINITY;
        }
        for j in lo..=hi {
            let cost = (ai - b[j]).norm();
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let up = if i > 0 { prev[j] } else { f32::INFINITY };
                let left = if j > lo { cur[j - 1] } else { f32::INFINITY };
                let diag = if i > 0 && j > 0 {
                    prev[j - 1]
                } else {
                    f32::INFINITY
                };
                up.min(left).min(diag)
            };
            cur[j] = cost + best;
        }
        if hi + 1 < m {
            cur[hi + 1] = f32::INFINITY;
        }
        std::mem::swap(prev, cur);
    }
    prev[m - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(xs: &[f32]) -> Vec<Pos> {
        xs.iter().map(|&x| Pos::new(x, 0.0)).collect()
    }

    fn d(a: &[f32], b: &[f32], band: usize) -> f32 {
        dtw(&line(a), &line(b), band, &mut DtwScratch::default())
    }

    #[test]
    fn identical_sequences_are_at_distance_zero() {
        let a = [0.0, 1.5, 2.0, 7.0, 7.0];
        assert_eq!(d(&a, &a, 3), 0.0);
        assert_eq!(d(&a, &a, 0), 0.0);
    }

    #[test]
    fn a_shifted_duplicated_point_is_absorbed_by_warping() {
        // a = 0 1 2, b = 0 0 1. Cost matrix |a_i − b_j| rows 0 0 1 / 1 1 0 / 2 2 1.
        // Best path (0,0) (0,1) (1,2) (2,2): 0 + 0 + 0 + 1 = 1 (lock-step: 0 + 1 + 1 = 2).
        assert_eq!(d(&[0.0, 1.0, 2.0], &[0.0, 0.0, 1.0], 1), 1.0);
        // A duplicated sample costs nothing: 0 1 2 vs 0 1 1 2 (lengths differ).
        assert_eq!(d(&[0.0, 1.0, 2.0], &[0.0, 1.0, 1.0, 2.0], 0), 0.0);
    }

    #[test]
    fn the_band_limits_the_warp() {
        // b is a delayed by 2 samples. Band 0: lock-step sum 0+1+2+2+2+2 = 9.
        let a = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [0.0, 0.0, 0.0, 1.0, 2.0, 3.0];
        assert_eq!(d(&a, &b, 0), 9.0);
        // Band 1: (0,0)(0,1)(1,2)(2,3)(3,4)(4,5)(5,5) = 0+0+1+1+1+1+2 = 6.
        assert_eq!(d(&a, &b, 1), 6.0);
        // Band 2: (0,0)(0,1)(0,2)(1,3)(2,4)(3,5)(4,5)(5,5) = 0+0+0+0+0+0+1+2 = 3.
        assert_eq!(d(&a, &b, 2), 3.0);
        // A wider band cannot do worse.
        assert!(d(&a, &b, 5) <= 3.0);
    }

    #[test]
    fn two_dimensional_points_use_euclidean_cost() {
        let a = [Pos::new(0.0, 0.0), Pos::new(3.0, 4.0)];
        let b = [Pos::new(0.0, 0.0), Pos::new(0.0, 0.0)];
        assert_eq!(dtw(&a, &b, 0, &mut DtwScratch::default()), 5.0);
    }
}
