//! Seeded synthetic magnetic sites for tests, benchmarks and demos (deterministic: same seed, same site).
//!
//! - [`SyntheticField`]: a smooth random indoor field, the Earth's field plus a sum of plane waves per NED
//!   component with wavelengths between a few metres and a few tens of metres, so B, B_D and B_H vary the
//!   way steel and wiring make them vary indoors.
//! - [`corridor_site`]: a floor with a grid of corridors and survey walks that follow them (random routes,
//!   overlapping like real surveys), sampled into [`crate::sitemap::MagPath`]s every 0.1 m.
//! - [`walk_route`]: a test walker along a route: steps, a dead-reckoned distance with a scale error,
//!   magnetometer features with noise and an optional constant device offset.

use super::features::MagFeatures;
use super::profile::{MeasuredProfile, ProfileBuffer};
use super::MagneticConfig;
use crate::error::Result;
use crate::sitemap::{MagPath, SiteMap};

pub use crate::random::Rng;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Wave {
    axis: usize,
    kx: f64,
    ky: f64,
    phase: f64,
    amp_ut: f64,
}

/// A smooth synthetic field over the site plane.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticField {
    /// Undisturbed field, north-east-down, microtesla.
    pub earth_ned_ut: [f64; 3],
    waves: Vec<Wave>,
}

impl SyntheticField {
    /// The Earth's field (north 20, east 0, down 45 uT: |B| about 49 uT, a mid-latitude value) plus
    /// `waves_per_axis` plane waves per component, wavelengths log-uniform in `[min, max]` metres, random
    /// directions and phases, scaled so each component's anomaly has standard deviation `anomaly_std_ut`.
    pub fn random(seed: u64, anomaly_std_ut: f64, min_wavelength_m: f64, max_wavelength_m: f64) -> Self {
        let mut rng = Rng::new(seed);
        let per_axis = 32;
        let amp = anomaly_std_ut * (2.0 / per_axis as f64).sqrt();
        let mut waves = Vec::with_capacity(3 * per_axis);
        for axis in 0..3 {
            for _ in 0..per_axis {
                let lambda = (rng.range(min_wavelength_m.ln(), max_wavelength_m.ln())).exp();
                let dir = rng.range(0.0, std::f64::consts::TAU);
                let k = std::f64::consts::TAU / lambda;
                waves.push(Wave {
                    axis,
                    kx: k * dir.cos(),
                    ky: k * dir.sin(),
                    phase: rng.range(0.0, std::f64::consts::TAU),
                    amp_ut: amp,
                });
            }
        }
        SyntheticField { earth_ned_ut: [20.0, 0.0, 45.0], waves }
    }

    /// A field without any anomaly (a featureless place: level 1 must refuse it).
    pub fn uniform(earth_ned_ut: [f64; 3]) -> Self {
        SyntheticField { earth_ned_ut, waves: Vec::new() }
    }

    /// The field vector at (east, north), north-east-down, microtesla.
    pub fn vector_ned_ut(&self, x_m: f64, y_m: f64) -> [f64; 3] {
        let mut v = self.earth_ned_ut;
        for w in &self.waves {
            v[w.axis] += w.amp_ut * (w.kx * x_m + w.ky * y_m + w.phase).cos();
        }
        v
    }

    /// Features B, B_D, B_H at (east, north).
    pub fn features(&self, x_m: f64, y_m: f64) -> MagFeatures {
        let v = self.vector_ned_ut(x_m, y_m);
        MagFeatures {
            b_ut: (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(),
            b_d_ut: v[2],
            b_h_ut: (v[0] * v[0] + v[1] * v[1]).sqrt(),
        }
    }
}

/// A polyline walked at constant speed.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// Vertices, (east, north) metres.
    pub points: Vec<[f64; 2]>,
    cum_m: Vec<f64>,
}

impl Route {
    /// A route through `points` (at least one).
    pub fn new(points: Vec<[f64; 2]>) -> Self {
        let mut cum_m = vec![0.0];
        for w in points.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            cum_m.push(cum_m[cum_m.len() - 1] + d);
        }
        Route { points, cum_m }
    }

    /// Length, metres.
    pub fn length_m(&self) -> f64 {
        self.cum_m.last().copied().unwrap_or(0.0)
    }

    /// Position at distance `s_m` from the start (clamped to the route).
    pub fn at(&self, s_m: f64) -> [f64; 2] {
        if self.points.len() == 1 {
            return self.points[0];
        }
        let s = s_m.clamp(0.0, self.length_m());
        let k = self.cum_m.partition_point(|&c| c <= s).clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[k - 1], self.points[k]);
        let seg = self.cum_m[k] - self.cum_m[k - 1];
        let w = if seg > 0.0 { (s - self.cum_m[k - 1]) / seg } else { 0.0 };
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }
}

/// A survey path along `route`: RPs every `spacing_m` with the field's features plus white noise of
/// `noise_ut` per feature, every seventh flagged as a step.
pub fn survey_path(
    field: &SyntheticField,
    route: &Route,
    walk: u32,
    floor: i32,
    spacing_m: f64,
    noise_ut: f64,
    rng: &mut Rng,
) -> MagPath {
    let n = (route.length_m() / spacing_m).floor() as usize + 1;
    let rps = (0..n)
        .map(|i| {
            let s = i as f64 * spacing_m;
            let [x, y] = route.at(s);
            let f = field.features(x, y);
            let noisy = MagFeatures {
                b_ut: f.b_ut + noise_ut * rng.normal(),
                b_d_ut: f.b_d_ut + noise_ut * rng.normal(),
                b_h_ut: f.b_h_ut + noise_ut * rng.normal(),
            };
            noisy.to_rp(x, y, s, i % 7 == 0)
        })
        .collect();
    MagPath { walk, floor, rps }
}

/// A synthetic site: the map, the survey routes and the field.
#[derive(Clone, Debug)]
pub struct CorridorSite {
    /// Site map with one magnetic path per survey walk.
    pub map: SiteMap,
    /// The route of each survey walk (same order as `map.mag_paths`).
    pub routes: Vec<Route>,
    /// The field everything was sampled from.
    pub field: SyntheticField,
}

/// Layout of [`corridor_site`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorridorLayout {
    /// Floor extent east, metres.
    pub width_m: f64,
    /// Floor extent north, metres.
    pub height_m: f64,
    /// Distance between parallel corridors, metres.
    pub corridor_spacing_m: f64,
    /// Survey walks are added until their total length reaches this, metres.
    pub total_length_m: f64,
    /// Each walk is between these lengths, metres.
    pub min_walk_m: f64,
    /// See `min_walk_m`.
    pub max_walk_m: f64,
    /// RP spacing, metres.
    pub spacing_m: f64,
    /// Survey noise per feature, microtesla.
    pub noise_ut: f64,
}

impl CorridorLayout {
    /// About the size of the Microsoft site2/F2 survey: a 225 m x 200 m floor with corridors every 25 m
    /// and about 1.5 km of survey walks of 20-80 m, RPs every 0.1 m (about 15,000 RPs).
    pub fn site2_like() -> Self {
        CorridorLayout {
            width_m: 225.0,
            height_m: 200.0,
            corridor_spacing_m: 25.0,
            total_length_m: 1500.0,
            min_walk_m: 20.0,
            max_walk_m: 80.0,
            spacing_m: 0.1,
            noise_ut: 0.3,
        }
    }
}

/// A floor whose survey walks follow a grid of corridors: each walk starts at a random crossing and turns at
/// random crossings (never straight back), so corridors are covered several times in both directions.
pub fn corridor_site(seed: u64, layout: &CorridorLayout, field: SyntheticField) -> CorridorSite {
    let mut rng = Rng::new(seed);
    let nx = (layout.width_m / layout.corridor_spacing_m).floor() as i64 + 1;
    let ny = (layout.height_m / layout.corridor_spacing_m).floor() as i64 + 1;
    let node = |i: i64, j: i64| [i as f64 * layout.corridor_spacing_m, j as f64 * layout.corridor_spacing_m];
    let mut map = SiteMap { site: format!("synthetic-{seed}"), floors: vec![0], ..Default::default() };
    let mut routes = Vec::new();
    let mut total = 0.0;
    while total < layout.total_length_m {
        let target = rng.range(layout.min_walk_m, layout.max_walk_m).min(layout.total_length_m - total + 1.0);
        let (mut i, mut j) = (rng.below(nx as usize) as i64, rng.below(ny as usize) as i64);
        // Start somewhere along the first corridor, not always at a crossing.
        let mut pts = vec![node(i, j)];
        let mut len = 0.0;
        let mut last_dir: Option<(i64, i64)> = None;
        while len < target {
            let dirs: Vec<(i64, i64)> = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .filter(|&(di, dj)| {
                    let (a, b) = (i + di, j + dj);
                    a >= 0 && a < nx && b >= 0 && b < ny && last_dir != Some((-di, -dj))
                })
                .collect();
            if dirs.is_empty() {
                break;
            }
            let (di, dj) = dirs[rng.below(dirs.len())];
            let step = layout.corridor_spacing_m.min(target - len);
            let from = node(i, j);
            let to = node(i + di, j + dj);
            let w = step / layout.corridor_spacing_m;
            pts.push([from[0] + w * (to[0] - from[0]), from[1] + w * (to[1] - from[1])]);
            len += step;
            i += di;
            j += dj;
            last_dir = Some((di, dj));
        }
        let route = Route::new(pts);
        if route.length_m() < layout.spacing_m * 2.0 {
            continue;
        }
        let walk = routes.len() as u32;
        map.mag_paths.push(survey_path(&field, &route, walk, 0, layout.spacing_m, layout.noise_ut, &mut rng));
        total += route.length_m();
        routes.push(route);
    }
    CorridorSite { map, routes, field }
}

/// A test walk: magnetometer features at their dead-reckoned distance, and the step boundaries.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticWalk {
    /// (dead-reckoned distance, features), in order.
    pub samples: Vec<(f64, MagFeatures)>,
    /// Dead-reckoned distance of every step boundary (the first at 0).
    pub steps_m: Vec<f64>,
    /// True position at the end of the walk.
    pub end_xy: [f64; 2],
}

impl SyntheticWalk {
    /// The measured profile at the end of the walk, through a [`ProfileBuffer`] fed the way a positioning
    /// engine feeds it (samples and step boundaries in distance order).
    pub fn profile(&self, cfg: &MagneticConfig) -> Result<MeasuredProfile> {
        let mut buf = ProfileBuffer::new(cfg)?;
        let mut k = 0;
        for &(d, f) in &self.samples {
            while k < self.steps_m.len() && self.steps_m[k] <= d {
                buf.mark_step(self.steps_m[k])?;
                k += 1;
            }
            buf.push(d, f)?;
        }
        for &s in &self.steps_m[k..] {
            buf.mark_step(s)?;
        }
        let mut p = MeasuredProfile::default();
        buf.profile(&mut p);
        Ok(p)
    }
}

/// Settings of [`walk_route`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkSettings {
    /// True step length, metres.
    pub step_length_m: f64,
    /// Dead-reckoned distance = true distance times this (the step-length model's error).
    pub dr_scale: f64,
    /// Distance walked between magnetometer samples (50 Hz at 1.3 m/s is about 0.026 m).
    pub sample_spacing_m: f64,
    /// Measurement noise per feature, microtesla.
    pub noise_ut: f64,
    /// Constant offset added to every feature (a device bias the differencing of 4-5 should cancel).
    pub offset: MagFeatures,
}

impl Default for WalkSettings {
    fn default() -> Self {
        WalkSettings {
            step_length_m: 0.7,
            dr_scale: 1.0,
            sample_spacing_m: 0.026,
            noise_ut: 0.5,
            offset: MagFeatures::default(),
        }
    }
}

/// Walks `route` from distance `from_m` to `to_m` (backwards along it when `to_m < from_m`).
pub fn walk_route(
    field: &SyntheticField,
    route: &Route,
    from_m: f64,
    to_m: f64,
    settings: &WalkSettings,
    rng: &mut Rng,
) -> SyntheticWalk {
    let total = (to_m - from_m).abs();
    let dir = if to_m >= from_m { 1.0 } else { -1.0 };
    let n_samples = (total / settings.sample_spacing_m).floor() as usize + 1;
    let mut samples = Vec::with_capacity(n_samples);
    for i in 0..n_samples {
        let t = i as f64 * settings.sample_spacing_m;
        let [x, y] = route.at(from_m + dir * t);
        let f = field.features(x, y);
        let o = settings.offset;
        let noisy = MagFeatures {
            b_ut: f.b_ut + o.b_ut + settings.noise_ut * rng.normal(),
            b_d_ut: f.b_d_ut + o.b_d_ut + settings.noise_ut * rng.normal(),
            b_h_ut: f.b_h_ut + o.b_h_ut + settings.noise_ut * rng.normal(),
        };
        samples.push((t * settings.dr_scale, noisy));
    }
    let n_steps = (total / settings.step_length_m).floor() as usize;
    let mut steps_m: Vec<f64> = (0..=n_steps).map(|k| k as f64 * settings.step_length_m * settings.dr_scale).collect();
    // The walk ends on a step boundary: the last sample's position is the position matched.
    let end_t = n_steps as f64 * settings.step_length_m;
    samples.retain(|(d, _)| *d <= end_t * settings.dr_scale + 1e-9);
    if steps_m.is_empty() {
        steps_m.push(0.0);
    }
    SyntheticWalk { samples, steps_m, end_xy: route.at(from_m + dir * end_t) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_site() {
        let layout = CorridorLayout { total_length_m: 200.0, ..CorridorLayout::site2_like() };
        let a = corridor_site(7, &layout, SyntheticField::random(3, 6.0, 2.0, 20.0));
        let b = corridor_site(7, &layout, SyntheticField::random(3, 6.0, 2.0, 20.0));
        assert_eq!(a.map, b.map);
        assert!(a.map.mag_rp_count() >= 1900, "{}", a.map.mag_rp_count());
    }

    #[test]
    fn field_statistics_are_as_asked() {
        let field = SyntheticField::random(11, 6.0, 2.0, 20.0);
        let mut rng = Rng::new(1);
        let n = 4000;
        let vals: Vec<f64> =
            (0..n).map(|_| field.vector_ned_ut(rng.range(0.0, 500.0), rng.range(0.0, 500.0))[2]).collect();
        let mean = vals.iter().sum::<f64>() / n as f64;
        let std = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((mean - 45.0).abs() < 1.0, "{mean}");
        assert!((std - 6.0).abs() < 1.0, "{std}");
        let f = field.features(3.0, 4.0);
        assert!((f.b_ut.powi(2) - f.b_d_ut.powi(2) - f.b_h_ut.powi(2)).abs() < 1e-9);
    }

    #[test]
    fn routes_interpolate_and_walks_end_on_a_step() {
        let r = Route::new(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]]);
        assert_eq!(r.length_m(), 15.0);
        assert_eq!(r.at(12.0), [10.0, 2.0]);
        assert_eq!(r.at(-1.0), [0.0, 0.0]);
        let field = SyntheticField::random(1, 5.0, 2.0, 20.0);
        let w = walk_route(&field, &r, 14.0, 1.0, &WalkSettings::default(), &mut Rng::new(2));
        assert_eq!(w.steps_m.len(), 19);
        assert!((w.end_xy[0] - 1.4).abs() < 1e-9 && w.end_xy[1] == 0.0, "{:?}", w.end_xy);
        assert!(w.samples.last().unwrap().0 <= *w.steps_m.last().unwrap() + 1e-9);
    }
}
