//! Seeded synthetic WiFi sites with known truth, for tests, benchmarks and examples.
//!
//! APs sit at random places on each floor and follow the log-distance model (5-1) with log-normal
//! shadowing; floors attenuate by a fixed amount per floor crossed. The random generator is a small
//! SplitMix64, so a seed gives the same site on every platform.

use super::radiomap::{ApModel, RadioPoint};

/// SplitMix64 with Box-Muller normals: deterministic and dependency-free.
#[derive(Clone, Debug, PartialEq)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng { state: seed ^ 0x9E37_79B9_7F4A_7C15, spare: None }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticParams {
    /// Seed of everything random.
    pub seed: u64,
    /// Extent of each floor, metres (east).
    pub width_m: f64,
    /// Extent of each floor, metres (north).
    pub height_m: f64,
    /// Floors (numbered 0..).
    pub floors: usize,
    /// APs per floor.
    pub aps_per_floor: usize,
    /// RP grid spacing, metres.
    pub rp_spacing_m: f64,
    /// Range of the path-loss exponents drawn per AP.
    pub n_range: (f64, f64),
    /// Range of A drawn per AP, dB.
    pub a_range_db: (f64, f64),
    /// Shadowing standard deviation per observation, dB.
    pub shadowing_db: f64,
    /// Attenuation per floor crossed, dB.
    pub floor_loss_db: f64,
    /// RSS below this is not reported by the simulated phone, dBm.
    pub detection_dbm: f64,
    /// Round RSS to whole dBm as phones report it.
    pub integer_rss: bool,
}

impl Default for SyntheticParams {
    fn default() -> Self {
        SyntheticParams {
            seed: 1,
            width_m: 60.0,
            height_m: 40.0,
            floors: 1,
            aps_per_floor: 25,
            rp_spacing_m: 2.0,
            n_range: (2.5, 3.5),
            a_range_db: (30.0, 40.0),
            shadowing_db: 4.0,
            floor_loss_db: 15.0,
            detection_dbm: -95.0,
            integer_rss: false,
        }
    }
}

/// A true AP: model and floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrueAp {
    /// The path-loss model (sigma_db is the shadowing).
    pub model: ApModel,
    /// Floor it is mounted on.
    pub floor: i32,
}

/// A generated site.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticSite {
    /// What it was generated from.
    pub params: SyntheticParams,
    /// The true APs.
    pub aps: Vec<TrueAp>,
    /// AP names (`ap0000`, ...).
    pub ap_names: Vec<String>,
    /// RPs on a grid on every floor, one noisy scan each.
    pub rps: Vec<RadioPoint>,
    rng: Rng,
}

impl SyntheticSite {
    /// Generates APs and a grid of RPs.
    pub fn generate(params: SyntheticParams) -> SyntheticSite {
        let mut rng = Rng::new(params.seed);
        let mut aps = Vec::new();
        for f in 0..params.floors {
            for _ in 0..params.aps_per_floor {
                let model = ApModel {
                    x_m: rng.range(0.0, params.width_m),
                    y_m: rng.range(0.0, params.height_m),
                    n: rng.range(params.n_range.0, params.n_range.1),
                    a_db: rng.range(params.a_range_db.0, params.a_range_db.1),
                    sigma_db: params.shadowing_db,
                    floor: Some(f as i32),
                };
                aps.push(TrueAp { model, floor: f as i32 });
            }
        }
        let ap_names = (0..aps.len()).map(|i| format!("ap{i:04}")).collect();
        let mut site = SyntheticSite { params: params.clone(), aps, ap_names, rps: Vec::new(), rng };
        let nx = (params.width_m / params.rp_spacing_m).floor() as usize + 1;
        let ny = (params.height_m / params.rp_spacing_m).floor() as usize + 1;
        for f in 0..params.floors {
            for j in 0..ny {
                for i in 0..nx {
                    let (x, y) = (i as f64 * params.rp_spacing_m, j as f64 * params.rp_spacing_m);
                    let rss = site.scan_at(x, y, f as i32);
                    site.rps.push(RadioPoint { x_m: x, y_m: y, floor: f as i32, building: 0, rss });
                }
            }
        }
        site
    }

    /// Noise-free RSS of AP `i` at a place, dBm.
    pub fn mean_rss_dbm(&self, i: usize, x_m: f64, y_m: f64, floor: i32) -> f64 {
        let ap = &self.aps[i];
        ap.model.predict_rss_dbm(x_m, y_m, 1.0) - self.params.floor_loss_db * (ap.floor - floor).abs() as f64
    }

    /// One simulated scan at a place: (AP index, RSS dBm) of every AP above the detection level.
    pub fn scan_at(&mut self, x_m: f64, y_m: f64, floor: i32) -> Vec<(u32, f64)> {
        self.scan_with_offset(x_m, y_m, floor, 0.0)
    }

    /// A scan by a phone whose RSS reads `offset_db` off (device diversity, 5.2.2).
    pub fn scan_with_offset(&mut self, x_m: f64, y_m: f64, floor: i32, offset_db: f64) -> Vec<(u32, f64)> {
        let mut out = Vec::new();
        for i in 0..self.aps.len() {
            let mut r =
                self.mean_rss_dbm(i, x_m, y_m, floor) + self.params.shadowing_db * self.rng.normal() + offset_db;
            if self.params.integer_rss {
                r = r.round();
            }
            r = r.min(-1.0);
            if r >= self.params.detection_dbm {
                out.push((i as u32, r));
            }
        }
        out
    }

    /// A random place on the site: (x, y, floor).
    pub fn random_place(&mut self) -> (f64, f64, i32) {
        let x = self.rng.range(0.0, self.params.width_m);
        let y = self.rng.range(0.0, self.params.height_m);
        let f = (self.rng.uniform() * self.params.floors as f64).floor() as i32;
        (x, y, f.min(self.params.floors as i32 - 1))
    }
}
