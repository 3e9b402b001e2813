//! The site map's magnetic paths prepared for matching.
//!
//! Each [`crate::sitemap::MagPath`] (RPs in walking order with their distance `s_m` along the path, 4-1) is
//! resampled at exactly the profile spacing, so that a candidate profile is a plain run of consecutive
//! points, and split where the survey left a gap longer than `magnetic.max_sample_gap_m`. Every resulting
//! [`Segment`] is stored twice: forward, and reversed (for walkers going the other way), each as one flat
//! array of `[B, B_D, B_H]` per point. A candidate ending at a point in either direction is then one
//! contiguous slice, read in place.
//!
//! A uniform grid over the points answers "which points lie in this circle" touching only the cells the
//! circle overlaps.
//!
//! The arrays matched against are the features times the square roots of the `magnetic.feature_weight_*`
//! weights, so DTW's plain sum of squares is the weighted local cost; prefix sums over them give any
//! candidate's mean in constant time (`mean` profiles).

use super::MagneticConfig;
use crate::error::{Error, Result};
use crate::grid::{bounding_box_m, PointGrid};
use crate::sitemap::{MagPath, SiteMap};

/// A stretch of one survey path without gaps, resampled at the index spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Index of the source path in [`SiteMap::mag_paths`].
    pub path: u32,
    /// Index of the survey walk ([`MagPath::walk`]).
    pub walk: u32,
    /// Floor.
    pub floor: i32,
    /// First point of the segment in the index's point arrays.
    pub start: usize,
    /// Number of points.
    pub len: usize,
    /// Distance along the source path of the first point, metres.
    pub s_start_m: f64,
}

/// Where to look for candidates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SearchRegion {
    /// Every point of the map (`mm`).
    Whole,
    /// Points within `radius_m` of a centre (`mm@wifi`, `mm@dr+wifi`, 5.3, 5.4).
    Circle {
        /// Centre, east, metres.
        x_m: f64,
        /// Centre, north, metres.
        y_m: f64,
        /// Radius, metres.
        radius_m: f64,
    },
}

/// A search region, optionally restricted to one floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchArea {
    /// The region.
    pub region: SearchRegion,
    /// Only points on this floor, when set.
    pub floor: Option<i32>,
}

impl SearchArea {
    /// The whole map, every floor.
    pub fn whole() -> Self {
        SearchArea { region: SearchRegion::Whole, floor: None }
    }

    /// A circle, every floor.
    pub fn circle(x_m: f64, y_m: f64, radius_m: f64) -> Self {
        SearchArea { region: SearchRegion::Circle { x_m, y_m, radius_m }, floor: None }
    }

    /// The same region on one floor only.
    pub fn on_floor(self, floor: i32) -> Self {
        SearchArea { floor: Some(floor), ..self }
    }

    /// Checks that a circle has a finite centre and a finite, non-negative radius.
    pub fn validate(&self) -> Result<()> {
        if let SearchRegion::Circle { x_m, y_m, radius_m } = self.region {
            if !(x_m.is_finite() && y_m.is_finite() && radius_m.is_finite() && radius_m >= 0.0) {
                return Err(Error::invalid(
                    "magnetic search area",
                    format!("circle centre ({x_m}, {y_m}) m, radius {radius_m} m is not a finite circle"),
                ));
            }
        }
        Ok(())
    }
}

/// Magnetic paths of a site map, resampled, in both directions, with a grid over their points.
#[derive(Clone, Debug)]
pub struct MagIndex {
    spacing_m: f64,
    segments: Vec<Segment>,
    /// Per point: east, north.
    xy: Vec<[f64; 2]>,
    /// Per point: `[B, B_D, B_H]` as surveyed, segments in walking order.
    raw: Vec<f64>,
    /// Per point: `[B, B_D, B_H]` times `scale`, segments in walking order (what is matched).
    fwd: Vec<f64>,
    /// Per point: the weighted features, each segment's range reversed (reversed position `i` of a segment
    /// holds its forward point `len - 1 - i`).
    rev: Vec<f64>,
    /// Prefix sums of `fwd` and `rev`: `cum[i * 3 + k]` is the sum of feature `k` over points `0 .. i`.
    cum_fwd: Vec<f64>,
    cum_rev: Vec<f64>,
    /// Square roots of the feature weights.
    scale: [f64; 3],
    /// Per point: its segment.
    segment_of: Vec<u32>,
    grid: PointGrid,
    source_rp_count: usize,
}

impl Default for MagIndex {
    /// An empty index (no points), unit feature weights.
    fn default() -> Self {
        MagIndex {
            spacing_m: 0.1,
            segments: Vec::new(),
            xy: Vec::new(),
            raw: Vec::new(),
            fwd: Vec::new(),
            rev: Vec::new(),
            cum_fwd: Vec::new(),
            cum_rev: Vec::new(),
            scale: [1.0; 3],
            segment_of: Vec::new(),
            grid: PointGrid::default(),
            source_rp_count: 0,
        }
    }
}

impl MagIndex {
    /// Prepares the magnetic paths of `map` with the `[magnetic]` spacing, gap, grid and feature weights.
    pub fn build(map: &SiteMap, cfg: &MagneticConfig) -> Result<MagIndex> {
        Self::from_paths_with(&map.mag_paths, cfg)
    }

    /// [`MagIndex::build`] from paths.
    pub fn from_paths_with(paths: &[MagPath], cfg: &MagneticConfig) -> Result<MagIndex> {
        let mut ix = Self::from_paths(paths, cfg.profile_spacing_m, cfg.max_sample_gap_m, cfg.index_cell_m)?;
        ix.set_feature_weights(cfg.feature_weights())?;
        Ok(ix)
    }

    /// Weights of B, B_D, B_H in the matching cost (each finite and non-negative, at least one positive).
    pub fn set_feature_weights(&mut self, weights: [f64; 3]) -> Result<()> {
        if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) || weights.iter().all(|&w| w == 0.0) {
            return Err(Error::invalid(
                "magnetic feature weights",
                format!("{weights:?}: each must be finite and non-negative, one positive"),
            ));
        }
        self.scale = weights.map(f64::sqrt);
        self.fill_matching_arrays();
        Ok(())
    }

    /// Square roots of the feature weights: the factor the matched values carry.
    pub fn feature_scale(&self) -> [f64; 3] {
        self.scale
    }

    fn fill_matching_arrays(&mut self) {
        let n = self.xy.len();
        self.fwd.clear();
        self.fwd.extend(self.raw.chunks_exact(3).flat_map(|v| [0, 1, 2].map(|k| v[k] * self.scale[k])));
        self.rev = vec![0.0; self.fwd.len()];
        for seg in &self.segments {
            for i in 0..seg.len {
                let (f, r) = ((seg.start + i) * 3, (seg.start + seg.len - 1 - i) * 3);
                self.rev[r..r + 3].copy_from_slice(&self.fwd[f..f + 3]);
            }
        }
        for (arr, cum) in [(&self.fwd, &mut self.cum_fwd), (&self.rev, &mut self.cum_rev)] {
            cum.clear();
            cum.resize((n + 1) * 3, 0.0);
            for i in 0..n {
                for k in 0..3 {
                    cum[(i + 1) * 3 + k] = cum[i * 3 + k] + arr[i * 3 + k];
                }
            }
        }
    }

    /// Mean of the matched (weighted) features over points `from .. to` of the forward or reversed array.
    #[inline]
    pub(crate) fn slice_mean(&self, reversed: bool, from: usize, to: usize) -> [f64; 3] {
        let cum = if reversed { &self.cum_rev } else { &self.cum_fwd };
        let inv = 1.0 / (to - from).max(1) as f64;
        [0, 1, 2].map(|k| (cum[to * 3 + k] - cum[from * 3 + k]) * inv)
    }

    /// Position of the point at `pos` along `seg` walked forward or reversed.
    #[inline]
    pub(crate) fn xy_along(&self, seg: &Segment, pos: usize, reversed: bool) -> [f64; 2] {
        self.xy[if reversed { seg.start + seg.len - 1 - pos } else { seg.start + pos }]
    }

    /// Prepares `paths` (see the module documentation). A path is refused when a value is not finite or its
    /// `s_m` goes backwards; RPs repeating the previous `s_m` are skipped. Paths (or pieces between gaps)
    /// shorter than two points are left out. An empty input gives an empty index, not an error.
    pub fn from_paths(paths: &[MagPath], spacing_m: f64, max_gap_m: f64, cell_m: f64) -> Result<MagIndex> {
        for (what, v) in [("spacing", spacing_m), ("gap limit", max_gap_m), ("grid cell", cell_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid("magnetic index", format!("{what} must be a positive distance, got {v}")));
            }
        }
        let mut ix = MagIndex { spacing_m, ..Default::default() };
        for (p, path) in paths.iter().enumerate() {
            ix.source_rp_count += path.rps.len();
            for (i, rp) in path.rps.iter().enumerate() {
                let vals = [rp.x_m, rp.y_m, rp.s_m, rp.b_ut, rp.b_d_ut, rp.b_h_ut];
                if vals.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid(format!("magnetic path {p}"), format!("RP {i} is not finite: {rp:?}")));
                }
                if i > 0 && rp.s_m < path.rps[i - 1].s_m {
                    return Err(Error::invalid(
                        format!("magnetic path {p}"),
                        format!("RP {i}: s_m {} goes back from {}", rp.s_m, path.rps[i - 1].s_m),
                    ));
                }
            }
            // Split into gap-free pieces, then resample each.
            let mut piece_start = 0;
            for i in 1..=path.rps.len() {
                if i == path.rps.len() || path.rps[i].s_m - path.rps[i - 1].s_m > max_gap_m {
                    ix.add_piece(p as u32, path, piece_start, i);
                    piece_start = i;
                }
            }
        }
        ix.fill_matching_arrays();
        ix.grid = PointGrid::build(&ix.xy, bounding_box_m(&ix.xy), cell_m);
        Ok(ix)
    }

    fn add_piece(&mut self, path_index: u32, path: &MagPath, from: usize, to: usize) {
        let rps = &path.rps[from..to];
        if rps.len() < 2 {
            return;
        }
        let (s0, s1) = (rps[0].s_m, rps[rps.len() - 1].s_m);
        let n = ((s1 - s0) / self.spacing_m + 1e-9).floor() as usize + 1;
        if n < 2 {
            return;
        }
        let start = self.xy.len();
        let seg_id = self.segments.len() as u32;
        let mut k = 0;
        for p in 0..n {
            let s = s0 + p as f64 * self.spacing_m;
            while k + 2 < rps.len() && rps[k + 1].s_m <= s {
                k += 1;
            }
            let (a, b) = (&rps[k], &rps[k + 1]);
            let w = if b.s_m > a.s_m { ((s - a.s_m) / (b.s_m - a.s_m)).clamp(0.0, 1.0) } else { 1.0 };
            let lerp = |u: f64, v: f64| u + w * (v - u);
            self.xy.push([lerp(a.x_m, b.x_m), lerp(a.y_m, b.y_m)]);
            self.raw.extend_from_slice(&[lerp(a.b_ut, b.b_ut), lerp(a.b_d_ut, b.b_d_ut), lerp(a.b_h_ut, b.b_h_ut)]);
            self.segment_of.push(seg_id);
        }
        self.segments.push(Segment {
            path: path_index,
            walk: path.walk,
            floor: path.floor,
            start,
            len: n,
            s_start_m: s0,
        });
    }

    /// Spacing of the points, metres (equal to the profile spacing it was built with).
    pub fn spacing_m(&self) -> f64 {
        self.spacing_m
    }

    /// Number of resampled points over all segments.
    pub fn point_count(&self) -> usize {
        self.xy.len()
    }

    /// Number of RPs in the source paths.
    pub fn source_rp_count(&self) -> usize {
        self.source_rp_count
    }

    /// The gap-free segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Points in the longest segment.
    pub fn longest_segment_len(&self) -> usize {
        self.segments.iter().map(|s| s.len).max().unwrap_or(0)
    }

    /// Position of point `i`, metres.
    pub fn xy(&self, i: usize) -> [f64; 2] {
        self.xy[i]
    }

    /// Segment of point `i`.
    pub fn segment_of(&self, i: usize) -> &Segment {
        &self.segments[self.segment_of[i] as usize]
    }

    /// Features `[B, B_D, B_H]` of point `i` as surveyed (forward order, unweighted).
    pub fn features(&self, i: usize) -> [f64; 3] {
        [self.raw[i * 3], self.raw[i * 3 + 1], self.raw[i * 3 + 2]]
    }

    /// The flat forward and reversed arrays that are matched (3 weighted features per point).
    pub(crate) fn arrays(&self) -> (&[f64], &[f64]) {
        (&self.fwd, &self.rev)
    }

    /// Walking heading at point `i` (clockwise from north, radians) when walking the segment forward or
    /// reversed, from the neighbouring points.
    pub fn heading_rad(&self, i: usize, reversed: bool) -> f64 {
        let seg = self.segment_of(i);
        let local = i - seg.start;
        let (a, b) = if local + 1 < seg.len { (i, i + 1) } else { (i - 1, i) };
        let (p, q) = (self.xy[a], self.xy[b]);
        let (de, dn) = if reversed { (p[0] - q[0], p[1] - q[1]) } else { (q[0] - p[0], q[1] - p[1]) };
        de.atan2(dn)
    }

    /// Appends to `out` (cleared first) the points inside `area`, in ascending order.
    pub fn points_in(&self, area: &SearchArea, out: &mut Vec<u32>) {
        out.clear();
        let on_floor =
            |i: u32| area.floor.is_none_or(|f| self.segments[self.segment_of[i as usize] as usize].floor == f);
        match area.region {
            SearchRegion::Whole => out.extend((0..self.xy.len() as u32).filter(|&i| on_floor(i))),
            SearchRegion::Circle { x_m, y_m, radius_m } => {
                if !radius_m.is_finite() {
                    return;
                }
                self.grid.for_each_within(&self.xy, x_m, y_m, radius_m, |i, _| {
                    if on_floor(i) {
                        out.push(i);
                    }
                });
                // Cells are visited row by row; sorting restores path order, which keeps candidate slices
                // that follow each other close in memory.
                out.sort_unstable();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sitemap::MagRp;

    fn straight_path(walk: u32, n: usize, spacing: f64, y: f64) -> MagPath {
        let rps = (0..n)
            .map(|i| {
                let s = i as f64 * spacing;
                MagRp {
                    x_m: s,
                    y_m: y,
                    s_m: s,
                    b_ut: 40.0 + s,
                    b_d_ut: 30.0,
                    b_h_ut: 20.0 + 0.5 * s,
                    at_step: i % 7 == 0,
                }
            })
            .collect();
        MagPath { walk, floor: 0, rps }
    }

    #[test]
    fn resampling_is_uniform_and_keeps_values() {
        // RPs every 0.25 m resampled at 0.1 m: values interpolate linearly, so they stay on the same lines.
        let ix = MagIndex::from_paths(&[straight_path(0, 41, 0.25, 0.0)], 0.1, 1.0, 5.0).unwrap();
        assert_eq!(ix.point_count(), 101);
        for i in 0..ix.point_count() {
            let s = i as f64 * 0.1;
            assert!((ix.xy(i)[0] - s).abs() < 1e-9);
            let f = ix.features(i);
            assert!((f[0] - (40.0 + s)).abs() < 1e-9 && (f[2] - (20.0 + 0.5 * s)).abs() < 1e-9);
        }
        let (fwd, rev) = ix.arrays();
        assert_eq!(&rev[..3], &fwd[fwd.len() - 3..]);
        assert!((ix.heading_rad(10, false) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((ix.heading_rad(10, true) + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn gaps_split_paths_and_bad_paths_are_refused() {
        let mut p = straight_path(0, 50, 0.1, 0.0);
        for rp in p.rps.iter_mut().skip(25) {
            rp.s_m += 3.0;
        }
        let ix = MagIndex::from_paths(&[p.clone()], 0.1, 1.0, 5.0).unwrap();
        assert_eq!(ix.segments().len(), 2);
        assert_eq!(ix.segments()[0].len + ix.segments()[1].len, 50);
        let mut back = p.clone();
        back.rps[10].s_m = 0.0;
        assert!(MagIndex::from_paths(&[back], 0.1, 1.0, 5.0).is_err());
        let mut nan = p;
        nan.rps[3].b_d_ut = f64::NAN;
        let e = MagIndex::from_paths(&[nan], 0.1, 1.0, 5.0).unwrap_err();
        assert!(e.to_string().contains("RP 3"), "{e}");
        let empty = MagIndex::from_paths(&[], 0.1, 1.0, 5.0).unwrap();
        assert_eq!(empty.point_count(), 0);
        let mut out = vec![7];
        empty.points_in(&SearchArea::circle(0.0, 0.0, 10.0), &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn circle_queries_match_a_brute_force_scan() {
        let paths: Vec<MagPath> = (0..6).map(|k| straight_path(k, 300, 0.1, k as f64 * 4.0)).collect();
        let ix = MagIndex::from_paths(&paths, 0.1, 1.0, 3.0).unwrap();
        let mut got = Vec::new();
        for (cx, cy, r) in
            [(10.0, 8.0, 5.0), (0.0, 0.0, 1.0), (-20.0, 0.0, 5.0), (15.0, 10.0, 100.0), (29.9, 20.0, 0.3)]
        {
            ix.points_in(&SearchArea::circle(cx, cy, r), &mut got);
            let want: Vec<u32> = (0..ix.point_count() as u32)
                .filter(|&i| {
                    let p = ix.xy(i as usize);
                    (p[0] - cx).powi(2) + (p[1] - cy).powi(2) <= r * r
                })
                .collect();
            assert_eq!(got, want, "circle ({cx}, {cy}, {r})");
        }
        ix.points_in(&SearchArea::whole().on_floor(1), &mut got);
        assert!(got.is_empty());
        ix.points_in(&SearchArea::whole(), &mut got);
        assert_eq!(got.len(), ix.point_count());
        assert!(SearchArea::circle(f64::NAN, 0.0, 1.0).validate().is_err());
        assert!(SearchArea::circle(0.0, 0.0, -1.0).validate().is_err());
    }
}
