//! Dynamic time warping between two sequences (thesis 4-7, 4-8), and its multi-dimensional form MD-DTW
//! (5-16) where the local cost sums the squared differences over every dimension at once.
//!
//! Sequences are stored flat: a sequence of `n` points of dimension `dim` is a slice of `n * dim` values,
//! point `i` at `[i * dim .. (i + 1) * dim]`. The returned cost is the accumulated sum of squared differences
//! along the best warping path, `D(A, B)` of (4-7); `sqrt` of it equals the distance `dtaidistance` reports.

/// Options of one DTW evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtwOptions {
    /// Sakoe-Chiba band half-width in points: cell (i, j) is allowed only when `|i - j'| <= band`, where `j'`
    /// is `j` rescaled to the length of the first sequence. `None` means no band.
    pub band: Option<usize>,
    /// Stop and return `f64::INFINITY` as soon as every cell of a row exceeds this cost (early abandoning);
    /// `f64::INFINITY` disables it.
    pub abandon_above: f64,
}

impl Default for DtwOptions {
    fn default() -> Self {
        DtwOptions { band: None, abandon_above: f64::INFINITY }
    }
}

/// DTW cost between `a` (n points) and `b` (m points), both of dimension `dim`.
///
/// Returns `f64::INFINITY` when either sequence is empty, when the lengths are not multiples of `dim`, or
/// when the evaluation was abandoned. Uses two rows of memory, O(m).
pub fn dtw_cost(a: &[f64], b: &[f64], dim: usize, opts: &DtwOptions) -> f64 {
    let mut rows = DtwScratch::default();
    dtw_cost_with(a, b, dim, opts, &mut rows)
}

/// Reusable buffers for [`dtw_cost_with`], so hot loops do not allocate.
#[derive(Clone, Debug, Default)]
pub struct DtwScratch {
    prev: Vec<f64>,
    curr: Vec<f64>,
}

/// [`dtw_cost`] with caller-owned scratch buffers.
pub fn dtw_cost_with(a: &[f64], b: &[f64], dim: usize, opts: &DtwOptions, scratch: &mut DtwScratch) -> f64 {
    if dim == 0 || a.is_empty() || b.is_empty() || a.len() % dim != 0 || b.len() % dim != 0 {
        return f64::INFINITY;
    }
    let n = a.len() / dim;
    let m = b.len() / dim;
    let inf = f64::INFINITY;
    scratch.prev.clear();
    scratch.prev.resize(m + 1, inf);
    scratch.curr.clear();
    scratch.curr.resize(m + 1, inf);
    scratch.prev[0] = 0.0;
    for i in 1..=n {
        let ai = &a[(i - 1) * dim..i * dim];
        // Band limits in the columns for this row, rescaled when the lengths differ.
        let (j_lo, j_hi) = match opts.band {
            None => (1, m),
            Some(w) => {
                let centre = ((i as f64) * (m as f64) / (n as f64)).round() as isize;
                let lo = (centre - w as isize).max(1) as usize;
                let hi = ((centre + w as isize).max(1) as usize).min(m);
                (lo.min(m), hi)
            }
        };
        scratch.curr.iter_mut().for_each(|c| *c = inf);
        let mut row_min = inf;
        for j in j_lo..=j_hi {
            let bj = &b[(j - 1) * dim..j * dim];
            let d: f64 = ai.iter().zip(bj).map(|(x, y)| (x - y) * (x - y)).sum();
            let best = scratch.prev[j].min(scratch.curr[j - 1]).min(scratch.prev[j - 1]);
            let v = d + best;
            scratch.curr[j] = v;
            row_min = row_min.min(v);
        }
        if row_min > opts.abandon_above {
            return inf;
        }
        std::mem::swap(&mut scratch.prev, &mut scratch.curr);
        scratch.curr[0] = inf;
    }
    scratch.prev[m]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Full-matrix DTW written the obvious way, as the reference.
    fn naive(a: &[f64], b: &[f64]) -> f64 {
        let (n, m) = (a.len(), b.len());
        let mut d = vec![vec![f64::INFINITY; m + 1]; n + 1];
        d[0][0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                let c = (a[i - 1] - b[j - 1]).powi(2);
                d[i][j] = c + d[i - 1][j].min(d[i][j - 1]).min(d[i - 1][j - 1]);
            }
        }
        d[n][m]
    }

    #[test]
    fn identical_sequences_cost_nothing() {
        let a = [1.0, 2.0, 3.0, 2.0];
        assert_eq!(dtw_cost(&a, &a, 1, &DtwOptions::default()), 0.0);
    }

    #[test]
    fn a_stretched_copy_costs_nothing() {
        let a = [0.0, 1.0, 2.0, 3.0];
        let b = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0];
        assert_eq!(dtw_cost(&a, &b, 1, &DtwOptions::default()), 0.0);
    }

    #[test]
    fn matches_the_full_matrix_reference() {
        let a = [0.3, -1.2, 2.5, 0.0, 4.1, 3.3];
        let b = [0.0, -1.0, 1.9, 2.2, 0.4, 3.8, 3.0, 2.9];
        let got = dtw_cost(&a, &b, 1, &DtwOptions::default());
        assert!((got - naive(&a, &b)).abs() < 1e-12);
    }

    #[test]
    fn multi_dimensional_cost_sums_over_dimensions() {
        // Two 2-D sequences whose second dimension is constant offset 1: cost = n * 1.
        let a = [0.0, 0.0, 1.0, 0.0, 2.0, 0.0];
        let b = [0.0, 1.0, 1.0, 1.0, 2.0, 1.0];
        assert!((dtw_cost(&a, &b, 2, &DtwOptions::default()) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn abandoning_returns_infinity_and_bad_input_too() {
        let a = [0.0, 10.0, 20.0];
        let b = [100.0, 110.0, 120.0];
        let opts = DtwOptions { band: None, abandon_above: 1.0 };
        assert!(dtw_cost(&a, &b, 1, &opts).is_infinite());
        assert!(dtw_cost(&[], &b, 1, &DtwOptions::default()).is_infinite());
        assert!(dtw_cost(&[1.0, 2.0, 3.0], &b, 2, &DtwOptions::default()).is_infinite());
    }
}
