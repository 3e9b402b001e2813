//! Batch replay over a [`Recording`]: the streams merged in time order and pushed through exactly the same
//! [`AttitudeFilter`] calls a phone would make, with output at a decimated rate.

use super::config::{AttitudeConfig, GyroBiasPrior, GyroBiasPriorMode};
use super::filter::{AttitudeDiagnostics, AttitudeFilter};
use crate::error::{Error, Result};
use crate::recording::Recording;

/// Which gyroscope stream of the recording drives the filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GyroSource {
    /// `Recording::gyro_rps` (the OS may already have removed its own bias estimate).
    #[default]
    Calibrated,
    /// `Recording::gyro_uncal_rps.raw` (Android `TYPE_GYROSCOPE_UNCALIBRATED`), to compare our bias estimate
    /// with the OS's.
    Uncalibrated,
}

impl GyroSource {
    /// Stable lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            GyroSource::Calibrated => "calibrated",
            GyroSource::Uncalibrated => "uncalibrated",
        }
    }

    /// Inverse of [`GyroSource::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "calibrated" => Some(GyroSource::Calibrated),
            "uncalibrated" => Some(GyroSource::Uncalibrated),
            _ => None,
        }
    }
}

/// One output epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeEpoch {
    /// Time, s from the recording start (a gyro sample time).
    pub t_s: f64,
    /// `q_nav_device`, `[w, x, y, z]`.
    pub q_nav_device: [f64; 4],
    /// Heading of the device's forward direction, clockwise from north, rad.
    pub heading_rad: f64,
    /// Gyro bias estimate, rad/s.
    pub gyro_bias_rps: [f64; 3],
    /// Its standard deviation, rad/s.
    pub gyro_bias_std_rps: [f64; 3],
    /// [`super::flags`] of every update epoch since the previous output epoch, or-ed together.
    pub flags: u32,
    /// The forward direction's heading as the bias-corrected gyro alone turned it, rad, unwrapped
    /// ([`super::AttitudeState::gyro_heading_rad`]).
    pub gyro_heading_rad: f64,
}

/// The output of [`run_attitude`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttitudeTrack {
    /// Output epochs in time order (from the end of the alignment on).
    pub epochs: Vec<AttitudeEpoch>,
    /// What the filter saw and did.
    pub diagnostics: AttitudeDiagnostics,
    /// The gyro stream that drove the filter.
    pub gyro_source: GyroSource,
    /// Human-readable remarks derived from the diagnostics (e.g. "no magnetometer").
    pub notes: Vec<String>,
}

impl AttitudeTrack {
    /// `q_nav_device` at `t_s`: normalised linear interpolation between the epochs around it on the shorter
    /// arc (the epochs are a few hundredths of a second apart, where it equals slerp to well below a
    /// millidegree). `None` outside the track or across a gap longer than `max_gap_s`. The survey's levelling
    /// and the hard-iron estimate both use it, so maps and positioning level the field the same way.
    pub fn q_nav_device_at(&self, t_s: f64, max_gap_s: f64) -> Option<[f64; 4]> {
        let e = &self.epochs;
        let k = e.partition_point(|x| x.t_s <= t_s);
        if k == 0 {
            return None;
        }
        if k == e.len() {
            return (e[k - 1].t_s == t_s).then_some(e[k - 1].q_nav_device);
        }
        let (a, b) = (&e[k - 1], &e[k]);
        if b.t_s - a.t_s > max_gap_s {
            return None;
        }
        let w = if b.t_s > a.t_s { (t_s - a.t_s) / (b.t_s - a.t_s) } else { 1.0 };
        let (qa, mut qb) = (a.q_nav_device, b.q_nav_device);
        if qa.iter().zip(&qb).map(|(x, y)| x * y).sum::<f64>() < 0.0 {
            qb = qb.map(|x| -x);
        }
        let q: [f64; 4] = [0, 1, 2, 3].map(|i| qa[i] + w * (qb[i] - qa[i]));
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        (n > 1e-12).then(|| q.map(|x| x / n))
    }
}

/// Runs the filter over a recording with the calibrated gyro.
pub fn run_attitude(rec: &Recording, cfg: &AttitudeConfig) -> Result<AttitudeTrack> {
    run_attitude_with(rec, cfg, GyroSource::Calibrated)
}

/// The gyro bias prior `attitude.gyro_bias_prior_mode` gives for `gyro` of `rec`: with `auto`, the
/// calibrated stream of a recording that also carries the OS's uncalibrated stream is OS-calibrated (the OS
/// published the bias it removed); every other stream is raw.
pub fn gyro_bias_prior_for(rec: &Recording, cfg: &AttitudeConfig, gyro: GyroSource) -> GyroBiasPrior {
    match cfg.gyro_bias_prior_mode {
        GyroBiasPriorMode::Raw => GyroBiasPrior::Raw,
        GyroBiasPriorMode::OsCalibrated => GyroBiasPrior::OsCalibrated,
        GyroBiasPriorMode::Auto => {
            if gyro == GyroSource::Calibrated && !rec.gyro_uncal_rps.is_empty() {
                GyroBiasPrior::OsCalibrated
            } else {
                GyroBiasPrior::Raw
            }
        }
    }
}

/// Runs the filter over a recording with the chosen gyro stream and the prior [`gyro_bias_prior_for`] gives.
pub fn run_attitude_with(rec: &Recording, cfg: &AttitudeConfig, gyro: GyroSource) -> Result<AttitudeTrack> {
    run_attitude_with_prior(rec, cfg, gyro, gyro_bias_prior_for(rec, cfg, gyro))
}

/// Runs the filter over a recording with the chosen gyro stream and gyro bias prior (the injection test runs
/// the raw prior: a stream with an added bias is no longer the OS's calibrated one).
///
/// Errors: `InsufficientData` when the gyro or accelerometer stream is empty, or when the filter never
/// completed its alignment (a log shorter than `attitude.alignment_window_s`, or one with no stretch of that
/// length free of gaps and saturation). Bad samples inside the streams are not errors: they are counted in
/// the diagnostics.
pub fn run_attitude_with_prior(
    rec: &Recording,
    cfg: &AttitudeConfig,
    gyro: GyroSource,
    prior: GyroBiasPrior,
) -> Result<AttitudeTrack> {
    let (g_t, g_v): (&[f64], &[[f64; 3]]) = match gyro {
        GyroSource::Calibrated => (&rec.gyro_rps.t_s, &rec.gyro_rps.xyz),
        GyroSource::Uncalibrated => (&rec.gyro_uncal_rps.t_s, &rec.gyro_uncal_rps.raw),
    };
    let what = match gyro {
        GyroSource::Calibrated => "gyroscope",
        GyroSource::Uncalibrated => "uncalibrated gyroscope",
    };
    if g_t.is_empty() {
        return Err(Error::insufficient(what, "the recording has no samples"));
    }
    if rec.accel_mps2.is_empty() {
        return Err(Error::insufficient("accelerometer", "the recording has no samples"));
    }
    if g_t.len() != g_v.len()
        || rec.accel_mps2.t_s.len() != rec.accel_mps2.xyz.len()
        || rec.mag_ut.t_s.len() != rec.mag_ut.xyz.len()
    {
        return Err(Error::invalid("recording", "a stream has different numbers of times and values"));
    }
    let mut filter = AttitudeFilter::with_bias_prior(cfg, prior)?;
    let (a_t, a_v) = (&rec.accel_mps2.t_s, &rec.accel_mps2.xyz);
    let (m_t, m_v) = (&rec.mag_ut.t_s, &rec.mag_ut.xyz);
    let period_s = 1.0 / cfg.output_rate_hz;
    let expected = ((g_t.last().unwrap_or(&0.0) - g_t[0]).max(0.0) * cfg.output_rate_hz) as usize + 2;
    let mut epochs = Vec::with_capacity(expected.min(g_t.len()));
    let (mut i, mut j, mut k) = (0usize, 0usize, 0usize);
    let mut next_out = f64::NEG_INFINITY;
    let mut flags_acc = 0u32;
    let mut last_epoch_count = 0u64;
    // Merge by time; on equal times the gyro goes first so the attitude is already at that time.
    loop {
        let tg = g_t.get(i).copied().unwrap_or(f64::INFINITY);
        let ta = a_t.get(j).copied().unwrap_or(f64::INFINITY);
        let tm = m_t.get(k).copied().unwrap_or(f64::INFINITY);
        // NaN times sort last within their stream's turn and are counted as non-finite by the filter.
        let key = |t: f64| if t.is_nan() { f64::NEG_INFINITY } else { t };
        if i >= g_t.len() && j >= a_t.len() && k >= m_t.len() {
            break;
        }
        if i < g_t.len() && key(tg) <= key(ta) && key(tg) <= key(tm) {
            filter.push_gyro(tg, g_v[i]);
            i += 1;
            let d = filter.diagnostics();
            if d.epochs != last_epoch_count {
                last_epoch_count = d.epochs;
                flags_acc |= filter.last_flags();
            }
            if filter.is_aligned() && tg.is_finite() && tg >= next_out {
                let s = filter.state();
                epochs.push(super::AttitudeEpoch {
                    t_s: s.t_s,
                    q_nav_device: s.q_nav_device,
                    heading_rad: s.heading_rad,
                    gyro_bias_rps: s.gyro_bias_rps,
                    gyro_bias_std_rps: s.gyro_bias_std_rps,
                    flags: flags_acc,
                    gyro_heading_rad: s.gyro_heading_rad,
                });
                flags_acc = 0;
                next_out = if next_out.is_finite() { next_out + period_s } else { tg + period_s };
                if next_out <= tg {
                    next_out = tg + period_s;
                }
            }
        } else if j < a_t.len() && key(ta) <= key(tm) {
            filter.push_accel(ta, a_v[j]);
            j += 1;
        } else {
            filter.push_mag(tm, m_v[k]);
            k += 1;
        }
    }
    let diagnostics = filter.diagnostics().clone();
    if diagnostics.aligned_at_s.is_none() {
        let span = g_t.last().copied().unwrap_or(0.0) - g_t[0];
        return Err(Error::insufficient(
            "attitude alignment",
            format!(
                "the {what} covers {span:.2} s without a gap-free stretch of attitude.alignment_window_s = {} s \
                 with accelerometer samples",
                cfg.alignment_window_s
            ),
        ));
    }
    let mut notes = Vec::new();
    if prior == GyroBiasPrior::OsCalibrated {
        notes.push(format!(
            "gyro treated as calibrated by the OS (attitude.gyro_bias_prior_mode = {}): bias prior {} deg/s \
             instead of {} deg/s",
            match cfg.gyro_bias_prior_mode {
                GyroBiasPriorMode::Auto => "auto, and the recording carries the OS's uncalibrated gyro",
                _ => "os_calibrated",
            },
            cfg.gyro_bias_initial_os_calibrated_dps,
            cfg.gyro_bias_initial_dps
        ));
    }
    if !diagnostics.magnetometer_present() {
        notes.push("no magnetometer samples: ran without magnetic updates; heading is relative to the start".into());
    } else if !diagnostics.magnetometer_used() {
        notes.push("no quasi-static magnetic-field period was found: no magnetometer update ran".into());
    }
    if diagnostics.gyro.gaps > 0 {
        notes.push(format!(
            "{} gyro gap(s) longer than {} s ({:.2} s in all): attitude uncertainty widened",
            diagnostics.gyro.gaps, cfg.max_gap_s, diagnostics.gyro.gap_s
        ));
    }
    let dropped = diagnostics.gyro.repeated + diagnostics.gyro.backwards + diagnostics.gyro.non_finite;
    if dropped > 0 {
        notes.push(format!("{dropped} gyro sample(s) dropped (repeated, backwards or non-finite)"));
    }
    if diagnostics.gyro.saturated + diagnostics.accel.saturated > 0 {
        notes.push(format!(
            "{} gyro and {} accelerometer sample(s) saturated",
            diagnostics.gyro.saturated, diagnostics.accel.saturated
        ));
    }
    Ok(AttitudeTrack { epochs, diagnostics, gyro_source: gyro, notes })
}
