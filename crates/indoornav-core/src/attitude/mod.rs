//! Attitude determination with autonomous gyro calibration (thesis chapter 3).
//!
//! An error-state Kalman filter around a gyro-driven attitude mechanization. The nominal state is the
//! attitude `q_nav_device`, the gyro bias, a mechanized velocity and position (which only exist to carry the
//! pseudo-observations), and optionally accelerometer biases and gyro/accelerometer scale factors (3-1..3-3).
//! The error state is laid out in [`state`]. Updates, each applied only when its condition holds
//! (3.3.3): pseudo-position and pseudo-velocity (3-5, 3-6), the accelerometer used directly with R from the
//! bands of (3-9) (3-7, 3-8), the magnetometer inside quasi-static magnetic-field periods with a reference
//! taken at each period's start (3-10, 3-11), the accelerometer x magnetometer normal vector (3-12), and the
//! quasi-static attitude update that observes the gyro bias directly (3-15). The first attitude comes from
//! the accelerometer, the magnetometer and their cross product (3-13, 3-14).
//!
//! The filter is streaming and causal ([`AttitudeFilter`]); [`run_attitude`] replays a [`Recording`] through
//! the same calls. The mathematics, the sign conventions and our choices are in
//! `docs/algorithms/attitude.md`.
//!
//! [`Recording`]: crate::recording::Recording

mod align;
mod config;
mod detect;
mod filter;
mod kf;
mod replay;

pub use config::{AccelBandMode, AttitudeConfig, GyroBiasPrior, GyroBiasPriorMode, MAX_WINDOW_EPOCHS};
pub use detect::{accel_band, AccelBand};
pub use filter::{AttitudeDiagnostics, AttitudeFilter, AttitudeState, QsmfEnds, StreamStats, UpdateCounts};
pub use replay::{
    gyro_bias_prior_for, run_attitude, run_attitude_with, run_attitude_with_prior, AttitudeEpoch, AttitudeTrack,
    GyroSource,
};

/// The error-state layout. Attitude errors are nav-frame angles (psi), the others are in the units of their
/// states: rad/s, m/s, m, uT, m/s^2, fractions.
pub mod state {
    /// Attitude error psi (east, north, up components), rad. The up component is the heading error.
    pub const ATT: usize = 0;
    /// Gyro bias (device x, y, z), rad/s.
    pub const GYRO_BIAS: usize = 3;
    /// Velocity error (east, north, up), m/s, for the pseudo-velocity (3-6).
    pub const VEL: usize = 6;
    /// Position error (east, north, up), m, for the pseudo-position (3-5).
    pub const POS: usize = 9;
    /// Error of the current QSMF period's reference field (east, north, up), uT (3-10); zero variance outside
    /// a period.
    pub const MAG_REF: usize = 12;
    /// Length of the default layout.
    pub const CORE_LEN: usize = 15;
    /// Accelerometer bias (device x, y, z), m/s^2 (3-1); present when any optional state is on.
    pub const ACCEL_BIAS: usize = 15;
    /// Gyro scale-factor errors (device x, y, z), fractions (3-2).
    pub const GYRO_SCALE: usize = 18;
    /// Accelerometer scale-factor errors (device x, y, z), fractions (3-1).
    pub const ACCEL_SCALE: usize = 21;
    /// Length of the layout with the optional states.
    pub const FULL_LEN: usize = 24;
}

/// The bit set of updates and conditions active in an update epoch (`AttitudeState::flags`).
pub mod flags {
    /// Pseudo-position update applied (3-5).
    pub const PSEUDO_POSITION: u32 = 1 << 0;
    /// Pseudo-velocity update applied (3-6).
    pub const PSEUDO_VELOCITY: u32 = 1 << 1;
    /// Accelerometer update applied (3-7, 3-8).
    pub const ACCEL: u32 = 1 << 2;
    /// Magnetometer update applied (3-11).
    pub const MAG: u32 = 1 << 3;
    /// Normal-vector update applied (3-12).
    pub const NORMAL_VECTOR: u32 = 1 << 4;
    /// Quasi-static attitude update applied (3-15).
    pub const QUASI_STATIC: u32 = 1 << 5;
    /// Inside a quasi-static magnetic-field period.
    pub const QSMF: u32 = 1 << 6;
    /// The accelerometer was in the high-acceleration band of (3-9) (not used).
    pub const ACCEL_HIGH: u32 = 1 << 7;
    /// A gyro gap happened in this epoch.
    pub const GAP: u32 = 1 << 8;

    /// Every flag with its stable name (JSON, plots, Python).
    pub const NAMES: [(u32, &str); 9] = [
        (PSEUDO_POSITION, "pseudo_position"),
        (PSEUDO_VELOCITY, "pseudo_velocity"),
        (ACCEL, "accel"),
        (MAG, "mag"),
        (NORMAL_VECTOR, "normal_vector"),
        (QUASI_STATIC, "quasi_static"),
        (QSMF, "qsmf"),
        (ACCEL_HIGH, "accel_high"),
        (GAP, "gap"),
    ];
}

#[cfg(test)]
mod tests;
