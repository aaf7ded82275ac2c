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

use crate::simd::with_avx;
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

/// How many sequences [`dtw_lanes`] compares at once for a human's goals
/// (one candidate goal per lane, one AVX register of `f32`).
pub const LANES: usize = 8;

/// One `f32` per lane.
pub type Lanes = [f32; LANES];

/// Reusable buffers for [`dtw_lanes`] of `L` lanes: no allocation once sized.
#[derive(Debug, Clone)]
pub struct LaneScratch<const L: usize = LANES> {
    prev: Vec<[f32; L]>,
    cur: Vec<[f32; L]>,
}

impl<const L: usize> Default for LaneScratch<L> {
    fn default() -> Self {
        LaneScratch {
            prev: Vec::new(),
            cur: Vec::new(),
        }
    }
}

/// [`dtw`] of `a` against `L` sequences at once: point `j` of sequence
/// `k` is `(bx[j][k], by[j][k])`. Lane `k` is bit for bit
/// `dtw(a, b_k, band, _)`: the same costs (`√(dx² + dy²)`, as nalgebra's
/// `norm`), summed along the same recurrence; the minimum of three cells is
/// exact whatever its order, and the band's infinite borders stand for the
/// cells the scalar version leaves out. The lanes share the shape, so the
/// band's bookkeeping is paid once for all of them and the arithmetic runs
/// in SIMD (a belief update values every candidate goal of one agent against
/// the same observed track). With `L` = 16 a cell is two registers whose
/// dependency chains (each cell waits for its left neighbour) interleave.
///
/// When every coordinate is finite no cost can be NaN (a difference of
/// finite numbers is finite or infinite, never NaN), so the minimum needs no
/// NaN handling and is one instruction; the rows then run in AVX2 when the
/// CPU has it (detected at run time; the same IEEE operations in wider
/// registers, so the same bits). Any NaN or infinity takes the plain path.
pub fn dtw_lanes<const L: usize>(
    a: &[Pos],
    bx: &[[f32; L]],
    by: &[[f32; L]],
    band: usize,
    scratch: &mut LaneScratch<L>,
) -> [f32; L] {
    assert_eq!(bx.len(), by.len(), "x and y of the same points");
    let (n, m) = (a.len(), bx.len());
    if n == 0 || m == 0 {
        return [0.0; L];
    }
    let band = band.max(n.abs_diff(m));
    rows_fastest(a, bx, by, band, scratch)
}

with_avx! {
    /// [`rows`] in AVX2 when the CPU has it.
    fn rows_fastest<const L: usize>(a: &[Pos], bx: &[[f32; L]], by: &[[f32; L]], band: usize, scratch: &mut LaneScratch<L>) -> [f32; L] => rows
}

/// [`finite_rows`] when every coordinate is finite, else [`general_rows`].
#[inline(always)]
fn rows<const L: usize>(
    a: &[Pos],
    bx: &[[f32; L]],
    by: &[[f32; L]],
    band: usize,
    scratch: &mut LaneScratch<L>,
) -> [f32; L] {
    if all_finite(a, bx, by) {
        finite_rows(a, bx, by, band, scratch)
    } else {
        general_rows(a, bx, by, band, scratch)
    }
}

/// The bits of `|v|`: below those of infinity exactly when `v` is finite.
#[inline(always)]
fn magnitude(v: f32) -> u32 {
    v.to_bits() & 0x7fff_ffff
}

/// Whether every coordinate of `a`, `bx` and `by` is finite: the largest
/// magnitude's bits (an integer maximum, so no chain of dependent float
/// operations and no branch per value: it runs in SIMD) stay below
/// infinity's only if every value does (a NaN's are above).
#[inline(always)]
fn all_finite<const L: usize>(a: &[Pos], bx: &[[f32; L]], by: &[[f32; L]]) -> bool {
    const INFINITY_BITS: u32 = 0x7f80_0000;
    let points = a
        .iter()
        .fold(0u32, |acc, p| acc.max(magnitude(p.x)).max(magnitude(p.y)));
    let mut lanes = [0u32; L];
    for (x, y) in bx.iter().zip(by) {
        // A plain loop: `array::from_fn` here was left out of line, in SSE.
        for k in 0..L {
            lanes[k] = lanes[k].max(magnitude(x[k])).max(magnitude(y[k]));
        }
    }
    points < INFINITY_BITS && lanes.iter().all(|&v| v < INFINITY_BITS)
}

/// The recurrence of [`dtw_lanes`] (`band` already widened). The rows are
/// stored one column to the right: column 0 is the infinite border left of
/// cell 0, so every cell past the first row reads its three neighbours with
/// no branch. No NaN can occur, so the minimum is a plain compare. Only the
/// border is initialised: every cell a row reads was written by the row
/// before it (its band, or the infinite cell just right of that band), so
/// stale values from an earlier call are never read.
#[inline(always)]
fn finite_rows<const L: usize>(
    a: &[Pos],
    bx: &[[f32; L]],
    by: &[[f32; L]],
    band: usize,
    scratch: &mut LaneScratch<L>,
) -> [f32; L] {
    let infinite = [f32::INFINITY; L];
    let m = bx.len();
    let LaneScratch { prev, cur } = scratch;
    prev.resize(m + 1, infinite);
    cur.resize(m + 1, infinite);
    let (mut prev, mut cur) = (&mut prev[..=m], &mut cur[..=m]);
    (prev[0], cur[0]) = (infinite, infinite);
    for (i, &ai) in a.iter().enumerate() {
        let lo = i.saturating_sub(band);
        let hi = (i + band).min(m - 1);
        if i == 0 {
            let cost = lane_distance(ai, &bx[0], &by[0]);
            cur[1] = std::array::from_fn(|k| cost[k] + 0.0);
            for j in 1..=hi {
                let cost = lane_distance(ai, &bx[j], &by[j]);
                cur[j + 1] = std::array::from_fn(|k| cost[k] + cur[j][k]);
            }
        } else {
            // The cell left of the band (column lo − 1) reads infinite.
            cur[lo] = infinite;
            // The left cell is carried in registers: it is the only one on
            // the chain from one cell to the next, so up and diagonal first.
            let mut left = infinite;
            let (bx, by) = (&bx[lo..=hi], &by[lo..=hi]);
            let (up_diag, row) = (&prev[lo..=hi + 1], &mut cur[lo + 1..=hi + 1]);
            for (((px, py), ud), out) in bx.iter().zip(by).zip(up_diag.windows(2)).zip(row) {
                let cost = lane_distance(ai, px, py);
                let (diag, up) = (&ud[0], &ud[1]);
                left = std::array::from_fn(|k| {
                    let vertical = min_finite(up[k], diag[k]);
                    cost[k] + min_finite(vertical, left[k])
                });
                *out = left;
            }
        }
        if hi + 1 < m {
            cur[hi + 2] = infinite;
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m]
}

/// `a.min(b)` when neither is NaN: a plain compare (one `minps`).
#[inline(always)]
fn min_finite(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// The recurrence of [`dtw_lanes`] (`band` already widened) for any input,
/// NaN included: the minimum ignores a NaN as `f32::min` does.
fn general_rows<const L: usize>(
    a: &[Pos],
    bx: &[[f32; L]],
    by: &[[f32; L]],
    band: usize,
    scratch: &mut LaneScratch<L>,
) -> [f32; L] {
    let infinite = [f32::INFINITY; L];
    let m = bx.len();
    let LaneScratch { prev, cur } = scratch;
    prev.clear();
    prev.resize(m, infinite);
    cur.clear();
    cur.resize(m, infinite);
    for (i, &ai) in a.iter().enumerate() {
        let lo = i.saturating_sub(band);
        let hi = (i + band).min(m - 1);
        if lo > 0 {
            cur[lo - 1] = infinite;
        }
        for j in lo..=hi {
            let cost = lane_distance(ai, &bx[j], &by[j]);
            // Outside the band every cell reads infinite, so min(up, left,
            // diag) over the cells that exist is the plain minimum of three.
            let best = if i == 0 {
                if j == 0 {
                    [0.0; L]
                } else {
                    cur[j - 1]
                }
            } else if j == 0 {
                prev[0]
            } else {
                min3(&prev[j], &cur[j - 1], &prev[j - 1])
            };
            cur[j] = std::array::from_fn(|k| cost[k] + best[k]);
        }
        if hi + 1 < m {
            cur[hi + 1] = infinite;
        }
        std::mem::swap(prev, cur);
    }
    prev[m - 1]
}

/// `|a − b_k|` per lane, as `(a − b).norm()` computes it.
#[inline(always)]
fn lane_distance<const L: usize>(a: Pos, bx: &[f32; L], by: &[f32; L]) -> [f32; L] {
    std::array::from_fn(|k| {
        let dx = a.x - bx[k];
        let dy = a.y - by[k];
        (dx * dx + dy * dy).sqrt()
    })
}

#[inline(always)]
fn min3<const L: usize>(up: &[f32; L], left: &[f32; L], diag: &[f32; L]) -> [f32; L] {
    std::array::from_fn(|k| up[k].min(left[k]).min(diag[k]))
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

    proptest::proptest! {
        /// Every lane of the batched DTW is bit for bit the scalar one,
        /// for any lengths and band (the belief update relies on it).
        #[test]
        fn each_lane_equals_the_scalar_dtw(
            a in proptest::collection::vec((-50.0f32..50.0, -50.0f32..50.0), 0..24),
            m in 0usize..24,
            seeds in proptest::collection::vec((-50.0f32..50.0, -50.0f32..50.0), 24 * LANES),
            band in 0usize..6,
        ) {
            let a: Vec<Pos> = a.into_iter().map(|(x, y)| Pos::new(x, y)).collect();
            let b: Vec<Vec<Pos>> = (0..LANES)
                .map(|k| (0..m).map(|j| Pos::new(seeds[j * LANES + k].0, seeds[j * LANES + k].1)).collect())
                .collect();
            let bx: Vec<Lanes> = (0..m).map(|j| std::array::from_fn(|k| b[k][j].x)).collect();
            let by: Vec<Lanes> = (0..m).map(|j| std::array::from_fn(|k| b[k][j].y)).collect();
            // A scratch left by another call (other lengths, another band)
            // must not leak into the next one.
            let mut scratch = LaneScratch::default();
            let rev: Vec<Pos> = a.iter().rev().map(|p| Pos::new(p.y, p.x)).collect();
            dtw_lanes(&rev, &by[..m / 2], &bx[..m / 2], band + 1, &mut scratch);
            dtw_lanes(&rev, &by, &bx, band + 2, &mut scratch);
            let got = dtw_lanes(&a, &bx, &by, band, &mut scratch);
            // Two blocks side by side (16 lanes) give each block's results.
            let wide = |v: &[Lanes]| -> Vec<[f32; 2 * LANES]> {
                v.iter().map(|p| std::array::from_fn(|k| p[k % LANES])).collect()
            };
            let got_wide = dtw_lanes(&a, &wide(&bx), &wide(&by), band, &mut LaneScratch::default());
            for (k, bk) in b.iter().enumerate() {
                let want = dtw(&a, bk, band, &mut DtwScratch::default());
                proptest::prop_assert_eq!(got[k].to_bits(), want.to_bits(), "lane {}", k);
                proptest::prop_assert_eq!(got_wide[k].to_bits(), want.to_bits(), "wide lane {}", k);
                proptest::prop_assert_eq!(got_wide[k + LANES].to_bits(), want.to_bits(), "wide lane {}", k + LANES);
            }
        }
    }

    /// An infinite coordinate sends the batch down the general path: every
    /// lane still equals the scalar DTW.
    #[test]
    fn a_non_finite_coordinate_gives_the_scalar_results_too() {
        let a = line(&[0.0, 1.0, 2.0, 3.0, 2.5]);
        let mut bx: Vec<Lanes> = (0..5)
            .map(|j| std::array::from_fn(|k| j as f32 + k as f32 * 0.5))
            .collect();
        let by = vec![[0.25; LANES]; 5];
        bx[2][3] = f32::INFINITY;
        assert!(!all_finite(&a, &bx, &by));
        let got = dtw_lanes(&a, &bx, &by, 1, &mut LaneScratch::default());
        for (k, got) in got.iter().enumerate() {
            let b: Vec<Pos> = (0..5).map(|j| Pos::new(bx[j][k], by[j][k])).collect();
            let want = dtw(&a, &b, 1, &mut DtwScratch::default());
            assert_eq!(got.to_bits(), want.to_bits(), "lane {k}");
        }
        assert_eq!(got[3], f32::INFINITY);
    }

    #[test]
    fn two_dimensional_points_use_euclidean_cost() {
        let a = [Pos::new(0.0, 0.0), Pos::new(3.0, 4.0)];
        let b = [Pos::new(0.0, 0.0), Pos::new(0.0, 0.0)];
        assert_eq!(dtw(&a, &b, 0, &mut DtwScratch::default()), 5.0);
    }
}
