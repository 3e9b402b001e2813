//! The covariance side of the error-state Kalman filter, generic over the state dimension so the default
//! layout (15 states) does not pay for the optional ones (24 states). Everything is fixed-size: no allocation
//! after construction.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::state;

/// Largest state dimension (all optional states on).
pub(crate) const N_MAX: usize = state::FULL_LEN;

/// An error-state correction, always `N_MAX` long (entries beyond the active dimension are zero).
pub(crate) type Correction = SVector<f64, N_MAX>;

/// The accumulated transition of one update epoch, as the blocks of (3-4) integrated over the epoch with the
/// time-varying attitude and specific force (see `docs/algorithms/attitude.md`). Identity elsewhere.
#[derive(Clone, Debug)]
pub(crate) struct Transition {
    /// Epoch length, s.
    pub t_s: f64,
    /// d(att)/d(gyro bias) = -integral of C_b^n dt.
    pub att_bg: Matrix3<f64>,
    /// d(att)/d(gyro scale) = -integral of C_b^n diag(w) dt.
    pub att_sg: Matrix3<f64>,
    /// d(vel)/d(att) = integral of [f^n x] dt.
    pub vel_att: Matrix3<f64>,
    /// d(vel)/d(gyro bias).
    pub vel_bg: Matrix3<f64>,
    /// d(vel)/d(gyro scale).
    pub vel_sg: Matrix3<f64>,
    /// d(vel)/d(accel bias) = integral of C_b^n dt.
    pub vel_ba: Matrix3<f64>,
    /// d(vel)/d(accel scale) = integral of C_b^n diag(f) dt.
    pub vel_sa: Matrix3<f64>,
    /// d(pos)/d(att) = double integral of [f^n x].
    pub pos_att: Matrix3<f64>,
    /// Gauss-Markov decay factors over the epoch (3-3).
    pub decay_bg: f64,
    pub decay_ba: f64,
    pub decay_sg: f64,
    pub decay_sa: f64,
}

impl Transition {
    pub fn zero() -> Self {
        let z = Matrix3::zeros();
        Transition {
            t_s: 0.0,
            att_bg: z,
            att_sg: z,
            vel_att: z,
            vel_bg: z,
            vel_sg: z,
            vel_ba: z,
            vel_sa: z,
            pos_att: z,
            decay_bg: 1.0,
            decay_ba: 1.0,
            decay_sg: 1.0,
            decay_sa: 1.0,
        }
    }
}

/// One block of a measurement matrix: the 3x3 `h` multiplies the three states starting at `col`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HBlock {
    pub col: usize,
    pub h: Matrix3<f64>,
}

/// What an update did.
#[derive(Clone, Copy, Debug)]
pub(crate) enum UpdateResult {
    /// Applied; the correction to inject.
    Applied(Correction),
    /// Rejected by the innovation gate.
    Gated,
    /// The innovation covariance was not invertible or not finite (nothing changed).
    Singular,
}

/// Covariance operations the filter needs, independent of the dimension.
pub(crate) trait Covariance: Send + Sync {
    fn dim(&self) -> usize;
    #[cfg(test)]
    fn block(&self, r: usize, c: usize) -> Matrix3<f64>;
    fn diag3(&self, i: usize) -> Vector3<f64>;
    /// Zeroes rows and columns `i..i+3` and sets the diagonal block to `diag(var)`.
    fn reset_block(&mut self, i: usize, var: Vector3<f64>);
    /// `P <- Phi P Phi^T + diag(q)` with `Phi` assembled from `tr` (blocks of absent states are ignored).
    fn propagate(&mut self, tr: &Transition, q: &Correction);
    /// Symmetrises and floors after the epoch's updates (the updates themselves skip it).
    fn finish_epoch(&mut self);
    /// The innovation covariance `H P H^T + R` of a measurement.
    fn innovation_cov(&self, h: &[HBlock], r: &Matrix3<f64>) -> Matrix3<f64>;
    /// A three-dimensional update with innovation `z = H dx + noise(R)`, gated at squared distance `gate2`.
    fn update(&mut self, h: &[HBlock], z: &Vector3<f64>, r: &Matrix3<f64>, gate2: f64) -> UpdateResult;
    /// Starts the magnetic reference error state: `P[ref, :] = M P[att, :]`, `P[ref, ref] = M P_att M^T + r0`.
    fn init_from_attitude(&mut self, dst: usize, m: &Matrix3<f64>, r0: &Matrix3<f64>);
    /// The full matrix, row-major, `dim * dim` (tests and diagnostics).
    fn to_rows(&self) -> Vec<f64>;
}

/// The covariance of an `N`-state layout.
#[derive(Clone, Debug)]
pub(crate) struct Kf<const N: usize> {
    pub p: SMatrix<f64, N, N>,
}

/// `dst += w * src` on contiguous slices (what the column operations below reduce to; it vectorises).
#[inline(always)]
fn axpy(dst: &mut [f64], w: f64, src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += w * s;
    }
}

/// Diagonal floor kept after every update (variances never reach zero or go negative through round-off).
const VAR_FLOOR: f64 = 1e-18;

impl<const N: usize> Kf<N> {
    pub fn new() -> Self {
        Kf { p: SMatrix::zeros() }
    }

    fn symmetrise_and_floor(&mut self) {
        for i in 0..N {
            for j in (i + 1)..N {
                let m = 0.5 * (self.p[(i, j)] + self.p[(j, i)]);
                self.p[(i, j)] = m;
                self.p[(j, i)] = m;
            }
            if self.p[(i, i)] < VAR_FLOOR {
                // Only states that carry variance are floored; inactive ones (exactly zero rows) stay zero.
                let row_active = (0..N).any(|j| self.p[(i, j)] != 0.0);
                if row_active {
                    self.p[(i, i)] = VAR_FLOOR;
                }
            }
        }
    }

    /// `P H^T` (exploiting the block sparsity of H: column axpys on P) and the symmetrised `H P H^T + R`.
    fn pht_and_s(&self, h: &[HBlock], r: &Matrix3<f64>) -> (SMatrix<f64, N, 3>, Matrix3<f64>) {
        let mut pht = SMatrix::<f64, N, 3>::zeros();
        let p = self.p.as_slice();
        {
            let out = pht.as_mut_slice();
            for b in h.iter().filter(|b| b.col + 3 <= N) {
                for row in 0..3 {
                    for c in 0..3 {
                        let w = b.h[(row, c)];
                        if w != 0.0 {
                            let col = (b.col + c) * N;
                            axpy(&mut out[row * N..(row + 1) * N], w, &p[col..col + N]);
                        }
                    }
                }
            }
        }
        let mut s = *r;
        for b in h.iter().filter(|b| b.col + 3 <= N) {
            s += b.h * pht.fixed_view::<3, 3>(b.col, 0);
        }
        (pht, 0.5 * (s + s.transpose()))
    }
}

impl<const N: usize> Covariance for Kf<N> {
    fn dim(&self) -> usize {
        N
    }

    #[cfg(test)]
    fn block(&self, r: usize, c: usize) -> Matrix3<f64> {
        if r + 3 <= N && c + 3 <= N {
            self.p.fixed_view::<3, 3>(r, c).into_owned()
        } else {
            Matrix3::zeros()
        }
    }

    fn diag3(&self, i: usize) -> Vector3<f64> {
        if i + 3 <= N {
            Vector3::new(self.p[(i, i)], self.p[(i + 1, i + 1)], self.p[(i + 2, i + 2)])
        } else {
            Vector3::zeros()
        }
    }

    fn reset_block(&mut self, i: usize, var: Vector3<f64>) {
        if i + 3 > N {
            return;
        }
        for k in i..i + 3 {
            for j in 0..N {
                self.p[(k, j)] = 0.0;
                self.p[(j, k)] = 0.0;
            }
        }
        for k in 0..3 {
            self.p[(i + k, i + k)] = var[k];
        }
    }

    fn propagate(&mut self, tr: &Transition, q: &Correction) {
        use state::*;
        // Phi = I + E with E a handful of 3x3 blocks, so Phi P Phi^T is computed with column operations only:
        // B = P Phi^T (columns of P combined), then Phi P Phi^T = (Phi B) = (B^T Phi^T)^T with B^T = Phi P,
        // so the same column step applied to B^T gives the result (transposed, which for a symmetric result
        // is itself). About a third of the work of two dense products, and no allocation.
        let id = Matrix3::identity();
        let pos_vel = id * tr.t_s;
        let d_bg = id * (tr.decay_bg - 1.0);
        let d_ba = id * (tr.decay_ba - 1.0);
        let d_sg = id * (tr.decay_sg - 1.0);
        let d_sa = id * (tr.decay_sa - 1.0);
        let blocks: [(usize, usize, &Matrix3<f64>); 13] = [
            (ATT, GYRO_BIAS, &tr.att_bg),
            (VEL, ATT, &tr.vel_att),
            (VEL, GYRO_BIAS, &tr.vel_bg),
            (POS, VEL, &pos_vel),
            (POS, ATT, &tr.pos_att),
            (GYRO_BIAS, GYRO_BIAS, &d_bg),
            (ATT, GYRO_SCALE, &tr.att_sg),
            (VEL, GYRO_SCALE, &tr.vel_sg),
            (VEL, ACCEL_BIAS, &tr.vel_ba),
            (VEL, ACCEL_SCALE, &tr.vel_sa),
            (ACCEL_BIAS, ACCEL_BIAS, &d_ba),
            (GYRO_SCALE, GYRO_SCALE, &d_sg),
            (ACCEL_SCALE, ACCEL_SCALE, &d_sa),
        ];
        let times_phi_t = |src: &SMatrix<f64, N, N>| {
            let mut out = *src;
            let (o, si) = (out.as_mut_slice(), src.as_slice());
            for &(r, c, m) in blocks.iter().filter(|(r, c, _)| r + 3 <= N && c + 3 <= N) {
                for i in 0..3 {
                    for k in 0..3 {
                        let w = m[(i, k)];
                        if w != 0.0 {
                            let (dc, sc) = ((r + i) * N, (c + k) * N);
                            axpy(&mut o[dc..dc + N], w, &si[sc..sc + N]);
                        }
                    }
                }
            }
            out
        };
        let b = times_phi_t(&self.p);
        self.p = times_phi_t(&b.transpose());
        for i in 0..N {
            self.p[(i, i)] += q[i];
        }
        self.symmetrise_and_floor();
    }

    fn finish_epoch(&mut self) {
        self.symmetrise_and_floor();
    }

    fn innovation_cov(&self, h: &[HBlock], r: &Matrix3<f64>) -> Matrix3<f64> {
        let (_, s) = self.pht_and_s(h, r);
        s
    }

    fn update(&mut self, h: &[HBlock], z: &Vector3<f64>, r: &Matrix3<f64>, gate2: f64) -> UpdateResult {
        let (pht, s) = self.pht_and_s(h, r);
        let Some(s_inv) = s.try_inverse() else {
            return UpdateResult::Singular;
        };
        let d2 = (z.transpose() * s_inv * z)[(0, 0)];
        if !d2.is_finite() {
            return UpdateResult::Singular;
        }
        if d2 > gate2 {
            return UpdateResult::Gated;
        }
        let k = pht * s_inv;
        let dx = k * z;
        if dx.iter().any(|v| !v.is_finite()) {
            return UpdateResult::Singular;
        }
        // P <- P - K (P H^T)^T as column axpys (the cheap form of the update; the docs say why it is enough).
        // Round-off asymmetry is removed once per epoch (`finish_epoch`); diagonals are held at the floor.
        let (ks, ps) = (k.as_slice(), pht.as_slice());
        let (k0, k1, k2) = (&ks[..N], &ks[N..2 * N], &ks[2 * N..3 * N]);
        let pm = self.p.as_mut_slice();
        for j in 0..N {
            let (a0, a1, a2) = (ps[j], ps[N + j], ps[2 * N + j]);
            let col = &mut pm[j * N..(j + 1) * N];
            for i in 0..N {
                col[i] -= a0 * k0[i] + a1 * k1[i] + a2 * k2[i];
            }
            if col[j] < VAR_FLOOR && col[j] != 0.0 {
                col[j] = VAR_FLOOR;
            }
        }
        let mut out = Correction::zeros();
        out.fixed_rows_mut::<N>(0).copy_from(&dx);
        UpdateResult::Applied(out)
    }

    fn init_from_attitude(&mut self, dst: usize, m: &Matrix3<f64>, r0: &Matrix3<f64>) {
        use state::ATT;
        if dst + 3 > N {
            return;
        }
        self.reset_block(dst, Vector3::zeros());
        let rows = m * self.p.fixed_view::<3, N>(ATT, 0);
        self.p.fixed_view_mut::<3, N>(dst, 0).copy_from(&rows);
        self.p.fixed_view_mut::<N, 3>(0, dst).copy_from(&rows.transpose());
        let att = self.p.fixed_view::<3, 3>(ATT, ATT).into_owned();
        let rr = m * att * m.transpose() + r0;
        self.p.fixed_view_mut::<3, 3>(dst, dst).copy_from(&rr);
        self.symmetrise_and_floor();
    }

    fn to_rows(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(N * N);
        for i in 0..N {
            for j in 0..N {
                v.push(self.p[(i, j)]);
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_like_update_matches_the_textbook_formula() {
        let mut kf = Kf::<15>::new();
        kf.reset_block(state::GYRO_BIAS, Vector3::new(4.0, 4.0, 4.0));
        let z = Vector3::new(1.0, 0.0, -2.0);
        let r = Matrix3::identity();
        let UpdateResult::Applied(dx) =
            kf.update(&[HBlock { col: state::GYRO_BIAS, h: Matrix3::identity() }], &z, &r, f64::INFINITY)
        else {
            panic!("update not applied");
        };
        // K = 4 / (4 + 1) = 0.8; posterior variance 0.8.
        assert!((dx[state::GYRO_BIAS] - 0.8).abs() < 1e-12);
        assert!((dx[state::GYRO_BIAS + 2] + 1.6).abs() < 1e-12);
        assert!((kf.diag3(state::GYRO_BIAS)[1] - 0.8).abs() < 1e-12);
        // States without variance are untouched.
        assert_eq!(kf.diag3(state::ATT), Vector3::zeros());
    }

    #[test]
    fn gate_rejects_far_innovations() {
        let mut kf = Kf::<15>::new();
        kf.reset_block(state::ATT, Vector3::new(1e-4, 1e-4, 1e-4));
        let r = Matrix3::identity() * 1e-4;
        let h = [HBlock { col: state::ATT, h: Matrix3::identity() }];
        assert!(matches!(kf.update(&h, &Vector3::new(1.0, 0.0, 0.0), &r, 25.0), UpdateResult::Gated));
        assert!(matches!(kf.update(&h, &Vector3::new(0.01, 0.0, 0.0), &r, 25.0), UpdateResult::Applied(_)));
    }

    #[test]
    fn propagation_couples_attitude_to_bias() {
        let mut kf = Kf::<15>::new();
        kf.reset_block(state::GYRO_BIAS, Vector3::new(1.0, 1.0, 1.0));
        let mut tr = Transition::zero();
        tr.t_s = 2.0;
        tr.att_bg = -Matrix3::identity() * 2.0;
        kf.propagate(&tr, &Correction::zeros());
        // Attitude variance = 4 * bias variance; correlation -2.
        assert!((kf.diag3(state::ATT)[0] - 4.0).abs() < 1e-12);
        assert!((kf.block(state::ATT, state::GYRO_BIAS)[(0, 0)] + 2.0).abs() < 1e-12);
    }
}
