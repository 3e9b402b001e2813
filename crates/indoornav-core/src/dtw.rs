//! Dynamic time warping between two sequences (thesis 4-7, 4-8), and its multi-dimensional form MD-DTW
//! (5-16) where the local cost sums the squared differences over every dimension at once.
//!
//! Sequences are stored flat: a sequence of `n` points of dimension `dim` is a slice of `n * dim` values,
//! point `i` at `[i * dim .. (i + 1) * dim]`. The returned cost is the accumulated sum of squared differences
//! along the best warping path, `D(A, B)` of (4-7); `sqrt` of it equals the distance `dtaidistance` reports.
//!
//! Two ways in:
//! - [`dtw_cost`] / [`dtw_cost_with`]: one pair of sequences, with an optional Sakoe-Chiba band and early
//!   abandoning.
//! - [`DtwQuery`]: one query sequence prepared once and compared against many candidates of one length (the
//!   magnetic matcher's hot loop). It adds the lower bounds LB_Kim and LB_Keogh for pruning, an offset per
//!   candidate (so difference-from-first-sample candidates, 4-5, need no copy), and early abandoning that
//!   adds the LB_Keogh contribution of the columns still ahead to each row's best cell (a tighter test than
//!   the row minimum alone). No allocation once its buffers have grown to size.
//!
//! The band follows the diagonal from the first cell `(0, 0)` to the last `(n - 1, m - 1)`: row `i` may use
//! the columns within `band` of `i * (m - 1) / (n - 1)`, widened where needed so that consecutive rows stay
//! connected (a steep diagonal with a narrow band would otherwise have no monotone path). For equal lengths
//! this is the classic `|i - j| <= band`, which is `window = band + 1` in `dtaidistance`.

const INF: f64 = f64::INFINITY;

/// Options of one DTW evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtwOptions {
    /// Sakoe-Chiba band half-width in columns of the second sequence around the diagonal from `(0, 0)` to
    /// `(n - 1, m - 1)` (see the module documentation). For equal lengths: cell `(i, j)` is allowed only when
    /// `|i - j| <= band`. `None` means no band.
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
/// Returns `f64::INFINITY` when either sequence is empty, when the lengths are not multiples of `dim`, when
/// a value is not finite, or when the evaluation was abandoned. Uses two rows of memory, O(m).
pub fn dtw_cost(a: &[f64], b: &[f64], dim: usize, opts: &DtwOptions) -> f64 {
    let mut rows = DtwScratch::default();
    dtw_cost_with(a, b, dim, opts, &mut rows)
}

/// Reusable buffers for [`dtw_cost_with`], so hot loops do not allocate.
#[derive(Clone, Debug, Default)]
pub struct DtwScratch {
    rows: RowBuffers,
    lo: Vec<usize>,
    hi: Vec<usize>,
    /// (n, m, band) the limits were computed for: repeated shapes (one query against many candidates) reuse
    /// them.
    limits_for: Option<(usize, usize, Option<usize>)>,
    zeros: Vec<f64>,
}

/// [`dtw_cost`] with caller-owned scratch buffers.
pub fn dtw_cost_with(a: &[f64], b: &[f64], dim: usize, opts: &DtwOptions, scratch: &mut DtwScratch) -> f64 {
    if !shapes_ok(a, b, dim) || !a.iter().chain(b).all(|v| v.is_finite()) {
        return INF;
    }
    let n = a.len() / dim;
    let m = b.len() / dim;
    if scratch.limits_for != Some((n, m, opts.band)) {
        band_limits(n, m, opts.band, &mut scratch.lo, &mut scratch.hi);
        scratch.limits_for = Some((n, m, opts.band));
    }
    if scratch.zeros.len() < m + 1 {
        scratch.zeros.resize(m + 1, 0.0);
    }
    let rows = Rows { lo: &scratch.lo, hi: &scratch.hi, tail: &scratch.zeros[..m + 1] };
    accumulate(a, b, dim, &rows, opts.abandon_above, &mut scratch.rows)
}

/// True when both sequences are non-empty whole multiples of `dim`.
fn shapes_ok(a: &[f64], b: &[f64], dim: usize) -> bool {
    dim > 0 && !a.is_empty() && !b.is_empty() && a.len() % dim == 0 && b.len() % dim == 0
}

/// Column limits `[lo[i], hi[i]]` (inclusive) of every row of an `n` x `m` DTW matrix under a band.
///
/// Both limits are non-decreasing in `i`, row 0 starts at column 0, the last row ends at column `m - 1`, and
/// `lo[i + 1] <= hi[i] + 1`, so a monotone warping path from the first to the last cell always exists.
/// Empty inputs (`n == 0` or `m == 0`) give empty limits.
pub fn band_limits(n: usize, m: usize, band: Option<usize>, lo: &mut Vec<usize>, hi: &mut Vec<usize>) {
    lo.clear();
    hi.clear();
    if n == 0 || m == 0 {
        return;
    }
    let Some(w) = band else {
        lo.resize(n, 0);
        hi.resize(n, m - 1);
        return;
    };
    if n == 1 {
        lo.push(0);
        hi.push(m - 1);
        return;
    }
    let slope = (m - 1) as f64 / (n - 1) as f64;
    for i in 0..n {
        let c = i as f64 * slope;
        lo.push((c.floor() as usize).saturating_sub(w));
        hi.push(((c.ceil() as usize).saturating_add(w)).min(m - 1));
    }
    hi[n - 1] = m - 1;
    // Keep consecutive rows connected when the diagonal is steeper than the band is wide.
    for i in 0..n - 1 {
        if lo[i + 1] > hi[i] + 1 {
            hi[i] = lo[i + 1] - 1;
        }
    }
}

/// Row limits of the band and the cumulative lower bound of the columns after each cell.
struct Rows<'a> {
    lo: &'a [usize],
    hi: &'a [usize],
    /// `tail[j + 1]` = lower bound of the cost still to come in columns `j + 1 .. m` (length `m + 1`); all
    /// zeros when no bound is known.
    tail: &'a [f64],
}

/// The two row buffers of the recursion.
#[derive(Clone, Debug, Default)]
struct RowBuffers {
    prev: Vec<f64>,
    curr: Vec<f64>,
}

#[inline(always)]
fn fmin(a: f64, b: f64) -> f64 {
    // Inputs are finite or +inf here, so the NaN handling of `f64::min` is not needed.
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn sqdist<const D: usize>(a: &[f64], b: &[f64]) -> f64 {
    if D > 0 {
        // Fixed-size views: one length check each instead of one per element, and an unrolled sum.
        let (Ok(a), Ok(b)) = (<&[f64; D]>::try_from(a), <&[f64; D]>::try_from(b)) else {
            return INF;
        };
        let mut s = 0.0;
        for k in 0..D {
            let d = a[k] - b[k];
            s += d * d;
        }
        s
    } else {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
    }
}

/// The accumulated-cost recursion (4-7) over the band, dispatched on the dimension so the common small ones
/// get an unrolled local cost (4-8 / 5-16).
fn accumulate(a: &[f64], b: &[f64], dim: usize, rows: &Rows, abandon: f64, bufs: &mut RowBuffers) -> f64 {
    match dim {
        1 => accumulate_d::<1>(a, b, 1, rows, abandon, bufs),
        2 => accumulate_d::<2>(a, b, 2, rows, abandon, bufs),
        3 => accumulate_d::<3>(a, b, 3, rows, abandon, bufs),
        _ => accumulate_d::<0>(a, b, dim, rows, abandon, bufs),
    }
}

/// Rows of the DTW matrix in buffers of `m + 1` cells: buffer index `j + 1` holds column `j`, index 0 is
/// the virtual column before the first. Only the band of each row is written; a buffer keeps `+inf` wherever
/// a later row can read it outside the band, so no row is ever cleared in full. The inner loop runs over
/// pre-cut slices zipped together, so it carries no bounds checks. Its speed is set by the chain through
/// the left neighbour (add, then min, per cell); a variant computing two rows at once to interleave two
/// chains measured no faster (the processor already overlaps consecutive rows), so the plain loop stays.
fn accumulate_d<const D: usize>(
    a: &[f64],
    b: &[f64],
    dim: usize,
    rows: &Rows,
    abandon: f64,
    bufs: &mut RowBuffers,
) -> f64 {
    let d = if D > 0 { D } else { dim };
    let m = b.len() / d;
    let RowBuffers { prev, curr } = bufs;
    for buf in [&mut *prev, &mut *curr] {
        buf.clear();
        buf.resize(m + 1, INF);
    }
    // Virtual row -1: only the corner before (0, 0) is reachable.
    prev[0] = 0.0;
    let tail = rows.tail;
    for (i, ai) in a.chunks_exact(d).enumerate() {
        let (l, h) = (rows.lo[i], rows.hi[i]);
        let (prv, cur) = (&prev[..], &mut curr[..]);
        // Column l - 1 of this row lies outside the band; the next row may read it as its diagonal.
        cur[l] = INF;
        let mut diag = prv[l];
        let mut left = INF;
        let mut best = INF;
        for (((c, &up), bj), &t) in cur[l + 1..=h + 1]
            .iter_mut()
            .zip(&prv[l + 1..=h + 1])
            .zip(b[l * d..(h + 1) * d].chunks_exact(d))
            .zip(&tail[l + 1..=h + 1])
        {
            let v = sqdist::<D>(ai, bj) + fmin(left, fmin(up, diag));
            *c = v;
            // Every path through this cell still has the later columns to visit.
            best = fmin(best, v + t);
            left = v;
            diag = up;
        }
        // Every path passes one cell of this row.
        if best > abandon {
            return INF;
        }
        std::mem::swap(prev, curr);
    }
    prev[m]
}

/// A query sequence prepared for comparison against many candidates of one length `m`: band limits, the
/// query's envelope per candidate column (for LB_Keogh), and the DTW rows.
///
/// Candidates are compared after subtracting a per-candidate `offset` (one value per dimension) from every
/// candidate point; pass zeros to compare raw values. All methods assume finite inputs of the prepared
/// shape (checked once by [`DtwQuery::prepare`] for the query; the caller owns the candidates' checks).
#[derive(Clone, Debug, Default)]
pub struct DtwQuery {
    dim: usize,
    n: usize,
    m: usize,
    query: Vec<f64>,
    lo: Vec<usize>,
    hi: Vec<usize>,
    /// Per candidate column: the smallest and largest query value (per dimension) over the rows whose band
    /// contains that column.
    env_lo: Vec<f64>,
    env_hi: Vec<f64>,
    /// Suffix sums of the per-column bounds of the last LB_Keogh that ran to the end: `tail[j]` bounds the
    /// columns `j .. m` (length `m + 1`, `tail[m] = 0`).
    tail: Vec<f64>,
    tail_valid: bool,
    zeros: Vec<f64>,
    shifted: Vec<f64>,
    rows: RowBuffers,
}

impl DtwQuery {
    /// An empty query; call [`DtwQuery::prepare`] before use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Prepares `query` (n points of `dim`) for candidates of `m` points under `band`. Returns false (and
    /// leaves the query unusable) when the shapes are invalid or a value is not finite.
    pub fn prepare(&mut self, query: &[f64], dim: usize, m: usize, band: Option<usize>) -> bool {
        self.n = 0;
        self.m = 0;
        self.tail_valid = false;
        if dim == 0 || m == 0 || query.is_empty() || query.len() % dim != 0 || !query.iter().all(|v| v.is_finite()) {
            return false;
        }
        let n = query.len() / dim;
        self.dim = dim;
        self.n = n;
        self.m = m;
        self.query.clear();
        self.query.extend_from_slice(query);
        band_limits(n, m, band, &mut self.lo, &mut self.hi);
        self.env_lo.clear();
        self.env_lo.resize(m * dim, INF);
        self.env_hi.clear();
        self.env_hi.resize(m * dim, -INF);
        for (i, qi) in query.chunks_exact(dim).enumerate() {
            let cols = self.lo[i] * dim..(self.hi[i] + 1) * dim;
            for (lo, hi) in self.env_lo[cols.clone()].chunks_exact_mut(dim).zip(self.env_hi[cols].chunks_exact_mut(dim))
            {
                for ((l, h), &q) in lo.iter_mut().zip(hi.iter_mut()).zip(qi) {
                    *l = l.min(q);
                    *h = h.max(q);
                }
            }
        }
        self.tail.clear();
        self.tail.resize(m + 1, 0.0);
        self.zeros.clear();
        self.zeros.resize(m + 1, 0.0);
        true
    }

    /// Number of query points (0 when not prepared).
    pub fn query_len(&self) -> usize {
        self.n
    }

    /// Candidate length this query was prepared for.
    pub fn candidate_len(&self) -> usize {
        self.m
    }

    /// LB_Kim for anchored DTW: every warping path contains the first and the last cell, so their local
    /// costs bound the total from below. `cand` must hold `m` points.
    #[inline]
    pub fn lb_kim(&self, cand: &[f64], offset: &[f64]) -> f64 {
        let (d, n, m) = (self.dim, self.n, self.m);
        let first = point_cost(&self.query[..d], &cand[..d], offset);
        if n == 1 && m == 1 {
            return first;
        }
        first + point_cost(&self.query[(n - 1) * d..], &cand[(m - 1) * d..], offset)
    }

    /// LB_Keogh with the query's envelope: every candidate column is visited by the warping path at least
    /// once, inside the band, so its squared distance to the query's envelope over the band bounds that
    /// visit's cost. Columns are summed from the last to the first (with difference-from-first-sample
    /// profiles the large differences sit at the end, so a hopeless candidate is recognised after a few
    /// columns), stopping as soon as the partial sum exceeds `abandon_above`; the partial sum is returned
    /// (a valid bound that is already too large). When it runs to the end it also keeps the suffix sums for
    /// the cumulative abandoning of [`DtwQuery::evaluate`].
    pub fn lb_keogh(&mut self, cand: &[f64], offset: &[f64], abandon_above: f64) -> f64 {
        self.tail_valid = false;
        if cand.len() != self.m * self.dim || offset.len() != self.dim {
            return INF;
        }
        let (sum, complete) = match self.dim {
            1 => self.lb_keogh_d::<1>(cand, offset, abandon_above),
            2 => self.lb_keogh_d::<2>(cand, offset, abandon_above),
            3 => self.lb_keogh_d::<3>(cand, offset, abandon_above),
            _ => self.lb_keogh_d::<0>(cand, offset, abandon_above),
        };
        self.tail_valid = complete;
        sum
    }

    fn lb_keogh_d<const D: usize>(&mut self, cand: &[f64], offset: &[f64], abandon_above: f64) -> (f64, bool) {
        let d = if D > 0 { D } else { self.dim };
        let m = self.m;
        let mut sum = 0.0;
        self.tail[m] = 0.0;
        for j in (0..m).rev() {
            let (c, lo, hi) =
                (&cand[j * d..(j + 1) * d], &self.env_lo[j * d..(j + 1) * d], &self.env_hi[j * d..(j + 1) * d]);
            let mut col = 0.0;
            for k in 0..d {
                let v = c[k] - offset[k];
                // Distance to [lo, hi] without branches: at most one of the two terms is positive.
                let e = (v - hi[k]).max(0.0) + (lo[k] - v).max(0.0);
                col += e * e;
            }
            sum += col;
            // tail[j] = bound of the columns j .. m.
            self.tail[j] = sum;
            if sum > abandon_above {
                return (sum, false);
            }
        }
        (sum, true)
    }

    /// DTW cost (4-7) between the query and `cand - offset`, abandoned (`+inf`) as soon as every cell of a
    /// row exceeds `abandon_above`. `cand` must hold the prepared `m` points, `offset` one value per dimension.
    pub fn cost(&mut self, cand: &[f64], offset: &[f64], abandon_above: f64) -> f64 {
        self.tail_valid = false;
        self.cost_inner(cand, offset, abandon_above)
    }

    /// The pruning cascade on one candidate: LB_Kim, then LB_Keogh, then DTW with early abandoning; each step
    /// is skipped when its flag in `prune` is off. With LB_Keogh on, DTW's row test adds the bound of the
    /// columns still ahead to each row's cells (cumulative lower bound), which abandons earlier than the
    /// row minimum alone. Returns the exact cost whenever it is at most `abandon_above`; a candidate above it
    /// is pruned, abandoned, or (when no test fired) reported with its exact cost.
    pub fn evaluate(&mut self, cand: &[f64], offset: &[f64], abandon_above: f64, prune: Pruning) -> Evaluation {
        if self.n == 0 || cand.len() != self.m * self.dim || offset.len() != self.dim {
            return Evaluation::Abandoned;
        }
        let limit = if prune.early_abandon { abandon_above } else { INF };
        if prune.lb_kim && self.lb_kim(cand, offset) > abandon_above {
            return Evaluation::PrunedKim;
        }
        if prune.lb_keogh {
            if self.lb_keogh(cand, offset, abandon_above) > abandon_above {
                return Evaluation::PrunedKeogh;
            }
        } else {
            self.tail_valid = false;
        }
        let c = self.cost_inner(cand, offset, limit);
        if c.is_finite() {
            Evaluation::Cost(c)
        } else {
            Evaluation::Abandoned
        }
    }

    fn cost_inner(&mut self, cand: &[f64], offset: &[f64], abandon_above: f64) -> f64 {
        let d = self.dim;
        if self.n == 0 || cand.len() != self.m * d || offset.len() != d {
            return INF;
        }
        let DtwQuery { query, shifted, lo, hi, tail, tail_valid, zeros, rows, .. } = self;
        // Shift the query rather than the candidate: (q + o) - c == q - (c - o), so the candidate is read in
        // place and the shift costs n additions whatever the candidate.
        shifted.clear();
        for q in query.chunks_exact(d) {
            shifted.extend(q.iter().zip(offset).map(|(x, o)| x + o));
        }
        let use_tail = *tail_valid && abandon_above.is_finite();
        *tail_valid = false;
        let limits = Rows { lo, hi, tail: if use_tail { tail } else { zeros } };
        accumulate(shifted, cand, d, &limits, abandon_above, rows)
    }
}

/// Which steps of [`DtwQuery::evaluate`]'s cascade run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pruning {
    /// Test LB_Kim (first and last cell) first.
    pub lb_kim: bool,
    /// Then LB_Keogh (query envelope against the candidate), which also feeds the cumulative abandoning.
    pub lb_keogh: bool,
    /// Abandon the DTW recursion once no path can stay below the threshold.
    pub early_abandon: bool,
}

impl Pruning {
    /// Every step on.
    pub const ALL: Pruning = Pruning { lb_kim: true, lb_keogh: true, early_abandon: true };
    /// Plain DTW on every candidate.
    pub const NONE: Pruning = Pruning { lb_kim: false, lb_keogh: false, early_abandon: false };
}

/// What [`DtwQuery::evaluate`] concluded about one candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Evaluation {
    /// LB_Kim already exceeded the threshold.
    PrunedKim,
    /// LB_Keogh exceeded the threshold.
    PrunedKeogh,
    /// The DTW recursion was abandoned (the cost exceeds the threshold).
    Abandoned,
    /// The exact DTW cost.
    Cost(f64),
}

#[inline(always)]
fn point_cost(q: &[f64], c: &[f64], offset: &[f64]) -> f64 {
    q.iter().zip(c).zip(offset).map(|((x, y), o)| (x - (y - o)) * (x - (y - o))).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Full-matrix DTW written the obvious way, as the reference; `allowed` says which cells the band keeps.
    fn naive_with(a: &[f64], b: &[f64], dim: usize, allowed: impl Fn(usize, usize) -> bool) -> f64 {
        let (n, m) = (a.len() / dim, b.len() / dim);
        let mut d = vec![vec![f64::INFINITY; m + 1]; n + 1];
        d[0][0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                if !allowed(i - 1, j - 1) {
                    continue;
                }
                let c: f64 = (0..dim).map(|k| (a[(i - 1) * dim + k] - b[(j - 1) * dim + k]).powi(2)).sum();
                d[i][j] = c + d[i - 1][j].min(d[i][j - 1]).min(d[i - 1][j - 1]);
            }
        }
        d[n][m]
    }

    fn naive(a: &[f64], b: &[f64]) -> f64 {
        naive_with(a, b, 1, |_, _| true)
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
        // A narrow band still finds the stretched alignment: the diagonal of a 4 x 8 matrix has slope 7/3.
        assert_eq!(dtw_cost(&a, &b, 1, &DtwOptions { band: Some(1), abandon_above: f64::INFINITY }), 0.0);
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
        assert!(dtw_cost(&[1.0, f64::NAN, 3.0], &b, 1, &DtwOptions::default()).is_infinite());
        assert!(dtw_cost(&a, &b, 0, &DtwOptions::default()).is_infinite());
    }

    #[test]
    fn band_limits_are_monotone_connected_and_span_the_corners() {
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for (n, m, w) in
            [(10, 10, 0), (10, 10, 2), (4, 8, 0), (8, 4, 1), (1, 5, 0), (5, 1, 0), (30, 80, 3), (80, 30, 0)]
        {
            band_limits(n, m, Some(w), &mut lo, &mut hi);
            assert_eq!((lo.len(), hi.len()), (n, n));
            assert_eq!(lo[0], 0);
            assert_eq!(hi[n - 1], m - 1);
            for i in 0..n {
                assert!(lo[i] <= hi[i] && hi[i] < m, "({n},{m},{w}) row {i}: {} {}", lo[i], hi[i]);
                if i + 1 < n {
                    assert!(lo[i + 1] >= lo[i] && hi[i + 1] >= hi[i]);
                    assert!(lo[i + 1] <= hi[i] + 1, "({n},{m},{w}) rows {i}, {} disconnected", i + 1);
                }
            }
        }
        band_limits(0, 5, Some(1), &mut lo, &mut hi);
        assert!(lo.is_empty() && hi.is_empty());
    }

    #[test]
    fn equal_length_band_is_the_classic_sakoe_chiba_band() {
        let a: Vec<f64> = (0..40).map(|i| (i as f64 * 0.37).sin() * 3.0).collect();
        let b: Vec<f64> = (0..40).map(|i| (i as f64 * 0.37 + 0.6).sin() * 3.0 + 0.1).collect();
        for w in [0usize, 1, 3, 7] {
            let want = naive_with(&a, &b, 1, |i, j| i.abs_diff(j) <= w);
            let got = dtw_cost(&a, &b, 1, &DtwOptions { band: Some(w), abandon_above: f64::INFINITY });
            assert!((got - want).abs() < 1e-9, "band {w}: {got} vs {want}");
        }
    }

    /// Deterministic pseudo-random sequences for the query tests (no RNG dependency).
    fn wave(n: usize, dim: usize, phase: f64) -> Vec<f64> {
        (0..n * dim)
            .map(|k| ((k / dim) as f64 * 0.21 + phase + (k % dim) as f64).sin() * (1.0 + (k % dim) as f64))
            .collect()
    }

    #[test]
    fn query_cost_equals_the_pair_function_with_an_offset() {
        let q = wave(30, 3, 0.0);
        let c = wave(33, 3, 0.4);
        let offset = [0.5, -1.0, 2.0];
        let shifted: Vec<f64> = c.chunks_exact(3).flat_map(|p| [p[0] - 0.5, p[1] + 1.0, p[2] - 2.0]).collect();
        let mut dq = DtwQuery::new();
        assert!(dq.prepare(&q, 3, 33, Some(4)));
        let want = dtw_cost(&q, &shifted, 3, &DtwOptions { band: Some(4), abandon_above: f64::INFINITY });
        let got = dq.cost(&c, &offset, f64::INFINITY);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        match dq.evaluate(&c, &offset, f64::INFINITY, Pruning::ALL) {
            Evaluation::Cost(v) => assert!((v - want).abs() < 1e-9),
            other => panic!("unexpected {other:?}"),
        }
        // Exactly at the threshold the cost is still reported.
        assert!(matches!(dq.evaluate(&c, &offset, want + 1e-9, Pruning::ALL), Evaluation::Cost(_)));
    }

    #[test]
    fn prepare_rejects_bad_queries() {
        let mut dq = DtwQuery::new();
        assert!(!dq.prepare(&[], 3, 10, None));
        assert!(!dq.prepare(&[1.0, 2.0], 3, 10, None));
        assert!(!dq.prepare(&[1.0, f64::INFINITY, 2.0], 3, 10, None));
        assert!(!dq.prepare(&[1.0, 2.0, 3.0], 3, 0, None));
        assert_eq!(dq.query_len(), 0);
        assert!(dq.cost(&[0.0; 30], &[0.0; 3], f64::INFINITY).is_infinite());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn lower_bounds_never_exceed_the_cost_and_pruning_is_exact(
            n in 1usize..25,
            m in 1usize..25,
            w in 0usize..6,
            dim in 1usize..4,
            seed_a in -3.0f64..3.0,
            seed_b in -3.0f64..3.0,
            frac in 0.0f64..1.5,
        ) {
            let a = wave(n, dim, seed_a);
            let b = wave(m, dim, seed_b);
            let zero = vec![0.0; dim];
            let mut dq = DtwQuery::new();
            prop_assert!(dq.prepare(&a, dim, m, Some(w)));
            let exact = dq.cost(&b, &zero, f64::INFINITY);
            let pair = dtw_cost(&a, &b, dim, &DtwOptions { band: Some(w), abandon_above: f64::INFINITY });
            prop_assert!((exact - pair).abs() <= 1e-9 * (1.0 + exact));
            // The banded recursion against the full matrix restricted to the band's cells.
            let (mut lo, mut hi) = (Vec::new(), Vec::new());
            band_limits(n, m, Some(w), &mut lo, &mut hi);
            let want = naive_with(&a, &b, dim, |i, j| lo[i] <= j && j <= hi[i]);
            prop_assert!((exact - want).abs() <= 1e-9 * (1.0 + want), "{} vs {}", exact, want);
            // The band only removes paths.
            let free = dtw_cost(&a, &b, dim, &DtwOptions::default());
            prop_assert!(exact + 1e-9 >= free);
            prop_assert!(dq.lb_kim(&b, &zero) <= exact + 1e-9);
            prop_assert!(dq.lb_keogh(&b, &zero, f64::INFINITY) <= exact + 1e-9);
            // With a threshold, the cascade gives the exact cost when it is within it, and only prunes or
            // abandons candidates that are really above it.
            let threshold = exact * frac;
            match dq.evaluate(&b, &zero, threshold, Pruning::ALL) {
                // A cost above the threshold may still come back when no row exceeded it: it is then exact.
                Evaluation::Cost(c) => prop_assert!((c - exact).abs() <= 1e-9 * (1.0 + exact)),
                _ => prop_assert!(exact > threshold - 1e-9),
            }
        }

        #[test]
        fn unbanded_cost_matches_the_reference(n in 1usize..15, m in 1usize..15, s in -2.0f64..2.0) {
            let a = wave(n, 2, s);
            let b = wave(m, 2, -s);
            let want = naive_with(&a, &b, 2, |_, _| true);
            let got = dtw_cost(&a, &b, 2, &DtwOptions::default());
            prop_assert!((got - want).abs() <= 1e-9 * (1.0 + want));
        }
    }
}
