//! From a raw survey recording to what the labelling and the RPs need: the attitude track (attitude
//! module), the magnetic features per magnetometer sample (magnetic module, 4-2..4-4, levelled with that
//! attitude), and the detected steps with walking heading and length (PDR module).

use crate::attitude::{run_attitude, AttitudeTrack};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::magnetic::features::features_from_attitude;
use crate::magnetic::heading::{device_heading_from_field_rad, CompassStep};
use crate::magnetic::MagneticConfig;
use crate::pdr::{HeadingTrack, PdrStream, StepModel};
use crate::recording::Recording;
use crate::survey::label::SurveyStep;
use crate::survey::magrps::MagFeatureSeries;
use crate::survey::walk::{survey_walk, walk_name, WalkSurvey};

/// What happened to the magnetometer samples on their way to features.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MagSeriesStats {
    /// Samples turned into features.
    pub used: usize,
    /// Samples outside the attitude track or in a gap of it (no levelling available).
    pub no_attitude: usize,
    /// Samples whose |B| lies outside [`magnetic.min_field_ut`, `magnetic.max_field_ut`] (missing or saturated).
    pub out_of_range: usize,
    /// Samples the feature function refused (non-finite).
    pub invalid: usize,
}

/// Magnetic features B, B_D, B_H of every magnetometer sample, levelled with the attitude track.
pub fn mag_feature_series(
    rec: &Recording,
    track: &AttitudeTrack,
    mcfg: &MagneticConfig,
    max_gap_s: f64,
) -> (MagFeatureSeries, MagSeriesStats) {
    let mut out = MagFeatureSeries::default();
    let mut stats = MagSeriesStats::default();
    for (t, m) in rec.mag_ut.t_s.iter().zip(&rec.mag_ut.xyz) {
        let Some(q) = track.q_nav_device_at(*t, max_gap_s) else {
            stats.no_attitude += 1;
            continue;
        };
        let b = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        if !(b >= mcfg.min_field_ut && b <= mcfg.max_field_ut) {
            stats.out_of_range += 1;
            continue;
        }
        match features_from_attitude(*m, q) {
            Ok(f) if f.is_finite() => {
                out.t_s.push(*t);
                out.feat_ut.push(f.to_array());
                stats.used += 1;
            }
            _ => stats.invalid += 1,
        }
    }
    (out, stats)
}

/// The attitude track the survey levels the magnetometer with: the attitude filter of `[attitude]`, with
/// its output every `1 / survey.attitude_rate_hz` seconds so the levelling keeps up with the magnetometer.
pub fn survey_attitude(rec: &Recording, config: &Config) -> Result<AttitudeTrack> {
    let mut acfg = config.attitude.clone();
    acfg.output_rate_hz = config.survey.attitude_rate_hz;
    run_attitude(rec, &acfg)
}

/// The detected steps of a recording with their PDR length and walking heading (raw attitude heading, no
/// offset: the labelling finds the offset itself), from the PDR module's streaming step detector fed with
/// the attitude heading track, the way `dr` replays a recording. `model` is a fitted step model for the
/// device, if any (the default Weinberg model otherwise).
pub fn pdr_steps(
    rec: &Recording,
    track: &AttitudeTrack,
    config: &Config,
    model: Option<&StepModel>,
) -> Vec<SurveyStep> {
    pdr_steps_along(rec, &raw_heading_track(track), config, model)
}

/// The raw heading of an attitude track: its rotation about the vertical, integrated
/// (`HeadingTrack::from_quaternions`). The survey's steps and its compass both read this one track.
pub fn raw_heading_track(track: &AttitudeTrack) -> HeadingTrack {
    let t: Vec<f64> = track.epochs.iter().map(|e| e.t_s).collect();
    let q: Vec<[f64; 4]> = track.epochs.iter().map(|e| e.q_nav_device).collect();
    HeadingTrack::from_quaternions(&t, &q)
}

/// [`pdr_steps`] on a raw heading track already built ([`raw_heading_track`]).
pub fn pdr_steps_along(
    rec: &Recording,
    heading: &HeadingTrack,
    config: &Config,
    model: Option<&StepModel>,
) -> Vec<SurveyStep> {
    let model = model.cloned().unwrap_or_else(|| StepModel::default_weinberg(&config.pdr));
    let mut stream = PdrStream::new(&config.pdr, model);
    let mut steps = Vec::new();
    let mut j = 0;
    for (t, a) in rec.accel_mps2.t_s.iter().zip(&rec.accel_mps2.xyz) {
        while j < heading.len() && heading.t_s[j] <= *t {
            stream.push_heading(heading.t_s[j], heading.psi_rad[j]);
            j += 1;
        }
        steps.extend(stream.push_accel(*t, *a));
    }
    while j < heading.len() {
        stream.push_heading(heading.t_s[j], heading.psi_rad[j]);
        j += 1;
    }
    steps.extend(stream.finish());
    steps.iter().map(|s| SurveyStep { t_s: s.event.t_s, heading_rad: s.heading_rad, length_m: s.length_m }).collect()
}

/// The steps of a survey walk as the site's compass sees them (`magnetic::heading`): each step's raw walking
/// heading, the circular mean over the magnetometer readings of the step of where the field points in the
/// frame of that raw heading (the raw heading at the reading minus the compass heading of the device), and
/// the mean total field.
///
/// The raw heading is the one the steps carry ([`pdr_steps`]: the attitude's rotation about the vertical,
/// integrated), read at each reading's time, as the engine reads its own raw heading at each reading
/// (`fusion::frontend`). It is not the heading of the device's forward axis (`frames::heading_rad`): the
/// two part whenever the phone's tilt changes, by an amount that builds up over a walk. Mixing them gave a
/// different rotation for every IPIN walk (their phones are held tilted and sway): -165 to +146 deg where
/// the walks' truth agrees within about 15 deg.
/// `raw` is [`raw_heading_track`] of `track`, the track the steps were detected on.
pub fn compass_steps(
    rec: &Recording,
    track: &AttitudeTrack,
    raw: &HeadingTrack,
    steps: &[SurveyStep],
) -> Vec<CompassStep> {
    let m = &rec.mag_ut;
    let mut out = Vec::with_capacity(steps.len());
    let mut j = 0;
    let mut prev_t = f64::NEG_INFINITY;
    for s in steps {
        // The readings since the previous step (at most one second's worth).
        let from = prev_t.max(s.t_s - 1.0);
        while j < m.t_s.len() && m.t_s[j] <= from {
            j += 1;
        }
        let (mut sd, mut cd, mut b, mut n) = (0.0, 0.0, 0.0, 0usize);
        let mut k = j;
        while k < m.t_s.len() && m.t_s[k] <= s.t_s {
            if let (Some(q), Some(psi)) = (track.q_nav_device_at(m.t_s[k], 0.5), raw.at(m.t_s[k])) {
                if let Some(dev) = device_heading_from_field_rad(q, m.xyz[k]) {
                    let d = psi - dev;
                    sd += d.sin();
                    cd += d.cos();
                    let v = m.xyz[k];
                    b += (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    n += 1;
                }
            }
            k += 1;
        }
        let (d_rad, field_ut) = if n > 0 { (sd.atan2(cd), b / n as f64) } else { (f64::NAN, f64::NAN) };
        out.push(CompassStep { t_s: s.t_s, raw_heading_rad: s.heading_rad, d_rad, field_ut });
        prev_t = s.t_s;
    }
    out
}

/// Surveys one raw recording end to end: attitude, PDR steps, magnetic features, then labelling and RPs
/// ([`survey_walk`]). Errors: fewer than two truth points (checked first, naming the walk), no
/// accelerometer or gyroscope, an attitude alignment that never completed.
pub fn survey_recording(rec: &Recording, config: &Config, model: Option<&StepModel>) -> Result<WalkSurvey> {
    let name = walk_name(rec);
    if rec.truth.len() < 2 {
        return Err(Error::insufficient(
            format!("walk `{name}`"),
            format!("has {} truth point(s); walk-survey labelling needs at least two", rec.truth.len()),
        ));
    }
    if rec.accel_mps2.is_empty() || rec.gyro_rps.is_empty() {
        return Err(Error::insufficient(
            format!("walk `{name}`"),
            "the survey needs the accelerometer (steps) and the gyroscope (heading); the recording lacks one",
        ));
    }
    let track = survey_attitude(rec, config)?;
    let raw_heading = raw_heading_track(&track);
    let steps = pdr_steps_along(rec, &raw_heading, config, model);
    let (mag, mag_stats) = if rec.mag_ut.is_empty() {
        (None, MagSeriesStats::default())
    } else {
        let (m, st) = mag_feature_series(rec, &track, &config.magnetic, config.survey.max_mag_gap_s);
        (Some(m), st)
    };
    let mut w = survey_walk(rec, &steps, mag.as_ref(), config)?;
    w.compass = compass_steps(rec, &track, &raw_heading, &steps);
    if !w.floor_transitions.is_empty() && !rec.pressure_hpa.t_s.is_empty() {
        // The barometer over each floor change: the detected change between the two truth points.
        let step_t_s: Vec<f64> = steps.iter().map(|s| s.t_s).collect();
        match crate::floor::baro::detect_floor_changes(
            &rec.pressure_hpa.t_s,
            &rec.pressure_hpa.value,
            &step_t_s,
            &config.floor.baro,
        ) {
            Ok(track) => {
                for tr in &mut w.floor_transitions {
                    tr.altitude_change_m = track
                        .changes
                        .iter()
                        .find(|c| c.start_t_s >= tr.t_from_s && c.end_t_s <= tr.t_to_s)
                        .map(|c| c.altitude_change_m);
                }
            }
            Err(e) => w.notes.push(format!("barometer: not used for the floor changes ({e})")),
        }
    }
    w.notes.extend(track.notes.iter().map(|n| format!("attitude: {n}")));
    w.notes.push(format!("{} steps detected", steps.len()));
    if mag_stats.no_attitude + mag_stats.out_of_range + mag_stats.invalid > 0 {
        w.notes.push(format!(
            "magnetometer: {} samples used, {} without attitude, {} out of range, {} invalid",
            mag_stats.used, mag_stats.no_attitude, mag_stats.out_of_range, mag_stats.invalid
        ));
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::AttitudeEpoch;

    fn epoch(t_s: f64, q: [f64; 4]) -> AttitudeEpoch {
        AttitudeEpoch {
            t_s,
            q_nav_device: q,
            heading_rad: 0.0,
            gyro_bias_rps: [0.0; 3],
            gyro_bias_std_rps: [0.0; 3],
            flags: 0,
            gyro_heading_rad: 0.0,
        }
    }

    #[test]
    fn attitude_is_interpolated_on_the_short_arc_and_not_across_gaps() {
        let h = std::f64::consts::FRAC_PI_4;
        // A rotation about the vertical by 0 and by 90 degrees; the second stored with the opposite sign.
        let q0 = [1.0, 0.0, 0.0, 0.0];
        let q1 = [-(h.cos()), 0.0, 0.0, -(h.sin())];
        let track =
            AttitudeTrack { epochs: vec![epoch(1.0, q0), epoch(1.1, q1), epoch(5.0, q0)], ..Default::default() };
        let q = track.q_nav_device_at(1.05, 0.5).unwrap();
        // Half-way: 45 degrees about z, w > 0 (the short way).
        let half = std::f64::consts::FRAC_PI_8;
        assert!((q[0] - half.cos()).abs() < 1e-12 && (q[3] - half.sin()).abs() < 1e-12, "{q:?}");
        assert!(track.q_nav_device_at(0.5, 0.5).is_none());
        assert!(track.q_nav_device_at(3.0, 0.5).is_none(), "a 3.9 s gap is not bridged");
        assert_eq!(track.q_nav_device_at(5.0, 0.5), Some(q0));
    }

    #[test]
    fn features_of_a_level_phone_are_the_field_itself() {
        // Phone lying flat (device = ENU), field 20 uT north and 40 uT down.
        let mut rec = Recording::default();
        for i in 0..100 {
            rec.mag_ut.push(i as f64 * 0.02, [0.0, 20.0, -40.0]);
        }
        rec.mag_ut.push(2.0, [0.0, 0.0, 0.0]);
        let track = AttitudeTrack {
            epochs: (0..=20).map(|i| epoch(i as f64 * 0.1, [1.0, 0.0, 0.0, 0.0])).collect(),
            ..Default::default()
        };
        let mcfg = Config::default().magnetic;
        let (series, stats) = mag_feature_series(&rec, &track, &mcfg, 0.5);
        assert_eq!(stats.used, 100);
        assert_eq!(stats.out_of_range, 1, "a zero reading is a missing one");
        let b = 2000f64.sqrt();
        for f in &series.feat_ut {
            assert!((f[0] - b).abs() < 1e-9 && (f[1] - 40.0).abs() < 1e-9 && (f[2] - 20.0).abs() < 1e-9, "{f:?}");
        }
    }
}
