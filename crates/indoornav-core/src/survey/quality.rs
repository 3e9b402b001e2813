//! Survey quality (beyond the thesis): is this site map good enough to position against, and where is it
//! thin?
//!
//! Figures, per floor and overall:
//! - **coverage**: the walked area is the convex hull of all RPs on the floor; it is cut into square cells
//!   of `survey.quality_cell_m`, and a cell is covered when an RP lies within
//!   `survey.quality_coverage_radius_m` of its centre. Coverage is the share of hull cells covered, for
//!   magnetic and WiFi RPs separately; **thin cells** are hull cells no RP of either kind covers.
//! - **density**: magnetic RPs per metre of survey path, WiFi RPs per 100 m^2 of hull.
//! - **APs per scan** and the weighted AP count of thesis 5.5.1 (fig. 5-12).
//! - **magnetic distinctiveness** (as fig. 4-5): over every window of `survey.quality_window_steps` steps
//!   along each path, the range (max - min) and standard deviation of B, B_D and B_H; the share of windows
//!   whose B range reaches `survey.quality_min_profile_range_gauss` says how much of the path magnetic
//!   matching can use.

use std::collections::{BTreeMap, HashMap};

use crate::sitemap::SiteMap;
use crate::survey::wifirps::weighted_ap_count;
use crate::survey::SurveyConfig;
use crate::units::gauss_to_ut;

/// Order statistics of a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Number of values.
    pub count: usize,
    /// Mean (NaN when empty).
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest value.
    pub max: f64,
}

/// Percentile `q` in [0, 1] of sorted values, linear between order statistics.
fn percentile_sorted(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let pos = q * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (pos - lo as f64) * (v[hi] - v[lo])
}

impl Summary {
    /// Summary of the finite values in `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Summary {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            let nan = f64::NAN;
            return Summary { count: 0, mean: nan, min: nan, p10: nan, p50: nan, p90: nan, max: nan };
        }
        v.sort_by(f64::total_cmp);
        Summary {
            count: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            min: v[0],
            p10: percentile_sorted(&v, 0.1),
            p50: percentile_sorted(&v, 0.5),
            p90: percentile_sorted(&v, 0.9),
            max: v[v.len() - 1],
        }
    }
}

/// Quality figures of one floor.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FloorQuality {
    /// The floor.
    pub floor: i32,
    /// Length of all magnetic survey paths on this floor, metres.
    pub path_length_m: f64,
    /// Magnetic RPs on this floor.
    pub mag_rps: usize,
    /// WiFi RPs on this floor.
    pub wifi_rps: usize,
    /// Area of the convex hull of the RPs (the walked area), m^2.
    pub hull_area_m2: f64,
    /// Corners of that hull, counter-clockwise, metres.
    pub hull_xy_m: Vec<[f64; 2]>,
    /// Magnetic RPs per metre of path.
    pub mag_rps_per_m: f64,
    /// WiFi RPs per 100 m^2 of hull.
    pub wifi_rps_per_100m2: f64,
    /// Grid cells whose centre lies inside the hull.
    pub cells_in_hull: usize,
    /// Share of hull cells with a magnetic RP within the coverage radius.
    pub mag_coverage_ratio: f64,
    /// Share of hull cells with a WiFi RP within the coverage radius.
    pub wifi_coverage_ratio: f64,
    /// Centres of hull cells that no RP covers: where the map is thin, metres.
    pub thin_cells_xy_m: Vec<[f64; 2]>,
}

/// Magnetic distinctiveness over one window of steps along a path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagWindow {
    /// Index into [`SiteMap::mag_paths`].
    pub path: usize,
    /// First RP of the window (a step RP).
    pub rp_start: usize,
    /// Last RP of the window (a step RP), inclusive.
    pub rp_end: usize,
    /// Position of the last RP (where a walker would be when matching this profile), metres.
    pub x_m: f64,
    /// North of the last RP, metres.
    pub y_m: f64,
    /// Range (max - min) of B, B_D, B_H over the window, microtesla.
    pub range_ut: [f64; 3],
    /// Standard deviation of B, B_D, B_H over the window, microtesla.
    pub std_ut: [f64; 3],
}

/// Magnetic distinctiveness of the whole map.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MagQuality {
    /// Number of windows.
    pub windows: usize,
    /// Range of B, B_D, B_H over the windows, microtesla.
    pub range_ut: [Summary; 3],
    /// Standard deviation of B, B_D, B_H over the windows, microtesla.
    pub std_ut: [Summary; 3],
    /// Share of windows whose B range reaches the configured threshold.
    pub distinctive_ratio: f64,
    /// The threshold, microtesla.
    pub min_range_ut: f64,
    /// Range of B over all RPs of the map (min, max), microtesla.
    pub b_min_max_ut: [f64; 2],
}

/// The survey-quality report of one site map.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurveyQuality {
    /// Per floor.
    pub floors: Vec<FloorQuality>,
    /// Grid cell size, metres.
    pub cell_m: f64,
    /// Coverage radius, metres.
    pub coverage_radius_m: f64,
    /// APs per WiFi RP.
    pub aps_per_scan: Summary,
    /// Weighted AP count per WiFi RP (thesis 5.5.1).
    pub weighted_aps_per_scan: Summary,
    /// APs by flag name (`ok`, `too_few_observations`, ...; `unflagged` when no flag is set).
    pub aps_by_flag: BTreeMap<String, usize>,
    /// Labelling residual RMS per walk, metres.
    pub labelling_residual_m: Summary,
    /// Magnetic distinctiveness.
    pub magnetic: MagQuality,
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, without repeated end point.
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    // Lower chain left to right, then upper chain back; both keep only left turns, and the upper chain
    // never pops into the lower one.
    for &p in &pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower_len = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower_len && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    let mut a = 0.0;
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        a += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * a.abs()
}

/// Inside or on the edge of a counter-clockwise convex polygon.
fn inside_convex(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = poly.len();
    if n < 3 {
        return false;
    }
    (0..n).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= -1e-9
    })
}

/// Points bucketed on a square grid for radius queries.
struct PointGrid {
    cell: f64,
    buckets: HashMap<(i64, i64), Vec<[f64; 2]>>,
}

impl PointGrid {
    fn new(cell: f64, pts: impl IntoIterator<Item = [f64; 2]>) -> Self {
        let cell = cell.max(1e-3);
        let mut buckets: HashMap<(i64, i64), Vec<[f64; 2]>> = HashMap::new();
        for p in pts {
            buckets.entry(((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64)).or_default().push(p);
        }
        PointGrid { cell, buckets }
    }

    fn any_within(&self, p: [f64; 2], r: f64) -> bool {
        let (cx, cy) = ((p[0] / self.cell).floor() as i64, (p[1] / self.cell).floor() as i64);
        let k = (r / self.cell).ceil() as i64;
        for dx in -k..=k {
            for dy in -k..=k {
                if let Some(b) = self.buckets.get(&(cx + dx, cy + dy)) {
                    if b.iter().any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) <= r) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

fn floor_quality(map: &SiteMap, floor: i32, cfg: &SurveyConfig) -> FloorQuality {
    let mag_pts: Vec<[f64; 2]> =
        map.mag_paths.iter().filter(|p| p.floor == floor).flat_map(|p| p.rps.iter().map(|r| [r.x_m, r.y_m])).collect();
    let wifi_pts: Vec<[f64; 2]> = map.wifi_rps.iter().filter(|r| r.floor == floor).map(|r| [r.x_m, r.y_m]).collect();
    let path_length_m: f64 = map
        .mag_paths
        .iter()
        .filter(|p| p.floor == floor)
        .map(|p| match (p.rps.first(), p.rps.last()) {
            (Some(a), Some(b)) => b.s_m - a.s_m,
            _ => 0.0,
        })
        .sum();
    let hull = convex_hull(mag_pts.iter().chain(wifi_pts.iter()).copied().collect());
    let hull_area_m2 = polygon_area(&hull);
    let r = cfg.quality_coverage_radius_m;
    let mag_grid = PointGrid::new(r.max(cfg.quality_cell_m), mag_pts.iter().copied());
    let wifi_grid = PointGrid::new(r.max(cfg.quality_cell_m), wifi_pts.iter().copied());
    let (mut cells, mut mag_cov, mut wifi_cov) = (0usize, 0usize, 0usize);
    let mut thin = Vec::new();
    if hull.len() >= 3 {
        let c = cfg.quality_cell_m;
        let xmin = hull.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        let xmax = hull.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
        let ymin = hull.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let ymax = hull.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        // Cells aligned to multiples of the cell size, so maps of one site share a grid.
        let (i0, i1) = ((xmin / c).floor() as i64, (xmax / c).ceil() as i64);
        let (j0, j1) = ((ymin / c).floor() as i64, (ymax / c).ceil() as i64);
        for i in i0..i1 {
            for j in j0..j1 {
                let p = [(i as f64 + 0.5) * c, (j as f64 + 0.5) * c];
                if !inside_convex(&hull, p) {
                    continue;
                }
                cells += 1;
                let m = mag_grid.any_within(p, r);
                let w = wifi_grid.any_within(p, r);
                mag_cov += m as usize;
                wifi_cov += w as usize;
                if !m && !w {
                    thin.push(p);
                }
            }
        }
    }
    let ratio = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { f64::NAN };
    FloorQuality {
        floor,
        path_length_m,
        mag_rps: mag_pts.len(),
        wifi_rps: wifi_pts.len(),
        hull_area_m2,
        hull_xy_m: hull,
        mag_rps_per_m: if path_length_m > 0.0 { mag_pts.len() as f64 / path_length_m } else { f64::NAN },
        wifi_rps_per_100m2: if hull_area_m2 > 0.0 { 100.0 * wifi_pts.len() as f64 / hull_area_m2 } else { f64::NAN },
        cells_in_hull: cells,
        mag_coverage_ratio: ratio(mag_cov, cells),
        wifi_coverage_ratio: ratio(wifi_cov, cells),
        thin_cells_xy_m: thin,
    }
}

/// Windows of `window_steps` steps along every magnetic path (sliding by one step), with the range and
/// spread of each feature over the window's RPs (as fig. 4-5).
pub fn mag_windows(map: &SiteMap, window_steps: usize) -> Vec<MagWindow> {
    let mut out = Vec::new();
    for (p, path) in map.mag_paths.iter().enumerate() {
        let steps: Vec<usize> = path.rps.iter().enumerate().filter(|(_, r)| r.at_step).map(|(i, _)| i).collect();
        if window_steps < 2 || steps.len() < window_steps {
            continue;
        }
        for w in steps.windows(window_steps) {
            let (a, b) = (w[0], w[window_steps - 1]);
            let rps = &path.rps[a..=b];
            let mut range_ut = [0.0; 3];
            let mut std_ut = [0.0; 3];
            for (k, (range, std)) in range_ut.iter_mut().zip(std_ut.iter_mut()).enumerate() {
                let v = |r: &crate::sitemap::MagRp| [r.b_ut, r.b_d_ut, r.b_h_ut][k];
                let lo = rps.iter().map(v).fold(f64::INFINITY, f64::min);
                let hi = rps.iter().map(v).fold(f64::NEG_INFINITY, f64::max);
                let mean = rps.iter().map(v).sum::<f64>() / rps.len() as f64;
                *range = hi - lo;
                *std = (rps.iter().map(|r| (v(r) - mean).powi(2)).sum::<f64>() / rps.len() as f64).sqrt();
            }
            out.push(MagWindow {
                path: p,
                rp_start: a,
                rp_end: b,
                x_m: rps[rps.len() - 1].x_m,
                y_m: rps[rps.len() - 1].y_m,
                range_ut,
                std_ut,
            });
        }
    }
    out
}

/// The survey-quality report of `map`.
pub fn survey_quality(map: &SiteMap, cfg: &SurveyConfig) -> SurveyQuality {
    let mut floors: Vec<i32> = map.floors.clone();
    floors.extend(map.mag_paths.iter().map(|p| p.floor));
    floors.extend(map.wifi_rps.iter().map(|r| r.floor));
    floors.sort_unstable();
    floors.dedup();

    let mut aps_by_flag = BTreeMap::new();
    for ap in &map.aps {
        *aps_by_flag.entry(ap.flag.map_or("unflagged", |f| f.name()).to_string()).or_insert(0) += 1;
    }
    let windows = mag_windows(map, cfg.quality_window_steps);
    let min_range_ut = gauss_to_ut(cfg.quality_min_profile_range_gauss);
    let feature_summary = |pick: &dyn Fn(&MagWindow) -> f64| Summary::of(windows.iter().map(pick));
    let all_b = map.mag_paths.iter().flat_map(|p| p.rps.iter().map(|r| r.b_ut));
    let (bmin, bmax) = all_b.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| (lo.min(b), hi.max(b)));
    let magnetic = MagQuality {
        windows: windows.len(),
        range_ut: [
            feature_summary(&|w| w.range_ut[0]),
            feature_summary(&|w| w.range_ut[1]),
            feature_summary(&|w| w.range_ut[2]),
        ],
        std_ut: [
            feature_summary(&|w| w.std_ut[0]),
            feature_summary(&|w| w.std_ut[1]),
            feature_summary(&|w| w.std_ut[2]),
        ],
        distinctive_ratio: if windows.is_empty() {
            f64::NAN
        } else {
            windows.iter().filter(|w| w.range_ut[0] >= min_range_ut).count() as f64 / windows.len() as f64
        },
        min_range_ut,
        b_min_max_ut: if bmin <= bmax { [bmin, bmax] } else { [f64::NAN, f64::NAN] },
    };
    SurveyQuality {
        floors: floors.iter().map(|f| floor_quality(map, *f, cfg)).collect(),
        cell_m: cfg.quality_cell_m,
        coverage_radius_m: cfg.quality_coverage_radius_m,
        aps_per_scan: Summary::of(map.wifi_rps.iter().map(|r| r.rss.len() as f64)),
        weighted_aps_per_scan: Summary::of(map.wifi_rps.iter().map(|r| weighted_ap_count(r.rss.iter().map(|e| e.1)))),
        aps_by_flag,
        labelling_residual_m: Summary::of(map.walks.iter().map(|w| w.labelling_residual_rms_m)),
        magnetic,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sitemap::{MagPath, MagRp, WifiRp};

    #[test]
    fn hull_and_area_of_a_square_with_inner_points() {
        let pts = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [5.0, 5.0], [2.0, 7.0], [10.0, 5.0]];
        let h = convex_hull(pts);
        assert_eq!(h.len(), 4, "{h:?}");
        assert!((polygon_area(&h) - 100.0).abs() < 1e-12);
        assert!(inside_convex(&h, [5.0, 5.0]) && inside_convex(&h, [0.0, 5.0]) && !inside_convex(&h, [10.5, 5.0]));
    }

    #[test]
    fn percentiles_and_summary() {
        let s = Summary::of((1..=11).map(|i| i as f64).chain([f64::NAN]));
        assert_eq!(s.count, 11);
        assert_eq!((s.min, s.p10, s.p50, s.p90, s.max, s.mean), (1.0, 2.0, 6.0, 10.0, 11.0, 6.0));
        assert!(Summary::of(std::iter::empty()).mean.is_nan());
    }

    /// A square loop of 40 m per side walked once with RPs every 0.1 m, plus one WiFi RP per 2 m.
    fn loop_map() -> SiteMap {
        let mut rps = Vec::new();
        let mut wifi = Vec::new();
        for i in 0..1600 {
            let s = i as f64 * 0.1;
            let (x, y) = match (s / 40.0) as usize {
                0 => (s, 0.0),
                1 => (40.0, s - 40.0),
                2 => (120.0 - s, 40.0),
                _ => (0.0, 160.0 - s),
            };
            // Field varies strongly on the first side only.
            let b = if s < 40.0 { 50.0 + 20.0 * (s / 2.0).sin() } else { 50.0 };
            rps.push(MagRp { x_m: x, y_m: y, s_m: s, b_ut: b, b_d_ut: 30.0, b_h_ut: 40.0, at_step: i % 7 == 0 });
            if i % 20 == 0 {
                wifi.push(WifiRp {
                    walk: 0,
                    t_s: s,
                    x_m: x,
                    y_m: y,
                    floor: 0,
                    rss: vec![(0, -55.0), (1, -65.0), (2, -90.0)],
                });
            }
        }
        SiteMap {
            floors: vec![0],
            mag_paths: vec![MagPath { walk: 0, floor: 0, rps }],
            wifi_rps: wifi,
            ..SiteMap::default()
        }
    }

    #[test]
    fn a_square_loop_is_covered_along_its_edges_and_thin_in_the_middle() {
        let map = loop_map();
        let cfg = SurveyConfig { quality_coverage_radius_m: 2.5, ..SurveyConfig::default() };
        let q = survey_quality(&map, &cfg);
        assert_eq!(q.floors.len(), 1);
        let f = &q.floors[0];
        assert!((f.hull_area_m2 - 1600.0).abs() < 1.0, "{}", f.hull_area_m2);
        assert!((f.path_length_m - 159.9).abs() < 1e-6);
        assert!((f.mag_rps_per_m - 1600.0 / 159.9).abs() < 1e-9);
        assert_eq!(f.cells_in_hull, 400);
        // With 2 m cells only the outer ring (centres 1 m from an edge) lies within 2.5 m of the path.
        let covered_expected = 400 - 18 * 18;
        assert!((f.mag_coverage_ratio - covered_expected as f64 / 400.0).abs() < 1e-9, "{}", f.mag_coverage_ratio);
        assert_eq!(f.thin_cells_xy_m.len(), 18 * 18);
        assert!(f.thin_cells_xy_m.iter().all(|p| p[0] > 2.0 && p[0] < 38.0 && p[1] > 2.0 && p[1] < 38.0));
        assert_eq!(q.aps_per_scan.p50, 3.0);
        assert_eq!(q.weighted_aps_per_scan.p50, 1.75);
        // Only the windows on the first side are distinctive.
        let m = &q.magnetic;
        assert!(m.windows > 100);
        assert!(m.distinctive_ratio > 0.15 && m.distinctive_ratio < 0.35, "{}", m.distinctive_ratio);
        assert_eq!(m.range_ut[1].max, 0.0);
    }
}
