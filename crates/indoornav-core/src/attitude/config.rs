//! `[attitude]`: every parameter of the attitude filter, with its unit in its name. The meaning of each key is
//! documented next to it in `configs/default.toml`; `docs/algorithms/attitude.md` explains the choices.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::validate::{check_count, check_range};

/// The largest number of update epochs a detector window may span (the windows are fixed-size ring buffers,
/// so the filter never allocates while running).
pub const MAX_WINDOW_EPOCHS: usize = 64;

/// How the linear acceleration A of (3-9) is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelBandMode {
    /// `A = |norm(f) - g|`, as printed in (3-9).
    Norm,
    /// `A = |C f - g up|`: also sees horizontal accelerations, which leave the norm almost unchanged.
    Vector,
}

/// Which initial uncertainty the gyro bias gets (`attitude.gyro_bias_prior_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GyroBiasPriorMode {
    /// Decided per recording: [`GyroBiasPrior::OsCalibrated`] for the calibrated stream of a recording that
    /// also carries the OS's uncalibrated stream with its bias estimate, [`GyroBiasPrior::Raw`] otherwise
    /// (and for a streaming filter, which cannot know).
    Auto,
    /// Always `gyro_bias_initial_dps`.
    Raw,
    /// Always `gyro_bias_initial_os_calibrated_dps`.
    OsCalibrated,
}

/// The prior a run uses for the gyro bias, resolved from [`GyroBiasPriorMode`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GyroBiasPrior {
    /// A gyro whose bias nobody removed: `gyro_bias_initial_dps` (table 3-1).
    #[default]
    Raw,
    /// A gyro the OS already calibrated (Android `TYPE_GYROSCOPE`): only a residual is left,
    /// `gyro_bias_initial_os_calibrated_dps`.
    OsCalibrated,
}

impl GyroBiasPrior {
    /// Stable lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            GyroBiasPrior::Raw => "raw",
            GyroBiasPrior::OsCalibrated => "os_calibrated",
        }
    }

    /// Inverse of [`GyroBiasPrior::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "raw" => Some(GyroBiasPrior::Raw),
            "os_calibrated" => Some(GyroBiasPrior::OsCalibrated),
            _ => None,
        }
    }
}

/// `[attitude]`: attitude determination and autonomous gyro calibration (thesis chapter 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeConfig {
    /// Length of one update epoch (covariance propagation and all updates), s.
    pub update_interval_s: f64,
    /// Output epochs per second of the batch replay.
    pub output_rate_hz: f64,
    /// Alignment window (3-13, 3-14), s.
    pub alignment_window_s: f64,
    /// A longer stream interval is a gap, s.
    pub max_gap_s: f64,
    /// Attitude uncertainty added per second of gyro gap or saturation, deg/s.
    pub gap_rotation_dps: f64,
    /// Gyro saturation level, deg/s.
    pub gyro_saturation_dps: f64,
    /// Accelerometer saturation level, m/s^2.
    pub accel_saturation_mps2: f64,

    /// Unmodelled attitude error per radian turned (fraction).
    pub gyro_motion_noise_ratio: f64,
    /// Timing uncertainty of accelerometer and magnetometer samples against the gyro, s.
    pub sensor_timing_s: f64,
    /// Gyro white-noise density, deg/s per sqrt(Hz).
    pub gyro_noise_density_dps: f64,
    /// Initial gyro bias standard deviation of a raw gyro, deg/s.
    pub gyro_bias_initial_dps: f64,
    /// Initial gyro bias standard deviation of a gyro the OS already calibrated, deg/s.
    pub gyro_bias_initial_os_calibrated_dps: f64,
    /// Which of the two applies: `auto`, `raw` or `os_calibrated`.
    pub gyro_bias_prior_mode: GyroBiasPriorMode,
    /// Steady-state standard deviation of the gyro bias Gauss-Markov process (3-3), deg/s.
    pub gyro_bias_instability_dps: f64,
    /// Correlation time of the gyro bias (3-3), s.
    pub gyro_bias_tau_s: f64,
    /// Estimate gyro biases.
    pub use_gyro_bias: bool,
    /// Accelerometer white-noise density, m/s^2 per sqrt(Hz).
    pub accel_noise_density_mps2: f64,
    /// Estimate accelerometer biases (3-1).
    pub use_accel_bias: bool,
    /// Initial accelerometer bias standard deviation, m/s^2.
    pub accel_bias_initial_mps2: f64,
    /// Steady-state standard deviation of the accelerometer bias process, m/s^2.
    pub accel_bias_instability_mps2: f64,
    /// Correlation time of the accelerometer bias, s.
    pub accel_bias_tau_s: f64,
    /// Estimate gyro scale-factor errors (3-2).
    pub use_gyro_scale: bool,
    /// Initial gyro scale-factor standard deviation (fraction).
    pub gyro_scale_initial_ratio: f64,
    /// Steady-state standard deviation of the gyro scale-factor process (fraction).
    pub gyro_scale_instability_ratio: f64,
    /// Correlation time of the gyro scale factors, s.
    pub gyro_scale_tau_s: f64,
    /// Estimate accelerometer scale-factor errors (3-1).
    pub use_accel_scale: bool,
    /// Initial accelerometer scale-factor standard deviation (fraction).
    pub accel_scale_initial_ratio: f64,
    /// Steady-state standard deviation of the accelerometer scale-factor process (fraction).
    pub accel_scale_instability_ratio: f64,
    /// Correlation time of the accelerometer scale factors, s.
    pub accel_scale_tau_s: f64,
    /// Initial roll/pitch standard deviation, deg.
    pub initial_tilt_deg: f64,
    /// Initial heading standard deviation, deg.
    pub initial_heading_deg: f64,

    /// Pseudo-velocity observation (3-6).
    pub use_pseudo_velocity: bool,
    /// Pseudo-velocity noise density while quasi-static, m/s.
    pub pseudo_velocity_static_mps: f64,
    /// Spread of the velocity while moving, m/s: the pseudo-velocity's noise density (a 1-second
    /// standard deviation; an epoch of length T gets R = sigma^2 / T), and the velocity's standard deviation
    /// after a reset.
    pub pseudo_velocity_moving_mps: f64,
    /// Mechanized speed above which the velocity is reset instead of observed, m/s.
    pub max_pseudo_velocity_mps: f64,
    /// Pseudo-position observation (3-5).
    pub use_pseudo_position: bool,
    /// Pseudo-position noise density, m.
    pub pseudo_position_m: f64,
    /// Distance from the anchor beyond which the anchor moves, m.
    pub max_pseudo_position_change_m: f64,

    /// Accelerometer update (3-7, 3-8).
    pub use_accel: bool,
    /// sigma_a of (3-9), a density, m/s^2.
    pub accel_sigma_mps2: f64,
    /// Th_acc1 of (3-9), m/s^2.
    pub accel_band1_mps2: f64,
    /// Th_acc2 of (3-9), m/s^2.
    pub accel_band2_mps2: f64,
    /// s of (3-9).
    pub accel_band2_scale_ratio: f64,
    /// How A of (3-9) is computed: `norm` or `vector`.
    pub accel_band_mode: AccelBandMode,

    /// Magnetometer update in QSMF periods (3-10, 3-11).
    pub use_mag: bool,
    /// Magnetometer noise density, uT.
    pub mag_sigma_ut: f64,
    /// Delay of the magnetometer samples behind the gyro, s.
    pub mag_delay_s: f64,
    /// Largest change of the mean field magnitude between the halves of the QSMF window for a start, uT.
    pub qsmf_max_change_ut: f64,
    /// QSMF detection window, s.
    pub qsmf_window_s: f64,
    /// Largest turn of the navigation-frame field direction between the window's halves for a start, deg.
    pub qsmf_max_turn_deg: f64,
    /// Largest departure of the magnitude from the period's reference magnitude, uT.
    pub qsmf_max_drift_ut: f64,
    /// Largest angle between the measured field and the period's reference, deg.
    pub qsmf_max_direction_deg: f64,
    /// Random walk of the period's reference field, uT per sqrt(s).
    pub qsmf_reference_walk_ut: f64,
    /// The same once the device has been quasi-static for `qsmf_static_after_s`, uT per sqrt(s).
    pub qsmf_reference_walk_static_ut: f64,
    /// Quasi-static time after which `qsmf_reference_walk_static_ut` applies, s.
    pub qsmf_static_after_s: f64,

    /// Normal-vector update (3-12).
    pub use_normal_vector: bool,

    /// Quasi-static attitude update (3-15).
    pub use_quasi_static: bool,
    /// Quasi-static detector window, s.
    pub quasi_static_window_s: f64,
    /// Largest gyro standard deviation (root of the per-axis variances' sum), deg/s.
    pub quasi_static_max_gyro_std_dps: f64,
    /// Largest accelerometer standard deviation, m/s^2.
    pub quasi_static_max_accel_std_mps2: f64,
    /// Largest turn of the accelerometer and magnetometer directions over the window, deg.
    pub quasi_static_max_rotation_deg: f64,
    /// Hysteresis factor on the thresholds while quasi-static.
    pub quasi_static_exit_ratio: f64,
    /// Delay after which a quasi-static epoch is confirmed and used, s.
    pub quasi_static_confirm_s: f64,
    /// Quasi-static observation noise density, deg/s.
    pub quasi_static_sigma_dps: f64,

    /// Innovation gate (Mahalanobis distance) of the magnetometer, normal-vector and quasi-static updates.
    pub innovation_gate_sigma: f64,
}

impl Default for AttitudeConfig {
    /// The compiled-in defaults of `configs/default.toml`.
    fn default() -> Self {
        crate::Config::default().attitude
    }
}

/// Number of update epochs covered by a window of `window_s` seconds.
pub(crate) fn window_epochs(window_s: f64, update_interval_s: f64) -> usize {
    ((window_s / update_interval_s).round() as usize).clamp(1, MAX_WINDOW_EPOCHS)
}

impl AttitudeConfig {
    /// Checks every range; the error names the dotted key.
    pub fn validate(&self) -> Result<()> {
        let k = |name: &str| format!("attitude.{name}");
        check_range(&k("update_interval_s"), self.update_interval_s, 0.001, 1.0)?;
        check_range(&k("output_rate_hz"), self.output_rate_hz, 0.01, 10_000.0)?;
        check_range(&k("alignment_window_s"), self.alignment_window_s, 0.05, 60.0)?;
        check_range(&k("max_gap_s"), self.max_gap_s, 0.005, 10.0)?;
        check_range(&k("gap_rotation_dps"), self.gap_rotation_dps, 0.0, 2000.0)?;
        check_range(&k("gyro_saturation_dps"), self.gyro_saturation_dps, 10.0, 1.0e5)?;
        check_range(&k("accel_saturation_mps2"), self.accel_saturation_mps2, 10.0, 1.0e4)?;
        check_range(&k("gyro_motion_noise_ratio"), self.gyro_motion_noise_ratio, 0.0, 1.0)?;
        check_range(&k("sensor_timing_s"), self.sensor_timing_s, 0.0, 1.0)?;

        check_range(&k("gyro_noise_density_dps"), self.gyro_noise_density_dps, 1e-6, 10.0)?;
        check_range(&k("gyro_bias_initial_dps"), self.gyro_bias_initial_dps, 1e-6, 100.0)?;
        check_range(&k("gyro_bias_initial_os_calibrated_dps"), self.gyro_bias_initial_os_calibrated_dps, 1e-6, 100.0)?;
        check_range(&k("gyro_bias_instability_dps"), self.gyro_bias_instability_dps, 0.0, 100.0)?;
        check_range(&k("gyro_bias_tau_s"), self.gyro_bias_tau_s, 1.0, 1.0e9)?;
        check_range(&k("accel_noise_density_mps2"), self.accel_noise_density_mps2, 1e-6, 10.0)?;
        check_range(&k("accel_bias_initial_mps2"), self.accel_bias_initial_mps2, 1e-6, 10.0)?;
        check_range(&k("accel_bias_instability_mps2"), self.accel_bias_instability_mps2, 0.0, 10.0)?;
        check_range(&k("accel_bias_tau_s"), self.accel_bias_tau_s, 1.0, 1.0e9)?;
        check_range(&k("gyro_scale_initial_ratio"), self.gyro_scale_initial_ratio, 1e-6, 0.5)?;
        check_range(&k("gyro_scale_instability_ratio"), self.gyro_scale_instability_ratio, 0.0, 0.5)?;
        check_range(&k("gyro_scale_tau_s"), self.gyro_scale_tau_s, 1.0, 1.0e9)?;
        check_range(&k("accel_scale_initial_ratio"), self.accel_scale_initial_ratio, 1e-6, 0.5)?;
        check_range(&k("accel_scale_instability_ratio"), self.accel_scale_instability_ratio, 0.0, 0.5)?;
        check_range(&k("accel_scale_tau_s"), self.accel_scale_tau_s, 1.0, 1.0e9)?;
        check_range(&k("initial_tilt_deg"), self.initial_tilt_deg, 0.01, 90.0)?;
        check_range(&k("initial_heading_deg"), self.initial_heading_deg, 0.01, 180.0)?;
        check_range(&k("pseudo_velocity_static_mps"), self.pseudo_velocity_static_mps, 1e-4, 100.0)?;
        check_range(&k("pseudo_velocity_moving_mps"), self.pseudo_velocity_moving_mps, 1e-4, 100.0)?;
        check_range(&k("max_pseudo_velocity_mps"), self.max_pseudo_velocity_mps, 0.01, 1000.0)?;
        check_range(&k("pseudo_position_m"), self.pseudo_position_m, 1e-4, 1000.0)?;
        check_range(&k("max_pseudo_position_change_m"), self.max_pseudo_position_change_m, 0.01, 1.0e4)?;
        check_range(&k("accel_sigma_mps2"), self.accel_sigma_mps2, 1e-5, 100.0)?;
        check_range(&k("accel_band1_mps2"), self.accel_band1_mps2, 0.0, 100.0)?;
        check_range(&k("accel_band2_mps2"), self.accel_band2_mps2, 0.0, 100.0)?;
        if self.accel_band2_mps2 < self.accel_band1_mps2 {
            return Err(Error::config(
                k("accel_band2_mps2"),
                format!(
                    "{} must not be below attitude.accel_band1_mps2 = {}",
                    self.accel_band2_mps2, self.accel_band1_mps2
                ),
            ));
        }
        check_range(&k("accel_band2_scale_ratio"), self.accel_band2_scale_ratio, 0.0, 1.0e4)?;
        check_range(&k("mag_sigma_ut"), self.mag_sigma_ut, 1e-4, 100.0)?;
        check_range(&k("mag_delay_s"), self.mag_delay_s, -0.1, 0.1)?;
        check_range(&k("qsmf_max_change_ut"), self.qsmf_max_change_ut, 0.0, 100.0)?;
        check_range(&k("qsmf_window_s"), self.qsmf_window_s, self.update_interval_s, 60.0)?;
        check_range(&k("qsmf_max_turn_deg"), self.qsmf_max_turn_deg, 0.0, 180.0)?;
        check_range(&k("qsmf_max_drift_ut"), self.qsmf_max_drift_ut, 0.0, 100.0)?;
        check_range(&k("qsmf_max_direction_deg"), self.qsmf_max_direction_deg, 0.0, 180.0)?;
        check_range(&k("qsmf_reference_walk_ut"), self.qsmf_reference_walk_ut, 0.0, 100.0)?;
        check_range(&k("qsmf_reference_walk_static_ut"), self.qsmf_reference_walk_static_ut, 0.0, 100.0)?;
        check_range(&k("qsmf_static_after_s"), self.qsmf_static_after_s, 0.0, 3600.0)?;
        check_range(&k("quasi_static_window_s"), self.quasi_static_window_s, self.update_interval_s, 60.0)?;
        check_range(&k("quasi_static_max_gyro_std_dps"), self.quasi_static_max_gyro_std_dps, 0.0, 1000.0)?;
        check_range(&k("quasi_static_max_accel_std_mps2"), self.quasi_static_max_accel_std_mps2, 0.0, 100.0)?;
        check_range(&k("quasi_static_max_rotation_deg"), self.quasi_static_max_rotation_deg, 0.0, 180.0)?;
        check_range(&k("quasi_static_exit_ratio"), self.quasi_static_exit_ratio, 1.0, 100.0)?;
        check_range(&k("quasi_static_confirm_s"), self.quasi_static_confirm_s, 0.0, 60.0)?;
        check_range(&k("quasi_static_sigma_dps"), self.quasi_static_sigma_dps, 1e-5, 100.0)?;
        check_range(&k("innovation_gate_sigma"), self.innovation_gate_sigma, 0.5, 1.0e6)?;
        // The detector windows are fixed-size ring buffers of epochs.
        for (name, w) in [
            ("qsmf_window_s", self.qsmf_window_s),
            ("quasi_static_window_s", self.quasi_static_window_s),
            ("quasi_static_confirm_s", self.quasi_static_confirm_s.max(self.update_interval_s)),
        ] {
            let epochs = (w / self.update_interval_s).round() as usize;
            check_count(&k(name), epochs, 1, MAX_WINDOW_EPOCHS).map_err(|_| {
                Error::config(
                    k(name),
                    format!(
                        "spans {epochs} update epochs of attitude.update_interval_s = {} s; at most \
                         {MAX_WINDOW_EPOCHS} are supported",
                        self.update_interval_s
                    ),
                )
            })?;
        }
        Ok(())
    }
}
