//! The strategy `dr` (thesis label A): PDR alone, through the position-tracking filter with no fixes.
//!
//! Steps come from the accelerometer, their lengths from the step model (a fitted one for the device when
//! given, Weinberg otherwise), and their headings from the attitude track. The start is the "known start
//! pose" the competitions give: the position of the first truth point, and the heading that makes the dead-
//! reckoned displacement over the first truth segment point along that segment. That second part also fixes
//! the constant offset between the phone's reference direction and the walking direction, whatever the
//! heading reference of the attitude track (magnetic north, or wherever it started).

use super::heading::HeadingTrack;
use super::length::{step_turn_rad, truth_segments_turning, StepModel, TruthSegment};
use super::steps::{StepEvent, StepStats};
use super::stream::PdrStream;
use super::{HeadingSource, Step};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::filter::{FilterInit, PositionFilter};
use crate::recording::Recording;
use crate::trajectory::Trajectory;
use crate::units::{rad_to_deg, wrap_pi};

/// How `dr` starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DrInit {
    /// Position of the first truth point; heading from the direction of the first truth segment (the first
    /// truth point at least `pdr.init_baseline_m` away), matched against the dead-reckoned displacement over
    /// the same time span.
    FirstTruthPose,
    /// An explicit start: walking heading `heading_rad` at time `t_s`.
    Pose {
        /// Start time, seconds.
        t_s: f64,
        /// East, metres.
        x_m: f64,
        /// North, metres.
        y_m: f64,
        /// Walking heading, clockwise from north, radians.
        heading_rad: f64,
        /// Floor.
        floor: i32,
    },
}

/// Everything `dr` computed.
#[derive(Clone, Debug, PartialEq)]
pub struct DrOutput {
    /// The trajectory: the start epoch, then one epoch per step after the start.
    pub trajectory: Trajectory,
    /// Every detected step of the recording (also those before the start), with length and heading
    /// (offset applied).
    pub steps: Vec<Step>,
    /// Index of the first step after the start in `steps`.
    pub first_used_step: usize,
    /// What the step detector saw.
    pub stats: StepStats,
    /// Offset added to the attitude heading track to get the walking heading, radians.
    pub heading_offset_rad: f64,
    /// The step model used.
    pub model: StepModel,
}

/// Truth segments of one training walk for the step-length fit, each step with its turn feature: the steps
/// and their heading changes are those `dr` sees (the attitude module and the streaming PDR, so the fit and
/// the run agree on both). A walk `dr` cannot run (no gyroscope, no attitude alignment) still gives its
/// segments, with straight steps (turn features zero).
pub fn walk_truth_segments(rec: &Recording, cfg: &Config, walk: u32) -> Vec<TruthSegment> {
    // With the turn term off (cap 0) every turn feature is zero: the detector alone is enough.
    let run = if cfg.pdr.turn_cap_rad > 0.0 {
        dead_reckon(rec, cfg, &DrInit::FirstTruthPose, None)
    } else {
        Err(Error::insufficient("turn term", "pdr.turn_cap_rad = 0"))
    };
    match run {
        Ok(out) => {
            let events: Vec<StepEvent> = out.steps.iter().map(|s| s.event).collect();
            let turns: Vec<f64> = out.steps.iter().map(|s| step_turn_rad(s.dheading_rad, &cfg.pdr)).collect();
            truth_segments_turning(&events, &turns, &rec.truth, walk)
        }
        Err(_) => {
            let (events, _) = super::steps::detect_steps(&rec.accel_mps2, &cfg.pdr);
            truth_segments_turning(&events, &[], &rec.truth, walk)
        }
    }
}

/// The strategy `dr` with the default step model (Weinberg): the trajectory alone.
pub fn run_dr(rec: &Recording, cfg: &Config, init: &DrInit) -> Result<Trajectory> {
    Ok(dead_reckon(rec, cfg, init, None)?.trajectory)
}

/// The strategy `dr`: the attitude module (`attitude::run_attitude`) gives the heading track, then
/// [`run_dr_with_heading`]. `model` is the device's fitted step model, if any.
///
/// Errors: no gyroscope (heading changes need it), no accelerometer, an attitude alignment that never
/// completed (too short a log), no truth point for [`DrInit::FirstTruthPose`].
pub fn dead_reckon(rec: &Recording, cfg: &Config, init: &DrInit, model: Option<&StepModel>) -> Result<DrOutput> {
    if rec.gyro_rps.is_empty() {
        return Err(Error::insufficient(
            "gyroscope",
            "dr needs the gyroscope for the heading changes between steps; the recording has none",
        ));
    }
    let att = crate::attitude::run_attitude(rec, &cfg.attitude)?;
    let track = HeadingTrack::from_attitude(&att, cfg.pdr.heading_source_mode);
    let mut out = run_dr_with_heading(rec, cfg, init, model, &track)?;
    out.trajectory.notes.push(match cfg.pdr.heading_source_mode {
        HeadingSource::Gyro => {
            "walking heading: the gyro with the attitude filter's bias estimate, without its heading \
             corrections (pdr.heading_source_mode = gyro)"
                .into()
        }
        HeadingSource::Attitude => {
            "walking heading: the attitude filter's rotation about the vertical, its corrections included \
             (pdr.heading_source_mode = attitude)"
                .into()
        }
    });
    out.trajectory.notes.extend(att.notes.iter().map(|n| format!("attitude: {n}")));
    Ok(out)
}

/// Runs `dr` with a given heading track (the integrated attitude heading, see [`HeadingTrack`]).
///
/// Errors: no accelerometer, no heading track, no truth point with [`DrInit::FirstTruthPose`], a
/// non-finite pose. A walk with no steps is not an error: the trajectory is the start epoch alone, with a
/// note.
pub fn run_dr_with_heading(
    rec: &Recording,
    cfg: &Config,
    init: &DrInit,
    model: Option<&StepModel>,
    track: &HeadingTrack,
) -> Result<DrOutput> {
    let pcfg = &cfg.pdr;
    if rec.accel_mps2.is_empty() {
        return Err(Error::insufficient(
            "accelerometer",
            "dr needs the accelerometer to detect steps; the recording has none",
        ));
    }
    if track.is_empty() {
        return Err(Error::insufficient("attitude", "dr needs a heading track; the attitude track is empty"));
    }
    let model = match model {
        Some(m) => {
            m.validate()?;
            m.clone()
        }
        None => StepModel::default_weinberg(pcfg),
    };
    // Replay the recording through the streaming PDR (offset 0: the raw attitude heading per step), feeding
    // every heading epoch up to each accelerometer sample's time first, as a phone would see them.
    let mut stream = PdrStream::new(pcfg, model.clone());
    let mut raw_steps: Vec<Step> = Vec::with_capacity(rec.accel_mps2.len() / 20);
    let mut j = 0;
    for (t, a) in rec.accel_mps2.t_s.iter().zip(&rec.accel_mps2.xyz) {
        while j < track.len() && track.t_s[j] <= *t {
            stream.push_heading(track.t_s[j], track.psi_rad[j]);
            j += 1;
        }
        raw_steps.extend(stream.push_accel(*t, *a));
    }
    while j < track.len() {
        stream.push_heading(track.t_s[j], track.psi_rad[j]);
        j += 1;
    }
    raw_steps.extend(stream.finish());
    let stats = stream.stats();
    let events: Vec<StepEvent> = raw_steps.iter().map(|s| s.event).collect();
    let lengths: Vec<f64> = raw_steps.iter().map(|s| s.length_m).collect();
    let raw_heading: Vec<f64> = raw_steps.iter().map(|s| s.heading_rad).collect();
    let mut notes = Vec::new();

    let (t0, x0, y0, floor, offset) = match *init {
        DrInit::Pose { t_s, x_m, y_m, heading_rad, floor } => {
            if ![t_s, x_m, y_m, heading_rad].iter().all(|v| v.is_finite()) {
                return Err(Error::invalid("dr start pose", format!("not finite: {init:?}")));
            }
            let at = track.at(t_s).unwrap_or(0.0);
            (t_s, x_m, y_m, floor, heading_rad - at)
        }
        DrInit::FirstTruthPose => {
            let Some(p0) = rec.truth.first() else {
                return Err(Error::insufficient(
                    "dr start pose",
                    "the known start pose needs truth points; the recording has none",
                ));
            };
            let baseline_m = pcfg.init_baseline_m;
            let offset = match rec.truth.iter().skip(1).find(|p| (p.x_m - p0.x_m).hypot(p.y_m - p0.y_m) >= baseline_m) {
                None => {
                    notes.push(format!(
                        "no truth point {baseline_m} m from the first (pdr.init_baseline_m): initial heading taken \
                         from the attitude frame as it is (no phone-to-walk offset)"
                    ));
                    0.0
                }
                Some(p1) => {
                    let chord = (p1.x_m - p0.x_m).atan2(p1.y_m - p0.y_m);
                    let (mut de, mut dn) = (0.0, 0.0);
                    for (k, e) in events.iter().enumerate() {
                        let share = time_share(e, p0.t_s, p1.t_s);
                        de += share * lengths[k] * raw_heading[k].sin();
                        dn += share * lengths[k] * raw_heading[k].cos();
                    }
                    if de.hypot(dn) > 0.5 {
                        chord - de.atan2(dn)
                    } else {
                        notes.push("no steps on the first truth segment: heading offset from the mean attitude heading over it".into());
                        chord - track.mean_over(p0.t_s, p1.t_s).unwrap_or(0.0)
                    }
                }
            };
            (p0.t_s, p0.x_m, p0.y_m, p0.floor, offset)
        }
    };
    let offset = wrap_pi(offset);

    let steps: Vec<Step> = raw_steps.iter().map(|s| Step { heading_rad: s.heading_rad + offset, ..*s }).collect();

    let start_heading = track.at(t0).unwrap_or(0.0) + offset;
    let mut filter = PositionFilter::new(&FilterInit::pose(t0, x0, y0, start_heading, floor), &cfg.filter)?;
    let mut traj = Trajectory { strategy: "dr".into(), ..Default::default() };
    traj.epochs.push(filter.epoch());
    let first_used_step = steps.partition_point(|s| s.event.t_s <= t0);
    let mut prev_heading = start_heading;
    for s in &steps[first_used_step..] {
        // The first step may have begun before the start: only its share after t0 counts.
        let share = time_share(&s.event, t0, f64::INFINITY);
        filter.predict_step(s.event.t_s, share * s.length_m, s.heading_rad - prev_heading)?;
        prev_heading = s.heading_rad;
        traj.epochs.push(filter.epoch());
    }

    let used = steps.len() - first_used_step;
    notes.push(format!(
        "{} steps detected ({} after the start at {:.1} s, {} walking bouts); step model: {}",
        steps.len(),
        used,
        t0,
        stats.bouts,
        describe(&model)
    ));
    notes.push(format!("heading offset (walking minus attitude track): {:.1} deg", rad_to_deg(offset)));
    if stats.short_bouts > 0 {
        notes.push(format!(
            "{} steps in {} bouts shorter than pdr.min_bout_steps were dropped (standing, shuffling or turning on \
             the spot)",
            stats.short_bout_steps, stats.short_bouts
        ));
    }
    if used == 0 {
        notes.push(
            "no steps after the start: the walker stood still (or the phone was not carried); position held".into(),
        );
    }
    if stats.peaks > 0 && stats.merged_too_fast as f64 > 0.3 * stats.peaks as f64 {
        notes.push(format!(
            "{} of {} acceleration peaks came faster than pdr.min_step_period_s and were merged: vibration or \
             shaking rather than walking?",
            stats.merged_too_fast, stats.peaks
        ));
    }
    if stats.skipped_samples > 0 || stats.gaps > 0 {
        notes.push(format!(
            "accelerometer: {} samples skipped (non-finite or backwards), {} gaps longer than pdr.max_step_period_s",
            stats.skipped_samples, stats.gaps
        ));
    }
    traj.notes = notes;
    Ok(DrOutput { trajectory: traj, steps, first_used_step, stats, heading_offset_rad: offset, model })
}

/// Share of a step's duration [t - period, t] that lies inside [a, b].
fn time_share(e: &StepEvent, a: f64, b: f64) -> f64 {
    if e.period_s <= 0.0 {
        return if e.t_s > a && e.t_s <= b { 1.0 } else { 0.0 };
    }
    let overlap = e.t_s.min(b) - (e.t_s - e.period_s).max(a);
    (overlap / e.period_s).clamp(0.0, 1.0)
}

fn describe(m: &StepModel) -> String {
    use super::length::StepLaw;
    let fitted = if m.fit.is_some() { format!("fitted for {:?}", m.device) } else { "default, no fit".into() };
    match m.law {
        StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
            format!("linear a={a_m_per_hz:.4} b={b_m_per_m2s4:.4} c={c_m:.4} d={d_m_per_rad:.4} ({fitted})")
        }
        StepLaw::Weinberg { k } => format!("weinberg K={k:.4} ({fitted})"),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::pdr::steps::tests::{synth_accel, Carry, Rng};
    use crate::recording::TruthPoint;

    /// A synthetic walk: legs of (steps, turn after the leg in rad), fixed step period and length. Returns the
    /// recording (accelerometer, truth at each corner) and a heading track standing in for the attitude
    /// module: the true heading plus a constant phone-to-walk offset and a small gyro drift.
    pub fn synthetic_walk(
        legs: &[(usize, f64)],
        start_heading: f64,
        step_len: f64,
        offset: f64,
        drift_rps: f64,
        seed: u64,
    ) -> (Recording, HeadingTrack, Vec<(f64, f64, f64)>) {
        let period = 0.55;
        let t_start = 3.0;
        let mut step_times = Vec::new();
        let mut truth = Vec::new();
        let mut path = Vec::new(); // (t, e, n) at every step
        let (mut e, mut n, mut psi, mut t) = (10.0, -5.0, start_heading, t_start);
        truth.push(TruthPoint { t_s: t, x_m: e, y_m: n, floor: 0 });
        let mut headings = vec![(t_start - 3.0, psi)];
        for (count, turn) in legs {
            for _ in 0..*count {
                t += period;
                step_times.push(t);
                e += step_len * psi.sin();
                n += step_len * psi.cos();
                path.push((t, e, n));
                headings.push((t - period / 2.0, psi));
            }
            truth.push(TruthPoint { t_s: t, x_m: e, y_m: n, floor: 0 });
            // The turn happens over the next step's first half.
            headings.push((t + 0.1, psi));
            psi += turn;
            headings.push((t + 0.25, psi));
        }
        let t_end = t + 3.0;
        headings.push((t_end, psi));
        let rec = Recording {
            accel_mps2: synth_accel(&step_times, t_end, 50.0, Carry::InFront, seed),
            truth,
            ..Default::default()
        };
        // Heading track sampled at 50 Hz from the piecewise-linear truth heading, with offset and drift, and
        // a little seeded noise.
        let mut rng = Rng(seed ^ 0x9e37);
        let mut track = HeadingTrack::default();
        let mut j = 0;
        let steps = (t_end * 50.0) as usize;
        for i in 0..steps {
            let ti = i as f64 / 50.0;
            while j + 1 < headings.len() - 1 && headings[j + 1].0 <= ti {
                j += 1;
            }
            let (ta, pa) = headings[j];
            let (tb, pb) = headings[(j + 1).min(headings.len() - 1)];
            let u = if tb > ta { ((ti - ta) / (tb - ta)).clamp(0.0, 1.0) } else { 1.0 };
            let h = pa + u * (pb - pa);
            track.t_s.push(ti);
            track.psi_rad.push(h - offset + drift_rps * ti + 0.002 * rng.normal());
        }
        (rec, track, path)
    }

    #[test]
    fn the_turn_term_shortens_the_turning_steps_only() {
        // Two right-angle corners: with d = -0.3 m/rad the steps through them are shorter by 0.3 times their
        // capped heading change, every other step keeps the (2-7) length.
        let legs = [(15, std::f64::consts::FRAC_PI_2), (15, -std::f64::consts::FRAC_PI_2), (15, 0.0)];
        let (rec, track, _) = synthetic_walk(&legs, 0.0, 0.7, 0.0, 0.0, 5);
        let cfg = Config::default();
        let linear = |d| StepModel {
            device: "synthetic".into(),
            law: crate::pdr::StepLaw::Linear { a_m_per_hz: 0.1, b_m_per_m2s4: 0.0, c_m: 0.5, d_m_per_rad: d },
            fit: None,
        };
        let plain = run_dr_with_heading(&rec, &cfg, &DrInit::FirstTruthPose, Some(&linear(0.0)), &track).unwrap();
        let turn = run_dr_with_heading(&rec, &cfg, &DrInit::FirstTruthPose, Some(&linear(-0.3)), &track).unwrap();
        assert_eq!(plain.steps.len(), turn.steps.len());
        let mut turning = 0;
        for (p, t) in plain.steps.iter().zip(&turn.steps) {
            let expect = p.length_m - 0.3 * crate::pdr::step_turn_rad(p.dheading_rad, &cfg.pdr);
            assert!((t.length_m - expect.max(cfg.pdr.min_step_length_m)).abs() < 1e-9, "{p:?} {t:?}");
            if p.dheading_rad.abs() > 0.3 {
                turning += 1;
                assert!(t.length_m < p.length_m - 0.09, "{p:?} {t:?}");
            } else if p.dheading_rad.abs() < 0.01 {
                assert!((t.length_m - p.length_m).abs() < 0.003, "{p:?} {t:?}");
            }
        }
        // Each corner turns over one or two steps.
        assert!((2..=4).contains(&turning), "{turning} turning steps");
        // This recording has no gyroscope (the heading track is given), so `dr` cannot run on it alone: its
        // fit segments are still there, with straight steps; the same with the turn term off.
        let segs = crate::pdr::walk_truth_segments(&rec, &cfg, 0);
        assert_eq!(segs.len(), 3);
        assert!(segs.iter().all(|s| s.sum_turn_rad == 0.0 && s.steps > 10.0), "{segs:?}");
        let mut off = cfg.clone();
        off.pdr.turn_cap_rad = 0.0;
        assert_eq!(crate::pdr::walk_truth_segments(&rec, &off, 0), segs);
    }

    #[test]
    fn a_simulated_walk_with_turns_is_reproduced() {
        let legs = [(20, std::f64::consts::FRAC_PI_2), (15, -std::f64::consts::FRAC_PI_2), (25, 3.0), (20, 0.0)];
        let (rec, track, path) = synthetic_walk(&legs, 0.4, 0.7, 0.6, 0.0, 21);
        let cfg = Config::default();
        // Calibrate K to this synthetic gait so the test checks geometry, not the default constant.
        let (events, _) = crate::pdr::detect_steps(&rec.accel_mps2, &cfg.pdr);
        let mean_qr = events.iter().map(|e| e.swing_mps2.powf(0.25)).sum::<f64>() / events.len() as f64;
        let law = crate::pdr::StepLaw::Weinberg { k: 0.7 / mean_qr };
        let model = StepModel { device: "synthetic".into(), law, fit: None };
        let out = run_dr_with_heading(&rec, &cfg, &DrInit::FirstTruthPose, Some(&model), &track).unwrap();
        assert_eq!(out.steps.len(), 80, "{:?}", out.stats);
        assert!((rad_to_deg(wrap_pi(out.heading_offset_rad - 0.6))).abs() < 1.0, "offset {}", out.heading_offset_rad);
        let traj = &out.trajectory;
        assert_eq!(traj.epochs.len(), 81);
        // Every step epoch is near the true position of that step.
        let mut worst: f64 = 0.0;
        for (ep, (_, e, n)) in traj.epochs[1..].iter().zip(&path) {
            worst = worst.max((ep.x_m - e).hypot(ep.y_m - n));
        }
        assert!(worst < 1.5, "worst error {worst} m over {} m walked", 80.0 * 0.7);
        for ep in &traj.epochs {
            assert!(ep.x_m.is_finite() && ep.y_m.is_finite() && ep.heading_rad.is_finite());
            let c = ep.cov_xy_m2;
            assert!(c[0][0] > 0.0 && c[1][1] > 0.0 && c[0][0] * c[1][1] - c[0][1] * c[1][0] > 0.0);
        }
        // The covariance grows along a walk without fixes.
        let first = traj.epochs[1].cov_xy_m2;
        let last = traj.epochs[80].cov_xy_m2;
        assert!(last[0][0] + last[1][1] > 10.0 * (first[0][0] + first[1][1]));
    }

    #[test]
    fn standing_still_keeps_the_start_and_says_so() {
        let rec = Recording { accel_mps2: synth_accel(&[], 20.0, 50.0, Carry::InFront, 2), ..Default::default() };
        let rec = Recording {
            truth: vec![
                TruthPoint { t_s: 1.0, x_m: 3.0, y_m: 4.0, floor: 2 },
                TruthPoint { t_s: 15.0, x_m: 3.0, y_m: 4.5, floor: 2 },
            ],
            ..rec
        };
        let track = HeadingTrack { t_s: vec![0.0, 20.0], psi_rad: vec![0.1, 0.1] };
        let out = run_dr_with_heading(&rec, &Config::default(), &DrInit::FirstTruthPose, None, &track).unwrap();
        assert!(out.steps.is_empty());
        assert_eq!(out.trajectory.epochs.len(), 1);
        let ep = out.trajectory.epochs[0];
        assert_eq!((ep.x_m, ep.y_m, ep.floor), (3.0, 4.0, 2));
        assert!(out.trajectory.notes.iter().any(|n| n.contains("stood still")), "{:?}", out.trajectory.notes);
    }

    #[test]
    fn missing_inputs_are_clear_errors() {
        let (rec, track, _) = synthetic_walk(&[(10, 0.0)], 0.0, 0.7, 0.0, 0.0, 3);
        let cfg = Config::default();
        let mut no_truth = rec.clone();
        no_truth.truth.clear();
        let e = run_dr_with_heading(&no_truth, &cfg, &DrInit::FirstTruthPose, None, &track).unwrap_err();
        assert!(matches!(e, Error::InsufficientData { .. }) && e.to_string().contains("truth"), "{e}");
        let mut no_acc = rec.clone();
        no_acc.accel_mps2 = Default::default();
        let e = run_dr_with_heading(&no_acc, &cfg, &DrInit::FirstTruthPose, None, &track).unwrap_err();
        assert!(e.to_string().contains("accelerometer"), "{e}");
        let e = run_dr_with_heading(&rec, &cfg, &DrInit::FirstTruthPose, None, &HeadingTrack::default()).unwrap_err();
        assert!(e.to_string().contains("attitude"), "{e}");
        let bad = DrInit::Pose { t_s: 0.0, x_m: f64::NAN, y_m: 0.0, heading_rad: 0.0, floor: 0 };
        assert!(run_dr_with_heading(&rec, &cfg, &bad, None, &track).is_err());
    }

    #[test]
    fn dead_reckon_needs_a_gyroscope_and_runs_the_attitude_module() {
        let (rec, _, path) = synthetic_walk(&[(30, 0.0)], 0.5, 0.7, 0.0, 0.0, 12);
        let e = dead_reckon(&rec, &Config::default(), &DrInit::FirstTruthPose, None).unwrap_err();
        assert!(matches!(e, Error::InsufficientData { .. }) && e.to_string().contains("gyroscope"), "{e}");
        // With a still gyroscope (a straight walk), the attitude module runs and dr follows the walk.
        let mut rec = rec;
        for (t, _) in rec.accel_mps2.t_s.iter().zip(0..) {
            rec.gyro_rps.push(*t, [0.0, 0.0, 0.0]);
        }
        let out = dead_reckon(&rec, &Config::default(), &DrInit::FirstTruthPose, None).unwrap();
        let last = out.trajectory.epochs.last().unwrap();
        let (_, e, n) = path.last().unwrap();
        // Direction from the first truth segment; the default Weinberg length sets the distance.
        let along = ((last.x_m - 10.0) * 0.5f64.sin() + (last.y_m + 5.0) * 0.5f64.cos()) / (e - 10.0).hypot(n + 5.0);
        let across = ((last.x_m - 10.0) * 0.5f64.cos() - (last.y_m + 5.0) * 0.5f64.sin()).abs();
        assert!(along > 0.5 && along < 1.5 && across < 1.0, "along {along}, across {across} m");
    }

    #[test]
    fn a_very_short_walk_still_gives_a_trajectory() {
        // Three steps, truth points 1.5 m apart: too short for the initial heading segment.
        let (rec, track, _) = synthetic_walk(&[(3, 0.0)], 1.0, 0.5, 0.2, 0.0, 4);
        let out = run_dr_with_heading(&rec, &Config::default(), &DrInit::FirstTruthPose, None, &track).unwrap();
        assert_eq!(out.trajectory.epochs.len(), 1 + out.steps.len() - out.first_used_step);
        assert!(out.trajectory.notes.iter().any(|n| n.contains("no truth point")), "{:?}", out.trajectory.notes);
        assert!(out.trajectory.epochs.iter().all(|e| e.x_m.is_finite()));
    }

    #[test]
    fn an_explicit_pose_start() {
        let (rec, track, path) = synthetic_walk(&[(30, 0.0)], 0.0, 0.7, 0.0, 0.0, 8);
        let cfg = Config::default();
        let init = DrInit::Pose { t_s: 3.0, x_m: 10.0, y_m: -5.0, heading_rad: 0.0, floor: 0 };
        let out = run_dr_with_heading(&rec, &cfg, &init, None, &track).unwrap();
        let last = out.trajectory.epochs.last().unwrap();
        let (_, e, n) = path.last().unwrap();
        // Heading right (north); the default Weinberg length sets the distance.
        assert!((last.x_m - e).abs() < 1.0, "{} vs {e}", last.x_m);
        assert!(last.y_m > -5.0 && (n - last.y_m).abs() < 0.6 * 21.0);
    }
}
