//! A seeded synthetic building for tests and benchmarks of the fusion engine, with known truth everywhere:
//! a 60 m x 40 m floor with corridors, WiFi APs with a path-loss model and shadowing (the WiFi module's
//! synthetic site), a smooth random magnetic field (the magnetic module's), a site map surveyed along the
//! corridors, and walks recorded as raw sensor streams (accelerometer bounces per step, gyroscope turns
//! with a bias, the field rotated into a phone held flat in front, WiFi scans every two seconds).

use crate::magnetic::synthetic::{survey_path, Route, SyntheticField};
use crate::magnetic::MagFeatures;
use crate::recording::{Recording, TruthPoint, Vec3Series, WifiObs, WifiScan};
use crate::sitemap::{ApRecord, SiteMap, SurveyWalk, WifiRp};
use crate::units::STANDARD_GRAVITY_MPS2;
use crate::wifi::synthetic::{Rng, SyntheticParams, SyntheticSite};

/// The building: map, truth models, and what is needed to simulate walks in it.
#[derive(Clone, Debug)]
pub struct SyntheticBuilding {
    /// The surveyed site map (WiFi RPs on a 2 m grid, magnetic paths along the corridors both ways).
    pub map: SiteMap,
    /// The WiFi truth (APs and their models), which also draws the scans.
    pub wifi: SyntheticSite,
    /// The magnetic field.
    pub field: SyntheticField,
    /// Corridor centre lines (the survey routes, one way).
    pub corridors: Vec<Route>,
}

/// How a synthetic walk is recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkSpec {
    /// Seed of the sensor noise and the WiFi shadowing of this walk.
    pub seed: u64,
    /// True step length, metres.
    pub step_length_m: f64,
    /// Step period, seconds.
    pub step_period_s: f64,
    /// Standing still before the first step (the attitude aligns), seconds.
    pub stand_s: f64,
    /// Turning on the spot at a corner takes this long, seconds.
    pub turn_s: f64,
    /// Constant gyro bias about the device z axis, rad/s (heading drift of the dead reckoning).
    pub gyro_bias_rps: f64,
    /// Gyro white noise per sample, rad/s.
    pub gyro_noise_rps: f64,
    /// Magnetometer white noise per sample and axis, uT.
    pub mag_noise_ut: f64,
    /// Constant hard-iron offset of the magnetometer in the device frame, uT.
    pub mag_offset_ut: [f64; 3],
    /// Period of the WiFi scans, seconds.
    pub wifi_period_s: f64,
    /// Sensor rate, Hz.
    pub rate_hz: f64,
    /// Truth points every this many steps (and at every corner).
    pub truth_every_steps: usize,
}

impl Default for WalkSpec {
    fn default() -> Self {
        WalkSpec {
            seed: 1,
            step_length_m: 0.7,
            step_period_s: 0.55,
            stand_s: 4.0,
            turn_s: 1.5,
            gyro_bias_rps: 0.004,
            gyro_noise_rps: 0.003,
            mag_noise_ut: 0.3,
            mag_offset_ut: [3.0, -2.0, 1.5],
            wifi_period_s: 2.0,
            rate_hz: 50.0,
            truth_every_steps: 12,
        }
    }
}

/// One recorded walk with its dense truth.
#[derive(Clone, Debug)]
pub struct SyntheticWalk {
    /// The recording (accelerometer, gyroscope, magnetometer, WiFi scans, truth points).
    pub recording: Recording,
    /// True (t, east, north) at every sensor sample.
    pub path: Vec<(f64, f64, f64)>,
    /// True step times.
    pub step_t_s: Vec<f64>,
}

impl SyntheticWalk {
    /// True position at `t_s` (linear between samples, held at the ends).
    pub fn position_at(&self, t_s: f64) -> [f64; 2] {
        let p = &self.path;
        if p.is_empty() {
            return [f64::NAN, f64::NAN];
        }
        let k = p.partition_point(|q| q.0 <= t_s);
        if k == 0 {
            return [p[0].1, p[0].2];
        }
        if k >= p.len() {
            let q = p[p.len() - 1];
            return [q.1, q.2];
        }
        let (a, b) = (p[k - 1], p[k]);
        let w = if b.0 > a.0 { (t_s - a.0) / (b.0 - a.0) } else { 0.0 };
        [a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2)]
    }
}

/// East-north-up field vector at a place, from the field's north-east-down one.
fn field_enu(field: &SyntheticField, x: f64, y: f64) -> [f64; 3] {
    let v = field.vector_ned_ut(x, y);
    [v[1], v[0], -v[2]]
}

impl SyntheticBuilding {
    /// The building of a seed: corridors east-west at y = 4, 20, 36 m and north-south at x = 4, 30, 56 m.
    pub fn generate(seed: u64) -> SyntheticBuilding {
        let wifi = SyntheticSite::generate(SyntheticParams {
            seed,
            width_m: 60.0,
            height_m: 40.0,
            aps_per_floor: 20,
            rp_spacing_m: 2.0,
            shadowing_db: 4.0,
            integer_rss: true,
            ..SyntheticParams::default()
        });
        let field = SyntheticField::random(seed ^ 0xf1e1d, 6.0, 2.0, 20.0);
        let mut corridors = Vec::new();
        for y in [4.0, 20.0, 36.0] {
            corridors.push(Route::new(vec![[2.0, y], [58.0, y]]));
        }
        for x in [4.0, 30.0, 56.0] {
            corridors.push(Route::new(vec![[x, 2.0], [x, 38.0]]));
        }
        let mut map = SiteMap { site: format!("synthetic-building-{seed}"), floors: vec![0], ..Default::default() };
        let mut rng = crate::magnetic::synthetic::Rng::new(seed ^ 0x5u64);
        for (k, r) in corridors.iter().enumerate() {
            for (dir, route) in [r.clone(), Route::new(r.points.iter().rev().copied().collect())].iter().enumerate() {
                let walk = map.walks.len() as u32;
                map.walks.push(SurveyWalk {
                    name: format!("survey-{k}-{dir}"),
                    device: "synthetic phone".into(),
                    source_path: String::new(),
                    truth_points: 2,
                    labelling_residual_rms_m: 0.0,
                });
                map.mag_paths.push(survey_path(&field, route, walk, 0, 0.1, 0.3, &mut rng));
            }
        }
        map.aps = wifi
            .ap_names
            .iter()
            .map(|n| ApRecord { bssid: n.clone(), observations: 0, ..Default::default() })
            .collect();
        map.wifi_rps = wifi
            .rps
            .iter()
            .map(|rp| {
                let mut rss = rp.rss.clone();
                rss.sort_by_key(|e| e.0);
                WifiRp { walk: 0, t_s: 0.0, x_m: rp.x_m, y_m: rp.y_m, floor: rp.floor, rss }
            })
            .collect();
        SyntheticBuilding { map, wifi, field, corridors }
    }

    /// Records a walk through `corners` (straight legs, turning on the spot at each corner).
    pub fn walk(&self, corners: &[[f64; 2]], spec: &WalkSpec) -> SyntheticWalk {
        self.walk_with(corners, spec, |_, f| f)
    }

    /// Like [`SyntheticBuilding::walk`], with `mag(t, field_enu)` allowed to change the true field the phone
    /// senses (a magnet, a saturated sensor, the field of another place).
    pub fn walk_with(
        &self,
        corners: &[[f64; 2]],
        spec: &WalkSpec,
        mag: impl Fn(f64, [f64; 3]) -> [f64; 3],
    ) -> SyntheticWalk {
        // Knots of the true motion: (t, x, y, heading); steps in between.
        let mut knots: Vec<(f64, f64, f64, f64)> = Vec::new();
        let mut step_t = Vec::new();
        let mut truth = Vec::new();
        let mut t = spec.stand_s;
        let heading_of = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).atan2(b[1] - a[1]);
        let mut psi = if corners.len() > 1 { heading_of(corners[0], corners[1]) } else { 0.0 };
        knots.push((0.0, corners[0][0], corners[0][1], psi));
        knots.push((t, corners[0][0], corners[0][1], psi));
        truth.push(TruthPoint { t_s: t, x_m: corners[0][0], y_m: corners[0][1], floor: 0 });
        for (leg, w) in corners.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let h = heading_of(a, b);
            if leg > 0 {
                // Turn the shorter way round, on the spot.
                let turn = crate::units::wrap_pi(h - psi);
                psi += turn;
                t += spec.turn_s;
                knots.push((t, a[0], a[1], psi));
            }
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len / spec.step_length_m).round().max(1.0) as usize;
            for j in 1..=n {
                t += spec.step_period_s;
                let u = j as f64 / n as f64;
                let (x, y) = (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]));
                knots.push((t, x, y, psi));
                step_t.push(t);
                if j == n || j % spec.truth_every_steps == 0 {
                    truth.push(TruthPoint { t_s: t, x_m: x, y_m: y, floor: 0 });
                }
            }
        }
        let t_end = t + 2.0;
        let last = *knots.last().unwrap_or(&(0.0, 0.0, 0.0, 0.0));
        knots.push((t_end, last.1, last.2, last.3));

        let mut rng = Rng::new(spec.seed ^ 0x77);
        let mut wifi_site = self.wifi.clone();
        let dt = 1.0 / spec.rate_hz;
        let n = (t_end / dt) as usize;
        let mut rec = Recording::default();
        let mut path = Vec::with_capacity(n);
        let mut k = 0;
        let mut next_scan = spec.stand_s * 0.5;
        rec.bssids = self.wifi.ap_names.clone();
        rec.ssids = vec![String::new(); rec.bssids.len()];
        let g = STANDARD_GRAVITY_MPS2;
        let mut acc = Vec3Series::default();
        let mut gyr = Vec3Series::default();
        let mut mg = Vec3Series::default();
        let at = |k: usize, ti: f64| {
            let (a, b) = (knots[k], knots[(k + 1).min(knots.len() - 1)]);
            let u = if b.0 > a.0 { ((ti - a.0) / (b.0 - a.0)).clamp(0.0, 1.0) } else { 1.0 };
            // Position linear between knots; heading with a smooth (cosine) turn profile.
            let s = 0.5 * (1.0 - (std::f64::consts::PI * u).cos());
            (a.1 + u * (b.1 - a.1), a.2 + u * (b.2 - a.2), a.3 + s * (b.3 - a.3), (b.3 - a.3), b.0 - a.0, u)
        };
        let mut s_idx = 0;
        for i in 0..n {
            let ti = i as f64 * dt;
            while k + 2 < knots.len() && knots[k + 1].0 <= ti {
                k += 1;
            }
            let (x, y, h, dh, span, u) = at(k, ti);
            path.push((ti, x, y));
            // Heading rate of the cosine profile.
            let rate = if span > 0.0 {
                dh * 0.5 * std::f64::consts::PI * (std::f64::consts::PI * u).sin() / span
            } else {
                0.0
            };
            // Step impacts: a pulse at each step time and an unloading dip after it.
            while s_idx < step_t.len() && step_t[s_idx] < ti - 0.6 {
                s_idx += 1;
            }
            let mut vert = 0.0;
            for &ts in &step_t[s_idx..] {
                let d = ti - ts;
                if d < -0.6 {
                    break;
                }
                vert += 3.0 * (-(d / 0.07).powi(2)).exp() - 1.4 * (-((d - 0.18) / 0.1).powi(2)).exp();
            }
            acc.push(ti, [0.1 * rng.normal(), 0.1 * rng.normal(), g + vert + 0.1 * rng.normal()]);
            // Flat phone, top forward: rotation about up only; the device z rate is minus the heading rate.
            gyr.push(
                ti,
                [
                    spec.gyro_noise_rps * rng.normal(),
                    spec.gyro_noise_rps * rng.normal(),
                    -rate + spec.gyro_bias_rps + spec.gyro_noise_rps * rng.normal(),
                ],
            );
            let m_nav = mag(ti, field_enu(&self.field, x, y));
            let (sn, cs) = h.sin_cos();
            // Device x is (cos h, -sin h) and device y is (sin h, cos h) in (east, north).
            let m_dev = [
                cs * m_nav[0] - sn * m_nav[1] + spec.mag_offset_ut[0] + spec.mag_noise_ut * rng.normal(),
                sn * m_nav[0] + cs * m_nav[1] + spec.mag_offset_ut[1] + spec.mag_noise_ut * rng.normal(),
                m_nav[2] + spec.mag_offset_ut[2] + spec.mag_noise_ut * rng.normal(),
            ];
            mg.push(ti, m_dev);
            if ti >= next_scan {
                next_scan += spec.wifi_period_s;
                let obs = wifi_site
                    .scan_at(x, y, 0)
                    .into_iter()
                    .map(|(ap, r)| WifiObs { ap, rss_dbm: r, freq_mhz: 2437.0, last_seen_s: None })
                    .collect();
                rec.wifi.push(WifiScan { t_s: ti, obs });
            }
        }
        rec.accel_mps2 = acc;
        rec.gyro_rps = gyr;
        rec.mag_ut = mg;
        rec.truth = truth;
        rec.meta.device = "synthetic phone".into();
        rec.meta.site = self.map.site.clone();
        SyntheticWalk { recording: rec, path, step_t_s: step_t }
    }

    /// Features of the true field at a place.
    pub fn features(&self, x_m: f64, y_m: f64) -> MagFeatures {
        self.field.features(x_m, y_m)
    }
}

/// A loop through the corridors of [`SyntheticBuilding`]: about 280 m, ten corners.
pub fn corridor_loop() -> Vec<[f64; 2]> {
    vec![
        [4.0, 4.0],
        [56.0, 4.0],
        [56.0, 20.0],
        [30.0, 20.0],
        [30.0, 36.0],
        [4.0, 36.0],
        [4.0, 20.0],
        [30.0, 20.0],
        [30.0, 4.0],
        [56.0, 4.0],
        [56.0, 36.0],
    ]
}
