//! The streaming attitude filter: gyro mechanization sample by sample, covariance propagation and every update
//! of 3.3.3 once per update epoch.

use nalgebra::{Matrix3, Vector3};

use super::align::Alignment;
use super::config::{AccelBandMode, AttitudeConfig, GyroBiasPrior, GyroBiasPriorMode, MAX_WINDOW_EPOCHS};
use super::detect::{accel_band, AccelBand, EpochSums, QsmfStart, QuasiStatic};
use super::kf::{Correction, Covariance, HBlock, Kf, Transition, UpdateResult};
use super::{flags, state};
use crate::error::Result;
use crate::frames::{self, quat_exp, skew, Quat, UP};
use crate::units::{deg_to_rad, wrap_pi};

/// Counts of what one input stream delivered and what the filter did with it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamStats {
    /// Samples pushed.
    pub samples: u64,
    /// Samples used (integrated or accumulated).
    pub used: u64,
    /// Intervals longer than `attitude.max_gap_s`.
    pub gaps: u64,
    /// Total time inside those gaps, s.
    pub gap_s: f64,
    /// Samples with the same time as the previous one (dropped).
    pub repeated: u64,
    /// Samples older than the previous one (dropped).
    pub backwards: u64,
    /// Samples at or beyond the saturation level.
    pub saturated: u64,
    /// Samples with a non-finite time or value (dropped).
    pub non_finite: u64,
}

/// How many update epochs applied (or rejected) each update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UpdateCounts {
    pub pseudo_position: u64,
    pub pseudo_velocity: u64,
    pub accel: u64,
    pub mag: u64,
    pub normal_vector: u64,
    pub quasi_static: u64,
}

/// Why quasi-static magnetic-field periods ended (a gap ends one too, counted in the stream stats).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QsmfEnds {
    /// The magnitude left the reference magnitude by more than `qsmf_max_drift_ut`.
    pub drift: u64,
    /// The direction left the reference by more than `qsmf_max_direction_deg`.
    pub direction: u64,
    /// The average innovation over about one window failed the gate (a slowly turning field).
    pub persistent: u64,
    /// One epoch's innovation failed the gate.
    pub gated: u64,
}

/// Everything the filter observed about its input and its own behaviour (data, not log lines).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttitudeDiagnostics {
    pub gyro: StreamStats,
    pub accel: StreamStats,
    pub mag: StreamStats,
    /// Time at which the initial alignment finished, s (None: never aligned).
    pub aligned_at_s: Option<f64>,
    /// Whether the alignment used the magnetometer (heading referenced to the local field) or not (heading 0 at
    /// the start).
    pub alignment_used_mag: bool,
    /// The gyro bias prior of the run.
    pub gyro_bias_prior: GyroBiasPrior,
    /// Update epochs run.
    pub epochs: u64,
    /// Updates applied, per kind.
    pub applied: UpdateCounts,
    /// Updates rejected by the innovation gate, per kind.
    pub gated: UpdateCounts,
    /// Epochs whose accelerometer fell in the high band of (3-9) (not used).
    pub accel_high_epochs: u64,
    /// Quasi-static magnetic-field periods started.
    pub qsmf_periods: u64,
    /// Time inside QSMF periods, s.
    pub qsmf_s: f64,
    /// Why QSMF periods ended.
    pub qsmf_ends: QsmfEnds,
    /// Time inside QSMF periods while quasi-static, s.
    pub qsmf_still_s: f64,
    /// Time detected quasi-static, s.
    pub quasi_static_s: f64,
    /// Times the mechanized velocity was reset (beyond `max_pseudo_velocity_mps`, or after a gap).
    pub velocity_resets: u64,
    /// Times the pseudo-position anchor moved.
    pub anchor_moves: u64,
    /// Updates skipped because the innovation covariance was singular or not finite.
    pub singular_updates: u64,
}

impl AttitudeDiagnostics {
    /// True when the recording had magnetometer samples at all.
    pub fn magnetometer_present(&self) -> bool {
        self.mag.samples > 0
    }

    /// True when at least one magnetometer update ran (otherwise the heading is gyro-only after alignment).
    pub fn magnetometer_used(&self) -> bool {
        self.applied.mag > 0
    }
}

/// The filter's estimate at its latest gyro sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeState {
    /// Time of the latest gyro sample, s.
    pub t_s: f64,
    /// Whether the initial alignment has finished (before it the other fields are placeholders).
    pub aligned: bool,
    /// `q_nav_device`, `[w, x, y, z]`, ENU navigation frame, Android device frame.
    pub q_nav_device: [f64; 4],
    /// Heading of the device's forward direction, clockwise from north, rad (see `frames`).
    pub heading_rad: f64,
    /// Gyro bias estimate, rad/s, device frame.
    pub gyro_bias_rps: [f64; 3],
    /// Its standard deviation, rad/s.
    pub gyro_bias_std_rps: [f64; 3],
    /// Bit set of [`flags`] for the latest update epoch.
    pub flags: u32,
    /// The heading of the device's forward direction as the bias-corrected gyro alone turned it since the
    /// alignment, rad, unwrapped (continuous across +-pi): `heading_rad` minus every correction the updates
    /// made about the up axis. The updates still correct the tilt and the bias it uses, but a disturbed
    /// magnetometer update cannot turn it. Being the heading of a direction fixed in the device (not an
    /// integral of the vertical rate), hand sway at the step frequency (coning) does not make it drift. PDR
    /// takes the walking heading from it (`docs/algorithms/pdr.md`).
    pub gyro_heading_rad: f64,
}

/// Parameters in SI units, derived once from the configuration.
#[derive(Clone, Debug)]
struct Params {
    dt_epoch_s: f64,
    max_gap_s: f64,
    gap_rate_rps: f64,
    gyro_sat_rps: f64,
    accel_sat_mps2: f64,
    gyro_psd: f64,
    motion_ratio: f64,
    timing_s: f64,
    accel_psd: f64,
    bg_var0: f64,
    bg_q: f64,
    bg_tau_s: f64,
    ba_var0: f64,
    ba_q: f64,
    ba_tau_s: f64,
    sg_var0: f64,
    sg_q: f64,
    sg_tau_s: f64,
    sa_var0: f64,
    sa_q: f64,
    sa_tau_s: f64,
    tilt_var0: f64,
    heading_var0: f64,
    use_bg: bool,
    use_ba: bool,
    use_sg: bool,
    use_sa: bool,
    use_pv: bool,
    pv_static_psd: f64,
    pv_moving_psd: f64,
    /// Velocity variance after a reset (alignment, too fast a mechanization): the walker's speed is known to
    /// within the same `pseudo_velocity_moving_mps`, now as a plain standard deviation, (m/s)^2.
    v_reset_var_m2ps2: f64,
    pv_max_mps: f64,
    use_pp: bool,
    pp_psd: f64,
    pp_max_m: f64,
    use_accel: bool,
    accel_psd_band: f64,
    band1: f64,
    band2: f64,
    band_scale: f64,
    band_vector: bool,
    use_mag: bool,
    mag_psd: f64,
    qsmf_drift_ut: f64,
    qsmf_dir_rad: f64,
    qsmf_window_s: f64,
    mref_walk_psd: f64,
    mag_delay_s: f64,
    mref_walk_static_psd: f64,
    mref_static_after_s: f64,
    use_normal: bool,
    use_qs: bool,
    qs_psd: f64,
    gate2: f64,
}

impl Params {
    fn new(c: &AttitudeConfig, prior: GyroBiasPrior) -> Self {
        let bias0_dps = match prior {
            GyroBiasPrior::Raw => c.gyro_bias_initial_dps,
            GyroBiasPrior::OsCalibrated => c.gyro_bias_initial_os_calibrated_dps,
        };
        let d = deg_to_rad;
        let gm_q = |sigma: f64, tau: f64| 2.0 * sigma * sigma / tau;
        Params {
            dt_epoch_s: c.update_interval_s,
            max_gap_s: c.max_gap_s,
            gap_rate_rps: d(c.gap_rotation_dps),
            gyro_sat_rps: d(c.gyro_saturation_dps),
            accel_sat_mps2: c.accel_saturation_mps2,
            gyro_psd: d(c.gyro_noise_density_dps).powi(2),
            motion_ratio: c.gyro_motion_noise_ratio,

            timing_s: c.sensor_timing_s,
            accel_psd: c.accel_noise_density_mps2.powi(2),
            bg_var0: d(bias0_dps).powi(2),
            bg_q: gm_q(d(c.gyro_bias_instability_dps), c.gyro_bias_tau_s),
            bg_tau_s: c.gyro_bias_tau_s,
            ba_var0: c.accel_bias_initial_mps2.powi(2),
            ba_q: gm_q(c.accel_bias_instability_mps2, c.accel_bias_tau_s),
            ba_tau_s: c.accel_bias_tau_s,
            sg_var0: c.gyro_scale_initial_ratio.powi(2),
            sg_q: gm_q(c.gyro_scale_instability_ratio, c.gyro_scale_tau_s),
            sg_tau_s: c.gyro_scale_tau_s,
            sa_var0: c.accel_scale_initial_ratio.powi(2),
            sa_q: gm_q(c.accel_scale_instability_ratio, c.accel_scale_tau_s),
            sa_tau_s: c.accel_scale_tau_s,
            tilt_var0: d(c.initial_tilt_deg).powi(2),
            heading_var0: d(c.initial_heading_deg).powi(2),
            use_bg: c.use_gyro_bias,
            use_ba: c.use_accel_bias,
            use_sg: c.use_gyro_scale,
            use_sa: c.use_accel_scale,
            use_pv: c.use_pseudo_velocity,
            pv_static_psd: c.pseudo_velocity_static_mps.powi(2),
            pv_moving_psd: c.pseudo_velocity_moving_mps.powi(2),
            v_reset_var_m2ps2: c.pseudo_velocity_moving_mps.powi(2),
            pv_max_mps: c.max_pseudo_velocity_mps,
            use_pp: c.use_pseudo_position,
            pp_psd: c.pseudo_position_m.powi(2),
            pp_max_m: c.max_pseudo_position_change_m,
            use_accel: c.use_accel,
            accel_psd_band: c.accel_sigma_mps2.powi(2),
            band1: c.accel_band1_mps2,
            band2: c.accel_band2_mps2,
            band_scale: c.accel_band2_scale_ratio,
            band_vector: c.accel_band_mode == AccelBandMode::Vector,
            use_mag: c.use_mag,
            mag_psd: c.mag_sigma_ut.powi(2),
            qsmf_drift_ut: c.qsmf_max_drift_ut,
            qsmf_dir_rad: d(c.qsmf_max_direction_deg),
            qsmf_window_s: c.qsmf_window_s,
            mref_walk_psd: c.qsmf_reference_walk_ut.powi(2),
            mag_delay_s: c.mag_delay_s,
            mref_walk_static_psd: c.qsmf_reference_walk_static_ut.powi(2),
            mref_static_after_s: c.qsmf_static_after_s,
            use_normal: c.use_normal_vector,
            use_qs: c.use_quasi_static,
            qs_psd: d(c.quasi_static_sigma_dps).powi(2),
            gate2: c.innovation_gate_sigma.powi(2),
        }
    }

    fn optional_states(&self) -> bool {
        self.use_ba || self.use_sg || self.use_sa
    }
}

/// A quasi-static magnetic-field period: its reference field in the navigation frame (3-10).
#[derive(Clone, Copy, Debug)]
struct QsmfPeriod {
    /// The reference field, corrected by the filter as the period goes on.
    m_ref_ut: Vector3<f64>,
    /// The reference as first taken: the linearisation point of the measurement matrices for the whole
    /// period. Keeping it fixed keeps a joint rotation of the heading and the reference exactly unobservable
    /// (the absolute heading is not observed by a relative reference), so no heading information leaks in
    /// through a changing linearisation.
    m_lin_ut: Vector3<f64>,
    ref_norm_ut: f64,
    /// Exponential average of the innovations over about one QSMF window: a field that turns slowly is
    /// followed by the filter epoch by epoch, each innovation staying small, but their average does not
    /// vanish (the "direction change" test of the period).
    innov_avg: Vector3<f64>,
}

/// What has been accumulated since the last update epoch.
#[derive(Clone, Debug)]
struct EpochAcc {
    start_t_s: f64,
    tr: Transition,
    /// Running integral of C dt (= -tr.att_bg), needed inside the velocity coupling.
    u: Matrix3<f64>,
    /// Running integral of C diag(w) dt.
    ug: Matrix3<f64>,
    /// Velocity process noise accumulated over the accelerometer intervals.
    q_vel: f64,
    /// Extra attitude variance from gaps and saturation.
    q_att_extra: f64,
    /// Angle turned in the epoch (sum of |rate| dt), rad.
    turned_rad: f64,
    /// Sums of the specific force and the field in the navigation frame, and of C (for accelerometer-error
    /// columns of H).
    f_nav_sum: Vector3<f64>,
    c_sum: Matrix3<f64>,
    cf_sum: Matrix3<f64>,
    n_f: u32,
    m_nav_sum: Vector3<f64>,
    n_m: u32,
    accel_bad: bool,
    sums: EpochSums,
    gap: bool,
}

impl EpochAcc {
    fn new(t_s: f64) -> Self {
        let mut sums = EpochSums::default();
        sums.clear();
        EpochAcc {
            start_t_s: t_s,
            tr: Transition::zero(),
            u: Matrix3::zeros(),
            ug: Matrix3::zeros(),
            q_vel: 0.0,
            q_att_extra: 0.0,
            turned_rad: 0.0,
            f_nav_sum: Vector3::zeros(),
            c_sum: Matrix3::zeros(),
            cf_sum: Matrix3::zeros(),
            n_f: 0,
            m_nav_sum: Vector3::zeros(),
            n_m: 0,
            accel_bad: false,
            sums,
            gap: false,
        }
    }
}

/// The state of a running (aligned) filter.
struct Running {
    q: Quat,
    bg: Vector3<f64>,
    ba: Vector3<f64>,
    sg: Vector3<f64>,
    sa: Vector3<f64>,
    v: Vector3<f64>,
    r: Vector3<f64>,
    anchor: Vector3<f64>,
    g_mps2: f64,
    qsmf: Option<QsmfPeriod>,
    kf: Box<dyn Covariance>,
    /// Bias-corrected rate of the latest gyro interval, for extrapolating to accelerometer and magnetometer
    /// sample times.
    rate: Vector3<f64>,
    acc: EpochAcc,
    qs: QuasiStatic,
    qs_queue: DelayQueue,
    qsmf_start: QsmfStart,
    flags: u32,
    /// `heading_rad` of the attitude at the end of the last epoch, unwrapped, and wrapped.
    heading_unwrapped_rad: f64,
    heading_last_rad: f64,
    /// Sum of the heading changes the updates' corrections made about the up axis since the alignment, rad.
    heading_corrections_rad: f64,
    /// How long the device has been quasi-static without a break, s.
    still_s: f64,
}

/// Quasi-static epochs waiting for their confirmation (a fixed ring: no allocation).
struct DelayQueue {
    buf: [(Vector3<f64>, f64); MAX_WINDOW_EPOCHS],
    head: usize,
    len: usize,
    delay: usize,
}

impl DelayQueue {
    fn new(delay: usize) -> Self {
        DelayQueue {
            buf: [(Vector3::zeros(), 0.0); MAX_WINDOW_EPOCHS],
            head: 0,
            len: 0,
            delay: delay.min(MAX_WINDOW_EPOCHS - 1),
        }
    }

    fn push(&mut self, w: Vector3<f64>, t: f64) {
        let i = (self.head + self.len) % MAX_WINDOW_EPOCHS;
        self.buf[i] = (w, t);
        self.len += 1;
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    /// The oldest epoch once `delay` quasi-static epochs have followed it.
    fn pop_confirmed(&mut self) -> Option<(Vector3<f64>, f64)> {
        if self.len > self.delay {
            let out = self.buf[self.head];
            self.head = (self.head + 1) % MAX_WINDOW_EPOCHS;
            self.len -= 1;
            Some(out)
        } else {
            None
        }
    }
}

enum Phase {
    Aligning(Box<Alignment>),
    Running(Box<Running>),
}

/// Streaming attitude filter with autonomous gyro calibration (thesis chapter 3).
///
/// Push each sensor stream as it arrives (`push_gyro`, `push_accel`, `push_mag`), in time order within each
/// stream; the gyro drives the mechanization and the epochs, the accelerometer and magnetometer feed the
/// updates with their latest values. [`AttitudeFilter::state`] is the estimate at the latest gyro sample.
/// Nothing allocates after construction.
pub struct AttitudeFilter {
    p: Params,
    phase: Phase,
    last_gyro: Option<(f64, Vector3<f64>)>,
    last_accel_t: Option<f64>,
    last_mag_t: Option<f64>,
    diag: AttitudeDiagnostics,
    cfg: AttitudeConfig,
}

/// Outcome of the timing checks of one sample.
enum Timing {
    First,
    Ok(f64),
    Gap(f64),
    Drop,
}

fn check_time(stats: &mut StreamStats, last: Option<f64>, t: f64, max_gap: f64) -> Timing {
    match last {
        None => Timing::First,
        Some(prev) => {
            let dt = t - prev;
            if dt < 0.0 {
                stats.backwards += 1;
                Timing::Drop
            } else if dt == 0.0 {
                stats.repeated += 1;
                Timing::Drop
            } else if dt > max_gap {
                stats.gaps += 1;
                stats.gap_s += dt;
                Timing::Gap(dt)
            } else {
                Timing::Ok(dt)
            }
        }
    }
}

fn saturated(v: &Vector3<f64>, level: f64) -> bool {
    v.iter().any(|c| c.abs() >= level)
}

impl AttitudeFilter {
    /// A filter for `cfg` (validated first). With `gyro_bias_prior_mode = "auto"` a streaming filter cannot
    /// know where its gyro samples come from and takes the raw prior; use [`AttitudeFilter::with_bias_prior`]
    /// for a gyro the OS already calibrated.
    pub fn new(cfg: &AttitudeConfig) -> Result<Self> {
        let prior = match cfg.gyro_bias_prior_mode {
            GyroBiasPriorMode::Auto | GyroBiasPriorMode::Raw => GyroBiasPrior::Raw,
            GyroBiasPriorMode::OsCalibrated => GyroBiasPrior::OsCalibrated,
        };
        Self::with_bias_prior(cfg, prior)
    }

    /// A filter for `cfg` whose gyro bias starts with the given prior (overriding
    /// `attitude.gyro_bias_prior_mode`).
    pub fn with_bias_prior(cfg: &AttitudeConfig, prior: GyroBiasPrior) -> Result<Self> {
        cfg.validate()?;
        Ok(AttitudeFilter {
            p: Params::new(cfg, prior),
            phase: Phase::Aligning(Box::new(Alignment::new(cfg.alignment_window_s))),
            last_gyro: None,
            last_accel_t: None,
            last_mag_t: None,
            diag: AttitudeDiagnostics { gyro_bias_prior: prior, ..Default::default() },
            cfg: cfg.clone(),
        })
    }

    /// The configuration the filter runs with.
    pub fn config(&self) -> &AttitudeConfig {
        &self.cfg
    }

    /// Whether the initial alignment has finished.
    pub fn is_aligned(&self) -> bool {
        matches!(self.phase, Phase::Running(_))
    }

    /// The [`flags`] of the latest update epoch (0 before the alignment).
    pub fn last_flags(&self) -> u32 {
        match &self.phase {
            Phase::Running(run) => run.flags,
            Phase::Aligning(_) => 0,
        }
    }

    /// Diagnostics so far.
    pub fn diagnostics(&self) -> &AttitudeDiagnostics {
        &self.diag
    }

    /// The error-state covariance, row-major, with its dimension (15, or 24 with optional states).
    pub fn covariance(&self) -> Option<(usize, Vec<f64>)> {
        match &self.phase {
            Phase::Running(run) => Some((run.kf.dim(), run.kf.to_rows())),
            Phase::Aligning(_) => None,
        }
    }

    /// The estimate at the latest gyro sample.
    pub fn state(&self) -> AttitudeState {
        let t_s = self.last_gyro.map(|g| g.0).unwrap_or(0.0);
        match &self.phase {
            Phase::Aligning(_) => AttitudeState {
                t_s,
                aligned: false,
                q_nav_device: [1.0, 0.0, 0.0, 0.0],
                heading_rad: 0.0,
                gyro_bias_rps: [0.0; 3],
                gyro_bias_std_rps: [0.0; 3],
                flags: 0,
                gyro_heading_rad: 0.0,
            },
            Phase::Running(run) => {
                let var = run.kf.diag3(state::GYRO_BIAS);
                AttitudeState {
                    t_s,
                    aligned: true,
                    q_nav_device: frames::quat_to_wxyz(&run.q),
                    heading_rad: frames::heading_rad(&run.q),
                    gyro_bias_rps: run.bg.into(),
                    gyro_bias_std_rps: [var[0].max(0.0).sqrt(), var[1].max(0.0).sqrt(), var[2].max(0.0).sqrt()],
                    flags: run.flags,
                    gyro_heading_rad: run.gyro_heading_rad(),
                }
            }
        }
    }

    /// One gyroscope sample: time (s) and angular rate (rad/s, device frame).
    pub fn push_gyro(&mut self, t_s: f64, w_rps: [f64; 3]) {
        self.diag.gyro.samples += 1;
        let w = Vector3::from(w_rps);
        if !t_s.is_finite() || w.iter().any(|c| !c.is_finite()) {
            self.diag.gyro.non_finite += 1;
            return;
        }
        let timing = check_time(&mut self.diag.gyro, self.last_gyro.map(|g| g.0), t_s, self.p.max_gap_s);
        if matches!(timing, Timing::Drop) {
            return;
        }
        let sat = saturated(&w, self.p.gyro_sat_rps);
        if sat {
            self.diag.gyro.saturated += 1;
        }
        self.diag.gyro.used += 1;
        let prev = self.last_gyro.replace((t_s, w));
        let p = &self.p;
        match &mut self.phase {
            Phase::Aligning(al) => {
                match timing {
                    Timing::Ok(dt) => al.gyro(t_s, &(0.5 * (prev.map(|g| g.1).unwrap_or(w) + w)), dt),
                    // A gap or saturation during alignment: start the window again.
                    Timing::Gap(_) => al.restart(t_s),
                    Timing::First => al.gyro(t_s, &w, 0.0),
                    Timing::Drop => {}
                }
                if sat {
                    al.restart(t_s);
                }
                if let Some(done) = al.finished(t_s) {
                    self.diag.aligned_at_s = Some(t_s);
                    self.diag.alignment_used_mag = done.used_mag;
                    self.phase = Phase::Running(Box::new(Running::new(p, &self.cfg, done.q, done.g_mps2, t_s)));
                }
            }
            Phase::Running(run) => {
                match timing {
                    Timing::Ok(dt) => {
                        let w_mid = 0.5 * (prev.map(|g| g.1).unwrap_or(w) + w);
                        run.mechanize(p, &w_mid, &w, dt);
                        if sat {
                            run.acc.q_att_extra += (p.gap_rate_rps * dt).powi(2);
                            run.acc.sums.disturbed = true;
                        }
                    }
                    Timing::Gap(dt) => {
                        // The rotation during the gap is unknown: widen the attitude, drop what depends on
                        // continuity (velocity, the magnetic period, the detector windows).
                        run.acc.q_att_extra += (p.gap_rate_rps * dt).powi(2);
                        run.acc.sums.disturbed = true;
                        run.acc.gap = true;
                        run.end_qsmf();
                        run.reset_velocity(p, &mut self.diag);
                    }
                    Timing::First | Timing::Drop => {}
                }
                if t_s - run.acc.start_t_s >= p.dt_epoch_s {
                    run.epoch(p, t_s, &mut self.diag);
                }
            }
        }
    }

    /// One accelerometer sample: time (s) and specific force (m/s^2, device frame).
    pub fn push_accel(&mut self, t_s: f64, f_mps2: [f64; 3]) {
        self.diag.accel.samples += 1;
        let f = Vector3::from(f_mps2);
        if !t_s.is_finite() || f.iter().any(|c| !c.is_finite()) {
            self.diag.accel.non_finite += 1;
            return;
        }
        let timing = check_time(&mut self.diag.accel, self.last_accel_t, t_s, self.p.max_gap_s);
        if matches!(timing, Timing::Drop) {
            return;
        }
        self.last_accel_t = Some(t_s);
        let sat = saturated(&f, self.p.accel_sat_mps2);
        if sat {
            self.diag.accel.saturated += 1;
        }
        self.diag.accel.used += 1;
        let t_gyro = self.last_gyro.map(|g| g.0);
        let p = &self.p;
        match &mut self.phase {
            Phase::Aligning(al) => {
                if sat {
                    al.restart(t_gyro.unwrap_or(t_s));
                } else {
                    al.accel(&f);
                }
            }
            Phase::Running(run) => {
                let dt = match timing {
                    Timing::Ok(dt) => Some(dt),
                    Timing::Gap(_) => {
                        run.reset_velocity(p, &mut self.diag);
                        None
                    }
                    _ => None,
                };
                if sat {
                    run.acc.accel_bad = true;
                    run.acc.sums.disturbed = true;
                    return;
                }
                run.accel(p, t_s, t_gyro.unwrap_or(t_s), &f, dt);
            }
        }
    }

    /// One magnetometer sample: time (s) and field (uT, device frame).
    pub fn push_mag(&mut self, t_s: f64, m_ut: [f64; 3]) {
        self.diag.mag.samples += 1;
        let m = Vector3::from(m_ut);
        if !t_s.is_finite() || m.iter().any(|c| !c.is_finite()) {
            self.diag.mag.non_finite += 1;
            return;
        }
        let timing = check_time(&mut self.diag.mag, self.last_mag_t, t_s, self.p.max_gap_s);
        if matches!(timing, Timing::Drop) {
            return;
        }
        self.last_mag_t = Some(t_s);
        self.diag.mag.used += 1;
        let t_gyro = self.last_gyro.map(|g| g.0);
        match &mut self.phase {
            Phase::Aligning(al) => al.mag(&m),
            Phase::Running(run) => {
                if matches!(timing, Timing::Gap(_)) {
                    run.end_qsmf();
                    run.acc.sums.disturbed = true;
                }
                run.mag(t_s - self.p.mag_delay_s, t_gyro.unwrap_or(t_s), &m);
            }
        }
    }
}

impl Running {
    fn new(p: &Params, cfg: &AttitudeConfig, q: Quat, g_mps2: f64, t_s: f64) -> Self {
        let mut kf: Box<dyn Covariance> = if p.optional_states() {
            Box::new(Kf::<{ state::FULL_LEN }>::new())
        } else {
            Box::new(Kf::<{ state::CORE_LEN }>::new())
        };
        kf.reset_block(state::ATT, Vector3::new(p.tilt_var0, p.tilt_var0, p.heading_var0));
        if p.use_bg {
            kf.reset_block(state::GYRO_BIAS, Vector3::repeat(p.bg_var0));
        }
        kf.reset_block(state::VEL, Vector3::repeat(p.v_reset_var_m2ps2));
        kf.reset_block(state::POS, Vector3::repeat(p.pp_psd));
        if p.use_ba {
            kf.reset_block(state::ACCEL_BIAS, Vector3::repeat(p.ba_var0));
        }
        if p.use_sg {
            kf.reset_block(state::GYRO_SCALE, Vector3::repeat(p.sg_var0));
        }
        if p.use_sa {
            kf.reset_block(state::ACCEL_SCALE, Vector3::repeat(p.sa_var0));
        }
        Running {
            q,
            bg: Vector3::zeros(),
            ba: Vector3::zeros(),
            sg: Vector3::zeros(),
            sa: Vector3::zeros(),
            v: Vector3::zeros(),
            r: Vector3::zeros(),
            anchor: Vector3::zeros(),
            g_mps2,
            qsmf: None,
            kf,
            rate: Vector3::zeros(),
            acc: EpochAcc::new(t_s),
            qs: QuasiStatic::new(cfg),
            qs_queue: DelayQueue::new((cfg.quasi_static_confirm_s / cfg.update_interval_s).round() as usize),
            qsmf_start: QsmfStart::new(cfg),
            flags: 0,
            heading_unwrapped_rad: frames::heading_rad(&q),
            heading_last_rad: frames::heading_rad(&q),
            heading_corrections_rad: 0.0,
            still_s: 0.0,
        }
    }

    /// The attitude's heading, unwrapped, without the corrections the updates made about the up axis: what
    /// the bias-corrected gyro alone turned the device's forward direction by (see
    /// [`AttitudeState::gyro_heading_rad`]).
    fn gyro_heading_rad(&self) -> f64 {
        let h = frames::heading_rad(&self.q);
        self.heading_unwrapped_rad + wrap_pi(h - self.heading_last_rad) - self.heading_corrections_rad
    }

    /// The corrected angular rate: `(w - b) (1 - s)` to first order in the scale error (3-2).
    #[inline]
    fn corrected_rate(&self, w: &Vector3<f64>) -> Vector3<f64> {
        (w - self.bg).component_mul(&(Vector3::repeat(1.0) - self.sg))
    }

    /// Attitude mechanization over one gyro interval, and the transition blocks of (3-4) that go with it.
    #[inline]
    fn mechanize(&mut self, p: &Params, w_mid: &Vector3<f64>, w_raw: &Vector3<f64>, dt: f64) {
        let c = self.q.to_rotation_matrix().into_inner();
        self.acc.u += c * dt;
        if p.use_sg {
            self.acc.ug += c * Matrix3::from_diagonal(w_mid) * dt;
        }
        self.acc.tr.t_s += dt;
        let rate = self.corrected_rate(w_mid);
        self.q *= quat_exp(&(rate * dt));
        self.q.renormalize_fast();
        self.acc.turned_rad += rate.norm() * dt;
        self.rate = rate;
        self.acc.sums.add_gyro(w_raw);
    }

    /// The attitude at `t_s`, extrapolated from the latest gyro sample at `t_gyro_s` with the latest rate.
    #[inline]
    fn attitude_at(&self, t_s: f64, t_gyro_s: f64) -> Quat {
        let dt = t_s - t_gyro_s;
        if dt.abs() < 1e-6 || dt.abs() > 0.1 {
            self.q
        } else {
            self.q * quat_exp(&(self.rate * dt))
        }
    }

    fn accel(&mut self, p: &Params, t_s: f64, t_gyro_s: f64, f: &Vector3<f64>, dt: Option<f64>) {
        let fc = (f - self.ba).component_mul(&(Vector3::repeat(1.0) - self.sa));
        let c = self.attitude_at(t_s, t_gyro_s).to_rotation_matrix().into_inner();
        let f_n = c * fc;
        if let Some(dt) = dt {
            // Velocity and position mechanization in the navigation frame (gravity up in ENU: f = a + g up).
            let a_n = f_n - UP * self.g_mps2;
            self.v += a_n * dt;
            self.r += self.v * dt;
            // d(vel)/d(att) = [f^n x] of (3-4), without its heading column: the walker's horizontal
            // accelerations average to zero, so through the v = 0 pseudo-observation they would only steer the
            // heading with spurious information (the heading is observed by the magnetometer alone).
            let mut fx = skew(&f_n);
            fx.set_column(2, &Vector3::zeros());
            let tr = &mut self.acc.tr;
            tr.vel_att += fx * dt;
            tr.vel_bg -= fx * self.acc.u * dt;
            if p.use_sg {
                tr.vel_sg -= fx * self.acc.ug * dt;
            }
            if p.use_ba {
                tr.vel_ba += c * dt;
            }
            if p.use_sa {
                tr.vel_sa += c * Matrix3::from_diagonal(&fc) * dt;
            }
            tr.pos_att += tr.vel_att * dt;
            self.acc.q_vel += p.accel_psd * dt;
        }
        self.acc.f_nav_sum += f_n;
        if p.use_ba {
            self.acc.c_sum += c;
        }
        if p.use_sa {
            self.acc.cf_sum += c * Matrix3::from_diagonal(&fc);
        }
        self.acc.n_f += 1;
        self.acc.sums.add_accel(f);
    }

    fn mag(&mut self, t_s: f64, t_gyro_s: f64, m: &Vector3<f64>) {
        let m_n = self.attitude_at(t_s, t_gyro_s).transform_vector(m);
        self.acc.m_nav_sum += m_n;
        self.acc.sums.mag_nav_sum += m_n;
        self.acc.n_m += 1;
        self.acc.sums.add_mag(m);
    }

    fn end_qsmf(&mut self) {
        if self.qsmf.take().is_some() {
            self.kf.reset_block(state::MAG_REF, Vector3::zeros());
        }
    }

    fn reset_velocity(&mut self, p: &Params, diag: &mut AttitudeDiagnostics) {
        self.v = Vector3::zeros();
        self.kf.reset_block(state::VEL, Vector3::repeat(p.v_reset_var_m2ps2));
        self.anchor = self.r;
        diag.velocity_resets += 1;
    }

    /// Injects an error-state correction into the nominal state (and the epoch's cached navigation-frame
    /// vectors, which were rotated with the old attitude). Sign conventions in `docs/algorithms/attitude.md`:
    /// attitude `C_true = (I + [psi x]) C_est`; sensor errors are truth minus estimate; velocity, position and
    /// the magnetic reference are estimate minus truth.
    fn inject(&mut self, dx: &Correction) {
        let psi = Vector3::new(dx[state::ATT], dx[state::ATT + 1], dx[state::ATT + 2]);
        // A rotation about up by psi_up turns every horizontal direction by -psi_up (heading is clockwise).
        self.heading_corrections_rad -= psi.z;
        let rot = quat_exp(&psi);
        self.q = rot * self.q;
        self.q.renormalize_fast();
        self.acc.f_nav_sum = rot.transform_vector(&self.acc.f_nav_sum);
        self.acc.m_nav_sum = rot.transform_vector(&self.acc.m_nav_sum);
        let v3 = |i: usize| Vector3::new(dx[i], dx[i + 1], dx[i + 2]);
        self.bg += v3(state::GYRO_BIAS);
        self.v -= v3(state::VEL);
        self.r -= v3(state::POS);
        if let Some(per) = &mut self.qsmf {
            per.m_ref_ut -= v3(state::MAG_REF);
        }
        if self.kf.dim() > state::CORE_LEN {
            self.ba += v3(state::ACCEL_BIAS);
            self.sg += v3(state::GYRO_SCALE);
            self.sa += v3(state::ACCEL_SCALE);
        }
    }

    /// Applies one update and injects it; returns whether it was applied.
    fn apply(
        &mut self,
        h: &[HBlock],
        z: &Vector3<f64>,
        r: &Matrix3<f64>,
        gate2: f64,
        diag: &mut AttitudeDiagnostics,
    ) -> Option<bool> {
        match self.kf.update(h, z, r, gate2) {
            UpdateResult::Applied(dx) => {
                self.inject(&dx);
                Some(true)
            }
            UpdateResult::Gated => Some(false),
            UpdateResult::Singular => {
                diag.singular_updates += 1;
                None
            }
        }
    }

    /// One update epoch: propagate the covariance over the accumulated transition, run the detectors, then
    /// every update whose condition holds.
    fn epoch(&mut self, p: &Params, t_s: f64, diag: &mut AttitudeDiagnostics) {
        diag.epochs += 1;
        let t_ep = self.acc.tr.t_s.max(1e-6);
        let mut flags = 0u32;
        if self.acc.gap {
            flags |= flags::GAP;
        }

        // --- propagation (3-3, 3-4) ---
        {
            let tr = &mut self.acc.tr;
            tr.att_bg = -self.acc.u;
            tr.att_sg = -self.acc.ug;
            tr.decay_bg = (-t_ep / p.bg_tau_s).exp();
            tr.decay_ba = (-t_ep / p.ba_tau_s).exp();
            tr.decay_sg = (-t_ep / p.sg_tau_s).exp();
            tr.decay_sa = (-t_ep / p.sa_tau_s).exp();
        }
        let mut q = Correction::zeros();
        let qa = p.gyro_psd * t_ep + self.acc.q_att_extra + (p.motion_ratio * self.acc.turned_rad).powi(2);
        for k in 0..3 {
            q[state::ATT + k] = qa;
            if p.use_bg {
                q[state::GYRO_BIAS + k] = p.bg_q * t_ep;
            }
            q[state::VEL + k] = self.acc.q_vel;
            if self.qsmf.is_some() {
                // The field at the device changes as the device moves through it; a device that stays put
                // (quasi-static at the previous epoch) sees the same field.
                let settled = self.qs.is_active() && self.still_s >= p.mref_static_after_s;
                let walk = if settled { p.mref_walk_static_psd } else { p.mref_walk_psd };
                q[state::MAG_REF + k] = walk * t_ep;
            }
            if p.use_ba {
                q[state::ACCEL_BIAS + k] = p.ba_q * t_ep;
            }
            if p.use_sg {
                q[state::GYRO_SCALE + k] = p.sg_q * t_ep;
            }
            if p.use_sa {
                q[state::ACCEL_SCALE + k] = p.sa_q * t_ep;
            }
        }
        self.kf.propagate(&self.acc.tr, &q);
        // The nominal Gauss-Markov states follow their mean dynamics (3-3).
        self.bg *= self.acc.tr.decay_bg;
        self.ba *= self.acc.tr.decay_ba;
        self.sg *= self.acc.tr.decay_sg;
        self.sa *= self.acc.tr.decay_sa;

        // --- detectors ---
        let sums = self.acc.sums;
        let still = self.qs.push(&sums);
        if still {
            diag.quasi_static_s += t_ep;
            self.still_s += t_ep;
        } else {
            self.still_s = 0.0;
        }
        let qsmf_may_start = self.qsmf_start.push(&sums);

        // --- quasi-static attitude update (3-15): the gyro output observes its bias ---
        // An epoch's mean rate is used only once the device has stayed quasi-static for the confirmation
        // delay after it: the detector needs a fraction of a second to see that a slow steady turn is not
        // hand tremor, and those first epochs would otherwise teach the turn rate as a bias. The bias is
        // constant over the delay, so observing it late costs nothing.
        if still && sums.n_gyro > 0 {
            self.qs_queue.push(sums.gyro_sum / sums.n_gyro as f64, t_ep);
        } else {
            self.qs_queue.clear();
        }
        if let Some((w_mean, t_w)) = self.qs_queue.pop_confirmed() {
            if p.use_qs && p.use_bg {
                let z = w_mean - self.bg;
                let r = Matrix3::identity() * (p.qs_psd / t_w);
                match self.apply(&[HBlock { col: state::GYRO_BIAS, h: Matrix3::identity() }], &z, &r, p.gate2, diag) {
                    Some(true) => {
                        diag.applied.quasi_static += 1;
                        flags |= flags::QUASI_STATIC;
                    }
                    Some(false) => diag.gated.quasi_static += 1,
                    None => {}
                }
            }
        }
        if still && self.acc.n_f > 0 {
            // Refine the local gravity magnitude while still (it absorbs the accelerometer's scale error).
            let f_mean = sums.accel_sum / sums.n_accel.max(1) as f64;
            self.g_mps2 += 0.02 * (f_mean.norm() - self.g_mps2);
        }

        // --- pseudo-velocity (3-6), R from the expected motion ---
        if p.use_pv {
            if self.v.norm() > p.pv_max_mps {
                self.reset_velocity(p, diag);
            } else {
                let psd = if still { p.pv_static_psd } else { p.pv_moving_psd };
                let r = Matrix3::identity() * (psd / t_ep);
                let z = self.v;
                if let Some(true) =
                    self.apply(&[HBlock { col: state::VEL, h: Matrix3::identity() }], &z, &r, f64::INFINITY, diag)
                {
                    diag.applied.pseudo_velocity += 1;
                    flags |= flags::PSEUDO_VELOCITY;
                }
            }
        }

        // --- pseudo-position (3-5) around an anchor that moves when the device has clearly moved ---
        if p.use_pp {
            if (self.r - self.anchor).norm() > p.pp_max_m {
                self.anchor = self.r;
                diag.anchor_moves += 1;
            } else {
                let r = Matrix3::identity() * (p.pp_psd / t_ep);
                let z = self.r - self.anchor;
                if let Some(true) =
                    self.apply(&[HBlock { col: state::POS, h: Matrix3::identity() }], &z, &r, f64::INFINITY, diag)
                {
                    diag.applied.pseudo_position += 1;
                    flags |= flags::PSEUDO_POSITION;
                }
            }
        }

        // Rotation rate of the epoch: accelerometer and magnetometer directions are uncertain by rate x timing.
        let timing_angle2 = (self.acc.turned_rad / t_ep * p.timing_s).powi(2);

        // --- accelerometer used directly (3-7, 3-8), R from the bands of (3-9) ---
        let g_up = UP * self.g_mps2;
        let mut band = AccelBand::High;
        let mut r_accel = Matrix3::zeros();
        if self.acc.n_f > 0 && !self.acc.accel_bad {
            let f_mean = self.acc.f_nav_sum / self.acc.n_f as f64;
            let a = if p.band_vector { (f_mean - g_up).norm() } else { (f_mean.norm() - self.g_mps2).abs() };
            band = accel_band(a, p.band1, p.band2);
            let psd = match band {
                AccelBand::Still => p.accel_psd_band,
                AccelBand::Low => p.accel_psd_band + p.band_scale * a * a,
                AccelBand::High => f64::INFINITY,
            };
            r_accel = Matrix3::identity() * (psd / t_ep + timing_angle2 * self.g_mps2 * self.g_mps2);
            if band == AccelBand::High {
                flags |= flags::ACCEL_HIGH;
                diag.accel_high_epochs += 1;
            } else if p.use_accel {
                let z = f_mean - g_up;
                let mut h = [HBlock { col: state::ATT, h: skew(&g_up) }; 3];
                let mut nh = 1;
                if p.use_ba {
                    h[nh] = HBlock { col: state::ACCEL_BIAS, h: self.acc.c_sum / self.acc.n_f as f64 };
                    nh += 1;
                }
                if p.use_sa {
                    h[nh] = HBlock { col: state::ACCEL_SCALE, h: self.acc.cf_sum / self.acc.n_f as f64 };
                    nh += 1;
                }
                if let Some(true) = self.apply(&h[..nh], &z, &r_accel, f64::INFINITY, diag) {
                    diag.applied.accel += 1;
                    flags |= flags::ACCEL;
                }
            }
        }

        // --- magnetometer inside QSMF periods (3-10, 3-11, fig. 3-2) ---
        let mut started_now = false;
        if p.use_mag && self.acc.n_m > 0 && sums.n_mag > 0 {
            let m_mean = self.acc.m_nav_sum / self.acc.n_m as f64;
            let norm_mean = sums.mag_norm_sum / sums.n_mag as f64;
            let r_mag = Matrix3::identity() * (p.mag_psd / t_ep + timing_angle2 * norm_mean * norm_mean);
            if let Some(per) = self.qsmf {
                let drift = (norm_mean - per.ref_norm_ut).abs();
                let dir = m_mean.cross(&per.m_ref_ut).norm().atan2(m_mean.dot(&per.m_ref_ut));
                let mut keep = drift <= p.qsmf_drift_ut && dir <= p.qsmf_dir_rad;
                if drift > p.qsmf_drift_ut {
                    diag.qsmf_ends.drift += 1;
                } else if dir > p.qsmf_dir_rad {
                    diag.qsmf_ends.direction += 1;
                }
                let z = m_mean - per.m_ref_ut;
                let h = [
                    HBlock { col: state::ATT, h: skew(&per.m_lin_ut) },
                    HBlock { col: state::MAG_REF, h: -Matrix3::identity() },
                ];
                if keep {
                    // Persistent-innovation test: the average of white innovations with weight a has
                    // covariance S a / (2 - a).
                    let a = (t_ep / p.qsmf_window_s).clamp(0.0, 1.0);
                    let avg = per.innov_avg * (1.0 - a) + z * a;
                    let s_avg = self.kf.innovation_cov(&h, &r_mag) * (a / (2.0 - a));
                    let d2 =
                        s_avg.try_inverse().map(|si| (avg.transpose() * si * avg)[(0, 0)]).unwrap_or(f64::INFINITY);
                    if let Some(cur) = &mut self.qsmf {
                        cur.innov_avg = avg;
                    }
                    if d2.is_nan() || d2 > p.gate2 {
                        diag.gated.mag += 1;
                        diag.qsmf_ends.persistent += 1;
                        keep = false;
                    }
                }
                if keep {
                    match self.apply(&h, &z, &r_mag, p.gate2, diag) {
                        Some(true) => {
                            diag.applied.mag += 1;
                            flags |= flags::MAG;
                        }
                        Some(false) => {
                            diag.gated.mag += 1;
                            diag.qsmf_ends.gated += 1;
                            keep = false;
                        }
                        None => keep = false,
                    }
                }
                if !keep {
                    self.end_qsmf();
                }
            }
            if self.qsmf.is_none() {
                if let Some(norm) = qsmf_may_start {
                    // (3-10): the period's reference is this epoch's field, through the current attitude. Its
                    // error is the attitude error turned into a field error plus the measurement noise.
                    let m_ref = self.acc.m_nav_sum / self.acc.n_m as f64;
                    self.kf.init_from_attitude(state::MAG_REF, &skew(&m_ref), &r_mag);
                    self.qsmf = Some(QsmfPeriod {
                        m_ref_ut: m_ref,
                        m_lin_ut: m_ref,
                        ref_norm_ut: norm,
                        innov_avg: Vector3::zeros(),
                    });
                    diag.qsmf_periods += 1;
                    started_now = true;
                }
            }
        }

        // --- normal vector of accelerometer and magnetometer (3-12) ---
        if p.use_normal && !started_now && band != AccelBand::High && self.acc.n_f > 0 && self.acc.n_m > 0 {
            if let Some(per) = self.qsmf {
                let f_mean = self.acc.f_nav_sum / self.acc.n_f as f64;
                let m_mean = self.acc.m_nav_sum / self.acc.n_m as f64;
                let z = f_mean.cross(&m_mean) - g_up.cross(&per.m_ref_ut);
                let l_lin = g_up.cross(&per.m_lin_ut);
                let mx = skew(&per.m_lin_ut);
                let fx = skew(&g_up);
                let r_mag =
                    Matrix3::identity() * (p.mag_psd / t_ep + timing_angle2 * per.ref_norm_ut * per.ref_norm_ut);
                let r = mx * r_accel * mx.transpose() + fx * r_mag * fx.transpose();
                let mut h = [HBlock { col: state::ATT, h: skew(&l_lin) }; 3];
                h[1] = HBlock { col: state::MAG_REF, h: -fx };
                let mut nh = 2;
                if p.use_ba {
                    h[2] = HBlock { col: state::ACCEL_BIAS, h: -mx * self.acc.c_sum / self.acc.n_f as f64 };
                    nh = 3;
                }
                match self.apply(&h[..nh], &z, &r, p.gate2, diag) {
                    Some(true) => {
                        diag.applied.normal_vector += 1;
                        flags |= flags::NORMAL_VECTOR;
                    }
                    Some(false) => diag.gated.normal_vector += 1,
                    None => {}
                }
            }
        }
        if self.qsmf.is_some() {
            flags |= flags::QSMF;
            diag.qsmf_s += t_ep;
            if still {
                diag.qsmf_still_s += t_ep;
            }
        }

        self.kf.finish_epoch();
        // Unwrap the heading once per epoch (the device cannot turn by half a turn in one epoch).
        let h = frames::heading_rad(&self.q);
        self.heading_unwrapped_rad += wrap_pi(h - self.heading_last_rad);
        self.heading_last_rad = h;
        self.flags = flags;
        self.acc = EpochAcc::new(t_s);
    }
}
