//! Access-point localization and path-loss parameters (thesis 5.2.1, 5-1..5-6), AP importance (5-7) and
//! predicted RSS.
//!
//! The unknowns are `x = [x0, y0, n, A]` of the model (5-1) `RSS = -10 n log10(d) - A`. The thesis
//! linearises the implicit condition (5-2) `d^2 - 10^(-(RSS + A) / (5 n)) = 0` in both the unknowns and the
//! observations `(x_u, y_u, RSS)` and solves the combined (Gauss-Helmert) adjustment (5-3..5-6). We solve
//! the explicit form instead: the residual of each observation is taken in dB, `RSS_i - f(x; x_i, y_i)`,
//! weighted by the inverse of its effective variance
//!
//! ```text
//! sigma_i^2 = sigma_RSS^2 + |grad_u f|^2 sigma_pos^2,   |grad_u f| = 10 n / (ln(10) d_i)
//! ```
//!
//! Dividing each condition of (5-2) by its derivative with respect to RSS maps it onto this residual, and
//! `B P^-1 B^T` of (5-6) then becomes exactly this variance, so both give the same normal equations to
//! first order. The explicit form avoids the exponential in (5-2), whose scale changes by orders of
//! magnitude between strong and weak RSS and makes the implicit misclosures badly conditioned. The
//! iteration is Gauss-Newton with Levenberg-Marquardt damping, the weights recomputed at each step (as
//! the thesis re-linearises until the update vanishes).
//!
//! Accuracy: the covariance is the a-posteriori variance factor times the inverse normal matrix; the
//! 2-D error ellipse is the "standard" one (1 sigma, 39.4 % in 2-D, as fig. 5-13); the HDOP is
//! `sqrt(Q_xx + Q_yy)` of the unit-weight cofactor matrix `(J^T J)^-1`, metres per dB of RSS noise.

use nalgebra::{Matrix4, Vector4};

use crate::sitemap::{ApEstimate, ApFlag, SiteMap};

use super::config::ApsConfig;
use super::radiomap::{ApModel, RadioMap};

/// One survey observation of an AP: where it was heard and how strongly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApObservation {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// RSS, dBm.
    pub rss_dbm: f64,
}

/// A 2-D error ellipse from a position covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorEllipse {
    /// Semi-major axis of the standard (1-sigma) ellipse, metres.
    pub semi_major_m: f64,
    /// Semi-minor axis, metres.
    pub semi_minor_m: f64,
    /// Direction of the major axis, clockwise from north, radians in [0, pi).
    pub orientation_rad: f64,
}

impl ErrorEllipse {
    /// Probability inside the standard ellipse in 2-D: `1 - exp(-1/2)` = 39.35 %.
    pub const STANDARD_PROBABILITY: f64 = 0.393_469_340_287_366_6;

    /// The standard ellipse of a symmetric 2x2 covariance [[ee, en], [ne, nn]]; `None` when it is not
    /// finite or not positive semi-definite.
    pub fn from_cov(c: [[f64; 2]; 2]) -> Option<ErrorEllipse> {
        let (a, b, d) = (c[0][0], 0.5 * (c[0][1] + c[1][0]), c[1][1]);
        if ![a, b, d].iter().all(|v| v.is_finite()) {
            return None;
        }
        let mean = 0.5 * (a + d);
        let r = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        let (l1, l2) = (mean + r, mean - r);
        if l2 < -1e-12 * l1.abs().max(1e-300) {
            return None;
        }
        // Major axis direction (east, north) = (b, l1 - a) or (l1 - d, b); angle from north clockwise.
        let (e, n) = if (l1 - a).abs() + b.abs() > (l1 - d).abs() + b.abs() { (b, l1 - a) } else { (l1 - d, b) };
        let mut ang = if e == 0.0 && n == 0.0 { 0.0 } else { e.atan2(n) };
        ang = ang.rem_euclid(std::f64::consts::PI);
        if ang >= std::f64::consts::PI {
            ang = 0.0;
        }
        Some(ErrorEllipse { semi_major_m: l1.max(0.0).sqrt(), semi_minor_m: l2.max(0.0).sqrt(), orientation_rad: ang })
    }

    /// Scale of the standard ellipse that holds probability `p` in 2-D: `sqrt(-2 ln(1 - p))`.
    pub fn scale_for_probability(p: f64) -> f64 {
        (-2.0 * (1.0 - p.clamp(0.0, 1.0 - 1e-15)).ln()).sqrt()
    }
}

/// Mahalanobis distance of an offset (east, north) under a 2x2 covariance (infinite when singular).
pub fn mahalanobis_2d(c: [[f64; 2]; 2], de_m: f64, dn_m: f64) -> f64 {
    let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    if det.is_nan() || det <= 0.0 {
        return f64::INFINITY;
    }
    let q = (c[1][1] * de_m * de_m - (c[0][1] + c[1][0]) * de_m * dn_m + c[0][0] * dn_m * dn_m) / det;
    q.max(0.0).sqrt()
}

/// The result of localising one AP.
#[derive(Clone, Debug, PartialEq)]
pub struct ApFit {
    /// `Ok` when the estimate is usable, else why not.
    pub flag: ApFlag,
    /// The estimate; present whenever an iteration produced one, usable only when `flag` is `Ok`.
    pub estimate: Option<ApEstimate>,
    /// Standard error ellipse of the position, when there is an estimate.
    pub ellipse: Option<ErrorEllipse>,
    /// Observations used: places (cells of `aps.bin_size_m`) after the RSS threshold and the censoring
    /// refit.
    pub observations: usize,
    /// Readings that went into them.
    pub readings: usize,
    /// Iterations of the chosen start.
    pub iterations: usize,
    /// True when n or A is held at a bound of its accepted range (the free fit ended outside it).
    pub bounded: bool,
    /// Share of the RSS variance over the observations the model explains (1 - SSR / SST); NaN without fit.
    pub explained_ratio: f64,
}

impl ApFit {
    fn flagged(flag: ApFlag, observations: usize, readings: usize) -> ApFit {
        ApFit {
            flag,
            estimate: None,
            ellipse: None,
            observations,
            readings,
            iterations: 0,
            bounded: false,
            explained_ratio: f64::NAN,
        }
    }
}

/// Averages the readings per square cell of `size_m` (RSS in dB, position as the mean of the cell's
/// readings). Readings repeated at one place share its shadowing, so they are one observation of the
/// model, not many: counted separately they would shrink the covariance far below the real error.
fn bin_observations(obs: &[ApObservation], size_m: f64) -> Vec<ApObservation> {
    let mut keyed: Vec<((i64, i64), ApObservation)> =
        obs.iter().map(|o| (((o.x_m / size_m).floor() as i64, (o.y_m / size_m).floor() as i64), *o)).collect();
    keyed.sort_by_key(|e| e.0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let key = keyed[i].0;
        let (mut sx, mut sy, mut sr, mut n) = (0.0, 0.0, 0.0, 0.0);
        while i < keyed.len() && keyed[i].0 == key {
            let o = keyed[i].1;
            sx += o.x_m;
            sy += o.y_m;
            sr += o.rss_dbm;
            n += 1.0;
            i += 1;
        }
        out.push(ApObservation { x_m: sx / n, y_m: sy / n, rss_dbm: sr / n });
    }
    out
}

/// Predicted RSS of an estimated AP at (x, y), dBm, the distance clamped to `min_range_m` (5-1).
pub fn predict_rss_dbm(e: &ApEstimate, x_m: f64, y_m: f64, min_range_m: f64) -> f64 {
    let d = (x_m - e.x_m).hypot(y_m - e.y_m).max(min_range_m);
    -10.0 * e.path_loss_exponent * d.log10() - e.a_db
}

/// AP importance (5-7 read as a spread, as DESIGN.md says: the printed formula sums deviations from the
/// mean, which is zero): the standard deviation of the AP's RSS over all `rp_count` RPs of the map, the
/// RPs that did not hear it counted at `missing_rss_dbm`, the value they take in the distance (2-2). An AP
/// whose RSS barely changes over the map, or that is heard almost nowhere, scores low.
pub fn ap_importance_db(heard_rss_dbm: &[f64], rp_count: usize, missing_rss_dbm: f64) -> f64 {
    let n = rp_count.max(heard_rss_dbm.len());
    if n == 0 {
        return 0.0;
    }
    let unheard = (n - heard_rss_dbm.len()) as f64;
    let s: f64 = heard_rss_dbm.iter().sum::<f64>() + unheard * missing_rss_dbm;
    let mean = s / n as f64;
    let ss: f64 =
        heard_rss_dbm.iter().map(|r| (r - mean).powi(2)).sum::<f64>() + unheard * (missing_rss_dbm - mean).powi(2);
    (ss / n as f64).sqrt()
}

/// Smaller semi-axis of the scatter ellipse of the observation points, metres.
fn scatter_minor_axis(obs: &[ApObservation]) -> f64 {
    let mf = obs.len().max(1) as f64;
    let (mx, my) = (obs.iter().map(|o| o.x_m).sum::<f64>() / mf, obs.iter().map(|o| o.y_m).sum::<f64>() / mf);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for o in obs {
        cxx += (o.x_m - mx).powi(2) / mf;
        cxy += (o.x_m - mx) * (o.y_m - my) / mf;
        cyy += (o.y_m - my).powi(2) / mf;
    }
    ErrorEllipse::from_cov([[cxx, cxy], [cxy, cyy]]).map_or(0.0, |e| e.semi_minor_m)
}

struct Solve {
    x: Vector4<f64>,
    ssr: f64,
    normal: Matrix4<f64>,
    normal_unit: Matrix4<f64>,
    chi2: f64,
    converged: bool,
    iterations: usize,
    fixed: [bool; 4],
}

/// Weighted residuals and Jacobian terms at `x`: returns (normal matrix J^T W J, J^T W r, chi2 with the
/// given weights, unweighted normal matrix, unweighted SSR).
fn system(
    obs: &[ApObservation],
    x: &Vector4<f64>,
    weights: &[f64],
    min_range_m: f64,
) -> (Matrix4<f64>, Vector4<f64>, f64, Matrix4<f64>, f64) {
    let ln10 = std::f64::consts::LN_10;
    let mut nm = Matrix4::zeros();
    let mut nu = Matrix4::zeros();
    let mut g = Vector4::zeros();
    let (mut chi2, mut ssr) = (0.0, 0.0);
    for (o, &w) in obs.iter().zip(weights) {
        let (dx, dy) = (x[0] - o.x_m, x[1] - o.y_m);
        let d = dx.hypot(dy);
        let dc = d.max(min_range_m);
        let l = dc.log10();
        let pred = -10.0 * x[2] * l - x[3];
        let r = o.rss_dbm - pred;
        let (jx, jy) = if d >= min_range_m {
            let s = -10.0 * x[2] / (ln10 * d * d);
            (s * dx, s * dy)
        } else {
            (0.0, 0.0)
        };
        let j = Vector4::new(jx, jy, -10.0 * l, -1.0);
        nm += w * j * j.transpose();
        nu += j * j.transpose();
        g += w * r * j;
        chi2 += w * r * r;
        ssr += r * r;
    }
    (nm, g, chi2, nu, ssr)
}

fn effective_weights(obs: &[ApObservation], x: &Vector4<f64>, cfg: &ApsConfig, out: &mut Vec<f64>) {
    let ln10 = std::f64::consts::LN_10;
    out.clear();
    for o in obs {
        let d = (x[0] - o.x_m).hypot(x[1] - o.y_m).max(cfg.min_range_m);
        let grad = 10.0 * x[2].abs() / (ln10 * d);
        let var = cfg.rss_sigma_db.powi(2) + grad * grad * cfg.position_sigma_m.powi(2);
        out.push(1.0 / var);
    }
}

fn solve_from(obs: &[ApObservation], start: Vector4<f64>, cfg: &ApsConfig, fixed: [bool; 4]) -> Option<Solve> {
    let mut x = start;
    let mut weights = Vec::with_capacity(obs.len());
    let mut lambda = 1e-3;
    let mut converged = false;
    let mut iterations = 0;
    while iterations < cfg.max_iterations_count {
        iterations += 1;
        effective_weights(obs, &x, cfg, &mut weights);
        let (mut nm, mut g, chi2, _, _) = system(obs, &x, &weights, cfg.min_range_m);
        hold(&mut nm, &mut g, fixed);
        let mut stepped = false;
        while lambda < 1e12 {
            let mut a = nm;
            for i in 0..4 {
                a[(i, i)] += lambda * nm[(i, i)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = chol.solve(&g);
            let trial = x + delta;
            let (_, _, tchi2, _, _) = system(obs, &trial, &weights, cfg.min_range_m);
            if tchi2.is_finite() && tchi2 <= chi2 {
                x = trial;
                lambda = (lambda / 3.0).max(1e-9);
                stepped = true;
                let small_pos = delta[0].hypot(delta[1]) < cfg.convergence_step_m;
                converged = small_pos && delta[2].abs() < 1e-4 && delta[3].abs() < 1e-3;
                break;
            }
            lambda *= 4.0;
        }
        if !stepped {
            converged = true;
        }
        if converged || !x.iter().all(|v| v.is_finite()) {
            break;
        }
    }
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    effective_weights(obs, &x, cfg, &mut weights);
    let (mut normal, mut g, chi2, mut normal_unit, ssr) = system(obs, &x, &weights, cfg.min_range_m);
    hold(&mut normal, &mut g, fixed);
    hold(&mut normal_unit, &mut g, fixed);
    Some(Solve { x, ssr, normal, normal_unit, chi2, converged, iterations, fixed })
}

/// Holds the `fixed` parameters: their rows and columns of the normal matrix become unit rows, their
/// gradient zero, so the step leaves them and the inverse's free block is the free parameters' cofactor.
fn hold(nm: &mut Matrix4<f64>, g: &mut Vector4<f64>, fixed: [bool; 4]) {
    for (i, f) in fixed.iter().enumerate() {
        if *f {
            for j in 0..4 {
                nm[(i, j)] = 0.0;
                nm[(j, i)] = 0.0;
            }
            nm[(i, i)] = 1.0;
            g[i] = 0.0;
        }
    }
}

/// Bound-constrained solve (active set): the free solution first; a path-loss parameter that ends
/// outside its accepted range ([`ApsConfig::min_n`].. and [`ApsConfig::min_a_db`]..) is held at the bound
/// it crossed and the others are solved again, as the thesis checks n and A against their typical
/// ranges (5-1).
fn solve_bounded(obs: &[ApObservation], start: Vector4<f64>, cfg: &ApsConfig) -> Option<Solve> {
    let mut fixed = [false; 4];
    let mut s = solve_from(obs, start, cfg, fixed)?;
    for _ in 0..2 {
        let mut x = s.x;
        let mut changed = false;
        for (i, lo, hi) in [(2, cfg.min_n, cfg.max_n), (3, cfg.min_a_db, cfg.max_a_db)] {
            if !fixed[i] && (x[i] < lo || x[i] > hi) {
                x[i] = x[i].clamp(lo, hi);
                fixed[i] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        s = solve_from(obs, x, cfg, fixed)?;
    }
    Some(s)
}

/// (n, A) by linear least squares for a fixed AP position (5-1 is linear in them), clamped to the
/// accepted ranges; the configured initial values when the distances do not vary.
fn linear_n_a(obs: &[ApObservation], x0: f64, y0: f64, cfg: &ApsConfig) -> (f64, f64) {
    let m = obs.len() as f64;
    let (mut sl, mut sll, mut sr, mut slr) = (0.0, 0.0, 0.0, 0.0);
    for o in obs {
        let l = -10.0 * (o.x_m - x0).hypot(o.y_m - y0).max(cfg.min_range_m).log10();
        sl += l;
        sll += l * l;
        sr += o.rss_dbm;
        slr += l * o.rss_dbm;
    }
    // RSS = n * l - A: regress RSS on l.
    let det = m * sll - sl * sl;
    if det.abs() < 1e-9 * m * m {
        return (cfg.n_init, cfg.init_a_db);
    }
    let n = (m * slr - sl * sr) / det;
    let a = -(sr - n * sl) / m;
    if !n.is_finite() || !a.is_finite() {
        return (cfg.n_init, cfg.init_a_db);
    }
    let n = n.clamp(cfg.min_n, cfg.max_n);
    let a = (-(sr - n * sl) / m).clamp(cfg.min_a_db, cfg.max_a_db);
    (n, a)
}

/// Localises one AP from its survey observations. Never fails: an AP that cannot be localised comes back
/// with its [`ApFlag`] (too few observations, points on a line or a singular normal matrix, no convergence
/// or parameters outside `[min_n, max_n]`, `[min_a_db, max_a_db]` or far outside the observations).
pub fn localize_ap(observations: &[ApObservation], cfg: &ApsConfig) -> ApFit {
    let obs: Vec<ApObservation> = observations
        .iter()
        .copied()
        .filter(|o| o.x_m.is_finite() && o.y_m.is_finite() && o.rss_dbm.is_finite() && o.rss_dbm >= cfg.min_rss_dbm)
        .collect();
    let readings = obs.len();
    let obs = if cfg.bin_size_m > 0.0 { bin_observations(&obs, cfg.bin_size_m) } else { obs };
    let m = obs.len();
    if m < cfg.min_observations_count.max(5) {
        return ApFit::flagged(ApFlag::TooFewObservations, m, readings);
    }
    // Geometry of the observation points: their scatter ellipse must have some width.
    let mf = m as f64;
    let (mx, my) = (obs.iter().map(|o| o.x_m).sum::<f64>() / mf, obs.iter().map(|o| o.y_m).sum::<f64>() / mf);
    if scatter_minor_axis(&obs) < cfg.min_observation_spread_m {
        return ApFit::flagged(ApFlag::DegenerateGeometry, m, readings);
    }
    let bbox = obs.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, o| {
        [b[0].min(o.x_m), b[1].min(o.y_m), b[2].max(o.x_m), b[3].max(o.y_m)]
    });
    // Starting points: the thesis's (mean position, n = 3, A = 35); with `strongest` also the centroid
    // weighted by received power and the strongest observation, each with (n, A) fitted linearly.
    let mut starts = vec![Vector4::new(mx, my, cfg.n_init, cfg.init_a_db)];
    if cfg.init_method == "strongest" {
        let rmax = obs.iter().map(|o| o.rss_dbm).fold(f64::NEG_INFINITY, f64::max);
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for o in &obs {
            let w = 10f64.powf((o.rss_dbm - rmax) / 10.0);
            sw += w;
            sx += w * o.x_m;
            sy += w * o.y_m;
        }
        let strongest = obs.iter().max_by(|a, b| a.rss_dbm.total_cmp(&b.rss_dbm)).copied().unwrap_or(obs[0]);
        let mut s = Vec::new();
        for (x0, y0) in [(sx / sw, sy / sw), (strongest.x_m, strongest.y_m), (mx, my)] {
            let (n, a) = linear_n_a(&obs, x0, y0, cfg);
            s.push(Vector4::new(x0, y0, n, a));
        }
        starts = s;
    }
    let valid = |s: &Solve| {
        let x = &s.x;
        s.converged
            && x[2] >= cfg.min_n
            && x[2] <= cfg.max_n
            && x[3] >= cfg.min_a_db
            && x[3] <= cfg.max_a_db
            && x[0] >= bbox[0] - cfg.max_outside_observations_m
            && x[0] <= bbox[2] + cfg.max_outside_observations_m
            && x[1] >= bbox[1] - cfg.max_outside_observations_m
            && x[1] <= bbox[3] + cfg.max_outside_observations_m
    };
    let mut best: Option<(bool, Solve)> = None;
    for start in starts {
        let Some(s) = solve_bounded(&obs, start, cfg) else { continue };
        let ok = valid(&s);
        let better = match &best {
            None => true,
            Some((bok, b)) => (ok && !bok) || (ok == *bok && s.ssr < b.ssr),
        };
        if better {
            best = Some((ok, s));
        }
    }
    let Some((ok, mut s)) = best else {
        return ApFit::flagged(ApFlag::NotConverged, m, readings);
    };
    // Censoring: survey RSS exists only above the threshold, so far from the AP only the readings with
    // favourable shadowing survive and the fit sees too slow a decay (n too low). Refit on the places where
    // the model itself predicts the AP well above the threshold, where hardly any reading was censored.
    let mut obs = obs;
    if ok && cfg.censoring_margin_sigma > 0.0 {
        for _ in 0..4 {
            let sigma = (s.ssr / (obs.len() as f64 - 4.0).max(1.0)).sqrt();
            let cut = cfg.min_rss_dbm + cfg.censoring_margin_sigma * sigma;
            let sel: Vec<ApObservation> = obs
                .iter()
                .copied()
                .filter(|o| {
                    let d = (o.x_m - s.x[0]).hypot(o.y_m - s.x[1]).max(cfg.min_range_m);
                    -10.0 * s.x[2] * d.log10() - s.x[3] >= cut
                })
                .collect();
            if sel.len() == obs.len() || sel.len() < cfg.min_observations_count.max(5) {
                break;
            }
            let spread = scatter_minor_axis(&sel);
            if spread < cfg.min_observation_spread_m {
                break;
            }
            match solve_from(&sel, s.x, cfg, s.fixed) {
                Some(s2) if valid(&s2) => {
                    s = s2;
                    obs = sel;
                }
                _ => break,
            }
        }
    }
    let m = obs.len();
    let mf = m as f64;
    let Some(q) = s.normal.try_inverse() else {
        return ApFit::flagged(ApFlag::DegenerateGeometry, m, readings);
    };
    let q_unit = s.normal_unit.try_inverse();
    let free = s.fixed.iter().filter(|f| !**f).count() as f64;
    let dof = (mf - free).max(1.0);
    let var_factor = s.chi2 / dof;
    let cov_m = q * var_factor;
    let mut cov = [[0.0; 4]; 4];
    for (i, row) in cov.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            // A parameter held at its bound has no variance of its own.
            *c = if s.fixed[i] || s.fixed[j] { 0.0 } else { 0.5 * (cov_m[(i, j)] + cov_m[(j, i)]) };
        }
    }
    let hdop = q_unit.map_or(f64::INFINITY, |qu| (qu[(0, 0)] + qu[(1, 1)]).max(0.0).sqrt());
    let estimate = ApEstimate {
        x_m: s.x[0],
        y_m: s.x[1],
        path_loss_exponent: s.x[2],
        a_db: s.x[3],
        cov,
        hdop,
        rss_residual_std_db: (s.ssr / dof).sqrt(),
    };
    let ellipse = ErrorEllipse::from_cov([[cov[0][0], cov[0][1]], [cov[1][0], cov[1][1]]]);
    let finite = cov.iter().flatten().all(|v| v.is_finite()) && ellipse.is_some();
    // Degenerate observations: the model must explain part of the RSS variation over the places, else the
    // RSS carries no distance information (flat, or rising away from every position the ranges allow).
    let mean_rss = obs.iter().map(|o| o.rss_dbm).sum::<f64>() / mf;
    let sst: f64 = obs.iter().map(|o| (o.rss_dbm - mean_rss).powi(2)).sum();
    let explained = if sst > 0.0 { 1.0 - s.ssr / sst } else { 0.0 };
    let flag = if !finite || explained < cfg.min_explained_ratio {
        ApFlag::DegenerateGeometry
    } else if ok {
        ApFlag::Ok
    } else {
        ApFlag::NotConverged
    };
    ApFit {
        flag,
        estimate: Some(estimate),
        ellipse,
        observations: m,
        readings,
        iterations: s.iterations,
        bounded: s.fixed[2] || s.fixed[3],
        explained_ratio: explained,
    }
}

/// Fills every AP of a site map from its WiFi RPs: `observations`, `rss_mean_dbm`, `importance_db`, and
/// the estimate with its flag (`Some(ApFlag::Ok)` and an estimate, or a flag and no estimate). An AP heard
/// on several floors is localised from the floor where it was heard most often (the model is 2-D).
pub fn localize_site_map_aps(map: &mut SiteMap, cfg: &ApsConfig, missing_rss_dbm: f64) {
    let n_aps = map.aps.len();
    let mut heard: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_aps];
    for (i, rp) in map.wifi_rps.iter().enumerate() {
        for &(ap, rss) in &rp.rss {
            if let Some(h) = heard.get_mut(ap as usize) {
                h.push((i, rss));
            }
        }
    }
    let rp_count = map.wifi_rps.len();
    for (a, list) in heard.iter().enumerate() {
        let rss: Vec<f64> = list.iter().map(|e| e.1).collect();
        let rec = &mut map.aps[a];
        rec.observations = list.len();
        rec.rss_mean_dbm = if rss.is_empty() { missing_rss_dbm } else { rss.iter().sum::<f64>() / rss.len() as f64 };
        rec.importance_db = ap_importance_db(&rss, rp_count, missing_rss_dbm);
        let mut floors: Vec<(i32, usize)> = Vec::new();
        for &(i, _) in list {
            let f = map.wifi_rps[i].floor;
            match floors.iter_mut().find(|e| e.0 == f) {
                Some(e) => e.1 += 1,
                None => floors.push((f, 1)),
            }
        }
        floors.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
        let floor = floors.first().map_or(0, |e| e.0);
        let obs: Vec<ApObservation> = list
            .iter()
            .filter(|(i, _)| map.wifi_rps[*i].floor == floor)
            .map(|&(i, r)| ApObservation { x_m: map.wifi_rps[i].x_m, y_m: map.wifi_rps[i].y_m, rss_dbm: r })
            .collect();
        let fit = localize_ap(&obs, cfg);
        rec.estimate = if fit.flag == ApFlag::Ok { fit.estimate } else { None };
        rec.flag = Some(fit.flag);
    }
}

/// Localises every AP of a radio map from its RPs (RSS as stored, i.e. above `wifi.min_rss_dbm`), on the
/// floor where each AP was heard most often, and attaches the models of the `Ok` ones to the map (the
/// others get none). Returns one fit per AP index.
pub fn localize_radio_map_aps(map: &mut RadioMap, cfg: &ApsConfig) -> Vec<ApFit> {
    let missing = map.missing_rss_dbm();
    let mut fits = Vec::with_capacity(map.ap_count());
    let mut models = Vec::with_capacity(map.ap_count());
    for ap in 0..map.ap_count() {
        let (rps, vals) = map.ap_rps(ap);
        let floor = map.dominant_floor(ap).unwrap_or(0);
        let obs: Vec<ApObservation> = rps
            .iter()
            .zip(vals)
            .filter(|(rp, _)| map.rp_floor(**rp as usize) == floor)
            .map(|(rp, v)| {
                let [x, y] = map.rp_xy(*rp as usize);
                ApObservation { x_m: x, y_m: y, rss_dbm: v + missing }
            })
            .collect();
        let fit = localize_ap(&obs, cfg);
        models.push(match (&fit.estimate, fit.flag) {
            (Some(e), ApFlag::Ok) => Some(ApModel { floor: Some(floor), ..ApModel::from_estimate(e) }),
            _ => None,
        });
        fits.push(fit);
    }
    // The models come from finite, checked estimates, so attaching them cannot fail; keep the map
    // unchanged if it ever did.
    let _ = map.set_ap_models(models);
    fits
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::wifi::synthetic::Rng;

    fn cfg() -> ApsConfig {
        Config::default().aps
    }

    fn survey(ap: (f64, f64, f64, f64), sigma_db: f64, seed: u64) -> Vec<ApObservation> {
        let mut rng = Rng::new(seed);
        let mut obs = Vec::new();
        for i in 0..15 {
            for j in 0..15 {
                let (x, y) = (i as f64 * 3.0, j as f64 * 3.0);
                let d = (x - ap.0).hypot(y - ap.1).max(1.0);
                let rss = -10.0 * ap.2 * d.log10() - ap.3 + sigma_db * rng.normal();
                obs.push(ApObservation { x_m: x, y_m: y, rss_dbm: rss });
            }
        }
        obs
    }

    #[test]
    fn noise_free_observations_give_back_the_model() {
        let truth = (17.0, 23.0, 2.8, 38.0);
        let fit = localize_ap(&survey(truth, 0.0, 1), &cfg());
        assert_eq!(fit.flag, ApFlag::Ok);
        let e = fit.estimate.unwrap();
        assert!((e.x_m - truth.0).abs() < 1e-3 && (e.y_m - truth.1).abs() < 1e-3, "{e:?}");
        assert!((e.path_loss_exponent - truth.2).abs() < 1e-4 && (e.a_db - truth.3).abs() < 1e-3, "{e:?}");
    }

    #[test]
    fn covariance_is_symmetric_positive_definite_and_the_ellipse_consistent() {
        let fit = localize_ap(&survey((10.0, 30.0, 3.2, 30.0), 4.0, 7), &cfg());
        assert_eq!(fit.flag, ApFlag::Ok);
        let e = fit.estimate.unwrap();
        let m = Matrix4::from_fn(|i, j| e.cov[i][j]);
        assert!((m - m.transpose()).norm() < 1e-12);
        assert!(m.cholesky().is_some());
        let el = fit.ellipse.unwrap();
        // The ellipse's axes are the square roots of the eigenvalues of the position block.
        let trace = e.cov[0][0] + e.cov[1][1];
        assert!((el.semi_major_m.powi(2) + el.semi_minor_m.powi(2) - trace).abs() < 1e-9 * trace);
        assert!(el.semi_major_m >= el.semi_minor_m && e.hdop.is_finite() && e.hdop > 0.0);
    }

    #[test]
    fn ellipse_orientation_follows_the_major_axis() {
        // Long along east: orientation pi/2 (clockwise from north).
        let el = ErrorEllipse::from_cov([[9.0, 0.0], [0.0, 1.0]]).unwrap();
        assert!((el.orientation_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((el.semi_major_m - 3.0).abs() < 1e-12 && (el.semi_minor_m - 1.0).abs() < 1e-12);
        // Long along north-east.
        let el = ErrorEllipse::from_cov([[5.0, 4.0], [4.0, 5.0]]).unwrap();
        assert!((el.orientation_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(ErrorEllipse::from_cov([[1.0, 0.0], [0.0, -1.0]]).is_none());
        assert!((ErrorEllipse::scale_for_probability(ErrorEllipse::STANDARD_PROBABILITY) - 1.0).abs() < 1e-12);
        assert!((mahalanobis_2d([[4.0, 0.0], [0.0, 1.0]], 2.0, 0.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn unlocalisable_aps_come_back_flagged() {
        let c = cfg();
        let few = survey((10.0, 10.0, 3.0, 35.0), 2.0, 3)[..c.min_observations_count - 1].to_vec();
        assert_eq!(localize_ap(&few, &c).flag, ApFlag::TooFewObservations);
        let line: Vec<ApObservation> =
            (0..40).map(|i| ApObservation { x_m: i as f64, y_m: 2.0, rss_dbm: -50.0 - i as f64 * 0.5 }).collect();
        assert_eq!(localize_ap(&line, &c).flag, ApFlag::DegenerateGeometry);
        // The same RSS everywhere: no distance information, n collapses below its range.
        let flat: Vec<ApObservation> = survey((10.0, 10.0, 3.0, 35.0), 0.0, 3)
            .into_iter()
            .map(|o| ApObservation { rss_dbm: -60.0, ..o })
            .collect();
        let fit = localize_ap(&flat, &c);
        assert_ne!(fit.flag, ApFlag::Ok, "{fit:?}");
        // Garbage in the observations is skipped, not propagated (censoring refit off to count them all).
        let c = ApsConfig { censoring_margin_sigma: 0.0, ..c };
        let mut nan = survey((10.0, 10.0, 3.0, 35.0), 1.0, 4);
        nan[3].rss_dbm = f64::NAN;
        nan[5].x_m = f64::INFINITY;
        let fit = localize_ap(&nan, &c);
        assert_eq!(fit.flag, ApFlag::Ok);
        assert_eq!(fit.observations, nan.len() - 2 - nan.iter().filter(|o| o.rss_dbm < c.min_rss_dbm).count());
    }

    #[test]
    fn importance_is_the_spread_with_missing_rps_at_the_floor() {
        assert_eq!(ap_importance_db(&[-60.0, -60.0], 2, -100.0), 0.0);
        // Heard at -60 by one RP of two: values -60 and -100, std 20.
        assert!((ap_importance_db(&[-60.0], 2, -100.0) - 20.0).abs() < 1e-12);
        assert_eq!(ap_importance_db(&[], 0, -100.0), 0.0);
    }
}
