//! Batch replay: a [`Recording`]'s streams merged in time order and pushed through an [`Engine`], exactly
//! the calls a phone would make (every strategy, `dr` included); the known start pose of `--init truth`;
//! and the steps of a recording for the step-length fit.

use std::sync::Arc;

use super::diagnostics::Diagnostics;
use super::engine::Engine;
use super::frontend::Frontend;
use super::odometry::time_share;
use super::prepared::PreparedMap;
use super::start::{known_start_truth_points, StartPose};
use super::Strategy;
use crate::attitude::{gyro_bias_prior_for, GyroBiasPrior, GyroSource};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::pdr::{detect_steps, step_turn_rad, truth_segments_turning, Step, StepModel, TruthSegment};
use crate::recording::Recording;
use crate::trajectory::Trajectory;

/// How a batch run starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// The known start pose from the recording's truth ([`truth_start_pose`]; `--init truth`).
    Truth,
    /// From nothing: no truth used (`--init none`; the start comes from WiFi, the compass and the map).
    Nothing,
    /// An explicit pose.
    Pose(StartPose),
}

/// One event of a recording, as the engine takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReplayEvent<'a> {
    /// Gyroscope, rad/s, device frame.
    Gyro([f64; 3]),
    /// Accelerometer, m/s^2, device frame.
    Accel([f64; 3]),
    /// Magnetometer, uT, device frame.
    Mag([f64; 3]),
    /// One WiFi scan (AP indices of the recording's `bssids`).
    Wifi(&'a crate::recording::WifiScan),
    /// Barometer, hPa.
    Pressure(f64),
    /// One BLE advertisement (beacon index of the recording's `ble_ids`).
    Ble(&'a crate::recording::BleObs),
}

/// Every sample of a recording in time order, each stream's samples in their order; on equal times gyro,
/// accelerometer, magnetometer, WiFi, barometer, BLE (the engine's reorder order). What a phone pushes, one
/// event at a time; the batch replay and the C ABI's log streams both read it.
pub struct RecordingEvents<'a> {
    rec: &'a Recording,
    /// Next index per stream, in the order of the ranks.
    next: [usize; 6],
}

impl<'a> RecordingEvents<'a> {
    /// The events of `rec`.
    pub fn new(rec: &'a Recording) -> Self {
        RecordingEvents { rec, next: [0; 6] }
    }
}

impl<'a> Iterator for RecordingEvents<'a> {
    type Item = (f64, ReplayEvent<'a>);

    fn next(&mut self) -> Option<Self::Item> {
        let r = self.rec;
        let n = &self.next;
        let times = [
            r.gyro_rps.t_s.get(n[0]).copied(),
            r.accel_mps2.t_s.get(n[1]).copied(),
            r.mag_ut.t_s.get(n[2]).copied(),
            r.wifi.get(n[3]).map(|s| s.t_s),
            r.pressure_hpa.t_s.get(n[4]).copied(),
            r.ble.get(n[5]).map(|b| b.t_s),
        ];
        // The earliest; on equal times the lowest rank (strict `<` keeps the first).
        let mut best: Option<(usize, f64)> = None;
        for (k, t) in times.iter().enumerate() {
            if let Some(t) = *t {
                if best.is_none_or(|(_, bt)| t < bt) {
                    best = Some((k, t));
                }
            }
        }
        let (k, t) = best?;
        let i = self.next[k];
        self.next[k] += 1;
        let ev = match k {
            0 => ReplayEvent::Gyro(r.gyro_rps.xyz[i]),
            1 => ReplayEvent::Accel(r.accel_mps2.xyz[i]),
            2 => ReplayEvent::Mag(r.mag_ut.xyz[i]),
            3 => ReplayEvent::Wifi(&r.wifi[i]),
            4 => ReplayEvent::Pressure(r.pressure_hpa.value[i]),
            _ => ReplayEvent::Ble(&r.ble[i]),
        };
        Some((t, ev))
    }
}

/// Pushes one event of a recording into `engine`. `ap_of` maps the recording's AP indices to the map's
/// ([`PreparedMap::index_names`]); `scan` is scratch space for the scan.
pub fn push_event(engine: &mut Engine, t_s: f64, ev: &ReplayEvent<'_>, ap_of: &[u32], scan: &mut Vec<(u32, f64)>) {
    match *ev {
        ReplayEvent::Gyro(v) => engine.push_gyro(t_s, v),
        ReplayEvent::Accel(v) => engine.push_accel(t_s, v),
        ReplayEvent::Mag(v) => engine.push_mag(t_s, v),
        ReplayEvent::Wifi(s) => {
            scan.clear();
            scan.extend(s.obs.iter().map(|o| (ap_of.get(o.ap as usize).copied().unwrap_or(u32::MAX), o.rss_dbm)));
            engine.push_wifi(t_s, scan);
        }
        ReplayEvent::Pressure(p) => engine.push_pressure(t_s, p),
        ReplayEvent::Ble(b) => engine.push_ble(t_s, b.beacon, b.rss_dbm),
    }
}

/// The gyro bias prior of the recording's gyro stream, as the attitude replay picks it
/// (`attitude::gyro_bias_prior_for`: OS-calibrated when the log also carries the uncalibrated stream). A
/// streaming caller replaying a recording sets it with [`Engine::set_gyro_bias_prior`].
pub fn gyro_prior(rec: &Recording, cfg: &Config) -> GyroBiasPrior {
    gyro_bias_prior_for(rec, &cfg.attitude, GyroSource::Calibrated)
}

/// The known start of `--init truth` and what it took from the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownStart {
    /// The pose.
    pub pose: StartPose,
    /// It is made of the truth points `0..truth_points_used` ([`known_start_truth_points`]): scoring leaves
    /// them out, and a strategy's output must not change when any later truth point moves.
    pub truth_points_used: usize,
}

/// The known start pose the competitions give (`--init truth`): the first truth point's time, position and
/// floor, and the walking heading that makes the dead-reckoned displacement from the first truth point to
/// the first one at least `pdr.init_baseline_m` away point along their chord (docs/algorithms/pdr.md). The
/// dead reckoning is the engine's own front end, run over the start of the recording, so the engine
/// reproduces the same attitude heading at the start. Nothing else of the truth is read.
///
/// Errors: no truth point; an attitude that never aligns after the first truth point.
pub fn truth_start_pose(rec: &Recording, cfg: &Config, model: Option<&StepModel>) -> Result<KnownStart> {
    let Some(p0) = rec.truth.first().copied() else {
        return Err(Error::insufficient("start pose", "--init truth needs truth points; the recording has none"));
    };
    let baseline = cfg.pdr.init_baseline_m;
    let used = known_start_truth_points(&rec.truth, baseline);
    // The chord's end, when the rule found one (the last point it uses).
    let p1 = (used >= 2).then(|| rec.truth[used - 1]);
    let model = model.cloned().unwrap_or_else(|| StepModel::default_weinberg(&cfg.pdr));
    let mut front = Frontend::new(cfg, model, Some(gyro_prior(rec, cfg)))?;
    let mut raw0: Option<f64> = None;
    let mut steps: Vec<Step> = Vec::new();
    // Replay past the chord's end by long enough for its last step to come out of the detector, which holds
    // the first steps of a bout until it has `min_bout_steps`.
    let stop_s = p1.map_or(p0.t_s, |p| p.t_s) + (cfg.pdr.min_bout_steps as f64 + 2.0) * cfg.pdr.max_step_period_s;
    for (t, ev) in RecordingEvents::new(rec) {
        match ev {
            ReplayEvent::Gyro(v) => {
                front.gyro(t, v);
                if raw0.is_none() && front.attitude().is_aligned() && front.aligned_at_s().is_some() && t >= p0.t_s {
                    raw0 = Some(front.raw_heading_rad());
                }
            }
            ReplayEvent::Accel(v) => steps.extend(front.accel(t, v)),
            ReplayEvent::Mag(v) => {
                front.mag(t, v);
            }
            ReplayEvent::Wifi(_) | ReplayEvent::Pressure(_) | ReplayEvent::Ble(_) => {}
        }
        if t > stop_s && raw0.is_some() {
            break;
        }
    }
    let Some(raw0) = raw0 else {
        return Err(Error::insufficient(
            "start pose",
            format!("the attitude never aligned after the first truth point ({:.1} s)", p0.t_s),
        ));
    };
    let min_sigma = crate::units::deg_to_rad(cfg.filter.init_heading_sigma_deg);
    let chord_sigma = |len: f64| cfg.fusion.start_chord_sigma_m.atan2(len.max(1e-3)).max(min_sigma);
    let heading_sigma = chord_sigma(p1.map_or(baseline, |p| (p.x_m - p0.x_m).hypot(p.y_m - p0.y_m)));
    let offset = match p1 {
        None => 0.0,
        Some(p1) => {
            let chord = (p1.x_m - p0.x_m).atan2(p1.y_m - p0.y_m);
            let (mut de, mut dn) = (0.0, 0.0);
            for s in &steps {
                let share = time_share(&s.event, p0.t_s, p1.t_s);
                de += share * s.length_m * s.heading_rad.sin();
                dn += share * s.length_m * s.heading_rad.cos();
            }
            if de.hypot(dn) > 0.5 {
                chord - de.atan2(dn)
            } else {
                chord - raw0
            }
        }
    };
    let mut pose = StartPose::pose(p0.t_s, p0.x_m, p0.y_m, raw0 + crate::units::wrap_pi(offset), p0.floor);
    pose.heading_sigma_rad = Some(heading_sigma);
    Ok(KnownStart { pose, truth_points_used: used })
}

/// What a batch run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutput {
    /// Epochs, every fix offered, and the run's notes.
    pub trajectory: Trajectory,
    /// The offline smoother's trajectory, when `particle.enable_smoothing` kept the particles' past
    /// (strategy `pf`); scored apart from the causal one, never mixed with it.
    pub smoothed: Option<Trajectory>,
    /// Every confirmed step with its length and walking heading in the site frame (the steps before the
    /// start get the start's heading offset too).
    pub steps: Vec<Step>,
    /// What the engine saw and did.
    pub diagnostics: Diagnostics,
    /// The known start and the truth points it used, for `Init::Truth`.
    pub known_start: Option<KnownStart>,
}

/// Runs `strategy` over `rec` (see [`run_with_output`]) and returns the trajectory.
pub fn run(
    map: &Arc<PreparedMap>,
    rec: &Recording,
    strategy: Strategy,
    cfg: &Config,
    init: &Init,
    model: Option<&StepModel>,
) -> Result<Trajectory> {
    Ok(run_with_output(map, rec, strategy, cfg, init, model)?.trajectory)
}

/// Runs `strategy` over `rec`: every sample pushed through an [`Engine`] in time order, then
/// [`Engine::finish`].
///
/// Errors: a recording that breaks its invariants; no accelerometer or gyroscope for a strategy that
/// needs steps; `Init::Truth` without truth points; an attitude that never aligns; the errors of
/// [`Engine::new`].
pub fn run_with_output(
    map: &Arc<PreparedMap>,
    rec: &Recording,
    strategy: Strategy,
    cfg: &Config,
    init: &Init,
    model: Option<&StepModel>,
) -> Result<RunOutput> {
    rec.validate()?;
    let plan = super::Plan::new(strategy, cfg)?;
    let needs_steps = plan.needs_steps;
    // Without WiFi a strategy whose output is WiFi fixes, or one that must start from WiFi (`--init none`),
    // would give an empty trajectory (issue 18, defect 10): say so instead.
    let wifi_output = plan.output == super::OutputOf::WifiFixes;
    if rec.wifi.is_empty() && (wifi_output || (matches!(init, Init::Nothing) && plan.runs_estimator)) {
        let why =
            if wifi_output { "outputs WiFi fixes" } else { "starts from WiFi without a known pose (--init none)" };
        return Err(Error::insufficient("WiFi", format!("{} {why}; the recording has no WiFi scan", strategy.name())));
    }
    if needs_steps && rec.accel_mps2.is_empty() {
        return Err(Error::insufficient(
            "accelerometer",
            format!("{} needs the accelerometer for steps; the recording has none", strategy.name()),
        ));
    }
    if needs_steps && rec.gyro_rps.is_empty() {
        return Err(Error::insufficient(
            "gyroscope",
            format!("{} needs the gyroscope for the heading; the recording has none", strategy.name()),
        ));
    }
    let known_start = match init {
        Init::Truth if needs_steps => Some(truth_start_pose(rec, cfg, model)?),
        // A single-scan WiFi strategy needs only the start position (the heading is not used).
        Init::Truth => Some(truth_start_pose(rec, cfg, model).or_else(|e| match rec.truth.first() {
            Some(p) => {
                Ok(KnownStart { pose: StartPose::pose(p.t_s, p.x_m, p.y_m, 0.0, p.floor), truth_points_used: 1 })
            }
            None => Err(e),
        })?),
        Init::Pose(_) | Init::Nothing => None,
    };
    let pose = match init {
        Init::Pose(p) => Some(*p),
        _ => known_start.map(|k| k.pose),
    };
    let mut engine = Engine::new(map.clone(), strategy, cfg, pose, model.cloned())?;
    engine.set_gyro_bias_prior(gyro_prior(rec, cfg))?;
    let ap_of = map.index_names(&rec.bssids);
    let mut scan: Vec<(u32, f64)> = Vec::new();
    for (t, ev) in RecordingEvents::new(rec) {
        push_event(&mut engine, t, &ev, &ap_of, &mut scan);
    }
    // Read after `finish`: the events of the last `fusion.reorder_window_s` are processed only when the
    // buffer is flushed, and a short log may align among them (issue 18, defect 9).
    let (trajectory, smoothed, mut steps, diagnostics) = engine.finish_with_smoothed();
    if needs_steps && diagnostics.aligned_at_s.is_none() {
        return Err(Error::insufficient(
            "attitude alignment",
            format!(
                "the attitude never aligned (no gap-free stretch of attitude.alignment_window_s = {} s with \
                 accelerometer samples)",
                cfg.attitude.alignment_window_s
            ),
        ));
    }
    // Steps confirmed before the start carry the attitude heading without the offset found at the start.
    for s in &mut steps[..diagnostics.steps_before_start as usize] {
        s.heading_rad += diagnostics.heading_offset_rad;
    }
    // Offline, the walk before the filter's first estimate is known in hindsight too.
    let smoothed = smoothed.map(|mut t| {
        super::smoother::backfill_before_start(&mut t, &steps);
        t
    });
    Ok(RunOutput { trajectory, smoothed, steps, diagnostics, known_start })
}

/// The steps of `rec` as the engine's front end makes them (attitude filter, streaming PDR; no start, so
/// the walking heading is the attitude track's), with the detector's counters. Errors: no accelerometer or
/// gyroscope; a recording that breaks its invariants.
pub fn replay_steps(rec: &Recording, cfg: &Config, model: Option<&StepModel>) -> Result<Vec<Step>> {
    rec.validate()?;
    if rec.accel_mps2.is_empty() || rec.gyro_rps.is_empty() {
        return Err(Error::insufficient("steps", "the front end needs the accelerometer and the gyroscope"));
    }
    let model = model.cloned().unwrap_or_else(|| StepModel::default_weinberg(&cfg.pdr));
    let mut front = Frontend::new(cfg, model, Some(gyro_prior(rec, cfg)))?;
    let mut steps = Vec::new();
    for (t, ev) in RecordingEvents::new(rec) {
        match ev {
            ReplayEvent::Gyro(v) => front.gyro(t, v),
            ReplayEvent::Accel(v) => steps.extend(front.accel(t, v)),
            ReplayEvent::Mag(v) => {
                front.mag(t, v);
            }
            ReplayEvent::Wifi(_) | ReplayEvent::Pressure(_) | ReplayEvent::Ble(_) => {}
        }
    }
    steps.extend(front.finish());
    Ok(steps)
}

/// Truth segments of one training walk for the step-length fit, each step with its turn feature: the steps
/// and their heading changes are the ones the engine sees ([`replay_steps`]), so the fit and the run agree
/// on both. A walk the front end cannot replay (no gyroscope) still gives its segments, with straight
/// steps (turn features zero).
pub fn walk_truth_segments(rec: &Recording, cfg: &Config, walk: u32) -> Vec<TruthSegment> {
    // With the turn term off (cap 0) every turn feature is zero: the detector alone is enough.
    let steps = if cfg.pdr.turn_cap_rad > 0.0 { replay_steps(rec, cfg, None).ok() } else { None };
    match steps {
        Some(steps) => {
            let events: Vec<_> = steps.iter().map(|s| s.event).collect();
            let turns: Vec<f64> = steps.iter().map(|s| step_turn_rad(s.dheading_rad, &cfg.pdr)).collect();
            truth_segments_turning(&events, &turns, &rec.truth, walk)
        }
        None => {
            let (events, _) = detect_steps(&rec.accel_mps2, &cfg.pdr);
            truth_segments_turning(&events, &[], &rec.truth, walk)
        }
    }
}
