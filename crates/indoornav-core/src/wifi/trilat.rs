//! Trilateration from the site map's AP models (beyond the thesis's fingerprinting; level-1 criterion 6 of
//! 5.4 is its DOP).
//!
//! Each scan AP with a model (5-1) predicts `RSS = -10 n log10(d) - A`. The position minimises the weighted
//! RSS residuals (log-normal shadowing is Gaussian in dB, so dB is the domain where least squares is
//! right), each AP weighted by the inverse variance of its model's residuals. The geometry is judged by
//! the HDOP of the range directions, `sqrt(trace((H^T H)^-1))` with `H` the unit vectors from the APs.

use super::radiomap::ApModel;

/// One scan AP with its model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrilatObs {
    /// The AP's path-loss model.
    pub model: ApModel,
    /// Measured RSS, dBm.
    pub rss_dbm: f64,
}

/// A trilateration solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrilatSolution {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Covariance of the position, m^2 (a-priori, scaled up by the residuals when they exceed the models).
    pub cov_xy_m2: [[f64; 2]; 2],
    /// Horizontal dilution of precision of the AP directions (infinite when they are collinear).
    pub hdop: f64,
    /// RMS of the RSS residuals, dB.
    pub residual_rms_db: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// Weighted least squares in the RSS domain, Levenberg-Marquardt damped. `None` when it does not
/// converge within `max_iterations` or the normal matrix is singular.
pub fn trilaterate(obs: &[TrilatObs], min_range_m: f64, max_iterations: usize) -> Option<TrilatSolution> {
    if obs.len() < 3 {
        return None;
    }
    let sigma2 = |o: &TrilatObs| o.model.sigma_db.max(1.0).powi(2);
    // Start at the centroid of the APs weighted by 1/range^2 (the strongest APs pull hardest).
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for o in obs {
        let r = o.model.range_m(o.rss_dbm).max(min_range_m);
        let w = 1.0 / (r * r);
        sw += w;
        sx += w * o.model.x_m;
        sy += w * o.model.y_m;
    }
    let mut p = [sx / sw, sy / sw];
    if !p[0].is_finite() || !p[1].is_finite() {
        return None;
    }
    let ln10 = std::f64::consts::LN_10;
    // Normal matrix, gradient and cost at a point.
    let system = |p: [f64; 2]| {
        let (mut n00, mut n01, mut n11, mut g0, mut g1, mut cost) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for o in obs {
            let (dx, dy) = (p[0] - o.model.x_m, p[1] - o.model.y_m);
            let d = dx.hypot(dy);
            let dc = d.max(min_range_m);
            let pred = -10.0 * o.model.n * dc.log10() - o.model.a_db;
            let r = o.rss_dbm - pred;
            let w = 1.0 / sigma2(o);
            let (jx, jy) = if d >= min_range_m {
                let s = -10.0 * o.model.n / (ln10 * d * d);
                (s * dx, s * dy)
            } else {
                (0.0, 0.0)
            };
            n00 += w * jx * jx;
            n01 += w * jx * jy;
            n11 += w * jy * jy;
            g0 += w * jx * r;
            g1 += w * jy * r;
            cost += w * r * r;
        }
        ([n00, n01, n11], [g0, g1], cost)
    };
    let mut lambda = 1e-3;
    let (mut nm, mut g, mut cost) = system(p);
    let mut converged = false;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut stepped = false;
        while lambda < 1e12 {
            let a00 = nm[0] * (1.0 + lambda) + 1e-12;
            let a11 = nm[2] * (1.0 + lambda) + 1e-12;
            let det = a00 * a11 - nm[1] * nm[1];
            if det.abs() < 1e-300 {
                lambda *= 10.0;
                continue;
            }
            let dx = (a11 * g[0] - nm[1] * g[1]) / det;
            let dy = (a00 * g[1] - nm[1] * g[0]) / det;
            let trial = [p[0] + dx, p[1] + dy];
            let (tn, tg, tc) = system(trial);
            if tc.is_finite() && tc <= cost {
                p = trial;
                nm = tn;
                g = tg;
                let small = dx.hypot(dy) < 1e-3 || cost - tc <= 1e-10 * cost.max(1e-300);
                cost = tc;
                lambda = (lambda / 3.0).max(1e-9);
                stepped = true;
                converged = small;
                break;
            }
            lambda *= 4.0;
        }
        if !stepped {
            // No step lowers the cost: we sit in a minimum.
            converged = true;
        }
        if converged {
            break;
        }
    }
    if !converged || !p[0].is_finite() || !p[1].is_finite() {
        return None;
    }
    let det = nm[0] * nm[2] - nm[1] * nm[1];
    if det.is_nan() || det <= 1e-300 {
        return None;
    }
    let m = obs.len() as f64;
    let factor = if m > 2.0 { (cost / (m - 2.0)).max(1.0) } else { 1.0 };
    let cov = [[factor * nm[2] / det, -factor * nm[1] / det], [-factor * nm[1] / det, factor * nm[0] / det]];
    // HDOP of the unit direction vectors.
    let (mut h00, mut h01, mut h11, mut ss) = (0.0, 0.0, 0.0, 0.0);
    for o in obs {
        let (dx, dy) = (p[0] - o.model.x_m, p[1] - o.model.y_m);
        let d = dx.hypot(dy).max(1e-9);
        let (ux, uy) = (dx / d, dy / d);
        h00 += ux * ux;
        h01 += ux * uy;
        h11 += uy * uy;
        let pred = -10.0 * o.model.n * d.max(min_range_m).log10() - o.model.a_db;
        ss += (o.rss_dbm - pred).powi(2);
    }
    let hdet = h00 * h11 - h01 * h01;
    let hdop = if hdet > 1e-12 { ((h00 + h11) / hdet).sqrt() } else { f64::INFINITY };
    Some(TrilatSolution { x_m: p[0], y_m: p[1], cov_xy_m2: cov, hdop, residual_rms_db: (ss / m).sqrt(), iterations })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(x: f64, y: f64) -> ApModel {
        ApModel { x_m: x, y_m: y, n: 3.0, a_db: 35.0, sigma_db: 3.0, floor: None }
    }

    #[test]
    fn exact_rss_gives_the_exact_position_and_a_low_dop() {
        let aps = [model(0.0, 0.0), model(30.0, 0.0), model(0.0, 30.0), model(30.0, 30.0)];
        let truth = (12.0, 7.0);
        let obs: Vec<TrilatObs> =
            aps.iter().map(|m| TrilatObs { model: *m, rss_dbm: m.predict_rss_dbm(truth.0, truth.1, 1.0) }).collect();
        let s = trilaterate(&obs, 1.0, 50).unwrap();
        assert!((s.x_m - truth.0).abs() < 1e-3 && (s.y_m - truth.1).abs() < 1e-3, "{s:?}");
        assert!(s.hdop < 1.5, "{}", s.hdop);
        assert!(s.cov_xy_m2[0][0] > 0.0 && s.cov_xy_m2[1][1] > 0.0);
        assert!((s.cov_xy_m2[0][1] - s.cov_xy_m2[1][0]).abs() < 1e-12);
    }

    #[test]
    fn collinear_aps_have_a_large_dop() {
        let aps = [model(0.0, 0.0), model(10.0, 0.0), model(20.0, 0.0), model(30.0, 0.0)];
        let obs: Vec<TrilatObs> =
            aps.iter().map(|m| TrilatObs { model: *m, rss_dbm: m.predict_rss_dbm(15.0, 0.5, 1.0) }).collect();
        if let Some(s) = trilaterate(&obs, 1.0, 50) {
            assert!(s.hdop > 4.0, "{}", s.hdop);
        }
    }

    #[test]
    fn too_few_aps_give_nothing() {
        let obs = [TrilatObs { model: model(0.0, 0.0), rss_dbm: -60.0 }; 2];
        assert!(trilaterate(&obs, 1.0, 50).is_none());
    }
}
