//! The position-tracking Kalman filter (thesis 4.3.1, 4.3.2, 4.3.3) in the site east/north frame.
//!
//! The thesis writes the system model (4-10) in latitude and longitude with a velocity state. Here it lives
//! in the site's east/north metres (the radii of curvature drop out) and is stepped per detected step, so the
//! step length takes the place of velocity times time, as a relative scale error of the step-length model:
//!
//! ```text
//! state: x = [E, N, psi, k]         (state::POS_E, POS_N, HEADING, STEP_SCALE)
//! step:  psi <- psi + dpsi          (heading change from the attitude track)
//!        s'  =  s (1 + k)            (model step length, corrected)
//!        E   <- E + s' sin(psi),  N <- N + s' cos(psi)
//! ```
//!
//! The heading and the scale are full states, so a position fix (4-11) also corrects the heading and the
//! step length through their correlation with the position (the discrete form of the d_psi and d_v columns of
//! 4-10). The filter is an extended KF linearised at the current state; the covariance update uses the Joseph
//! form so it stays symmetric positive definite for any gain, including the adaptive one.
//!
//! Two updates with the same measurement model (4-11), and a preview:
//! - [`PositionFilter::update_position`]: the plain KF update;
//! - [`PositionFilter::update_position_adaptive`]: the AKF of 4-12..4-18, whose gain uses the moving-window
//!   innovation covariance (N = 3 by default) instead of the predicted one;
//! - [`PositionFilter::preview`]: the innovation and its normalised square without an update.
//!
//! Every update returns a [`FixOutcome`] (innovation, its norm, the normalised innovation squared, used or
//! not and why). The filter itself refuses only fixes it cannot use (invalid, singular); which fixes to
//! offer and with what sigma is quality control's (`crate::qc::Level2`: gates, the threshold rule, the
//! fusion rule).

use nalgebra::{Matrix2, Matrix4, Matrix4x2, SMatrix, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::qc::Reason;
use crate::trajectory::{Epoch, FixRecord, FixSource};
use crate::units::{deg_to_rad, wrap_pi};
use crate::validate::{check_count, check_range};

/// Named layout of the error state.
pub mod state {
    /// East position, metres.
    pub const POS_E: usize = 0;
    /// North position, metres.
    pub const POS_N: usize = 1;
    /// Walking heading, clockwise from north, radians.
    pub const HEADING: usize = 2;
    /// Relative error of the step-length model (the corrected length is `s (1 + k)`).
    pub const STEP_SCALE: usize = 3;
    /// Number of states.
    pub const DIM: usize = 4;
}

/// `[filter]`: initial uncertainty, per-step process noise and the adaptive window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterConfig {
    /// Initial position standard deviation per axis, m.
    pub init_position_sigma_m: f64,
    /// Initial heading standard deviation, deg.
    pub init_heading_sigma_deg: f64,
    /// Initial step-scale standard deviation.
    pub init_step_scale_sigma_ratio: f64,
    /// Per-step white noise on the step length, m.
    pub step_length_sigma_m: f64,
    /// Per-step heading random walk, deg.
    pub heading_step_sigma_deg: f64,
    /// Per-step random walk of the step scale.
    pub step_scale_walk_sigma_ratio: f64,
    /// Per-step isotropic position noise, m.
    pub position_walk_sigma_m: f64,
    /// Window N of the adaptive update (4-15).
    pub adaptive_window_count: usize,
}

impl FilterConfig {
    /// Range checks; errors name the dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("filter.init_position_sigma_m", self.init_position_sigma_m, 1e-3, 1e3)?;
        check_range("filter.init_heading_sigma_deg", self.init_heading_sigma_deg, 1e-3, 180.0)?;
        check_range("filter.init_step_scale_sigma_ratio", self.init_step_scale_sigma_ratio, 1e-4, 1.0)?;
        check_range("filter.step_length_sigma_m", self.step_length_sigma_m, 0.0, 1.0)?;
        check_range("filter.heading_step_sigma_deg", self.heading_step_sigma_deg, 0.0, 30.0)?;
        check_range("filter.step_scale_walk_sigma_ratio", self.step_scale_walk_sigma_ratio, 0.0, 0.5)?;
        check_range("filter.position_walk_sigma_m", self.position_walk_sigma_m, 0.0, 5.0)?;
        check_count("filter.adaptive_window_count", self.adaptive_window_count, 1, 100)?;
        Ok(())
    }
}

/// Where the filter starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterInit {
    /// Time of the initial state, seconds.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Walking heading, clockwise from north, radians.
    pub heading_rad: f64,
    /// Floor reported in the epochs.
    pub floor: i32,
    /// Position standard deviation per axis, metres (`None`: `filter.init_position_sigma_m`).
    pub position_sigma_m: Option<f64>,
    /// Heading standard deviation, radians (`None`: `filter.init_heading_sigma_deg`).
    pub heading_sigma_rad: Option<f64>,
}

impl FilterInit {
    /// A start pose with the configured initial uncertainty.
    pub fn pose(t_s: f64, x_m: f64, y_m: f64, heading_rad: f64, floor: i32) -> Self {
        FilterInit { t_s, x_m, y_m, heading_rad, floor, position_sigma_m: None, heading_sigma_rad: None }
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        [self.t_s, self.x_m, self.y_m, self.heading_rad].iter().all(|v| v.is_finite())
    }
}

/// A 2-D position fix offered to the filter (4-11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionFix {
    /// Where it came from.
    pub source: FixSource,
    /// Time of the fix, seconds (the filter applies it to its current, last-step state).
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Measurement covariance [[ee, en], [ne, nn]], m^2 (symmetric positive definite).
    pub cov_m2: [[f64; 2]; 2],
}

impl PositionFix {
    /// A fix with the same standard deviation on both axes and no correlation.
    pub fn isotropic(source: FixSource, t_s: f64, x_m: f64, y_m: f64, sigma_m: f64) -> Self {
        let v = sigma_m * sigma_m;
        PositionFix { source, t_s, x_m, y_m, cov_m2: [[v, 0.0], [0.0, v]] }
    }

    /// Per-axis standard deviation (square root of the mean variance), metres.
    pub fn sigma_m(&self) -> f64 {
        (0.5 * (self.cov_m2[0][0] + self.cov_m2[1][1])).max(0.0).sqrt()
    }

    fn r(&self) -> Matrix2<f64> {
        Matrix2::new(self.cov_m2[0][0], self.cov_m2[0][1], self.cov_m2[1][0], self.cov_m2[1][1])
    }

    fn is_valid(&self) -> bool {
        let c = self.cov_m2;
        let finite = [self.t_s, self.x_m, self.y_m, c[0][0], c[0][1], c[1][0], c[1][1]].iter().all(|v| v.is_finite());
        finite
            && c[0][0] > 0.0
            && c[1][1] > 0.0
            && (c[0][1] - c[1][0]).abs() <= 1e-9 * (c[0][0] + c[1][1])
            && c[0][0] * c[1][1] - c[0][1] * c[1][0] > 0.0
    }
}

/// What an update did with a fix.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FixOutcome {
    /// Innovation east: fix minus predicted position, metres (NaN when the fix was invalid).
    pub innovation_e_m: f64,
    /// Innovation north, metres (NaN when the fix was invalid).
    pub innovation_n_m: f64,
    /// Innovation norm, metres.
    pub innovation_m: f64,
    /// Normalised innovation squared y' S^-1 y with S = H P H' + R (chi-square with 2 degrees of freedom
    /// when the filter is consistent).
    pub nis: f64,
    /// Whether the fix changed the state.
    pub used: bool,
    /// Why: [`Reason::Used`], [`Reason::InvalidFix`], [`Reason::SingularInnovation`], [`Reason::Preview`]
    /// from the filter itself; quality control puts its own reason on the outcomes it decides.
    pub reason: Reason,
    /// Standard deviation per axis the update effectively gave the fix, metres (larger than the fix's own
    /// when the adaptive update inflated it; NaN when not used).
    pub effective_sigma_m: f64,
}

impl FixOutcome {
    /// The trajectory's record of this fix.
    pub fn record(&self, fix: &PositionFix, cost: f64) -> FixRecord {
        FixRecord {
            t_s: fix.t_s,
            source: fix.source,
            x_m: fix.x_m,
            y_m: fix.y_m,
            sigma_m: fix.sigma_m(),
            used: self.used,
            reason: self.reason,
            innovation_m: self.innovation_m,
            cost,
        }
    }
}

type Mat4 = Matrix4<f64>;
type Vec4 = Vector4<f64>;

/// Moving window of innovations of one fix source (4-15).
#[derive(Clone, Debug)]
struct InnovationWindow {
    source: FixSource,
    items: Vec<Vector2<f64>>,
    next: usize,
}

/// The position-tracking filter. Callers: `dr` (steps only), and the WiFi, magnetic and fusion strategies
/// (steps plus fixes). The API is `predict_step`, `update_position` / `update_position_adaptive`, and the
/// accessors; it is kept small and stable.
#[derive(Clone, Debug)]
pub struct PositionFilter {
    cfg: FilterConfig,
    x: Vec4,
    p: Mat4,
    t_s: f64,
    floor: i32,
    steps: u64,
    windows: Vec<InnovationWindow>,
}

const H: SMatrix<f64, 2, 4> = SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);

impl PositionFilter {
    /// A filter at the initial pose. Errors when the pose is not finite or the config is out of range.
    pub fn new(init: &FilterInit, cfg: &FilterConfig) -> Result<Self> {
        cfg.validate()?;
        if ![init.t_s, init.x_m, init.y_m, init.heading_rad].iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("filter initial state", format!("not finite: {init:?}")));
        }
        let ps = init.position_sigma_m.unwrap_or(cfg.init_position_sigma_m);
        let hs = init.heading_sigma_rad.unwrap_or_else(|| deg_to_rad(cfg.init_heading_sigma_deg));
        if !(ps.is_finite() && ps > 0.0 && hs.is_finite() && hs > 0.0) {
            return Err(Error::invalid("filter initial state", "initial sigmas must be positive and finite"));
        }
        let mut p = Mat4::zeros();
        p[(state::POS_E, state::POS_E)] = ps * ps;
        p[(state::POS_N, state::POS_N)] = ps * ps;
        p[(state::HEADING, state::HEADING)] = hs * hs;
        p[(state::STEP_SCALE, state::STEP_SCALE)] = cfg.init_step_scale_sigma_ratio.powi(2);
        let mut x = Vec4::zeros();
        x[state::POS_E] = init.x_m;
        x[state::POS_N] = init.y_m;
        x[state::HEADING] = wrap_pi(init.heading_rad);
        Ok(PositionFilter { cfg: cfg.clone(), x, p, t_s: init.t_s, floor: init.floor, steps: 0, windows: Vec::new() })
    }

    /// Propagates the state over one step of model length `length_m` after a heading change `dheading_rad`
    /// (4-10 in discrete form, 4-12, 4-13). Rejects non-finite or negative inputs and time going back,
    /// leaving the state untouched.
    pub fn predict_step(&mut self, t_s: f64, length_m: f64, dheading_rad: f64) -> Result<()> {
        if !(t_s.is_finite() && length_m.is_finite() && dheading_rad.is_finite()) || length_m < 0.0 {
            return Err(Error::invalid("step", format!("t {t_s} s, length {length_m} m, turn {dheading_rad} rad")));
        }
        if t_s < self.t_s {
            return Err(Error::invalid("step", format!("time {t_s} s is before the filter time {} s", self.t_s)));
        }
        let psi = wrap_pi(self.x[state::HEADING] + dheading_rad);
        let k = self.x[state::STEP_SCALE];
        let s = length_m * (1.0 + k);
        let (sn, cs) = psi.sin_cos();
        self.x[state::HEADING] = psi;
        self.x[state::POS_E] += s * sn;
        self.x[state::POS_N] += s * cs;

        // Jacobian of the step with respect to the state before it.
        let mut f = Mat4::identity();
        f[(state::POS_E, state::HEADING)] = s * cs;
        f[(state::POS_N, state::HEADING)] = -s * sn;
        f[(state::POS_E, state::STEP_SCALE)] = length_m * sn;
        f[(state::POS_N, state::STEP_SCALE)] = length_m * cs;

        // Noise: step length (along the walk), heading (enters this step's direction and every later one),
        // scale random walk, isotropic position.
        let c = &self.cfg;
        let sig_l = c.step_length_sigma_m;
        let sig_h = deg_to_rad(c.heading_step_sigma_deg);
        let g_l = Vec4::new(sn, cs, 0.0, 0.0);
        let g_h = Vec4::new(s * cs, -s * sn, 1.0, 0.0);
        let mut q = g_l * g_l.transpose() * (sig_l * sig_l) + g_h * g_h.transpose() * (sig_h * sig_h);
        q[(state::STEP_SCALE, state::STEP_SCALE)] += c.step_scale_walk_sigma_ratio.powi(2);
        let pw = c.position_walk_sigma_m.powi(2);
        q[(state::POS_E, state::POS_E)] += pw;
        q[(state::POS_N, state::POS_N)] += pw;

        self.p = f * self.p * f.transpose() + q;
        self.symmetrise();
        self.t_s = t_s;
        self.steps += 1;
        Ok(())
    }

    /// The innovation of a fix against the current state without changing anything: (y, S, NIS).
    fn innovation(&self, fix: &PositionFix) -> (Vector2<f64>, Matrix2<f64>, f64) {
        let y = Vector2::new(fix.x_m - self.x[state::POS_E], fix.y_m - self.x[state::POS_N]);
        let s = H * self.p * H.transpose() + fix.r();
        let nis = s.try_inverse().map(|si| (y.transpose() * si * y)[(0, 0)]).unwrap_or(f64::INFINITY);
        (y, s, nis)
    }

    /// What an update would see for this fix (innovation, NIS), without applying it. `used` is false and
    /// `reason` is [`Reason::Preview`] (or [`Reason::InvalidFix`]).
    pub fn preview(&self, fix: &PositionFix) -> FixOutcome {
        if !fix.is_valid() {
            return Self::invalid_outcome();
        }
        let (y, _, nis) = self.innovation(fix);
        FixOutcome {
            innovation_e_m: y[0],
            innovation_n_m: y[1],
            innovation_m: y.norm(),
            nis,
            used: false,
            reason: Reason::Preview,
            effective_sigma_m: f64::NAN,
        }
    }

    fn invalid_outcome() -> FixOutcome {
        FixOutcome {
            innovation_e_m: f64::NAN,
            innovation_n_m: f64::NAN,
            innovation_m: f64::NAN,
            nis: f64::NAN,
            used: false,
            reason: Reason::InvalidFix,
            effective_sigma_m: f64::NAN,
        }
    }

    /// The innovation y, its predicted covariance S and the outcome so far of a valid fix; `Err` is the
    /// final outcome of an invalid one (state untouched).
    fn checked_innovation(
        &self,
        fix: &PositionFix,
    ) -> std::result::Result<(Vector2<f64>, Matrix2<f64>, FixOutcome), FixOutcome> {
        if !fix.is_valid() {
            return Err(Self::invalid_outcome());
        }
        let (y, s, nis) = self.innovation(fix);
        let out = FixOutcome {
            innovation_e_m: y[0],
            innovation_n_m: y[1],
            innovation_m: y.norm(),
            nis,
            used: false,
            reason: Reason::Used,
            effective_sigma_m: f64::NAN,
        };
        Ok((y, s, out))
    }

    /// The position-fix update (4-11) with the fix's own covariance. Invalid fixes (non-finite, covariance
    /// not symmetric positive definite) leave the state untouched; the outcome says why.
    pub fn update_position(&mut self, fix: &PositionFix) -> FixOutcome {
        let (y, s, mut out) = match self.checked_innovation(fix) {
            Ok(v) => v,
            Err(refused) => return refused,
        };
        if self.apply(y, s, fix.r()) {
            out.used = true;
            out.effective_sigma_m = fix.sigma_m();
        } else {
            out.reason = Reason::SingularInnovation;
        }
        out
    }

    /// The adaptive update of 4-12..4-18: the gain uses the moving-window estimate of the innovation
    /// covariance, C = (1/N) sum of y y' over the last N innovations of this fix's source (4-15, 4-16),
    /// instead of the predicted S = H P H' + R.
    ///
    /// Our choice: C is never allowed below S (we use S plus the positive part of C - S), so large recent
    /// innovations lower the gain (the thesis's intent: rely less on a source that has been jumping) while
    /// small ones never raise it above the plain KF gain, which a window of two or three innovations would
    /// otherwise do at random. That is the same as inflating R to R' = C - H P H', so the Joseph update with
    /// R' is exact for this gain. Only fixes offered to this update enter the window (quality control that
    /// refuses a fix keeps it out).
    pub fn update_position_adaptive(&mut self, fix: &PositionFix) -> FixOutcome {
        let (y, s, mut out) = match self.checked_innovation(fix) {
            Ok(v) => v,
            Err(refused) => return refused,
        };
        let c_hat = self.push_innovation(fix.source, y);
        let excess = positive_part(c_hat - s);
        let r_eff = fix.r() + excess;
        if self.apply(y, s + excess, r_eff) {
            out.used = true;
            out.effective_sigma_m = (0.5 * r_eff.trace()).max(0.0).sqrt();
        } else {
            out.reason = Reason::SingularInnovation;
        }
        out
    }

    fn push_innovation(&mut self, source: FixSource, y: Vector2<f64>) -> Matrix2<f64> {
        let n = self.cfg.adaptive_window_count;
        let idx = match self.windows.iter().position(|w| w.source == source) {
            Some(i) => i,
            None => {
                self.windows.push(InnovationWindow { source, items: Vec::with_capacity(n), next: 0 });
                self.windows.len() - 1
            }
        };
        let w = &mut self.windows[idx];
        if w.items.len() < n {
            w.items.push(y);
        } else {
            w.items[w.next] = y;
        }
        w.next = (w.next + 1) % n;
        let mut c = Matrix2::zeros();
        for v in &w.items {
            c += v * v.transpose();
        }
        c / w.items.len() as f64
    }

    /// Applies gain K = P H' S^-1 and the Joseph covariance update with measurement covariance `r`.
    fn apply(&mut self, y: Vector2<f64>, s: Matrix2<f64>, r: Matrix2<f64>) -> bool {
        let Some(s_inv) = s.try_inverse() else { return false };
        let k: Matrix4x2<f64> = self.p * H.transpose() * s_inv;
        let dx = k * y;
        if dx.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let ikh = Mat4::identity() - k * H;
        let p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        if p.iter().any(|v| !v.is_finite()) {
            return false;
        }
        self.x += dx;
        self.x[state::HEADING] = wrap_pi(self.x[state::HEADING]);
        self.p = p;
        self.symmetrise();
        true
    }

    /// Adds `variance_m2` to the variance of each position axis (unmodelled motion over a time without
    /// steps: sensors that were silent). Ignores a value that is not finite and positive.
    pub fn add_position_variance(&mut self, variance_m2: f64) {
        if variance_m2.is_finite() && variance_m2 > 0.0 {
            self.p[(state::POS_E, state::POS_E)] += variance_m2;
            self.p[(state::POS_N, state::POS_N)] += variance_m2;
        }
    }

    fn symmetrise(&mut self) {
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    /// Time of the last step (or of the initial state), seconds.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Position (east, north), metres.
    pub fn position_m(&self) -> [f64; 2] {
        [self.x[state::POS_E], self.x[state::POS_N]]
    }

    /// Walking heading, clockwise from north, radians in (-pi, pi].
    pub fn heading_rad(&self) -> f64 {
        self.x[state::HEADING]
    }

    /// Estimated relative step-length error k (the corrected length is s (1 + k)).
    pub fn step_scale(&self) -> f64 {
        self.x[state::STEP_SCALE]
    }

    /// Position covariance [[ee, en], [ne, nn]], m^2.
    pub fn cov_xy_m2(&self) -> [[f64; 2]; 2] {
        let p = &self.p;
        [[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]]
    }

    /// The full state covariance, rows and columns in `state::*` order.
    pub fn covariance(&self) -> [[f64; state::DIM]; state::DIM] {
        let mut out = [[0.0; state::DIM]; state::DIM];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.p[(i, j)];
            }
        }
        out
    }

    /// Steps predicted so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The current state as a trajectory epoch.
    pub fn epoch(&self) -> Epoch {
        Epoch {
            t_s: self.t_s,
            x_m: self.x[state::POS_E],
            y_m: self.x[state::POS_N],
            floor: self.floor,
            heading_rad: self.x[state::HEADING],
            cov_xy_m2: self.cov_xy_m2(),
            kind: crate::trajectory::EpochKind::Step,
        }
    }
}

/// The positive semi-definite part of a symmetric 2x2 matrix (negative eigenvalues set to zero).
fn positive_part(m: Matrix2<f64>) -> Matrix2<f64> {
    let m = 0.5 * (m + m.transpose());
    let e = m.symmetric_eigen();
    let mut out = Matrix2::zeros();
    for i in 0..2 {
        let l = e.eigenvalues[i];
        if l > 0.0 {
            let v = e.eigenvectors.column(i);
            out += v * v.transpose() * l;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pdr::steps::tests::Rng;
    use crate::Config;

    fn cfg() -> FilterConfig {
        Config::default().filter
    }

    fn assert_spd(f: &PositionFilter) {
        let p = f.covariance();
        for (i, row) in p.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!(v.is_finite(), "P[{i}][{j}] = {v}");
                assert!((v - p[j][i]).abs() <= 1e-12 * (1.0 + v.abs()), "not symmetric at {i},{j}");
            }
        }
        let m = Matrix4::from_fn(|i, j| p[i][j]);
        assert!(m.cholesky().is_some(), "not positive definite: {m}");
    }

    #[test]
    fn straight_and_turning_steps_move_the_position() {
        let mut f = PositionFilter::new(&FilterInit::pose(0.0, 10.0, 20.0, 0.0, 0), &cfg()).unwrap();
        for k in 0..10 {
            f.predict_step(0.5 * (k + 1) as f64, 0.7, 0.0).unwrap();
        }
        let [e, n] = f.position_m();
        assert!((e - 10.0).abs() < 1e-12 && (n - 27.0).abs() < 1e-12);
        // A 90 deg right turn, then east.
        f.predict_step(5.5, 0.7, std::f64::consts::FRAC_PI_2).unwrap();
        let [e, n] = f.position_m();
        assert!((e - 10.7).abs() < 1e-12 && (n - 27.0).abs() < 1e-12);
        assert!((f.heading_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_spd(&f);
    }

    #[test]
    fn covariance_grows_between_fixes_and_shrinks_at_fixes() {
        let mut f = PositionFilter::new(&FilterInit::pose(0.0, 0.0, 0.0, 0.3, 0), &cfg()).unwrap();
        let mut last_trace = f.cov_xy_m2()[0][0] + f.cov_xy_m2()[1][1];
        let mut t = 0.0;
        for round in 0..5 {
            for _ in 0..20 {
                t += 0.5;
                f.predict_step(t, 0.7, 0.02).unwrap();
                let tr = f.cov_xy_m2()[0][0] + f.cov_xy_m2()[1][1];
                assert!(tr > last_trace, "round {round}: trace {tr} did not grow from {last_trace}");
                last_trace = tr;
                assert_spd(&f);
            }
            let [e, n] = f.position_m();
            let fix = PositionFix::isotropic(FixSource::Wifi, t, e + 1.0, n - 1.0, 2.0);
            let out = f.update_position(&fix);
            assert!(out.used, "{out:?}");
            let tr = f.cov_xy_m2()[0][0] + f.cov_xy_m2()[1][1];
            assert!(tr < last_trace, "fix did not shrink the covariance");
            // Never below the fix's own information plus the prior: the trace is below 2 sigma^2 of the fix.
            assert!(tr < 2.0 * 4.0);
            last_trace = tr;
            assert_spd(&f);
        }
    }

    #[test]
    fn a_fix_far_outside_the_covariance_is_reported_and_gated() {
        use crate::qc::Level2;
        let mut f = PositionFilter::new(&FilterInit::pose(0.0, 0.0, 0.0, 0.0, 0), &cfg()).unwrap();
        for k in 0..10 {
            f.predict_step(0.5 * (k + 1) as f64, 0.7, 0.0).unwrap();
        }
        let gate = Level2::Gated { max_innovation_m: 15.0, max_nis: 13.8, adaptive: false };
        let [e, n] = f.position_m();
        let far = PositionFix::isotropic(FixSource::Mm, 5.0, e + 30.0, n, 3.0);
        let before = f.position_m();
        let (out, _) = gate.offer(&mut f, &far);
        assert!(!out.used);
        assert_eq!(out.reason, Reason::InnovationAboveGate);
        assert!((out.innovation_m - 30.0).abs() < 1e-9 && (out.innovation_e_m - 30.0).abs() < 1e-9);
        assert!(out.nis > 50.0, "{out:?}");
        assert_eq!(f.position_m(), before);
        // A fix within the metre gate but far outside the covariance: the chi-square gate catches it.
        let mid = PositionFix::isotropic(FixSource::Mm, 5.0, e + 10.0, n, 0.5);
        let (out, _) = gate.offer(&mut f, &mid);
        assert_eq!(out.reason, Reason::NisAboveGate, "{out:?}");
        // Without a gate it is used, and the outcome still shows how unlikely it was.
        let out = f.update_position(&mid);
        assert!(out.used && out.nis > 13.8);
        assert_spd(&f);
    }

    #[test]
    fn invalid_fixes_and_steps_are_refused_without_touching_the_state() {
        let mut f = PositionFilter::new(&FilterInit::pose(1.0, 0.0, 0.0, 0.0, 0), &cfg()).unwrap();
        let before = f.clone().covariance();
        let mut bad = PositionFix::isotropic(FixSource::Wifi, 1.0, f64::NAN, 0.0, 3.0);
        assert_eq!(f.update_position(&bad).reason, Reason::InvalidFix);
        bad = PositionFix {
            cov_m2: [[1.0, 2.0], [2.0, 1.0]],
            ..PositionFix::isotropic(FixSource::Wifi, 1.0, 0.0, 0.0, 1.0)
        };
        assert_eq!(f.update_position_adaptive(&bad).reason, Reason::InvalidFix);
        assert!(f.predict_step(2.0, f64::NAN, 0.0).is_err());
        assert!(f.predict_step(2.0, -0.5, 0.0).is_err());
        assert!(f.predict_step(0.5, 0.7, 0.0).is_err());
        assert_eq!(f.covariance(), before);
        assert_eq!(f.steps(), 0);
        assert!(PositionFilter::new(&FilterInit::pose(0.0, f64::INFINITY, 0.0, 0.0, 0), &cfg()).is_err());
    }

    #[test]
    fn adaptive_update_trusts_a_jumping_source_less() {
        // Two identical filters see the same fixes from a source that claims 2 m but scatters by 6 m. The
        // adaptive update learns from its innovations that the source is worse than it says and ends closer
        // to the truth; it never gives a fix more weight than its own covariance allows.
        let mk = || PositionFilter::new(&FilterInit::pose(0.0, 0.0, 0.0, 0.0, 0), &cfg()).unwrap();
        let (mut plain, mut adapt) = (mk(), mk());
        let mut rng = Rng(5);
        let (mut t, mut se_plain, mut se_adapt) = (0.0, 0.0, 0.0);
        for k in 0..200 {
            for _ in 0..2 {
                t += 0.5;
                plain.predict_step(t, 0.7, 0.0).unwrap();
                adapt.predict_step(t, 0.7, 0.0).unwrap();
            }
            let true_n = 0.7 * 2.0 * (k + 1) as f64;
            let fix = PositionFix::isotropic(FixSource::Mm, t, 6.0 * rng.normal(), true_n + 6.0 * rng.normal(), 2.0);
            let a = plain.update_position(&fix);
            let b = adapt.update_position_adaptive(&fix);
            assert!(a.used && b.used);
            assert!(b.effective_sigma_m >= 2.0 - 1e-9, "{b:?}");
            assert_spd(&adapt);
            let err = |f: &PositionFilter| f.position_m()[0].powi(2) + (f.position_m()[1] - true_n).powi(2);
            se_plain += err(&plain);
            se_adapt += err(&adapt);
        }
        let (rms_plain, rms_adapt) = ((se_plain / 200.0).sqrt(), (se_adapt / 200.0).sqrt());
        assert!(rms_adapt < 0.8 * rms_plain, "adaptive {rms_adapt} m, plain {rms_plain} m");
        // Consistent fixes are not down-weighted: with small innovations the adaptive gain equals the KF's.
        let (mut p2, mut a2) = (mk(), mk());
        p2.predict_step(0.5, 0.7, 0.0).unwrap();
        a2.predict_step(0.5, 0.7, 0.0).unwrap();
        let fix = PositionFix::isotropic(FixSource::Wifi, 0.5, 0.05, 0.7, 3.0);
        p2.update_position(&fix);
        let out = a2.update_position_adaptive(&fix);
        assert!((out.effective_sigma_m - 3.0).abs() < 1e-9);
        assert_eq!(p2.position_m(), a2.position_m());
    }

    #[test]
    fn fixes_correct_heading_and_step_scale() {
        // The walker truly heads 10 deg right of the filter's belief, with steps 10 % longer than modelled.
        let truth_heading = 10f64.to_radians();
        let mut f = PositionFilter::new(&FilterInit::pose(0.0, 0.0, 0.0, 0.0, 0), &cfg()).unwrap();
        let (mut te, mut tn, mut t) = (0.0, 0.0, 0.0);
        for _ in 0..40 {
            for _ in 0..10 {
                t += 0.5;
                te += 0.77 * truth_heading.sin();
                tn += 0.77 * truth_heading.cos();
                f.predict_step(t, 0.7, 0.0).unwrap();
            }
            f.update_position(&PositionFix::isotropic(FixSource::Known, t, te, tn, 0.5));
        }
        assert!((f.heading_rad() - truth_heading).abs() < 1.5f64.to_radians(), "heading {}", f.heading_rad());
        assert!((f.step_scale() - 0.1).abs() < 0.02, "scale {}", f.step_scale());
        assert_spd(&f);
    }

    #[test]
    fn default_config_validates_and_bad_values_name_the_key() {
        cfg().validate().unwrap();
        let e = Config::from_toml_str("[filter]\nmax_nis = -1\n", "u.toml").unwrap_err();
        assert!(e.to_string().contains("filter.max_nis"), "{e}");
        let e = Config::from_toml_str("[filter]\nadaptive_window_count = 0\n", "u.toml").unwrap_err();
        assert!(e.to_string().contains("filter.adaptive_window_count"), "{e}");
    }
}
