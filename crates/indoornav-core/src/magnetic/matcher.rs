//! Profile matching (thesis 4.2.2): DTW (4-7, 4-8) between the measured profile and every candidate profile
//! ending at a map point inside the search area, in both walking directions; the k best are combined with
//! weights 1/D (4-9), the position of a candidate being its end point.
//!
//! Candidates. For an end point and a direction, a candidate is the run of points behind it along its
//! segment. Its length is the measured profile's, times `1 -/+ candidate_length_tolerance_ratio` in
//! `candidate_length_count` steps: the dead-reckoned length is off by the step-length error, and with both
//! ends of the warping path anchored a candidate covering a different stretch than the walker did pays for
//! it at the start. The cost of each length is rescaled by `2n / (n + m)` (n measured points, m candidate
//! points) so lengths compete on the same footing, and the end point keeps its best length. In `difference`
//! mode every candidate is taken minus its own first point (4-5), in `mean` mode minus its own mean, passed
//! to DTW as an offset so it is read in place. The local cost weighs the features by
//! `magnetic.feature_weight_*` (the index stores them scaled, the query is scaled alike).
//!
//! Checks beyond the thesis, each off by default and measured in `docs/algorithms/magnetic-matching.md`:
//! - shape: a candidate whose turn (or, with an absolute heading, walking direction) differs from the
//!   profile's dead-reckoned one is skipped before any DTW;
//! - cost: a best match costing more than `max_match_rms_ut` per point is refused (the place is not mapped);
//! - ambiguity: the best other place (farther than `ambiguity_separation_m`) is tracked alongside the k best,
//!   and a match whose cost ratio to it exceeds `max_ambiguity_ratio` is refused.
//!
//! Speed, all exact (the result equals plain DTW over every candidate): a Sakoe-Chiba band; per candidate
//! LB_Kim, then LB_Keogh against the current k-th best cost; DTW abandoned once every cell of a row plus
//! the bound of the columns still ahead exceeds it; and the grid index so a circle touches only its points.
//! `docs/algorithms/magnetic-matching.md` has the measured effect of each.

use super::checks::level1_check;
use super::index::{MagIndex, SearchArea, Segment};
use super::profile::{Level1Features, MeasuredProfile, PathShape, ProfileMode};
use super::MagneticConfig;
use crate::dtw::{DtwQuery, Evaluation, Pruning};
use crate::error::{Error, Result};
use crate::qc::Reason;
use crate::units::{deg_to_rad, wrap_pi};

/// One selected candidate profile.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MagCandidate {
    /// End point, east, metres.
    pub x_m: f64,
    /// End point, north, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// DTW cost (4-7) of the best candidate length, rescaled to the measured profile's length, uT^2.
    pub cost_ut2: f64,
    /// End point in the [`MagIndex`].
    pub point: u32,
    /// Source path in [`crate::sitemap::SiteMap::mag_paths`].
    pub path: u32,
    /// Survey walk.
    pub walk: u32,
    /// True when the candidate runs against the survey's walking direction.
    pub reversed: bool,
    /// Points in the best candidate length.
    pub length_points: usize,
    /// Walking heading at the end point in the candidate's direction, clockwise from north, radians.
    pub heading_rad: f64,
}

/// How much work one match did. Candidate profiles are counted per (end point, direction, length).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MatchStats {
    /// Map points inside the search area.
    pub points_in_area: usize,
    /// Candidate profiles that fit in their segment.
    pub profiles_considered: usize,
    /// Candidate profiles that would run past the start of their segment.
    pub profiles_not_fitting: usize,
    /// Pruned by LB_Kim.
    pub pruned_kim: usize,
    /// Pruned by LB_Keogh.
    pub pruned_keogh: usize,
    /// DTW abandoned part way.
    pub abandoned: usize,
    /// DTW run to the end.
    pub dtw_completed: usize,
    /// (End point, direction) pairs skipped by the shape or direction check, before any DTW.
    pub rejected_shape: usize,
}

/// The result of one match, whatever happened.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MagMatch {
    /// What happened; [`Reason::name`] is the reason code for fix records.
    pub outcome: Reason,
    /// The KNN position (4-9), when matched.
    pub position_m: Option<[f64; 2]>,
    /// Floor of the best candidate, when matched.
    pub floor: Option<i32>,
    /// The selected candidates, best first (at most `k_nearest`).
    pub candidates: Vec<MagCandidate>,
    /// Cost of the best candidate, uT^2 (`+inf` when there is none).
    pub best_cost_ut2: f64,
    /// sqrt(best cost / measured points): the RMS feature difference per point, uT (`+inf` when none).
    pub best_rms_ut: f64,
    /// Largest distance of a selected candidate from the KNN position, metres (0 when not matched).
    pub spread_m: f64,
    /// Level-1 features of the measured profile (4.3.3).
    #[serde(flatten)]
    pub level1: Level1Features,
    /// Points in the measured profile.
    pub profile_points: usize,
    /// Length of the measured profile, metres.
    pub profile_length_m: f64,
    /// Work done.
    pub stats: MatchStats,
    /// The KNN position whenever candidates were found, also when a check after the search (cost,
    /// ambiguity) refused the match: what the refused fix would have been, for diagnostics.
    pub knn_position_m: Option<[f64; 2]>,
    /// Cost of the best candidate farther than `ambiguity_separation_m` from the best one, uT^2 (`+inf`
    /// when the check is off or no other place fits).
    pub runner_up_cost_ut2: f64,
    /// Best cost over the runner-up's (in [0, 1]; near 1 = another place fits as well), when known. Exact
    /// when `max_ambiguity_ratio` is 1 (diagnostic only); below 1, places dearer than best / ratio are
    /// pruned, so a value under the ratio may be an underestimate (the refusal itself is exact).
    pub ambiguity_ratio: Option<f64>,
}

impl MagMatch {
    /// Reason code of the outcome.
    pub fn reason(&self) -> &'static str {
        self.outcome.name()
    }

    fn unmatched(outcome: Reason, profile: &MeasuredProfile) -> Self {
        MagMatch {
            outcome,
            position_m: None,
            floor: None,
            candidates: Vec::new(),
            best_cost_ut2: f64::INFINITY,
            best_rms_ut: f64::INFINITY,
            spread_m: 0.0,
            level1: profile.level1,
            profile_points: profile.len(),
            profile_length_m: profile.length_m(),
            stats: MatchStats::default(),
            knn_position_m: None,
            runner_up_cost_ut2: f64::INFINITY,
            ambiguity_ratio: None,
        }
    }
}

/// The shape the candidates must have, from the profile and the config (angles in radians).
#[derive(Clone, Copy, Debug, Default)]
struct ShapeGate {
    turn: Option<(f64, f64)>,
    heading: Option<(f64, f64)>,
}

impl ShapeGate {
    fn active(&self) -> bool {
        self.turn.is_some() || self.heading.is_some()
    }
}

/// The matcher: its settings and reusable buffers (one per thread; matching allocates only the returned
/// candidate list once the buffers have grown).
#[derive(Clone, Debug)]
pub struct MagMatcher {
    cfg: MagneticConfig,
    pruning: Pruning,
    queries: Vec<DtwQuery>,
    lens: Vec<usize>,
    scales: Vec<f64>,
    points: Vec<u32>,
    top: Vec<MagCandidate>,
    /// The best candidates at mutually distinct places (`ambiguity_separation_m` apart), best first.
    places: Vec<MagCandidate>,
    seeds: Vec<(f64, u32, bool)>,
    /// One bit per (point, direction): already evaluated as a seed.
    seen: Vec<u64>,
    weighted: Vec<f64>,
    gate: ShapeGate,
}

/// Distinct places tracked for the ambiguity check: the best and its runner-up.
const PLACES: usize = 2;

impl MagMatcher {
    /// A matcher configured by `[magnetic]` (checked).
    pub fn new(cfg: &MagneticConfig) -> Result<Self> {
        cfg.validate()?;
        let pruning = Pruning {
            lb_kim: cfg.use_lower_bounds,
            lb_keogh: cfg.use_lower_bounds,
            early_abandon: cfg.use_early_abandoning,
        };
        Ok(MagMatcher {
            cfg: cfg.clone(),
            pruning,
            queries: Vec::new(),
            lens: Vec::new(),
            scales: Vec::new(),
            points: Vec::new(),
            top: Vec::with_capacity(cfg.k_nearest + 1),
            places: Vec::with_capacity(PLACES + 1),
            seeds: Vec::new(),
            seen: Vec::new(),
            weighted: Vec::new(),
            gate: ShapeGate::default(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MagneticConfig {
        &self.cfg
    }

    /// Overrides which pruning steps run (for measuring what each buys; the result does not change).
    pub fn set_pruning(&mut self, pruning: Pruning) {
        self.pruning = pruning;
    }

    /// Matches `profile` against the candidates of `index` ending inside `area`.
    ///
    /// Data problems (faulty or flat profile, empty map, nothing in the area, profile longer than the
    /// paths) are outcomes of the returned [`MagMatch`]; only arguments that cannot be used at all (a circle
    /// that is not finite, a profile spacing different from the index's) are errors.
    pub fn match_profile(
        &mut self,
        index: &MagIndex,
        profile: &MeasuredProfile,
        area: &SearchArea,
    ) -> Result<MagMatch> {
        area.validate()?;
        if let Some(fault) = profile.fault {
            return Ok(MagMatch::unmatched(fault, profile));
        }
        if self.cfg.use_level1 {
            if let Some(o) = level1_check(&profile.level1, &self.cfg) {
                return Ok(MagMatch::unmatched(o, profile));
            }
        }
        let n = profile.len();
        if n < 2 {
            return Ok(MagMatch::unmatched(Reason::ProfileTooShort, profile));
        }
        if index.point_count() == 0 {
            return Ok(MagMatch::unmatched(Reason::NoMagneticRps, profile));
        }
        let tol = 1e-9 * index.spacing_m().max(1.0);
        if (profile.spacing_m - index.spacing_m()).abs() > tol {
            return Err(Error::invalid(
                "magnetic profile",
                format!("spacing {} m differs from the map index spacing {} m", profile.spacing_m, index.spacing_m()),
            ));
        }
        if !self.prepare(profile, index.feature_scale()) {
            return Err(Error::invalid("magnetic profile", "values are not finite"));
        }
        let shortest = self.lens.iter().copied().min().unwrap_or(n);
        if shortest > index.longest_segment_len() {
            return Ok(MagMatch::unmatched(Reason::ProfileLongerThanPaths, profile));
        }
        index.points_in(area, &mut self.points);
        let mut out = MagMatch::unmatched(Reason::Matched, profile);
        out.stats.points_in_area = self.points.len();
        if self.points.is_empty() {
            out.outcome = Reason::NoRpsInSearchArea;
            return Ok(out);
        }
        self.search(index, profile.mode, n, &mut out.stats);
        if self.top.is_empty() {
            let fitting = out.stats.profiles_considered > 0;
            out.outcome =
                if out.stats.rejected_shape > 0 && !fitting { Reason::ShapeMismatch } else { Reason::NoCandidateFits };
            return Ok(out);
        }
        self.knn(n, &mut out);
        self.post_checks(&mut out);
        Ok(out)
    }

    /// Candidate lengths, their cost scales, the shape gate and one prepared DTW query per length.
    fn prepare(&mut self, profile: &MeasuredProfile, feature_scale: [f64; 3]) -> bool {
        let n = profile.len();
        let count = self.cfg.candidate_length_count;
        let tol = self.cfg.candidate_length_tolerance_ratio;
        self.lens.clear();
        // The measured length first, then outwards: the first length's cost already bounds the others.
        let mut ratios: Vec<f64> = (0..count)
            .map(|v| if count == 1 { 1.0 } else { 1.0 - tol + 2.0 * tol * v as f64 / (count - 1) as f64 })
            .collect();
        ratios.sort_by(|a, b| (a - 1.0).abs().total_cmp(&(b - 1.0).abs()).then(a.total_cmp(b)));
        for ratio in ratios {
            let m = (((n - 1) as f64 * ratio).round() as usize + 1).max(2);
            if !self.lens.contains(&m) {
                self.lens.push(m);
            }
        }
        self.scales.clear();
        self.scales.extend(self.lens.iter().map(|&m| 2.0 * n as f64 / (n + m) as f64));
        let band = (self.cfg.dtw_band_ratio * n as f64).ceil() as usize;
        if self.queries.len() < self.lens.len() {
            self.queries.resize_with(self.lens.len(), DtwQuery::new);
        }
        // The index holds the features times the square roots of their weights; scale the query alike.
        self.weighted.clear();
        self.weighted.extend(profile.values.chunks_exact(3).flat_map(|v| [0, 1, 2].map(|k| v[k] * feature_scale[k])));
        let max_turn = deg_to_rad(self.cfg.max_turn_difference_deg);
        let max_heading = deg_to_rad(self.cfg.max_heading_difference_deg);
        let limit = std::f64::consts::PI - 1e-9;
        self.gate = ShapeGate {
            turn: profile.turn_rad.filter(|_| max_turn < limit).map(|t| (t, max_turn)),
            heading: profile.end_heading_rad.filter(|_| max_heading < limit).map(|h| (h, max_heading)),
        };
        let weighted = std::mem::take(&mut self.weighted);
        let ok = self.lens.iter().zip(&mut self.queries).all(|(&m, q)| q.prepare(&weighted, 3, m, Some(band)));
        self.weighted = weighted;
        ok
    }

    /// The pruning threshold: no candidate above it can enter the k best (or, with the ambiguity check,
    /// become the runner-up place).
    #[inline]
    fn threshold(&self) -> f64 {
        let k = self.cfg.k_nearest;
        let kth = if self.top.len() == k { self.top[k - 1].cost_ut2 } else { f64::INFINITY };
        if self.cfg.ambiguity_separation_m > 0.0 {
            let mut place = if self.places.len() == PLACES { self.places[PLACES - 1].cost_ut2 } else { f64::INFINITY };
            // With a refusing ratio r < 1, another place matters only if it costs less than best / r: a
            // dearer one cannot push the ratio above r. Pruning the rest keeps the decision exact and the
            // circle as fast as without the check (the best so far only falls, so the bound only tightens).
            if self.cfg.max_ambiguity_ratio < 1.0 {
                if let Some(best) = self.places.first() {
                    place = place.min(best.cost_ut2 / self.cfg.max_ambiguity_ratio.max(1e-9));
                }
            }
            kth.max(place)
        } else {
            kth
        }
    }

    fn search(&mut self, index: &MagIndex, mode: ProfileMode, n: usize, stats: &mut MatchStats) {
        self.top.clear();
        self.places.clear();
        // Seeds: the candidates whose ends fit best (smallest LB_Kim) go first, so the k-th best cost that
        // every other candidate is pruned against is tight from the start instead of after a scan of
        // whatever happens to come first. Exact either way; only the order changes.
        let points = std::mem::take(&mut self.points);
        self.pick_seeds(index, mode, n, &points);
        let words = (2 * index.point_count()).div_ceil(64);
        self.seen.clear();
        self.seen.resize(words, 0);
        let seeds = std::mem::take(&mut self.seeds);
        for &(_, g, reversed) in &seeds {
            let bit = 2 * g as usize + reversed as usize;
            self.seen[bit / 64] |= 1 << (bit % 64);
            self.evaluate_end(index, mode, g as usize, reversed, stats);
        }
        for &g in &points {
            for reversed in [false, true] {
                let bit = 2 * g as usize + reversed as usize;
                if self.seen[bit / 64] & (1 << (bit % 64)) != 0 {
                    continue;
                }
                if self.gate.active() && !self.shape_fits(index, g as usize, reversed, n) {
                    stats.rejected_shape += 1;
                    continue;
                }
                self.evaluate_end(index, mode, g as usize, reversed, stats);
            }
        }
        self.seeds = seeds;
        self.points = points;
    }

    /// Shape and direction checks of the candidate of the measured length (or the longest that fits)
    /// ending at point `g`: the same chords as [`PathShape::of_points`] on the profile.
    fn shape_fits(&self, index: &MagIndex, g: usize, reversed: bool, n: usize) -> bool {
        let seg = index.segment_of(g);
        let local = g - seg.start;
        let pos = if reversed { seg.len - 1 - local } else { local };
        let m = n.min(pos + 1);
        if m < 3 {
            return true;
        }
        let start = pos + 1 - m;
        let span = (m - 1) as f64;
        let at = |frac: f64| index.xy_along(seg, start + (span * frac).round() as usize, reversed);
        let Some(shape) = PathShape::of_points(at(0.0), at(PathShape::END_FRACTION), at(0.5), at(1.0)) else {
            return true;
        };
        let ok =
            |gate: Option<(f64, f64)>, value: f64| gate.is_none_or(|(want, tol)| wrap_pi(value - want).abs() <= tol);
        ok(self.gate.turn, shape.turn_rad) && ok(self.gate.heading, shape.end_heading_rad)
    }

    /// The `4 k` (end point, direction) pairs with the smallest LB_Kim over their candidate lengths.
    fn pick_seeds(&mut self, index: &MagIndex, mode: ProfileMode, n: usize, points: &[u32]) {
        let want = 4 * self.cfg.k_nearest;
        self.seeds.clear();
        let (fwd, rev) = index.arrays();
        for &g in points {
            let seg = index.segment_of(g as usize);
            let local = g as usize - seg.start;
            for reversed in [false, true] {
                let pos = if reversed { seg.len - 1 - local } else { local };
                let arr = if reversed { rev } else { fwd };
                let end = seg.start + pos + 1;
                let mut lb = f64::INFINITY;
                for (q, &m) in self.queries.iter().zip(&self.lens) {
                    if pos + 1 >= m {
                        let cand = &arr[(end - m) * 3..end * 3];
                        lb = lb.min(q.lb_kim(cand, &candidate_offset(index, mode, reversed, end - m, end, cand)));
                    }
                }
                if lb.is_finite() && (self.seeds.len() < want || lb < self.seeds[want - 1].0) {
                    if self.gate.active() && !self.shape_fits(index, g as usize, reversed, n) {
                        continue;
                    }
                    let at = self.seeds.partition_point(|s| s.0 <= lb);
                    self.seeds.insert(at, (lb, g, reversed));
                    self.seeds.truncate(want);
                }
            }
        }
    }

    /// Every candidate length ending at point `g` in one direction; the best offered to the top list.
    fn evaluate_end(&mut self, index: &MagIndex, mode: ProfileMode, g: usize, reversed: bool, stats: &mut MatchStats) {
        let (fwd, rev) = index.arrays();
        let k = self.cfg.k_nearest;
        let seg: Segment = *index.segment_of(g);
        let local = g - seg.start;
        let pos = if reversed { seg.len - 1 - local } else { local };
        let arr = if reversed { rev } else { fwd };
        let end = seg.start + pos + 1;
        let mut best = f64::INFINITY;
        let mut best_len = 0;
        let threshold = self.threshold();
        for ((q, &m), &scale) in self.queries.iter_mut().zip(&self.lens).zip(&self.scales) {
            if pos + 1 < m {
                stats.profiles_not_fitting += 1;
                continue;
            }
            stats.profiles_considered += 1;
            let cand = &arr[(end - m) * 3..end * 3];
            let limit = threshold.min(best) / scale;
            let offset = candidate_offset(index, mode, reversed, end - m, end, cand);
            match q.evaluate(cand, &offset, limit, self.pruning) {
                Evaluation::Cost(c) => {
                    stats.dtw_completed += 1;
                    if c * scale < best {
                        best = c * scale;
                        best_len = m;
                    }
                }
                Evaluation::PrunedKim => stats.pruned_kim += 1,
                Evaluation::PrunedKeogh => stats.pruned_keogh += 1,
                Evaluation::Abandoned => stats.abandoned += 1,
            }
        }
        if !best.is_finite() {
            return;
        }
        let kth = if self.top.len() == k { self.top[k - 1].cost_ut2 } else { f64::INFINITY };
        let sep = self.cfg.ambiguity_separation_m;
        if best < kth || self.cfg.knn_min_separation_m > 0.0 || sep > 0.0 {
            let [x_m, y_m] = index.xy(g);
            let cand = MagCandidate {
                x_m,
                y_m,
                floor: seg.floor,
                cost_ut2: best,
                point: g as u32,
                path: seg.path,
                walk: seg.walk,
                reversed,
                length_points: best_len,
                heading_rad: index.heading_rad(g, reversed),
            };
            if best < kth || self.cfg.knn_min_separation_m > 0.0 {
                offer(&mut self.top, cand, k, self.cfg.knn_min_separation_m);
            }
            if sep > 0.0 {
                offer(&mut self.places, cand, PLACES, sep);
            }
        }
    }

    /// Weighted KNN (4-9) over the selected candidates on the best one's floor.
    fn knn(&self, n: usize, out: &mut MagMatch) {
        let best = self.top[0];
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for c in self.top.iter().filter(|c| c.floor == best.floor) {
            // c_i = 1/d_i; a perfect match (cost 0) dominates instead of dividing by zero.
            let w = 1.0 / c.cost_ut2.max(1e-12);
            sx += w * c.x_m;
            sy += w * c.y_m;
            sw += w;
        }
        let (x, y) = (sx / sw, sy / sw);
        out.position_m = Some([x, y]);
        out.knn_position_m = Some([x, y]);
        out.floor = Some(best.floor);
        out.best_cost_ut2 = best.cost_ut2;
        out.best_rms_ut = (best.cost_ut2 / n as f64).sqrt();
        out.spread_m = self
            .top
            .iter()
            .filter(|c| c.floor == best.floor)
            .map(|c| ((c.x_m - x).powi(2) + (c.y_m - y).powi(2)).sqrt())
            .fold(0.0, f64::max);
        out.candidates = self.top.clone();
        out.outcome = Reason::Matched;
        let sep = self.cfg.ambiguity_separation_m;
        if sep > 0.0 {
            let far = |c: &&MagCandidate| {
                c.floor != best.floor || (c.x_m - best.x_m).powi(2) + (c.y_m - best.y_m).powi(2) >= sep * sep
            };
            out.runner_up_cost_ut2 = self.places.iter().find(far).map_or(f64::INFINITY, |c| c.cost_ut2);
            // No other place fitting at all (within the pruning) is as distinct as it gets: ratio 0.
            out.ambiguity_ratio = Some(if out.runner_up_cost_ut2.is_finite() && out.runner_up_cost_ut2 > 0.0 {
                (best.cost_ut2 / out.runner_up_cost_ut2).min(1.0)
            } else {
                0.0
            });
        }
    }

    /// The checks after the search (cost per point, ambiguity): a refused match keeps its diagnostics and
    /// `knn_position_m` but loses `position_m` and `floor`.
    fn post_checks(&self, out: &mut MagMatch) {
        let refuse = if out.best_rms_ut > self.cfg.max_match_rms_ut {
            Some(Reason::CostTooHigh)
        } else if out.ambiguity_ratio.is_some_and(|r| r > self.cfg.max_ambiguity_ratio) {
            Some(Reason::Ambiguous)
        } else {
            None
        };
        if let Some(o) = refuse {
            out.outcome = o;
            out.position_m = None;
            out.floor = None;
        }
    }
}

/// The offset a candidate is compared after: its own first point in `difference` mode (4-5), its mean over
/// points `from .. to` of its directional array in `mean` mode, none in `raw`.
#[inline]
fn candidate_offset(
    index: &MagIndex,
    mode: ProfileMode,
    reversed: bool,
    from: usize,
    to: usize,
    cand: &[f64],
) -> [f64; 3] {
    match mode {
        ProfileMode::Difference => [cand[0], cand[1], cand[2]],
        ProfileMode::Mean => index.slice_mean(reversed, from, to),
        ProfileMode::Raw => [0.0; 3],
    }
}

/// Inserts `c` into the ascending list `top` of at most `k`. With a separation, a candidate within `sep_m`
/// of a better one already listed is dropped, and listed ones within `sep_m` of a better newcomer leave.
/// (Greedy: a candidate pruned earlier against the k-th best is not reconsidered when a newcomer later
/// displaces two listed ones; with `sep_m = 0` the list is exactly the k best.)
fn offer(top: &mut Vec<MagCandidate>, c: MagCandidate, k: usize, sep_m: f64) {
    if sep_m > 0.0 {
        let near =
            |o: &MagCandidate| o.floor == c.floor && (o.x_m - c.x_m).powi(2) + (o.y_m - c.y_m).powi(2) < sep_m * sep_m;
        if top.iter().any(|o| near(o) && o.cost_ut2 <= c.cost_ut2) {
            return;
        }
        top.retain(|o| !near(o));
    }
    if top.len() >= k && c.cost_ut2 >= top[k - 1].cost_ut2 {
        return;
    }
    let at = top.partition_point(|o| o.cost_ut2 <= c.cost_ut2);
    top.insert(at, c);
    top.truncate(k);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dtw::{dtw_cost, DtwOptions};
    use crate::magnetic::features::MagFeatures;
    use crate::magnetic::synthetic::{
        corridor_site, walk_route, CorridorLayout, CorridorSite, Rng, SyntheticField, WalkSettings,
    };
    use crate::qc::Verdict;
    use crate::sitemap::SiteMap;

    fn small_site(seed: u64) -> CorridorSite {
        let layout =
            CorridorLayout { width_m: 100.0, height_m: 100.0, total_length_m: 500.0, ..CorridorLayout::site2_like() };
        corridor_site(seed, &layout, SyntheticField::random(seed + 100, 6.0, 2.0, 20.0))
    }

    fn profile_of(walk: &crate::magnetic::synthetic::SyntheticWalk, cfg: &MagneticConfig) -> MeasuredProfile {
        walk.profile(cfg).unwrap()
    }

    /// Matching settings for the location tests: level 1 is judged by its own test, here every profile is
    /// matched so the matching itself is what is measured.
    fn match_cfg() -> MagneticConfig {
        MagneticConfig {
            use_level1: false,
            // The refusing checks have their own tests; here the matching itself is measured.
            max_match_rms_ut: 1000.0,
            max_ambiguity_ratio: 1.0,
            ambiguity_separation_m: 0.0,
            max_turn_difference_deg: 180.0,
            ..MagneticConfig::default()
        }
    }

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    }

    /// Test walks along survey routes of the site: `count` of them, alternating directions.
    fn walks(
        site: &CorridorSite,
        count: usize,
        settings: &WalkSettings,
        seed: u64,
    ) -> Vec<crate::magnetic::synthetic::SyntheticWalk> {
        let mut rng = Rng::new(seed);
        let mut out = Vec::new();
        while out.len() < count {
            let r = &site.routes[rng.below(site.routes.len())];
            if r.length_m() < 12.0 {
                continue;
            }
            let a = rng.range(0.0, r.length_m() - 10.0);
            let (from, to) = if out.len() % 2 == 0 { (a, a + 10.0) } else { (a + 10.0, a) };
            out.push(walk_route(&site.field, r, from, to, settings, &mut rng));
        }
        out
    }

    #[test]
    fn walks_are_located_where_they_were_in_both_directions() {
        let site = small_site(1);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        // 5 % step-length error, 0.5 uT noise.
        let settings = WalkSettings { dr_scale: 1.05, ..WalkSettings::default() };
        let mut errors = Vec::new();
        let mut reversed_hits = 0;
        for (i, w) in walks(&site, 20, &settings, 9).iter().enumerate() {
            let p = profile_of(w, &cfg);
            assert_eq!(p.fault, None);
            let r = m.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            assert_eq!(r.outcome, Reason::Matched, "walk {i}: {:?}", r.outcome);
            let e = dist(r.position_m.unwrap(), w.end_xy);
            if i % 2 == 1 && e < 2.0 {
                reversed_hits += 1;
            }
            errors.push(e);
        }
        errors.sort_by(f64::total_cmp);
        let within = errors.iter().filter(|&&e| e < 2.0).count();
        assert!(within >= 18, "only {within}/20 within 2 m: {errors:?}");
        assert!(errors[10] < 1.0, "median error {} m", errors[10]);
        assert!(reversed_hits >= 9, "walks against the survey direction: {reversed_hits}/10");
    }

    #[test]
    fn a_circle_finds_the_same_place_touching_fewer_points() {
        let site = small_site(2);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        for w in walks(&site, 6, &WalkSettings::default(), 4) {
            let p = profile_of(&w, &cfg);
            let whole = m.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            // A WiFi-like fix 6 m off the truth, 15 m circle.
            let c = SearchArea::circle(w.end_xy[0] + 6.0, w.end_xy[1], cfg.wifi_search_radius_m);
            let near = m.match_profile(&index, &p, &c).unwrap();
            assert_eq!(near.outcome, Reason::Matched);
            assert!(near.stats.points_in_area < whole.stats.points_in_area / 4);
            assert!(dist(near.position_m.unwrap(), w.end_xy) < 2.0, "{:?} vs {:?}", near.position_m, w.end_xy);
        }
    }

    #[test]
    fn a_flat_field_is_rejected_by_level1() {
        let mut site = small_site(3);
        site.field = SyntheticField::uniform([20.0, 0.0, 45.0]);
        let cfg = MagneticConfig::default();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        for w in walks(&site, 4, &WalkSettings::default(), 5) {
            let p = profile_of(&w, &cfg);
            // Sensor noise only: not stuck, but no feature.
            assert_eq!(p.fault, None);
            let r = m.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            assert_eq!(r.outcome, Reason::Level1Flat);
            assert_eq!(r.reason(), "level1_flat_profile");
            assert!(r.position_m.is_none() && r.candidates.is_empty());
            assert!(r.level1.b_range_ut < 5.0 && r.level1.b_std_ut > 0.0);
        }
    }

    #[test]
    fn a_constant_device_offset_cancels_with_differencing() {
        let site = small_site(4);
        let mut cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let offset = MagFeatures { b_ut: 7.0, b_d_ut: -5.0, b_h_ut: 4.0 };
        for w in walks(&site, 4, &WalkSettings::default(), 6) {
            let shifted = crate::magnetic::synthetic::SyntheticWalk {
                samples: w
                    .samples
                    .iter()
                    .map(|&(d, f)| {
                        (d, MagFeatures::from_array([0, 1, 2].map(|k| f.to_array()[k] + offset.to_array()[k])))
                    })
                    .collect(),
                ..w.clone()
            };
            cfg.profile_mode = "difference".into();
            let mut m = MagMatcher::new(&cfg).unwrap();
            let a = m.match_profile(&index, &profile_of(&w, &cfg), &SearchArea::whole()).unwrap();
            let b = m.match_profile(&index, &profile_of(&shifted, &cfg), &SearchArea::whole()).unwrap();
            assert_eq!(a.candidates.len(), b.candidates.len());
            for (x, y) in a.candidates.iter().zip(&b.candidates) {
                assert_eq!(x.point, y.point);
                assert!((x.cost_ut2 - y.cost_ut2).abs() < 1e-6 * (1.0 + x.cost_ut2));
            }
            // Raw intensities carry the offset into every cell.
            cfg.profile_mode = "raw".into();
            let mut m = MagMatcher::new(&cfg).unwrap();
            let raw = m.match_profile(&index, &profile_of(&w, &cfg), &SearchArea::whole()).unwrap();
            let raw_off = m.match_profile(&index, &profile_of(&shifted, &cfg), &SearchArea::whole()).unwrap();
            assert!(dist(raw.position_m.unwrap(), w.end_xy) < 2.0);
            assert!(raw_off.best_rms_ut > 3.0 * raw.best_rms_ut, "{} vs {}", raw_off.best_rms_ut, raw.best_rms_ut);
        }
    }

    #[test]
    fn a_profile_from_elsewhere_is_rejected_by_level2() {
        let site = small_site(5);
        let other = small_site(6);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        let mut rejected = 0;
        let mut true_rms = Vec::new();
        let mut alien_rms = Vec::new();
        for (w, alien) in
            walks(&site, 10, &WalkSettings::default(), 7).iter().zip(walks(&other, 10, &WalkSettings::default(), 8))
        {
            let good = m.match_profile(&index, &profile_of(w, &cfg), &SearchArea::whole()).unwrap();
            let d_good = dist(good.position_m.unwrap(), w.end_xy);
            let judge = |d: f64| cfg.level2_rule().judge(d, 0.0, [[1.0, 0.0], [0.0, 1.0]]);
            assert!(!matches!(judge(d_good), Verdict::Refuse(_)), "a correct fix is kept ({d_good} m)");
            true_rms.push(good.best_rms_ut);
            // The walker is at w.end_xy, but the profile was measured in another building.
            let bad = m.match_profile(&index, &profile_of(&alien, &cfg), &SearchArea::whole()).unwrap();
            alien_rms.push(bad.best_rms_ut);
            if let Verdict::Refuse(why) = judge(dist(bad.position_m.unwrap(), w.end_xy)) {
                rejected += 1;
                assert_eq!(why, Reason::Level2Far);
            }
        }
        assert!(rejected >= 8, "{rejected}/10 alien profiles rejected");
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(mean(&alien_rms) > 2.0 * mean(&true_rms), "{alien_rms:?} vs {true_rms:?}");
    }

    #[test]
    fn pruning_is_exact() {
        let site = small_site(7);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut fast = MagMatcher::new(&cfg).unwrap();
        let mut plain = MagMatcher::new(&cfg).unwrap();
        plain.set_pruning(Pruning::NONE);
        for w in walks(&site, 5, &WalkSettings { dr_scale: 0.93, ..WalkSettings::default() }, 10) {
            let p = profile_of(&w, &cfg);
            let a = fast.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            let b = plain.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            assert_eq!(a.position_m, b.position_m);
            assert_eq!(a.candidates, b.candidates);
            assert_eq!(b.stats.dtw_completed, b.stats.profiles_considered);
            let pruned = a.stats.pruned_kim + a.stats.pruned_keogh + a.stats.abandoned;
            assert_eq!(pruned + a.stats.dtw_completed, a.stats.profiles_considered);
            assert!(pruned > a.stats.profiles_considered / 2, "{:?}", a.stats);
        }
    }

    #[test]
    fn costs_and_knn_weights_follow_the_thesis() {
        let site = small_site(8);
        let mut cfg = match_cfg();
        cfg.candidate_length_count = 1;
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        let w = &walks(&site, 1, &WalkSettings::default(), 11)[0];
        let p = profile_of(w, &cfg);
        let r = m.match_profile(&index, &p, &SearchArea::whole()).unwrap();
        assert_eq!(r.candidates.len(), 3);
        // The best candidate's cost is the DTW of (4-7) between the profile and its differenced slice.
        let c = r.candidates[0];
        let (fwd, rev) = index.arrays();
        let seg = index.segment_of(c.point as usize);
        let local = c.point as usize - seg.start;
        let pos = if c.reversed { seg.len - 1 - local } else { local };
        let arr = if c.reversed { rev } else { fwd };
        let end = seg.start + pos + 1;
        let slice = &arr[(end - p.len()) * 3..end * 3];
        let diffed: Vec<f64> =
            slice.chunks_exact(3).flat_map(|q| [q[0] - slice[0], q[1] - slice[1], q[2] - slice[2]]).collect();
        let band = (cfg.dtw_band_ratio * p.len() as f64).ceil() as usize;
        let want = dtw_cost(&p.values, &diffed, 3, &DtwOptions { band: Some(band), abandon_above: f64::INFINITY });
        assert!((c.cost_ut2 - want).abs() < 1e-9 * (1.0 + want), "{} vs {want}", c.cost_ut2);
        // 4-9: weights 1/D.
        let wsum: f64 = r.candidates.iter().map(|c| 1.0 / c.cost_ut2).sum();
        let x: f64 = r.candidates.iter().map(|c| c.x_m / c.cost_ut2).sum::<f64>() / wsum;
        let y: f64 = r.candidates.iter().map(|c| c.y_m / c.cost_ut2).sum::<f64>() / wsum;
        let [px, py] = r.position_m.unwrap();
        assert!((px - x).abs() < 1e-9 && (py - y).abs() < 1e-9);
        assert!(r.candidates.windows(2).all(|w| w[0].cost_ut2 <= w[1].cost_ut2));
        assert!((r.best_rms_ut - (c.cost_ut2 / p.len() as f64).sqrt()).abs() < 1e-12);
        // With a separation the selected candidates are distinct places.
        cfg.knn_min_separation_m = 3.0;
        let mut sep = MagMatcher::new(&cfg).unwrap();
        let s = sep.match_profile(&index, &p, &SearchArea::whole()).unwrap();
        assert_eq!(s.candidates[0], r.candidates[0]);
        for (i, a) in s.candidates.iter().enumerate() {
            for b in &s.candidates[i + 1..] {
                assert!(dist([a.x_m, a.y_m], [b.x_m, b.y_m]) >= 3.0);
            }
        }
    }

    #[test]
    fn a_cost_threshold_refuses_profiles_from_elsewhere() {
        let site = small_site(12);
        let other = small_site(13);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        let good: Vec<MagMatch> = walks(&site, 8, &WalkSettings::default(), 14)
            .iter()
            .map(|w| m.match_profile(&index, &profile_of(w, &cfg), &SearchArea::whole()).unwrap())
            .collect();
        let worst_good = good.iter().map(|r| r.best_rms_ut).fold(0.0, f64::max);
        // The threshold just above the worst true match: every true match stays, most alien ones go.
        let strict = MagneticConfig { max_match_rms_ut: worst_good * 1.01, ..cfg.clone() };
        let mut gated = MagMatcher::new(&strict).unwrap();
        for w in walks(&site, 8, &WalkSettings::default(), 14) {
            let r = gated.match_profile(&index, &profile_of(&w, &strict), &SearchArea::whole()).unwrap();
            assert_eq!(r.outcome, Reason::Matched);
        }
        let mut refused = 0;
        for w in walks(&other, 8, &WalkSettings::default(), 15) {
            let r = gated.match_profile(&index, &profile_of(&w, &strict), &SearchArea::whole()).unwrap();
            if r.outcome == Reason::CostTooHigh {
                refused += 1;
                assert!(r.position_m.is_none() && r.knn_position_m.is_some());
                assert!(r.best_rms_ut > strict.max_match_rms_ut);
                assert_eq!(r.reason(), "match_cost_too_high");
            }
        }
        assert!(refused >= 5, "{refused}/8 alien profiles refused by the cost threshold");
    }

    #[test]
    fn a_place_that_repeats_is_refused_as_ambiguous() {
        let site = small_site(16);
        // The same survey twice, the copy 300 m east: every profile fits two distinct places equally well.
        let mut twice = site.map.clone();
        for p in &site.map.mag_paths {
            let mut q = p.clone();
            q.rps.iter_mut().for_each(|rp| rp.x_m += 300.0);
            twice.mag_paths.push(q);
        }
        let cfg = MagneticConfig { ambiguity_separation_m: 10.0, max_ambiguity_ratio: 0.9, ..match_cfg() };
        let unique = MagIndex::build(&site.map, &cfg).unwrap();
        let doubled = MagIndex::build(&twice, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        let mut kept = 0;
        for w in walks(&site, 8, &WalkSettings::default(), 17) {
            let p = profile_of(&w, &cfg);
            let a = m.match_profile(&doubled, &p, &SearchArea::whole()).unwrap();
            assert_eq!(a.outcome, Reason::Ambiguous, "{:?}", a.ambiguity_ratio);
            assert!(a.ambiguity_ratio.unwrap() > 0.99 && a.position_m.is_none());
            // A circle around one copy leaves one place: the ambiguity is gone.
            let c = SearchArea::circle(w.end_xy[0], w.end_xy[1], cfg.wifi_search_radius_m);
            let near = m.match_profile(&doubled, &p, &c).unwrap();
            assert!(near.ambiguity_ratio.unwrap() < 0.99);
            let u = m.match_profile(&unique, &p, &SearchArea::whole()).unwrap();
            assert!(u.ambiguity_ratio.is_some_and(|r| (0.0..=1.0).contains(&r)));
            if u.outcome == Reason::Matched {
                kept += 1;
                assert!(dist(u.position_m.unwrap(), w.end_xy) < 2.0);
            }
        }
        assert!(kept >= 6, "{kept}/8 unique places kept");
        // The pruning that a refusing ratio allows leaves the decision as the exact ratio would make it.
        let exact_cfg = MagneticConfig { max_ambiguity_ratio: 1.0, ..cfg.clone() };
        let mut exact = MagMatcher::new(&exact_cfg).unwrap();
        let tight = MagneticConfig { max_ambiguity_ratio: 0.5, ..cfg.clone() };
        let mut bounded = MagMatcher::new(&tight).unwrap();
        let mut refused = 0;
        for w in walks(&site, 12, &WalkSettings { noise_ut: 2.0, ..WalkSettings::default() }, 23) {
            let p = profile_of(&w, &cfg);
            let e = exact.match_profile(&unique, &p, &SearchArea::whole()).unwrap();
            let b = bounded.match_profile(&unique, &p, &SearchArea::whole()).unwrap();
            let want = e.ambiguity_ratio.unwrap() > tight.max_ambiguity_ratio;
            assert_eq!(b.outcome == Reason::Ambiguous, want, "{:?} vs {:?}", e.ambiguity_ratio, b.ambiguity_ratio);
            assert_eq!(b.knn_position_m, e.knn_position_m);
            refused += usize::from(want);
        }
        assert!(refused > 0, "no noisy walk was ambiguous at 0.5");
    }

    #[test]
    fn mean_removal_and_feature_weights_keep_true_places() {
        let site = small_site(18);
        for cfg in [
            MagneticConfig { profile_mode: "mean".into(), ..match_cfg() },
            MagneticConfig { feature_weight_b_d_ratio: 0.0, feature_weight_b_h_ratio: 0.0, ..match_cfg() },
        ] {
            let index = MagIndex::build(&site.map, &cfg).unwrap();
            let mut m = MagMatcher::new(&cfg).unwrap();
            let mut within = 0;
            for w in walks(&site, 10, &WalkSettings::default(), 19) {
                let r = m.match_profile(&index, &profile_of(&w, &cfg), &SearchArea::whole()).unwrap();
                if r.position_m.is_some_and(|p| dist(p, w.end_xy) < 2.0) {
                    within += 1;
                }
            }
            assert!(within >= 8, "{}: {within}/10 within 2 m", cfg.profile_mode);
        }
        // A zero weight removes the feature from the cost: B alone costs no more than all three.
        let all = match_cfg();
        let b_only = MagneticConfig { feature_weight_b_d_ratio: 0.0, feature_weight_b_h_ratio: 0.0, ..match_cfg() };
        let w = &walks(&site, 1, &WalkSettings::default(), 20)[0];
        let ia = MagIndex::build(&site.map, &all).unwrap();
        let ib = MagIndex::build(&site.map, &b_only).unwrap();
        let ra = MagMatcher::new(&all).unwrap().match_profile(&ia, &profile_of(w, &all), &SearchArea::whole()).unwrap();
        let rb = MagMatcher::new(&b_only)
            .unwrap()
            .match_profile(&ib, &profile_of(w, &b_only), &SearchArea::whole())
            .unwrap();
        assert!(rb.best_cost_ut2 <= ra.best_cost_ut2 + 1e-9, "{} vs {}", rb.best_cost_ut2, ra.best_cost_ut2);
    }

    #[test]
    fn the_shape_check_keeps_candidates_that_turn_like_the_walker() {
        let site = small_site(21);
        let cfg = MagneticConfig { max_turn_difference_deg: 20.0, ..match_cfg() };
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        for w in walks(&site, 5, &WalkSettings::default(), 22) {
            // The test walks are 10 m straight along one corridor: no turn.
            let mut p = profile_of(&w, &cfg);
            p.turn_rad = Some(0.0);
            let r = m.match_profile(&index, &p, &SearchArea::whole()).unwrap();
            assert_eq!(r.outcome, Reason::Matched);
            assert!(dist(r.position_m.unwrap(), w.end_xy) < 2.0);
            // A walker who turned back on himself fits no straight corridor of the map.
            p.turn_rad = Some(std::f64::consts::PI);
            let u = m.match_profile(&index, &p, &SearchArea::circle(w.end_xy[0], w.end_xy[1], 5.0)).unwrap();
            assert_eq!(u.outcome, Reason::ShapeMismatch, "{:?}", u.stats);
            assert!(u.stats.rejected_shape > 0 && u.position_m.is_none());
        }
    }

    #[test]
    fn bad_input_has_defined_outcomes() {
        let site = small_site(9);
        let cfg = match_cfg();
        let index = MagIndex::build(&site.map, &cfg).unwrap();
        let mut m = MagMatcher::new(&cfg).unwrap();
        let w = &walks(&site, 1, &WalkSettings::default(), 12)[0];
        let p = profile_of(w, &cfg);
        // A map without magnetic RPs.
        let empty = MagIndex::build(&SiteMap::default(), &cfg).unwrap();
        assert_eq!(m.match_profile(&empty, &p, &SearchArea::whole()).unwrap().outcome, Reason::NoMagneticRps);
        // Nothing in the circle, or on that floor.
        let far = SearchArea::circle(-500.0, -500.0, 15.0);
        assert_eq!(m.match_profile(&index, &p, &far).unwrap().outcome, Reason::NoRpsInSearchArea);
        let floor = SearchArea::whole().on_floor(3);
        assert_eq!(m.match_profile(&index, &p, &floor).unwrap().outcome, Reason::NoRpsInSearchArea);
        // A profile longer than every survey path.
        let longest = index.longest_segment_len();
        let raw: Vec<MagFeatures> = (0..longest + 500).map(|i| site.field.features(i as f64 * 0.1, 0.0)).collect();
        let long = MeasuredProfile::from_resampled(&raw, 0.1, ProfileMode::Difference, &cfg).unwrap();
        let r = m.match_profile(&index, &long, &SearchArea::whole()).unwrap();
        assert_eq!(r.outcome, Reason::ProfileLongerThanPaths);
        // A point near the start of a path in the forward direction only, with a profile too long to fit.
        let short_paths = MagIndex::from_paths(&site.map.mag_paths[..1], 0.1, 1.0, 5.0).unwrap();
        let seg = short_paths.segments()[0];
        let mid = short_paths.xy(seg.start + seg.len / 2);
        let n = seg.len * 3 / 4;
        let raw: Vec<MagFeatures> = (0..n).map(|i| site.field.features(i as f64 * 0.1, 3.0)).collect();
        let fits_nowhere = MeasuredProfile::from_resampled(&raw, 0.1, ProfileMode::Difference, &cfg).unwrap();
        let r = m.match_profile(&short_paths, &fits_nowhere, &SearchArea::circle(mid[0], mid[1], 0.05)).unwrap();
        assert_eq!(r.outcome, Reason::NoCandidateFits);
        assert!(r.stats.profiles_not_fitting > 0);
        // Faults of the profile pass through with their reason.
        let mut stuck = p.clone();
        stuck.fault = Some(Reason::StuckMagnetometer);
        assert_eq!(m.match_profile(&index, &stuck, &SearchArea::whole()).unwrap().reason(), "stuck_magnetometer");
        // Arguments that cannot be used at all are errors.
        assert!(m.match_profile(&index, &p, &SearchArea::circle(f64::NAN, 0.0, 10.0)).is_err());
        let coarse = MagIndex::from_paths(&site.map.mag_paths, 0.2, 1.0, 5.0).unwrap();
        assert!(m.match_profile(&coarse, &p, &SearchArea::whole()).is_err());
        // Every reason code is distinct.
        let names: std::collections::HashSet<_> = Reason::MAGNETIC.iter().map(|o| o.name()).collect();
        assert_eq!(names.len(), Reason::MAGNETIC.len());
    }
}
