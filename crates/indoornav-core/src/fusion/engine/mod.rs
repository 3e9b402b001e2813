//! The streaming engine: one walk, one strategy, events in, estimates and diagnostics out.
//!
//! Per event, after the reorder buffer: the gyro, accelerometer and magnetometer go through the front end
//! (attitude filter, PDR, magnetic features); a confirmed step predicts the estimator and may trigger
//! magnetic matching; a WiFi scan goes to the WiFi locator. What each fix is for comes from the strategy's
//! [`Plan`]; how it enters the estimator from its level-2 rule (`crate::qc`). Everything offered is
//! recorded with its outcome. The WiFi and magnetic feeds live in [`wifi`] and [`magnetic`].

pub mod health;
mod magnetic;
mod wifi;

use std::sync::Arc;

use super::diagnostics::{condition, notes, Diagnostics, Estimate, Mode, NoteContext, Output, StartKind};
use super::estimator::{Estimator, KalmanEstimator};
use super::frontend::{Frontend, MagSample};
use super::mag_pipe::MagPipe;
use super::odometry::{time_share, Odometry};
use super::particle::ParticleFilter;
use super::plan::{EstimatorKind, OutputOf, Plan};
use super::prepared::PreparedMap;
use super::reorder::{Event, Payload, Reorder};
use super::start::{Start, StartPose, WifiStart};
use super::{FusionConfig, Strategy};
use crate::attitude::GyroBiasPrior;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::filter::FilterInit;
use crate::floor::baro::BaroFloorDetector;
use crate::floor::FloorTracker;
use crate::pdr::{Step, StepModel};
use crate::trajectory::{Epoch, EpochKind, FixRecord, FixSource, Trajectory};
use crate::wifi::{ProfileLink, WifiLocator};

const MAX_PENDING_EVENTS: usize = 1 << 16;

/// The streaming engine. See the module documentation.
pub struct Engine {
    map: Arc<PreparedMap>,
    plan: Plan,
    cfg: Config,
    fc: FusionConfig,
    reorder: Reorder,
    front: Frontend,
    model: StepModel,
    start: Start,
    /// Time from which the output counts: the start's time (or -inf when no start is needed).
    start_t_s: f64,
    wifi: Option<WifiLocator>,
    mag: Option<MagPipe>,
    estimator: Option<Box<dyn Estimator>>,
    /// The walking heading of the last step the estimator took, radians.
    prev_heading_rad: f64,
    /// The floor everything is on: the start's, then the floor tracker's.
    floor: i32,
    /// The floor tracker (WiFi floor likelihoods, barometric changes); it decides only on maps of several
    /// floors.
    floors: FloorTracker,
    multi_floor: bool,
    /// The barometric floor-change detector (maps of several floors).
    baro: Option<BaroFloorDetector>,
    /// The floor a change still under way leads to (the altitude has moved far enough; the detector has
    /// not confirmed it yet).
    provisional_floor: Option<i32>,
    floor_lik: Vec<(i32, f64)>,
    odometry: Odometry,
    links: Vec<ProfileLink>,
    /// The last scan's fingerprint distance to every RP (for an estimator that weighs hypotheses by them).
    rp_rms_db: Vec<f64>,
    last_wifi_fix: Option<(f64, [f64; 2])>,
    last_wifi_scan_s: f64,
    last_good_mag_s: f64,
    last_saturated_s: f64,
    last_fix_used_s: f64,
    in_dr_only: bool,
    gate_rejections: usize,
    /// How consistent the recent WiFi fixes were with the filter (their learned sigmas).
    wifi_bias: wifi::WifiBias,
    /// The PDR track and the WiFi fixes that passed level 1, for the re-fit after a divergence.
    recent: WifiStart,
    last_step_s: f64,
    outside: bool,
    latest: Option<Epoch>,
    last_out_t_s: f64,
    now_s: f64,
    out: Output,
    diag: Diagnostics,
    scratch: Vec<u32>,
}

impl Engine {
    /// An engine for one walk. `init` is a known start pose, or `None` to start from WiFi alone. `model` is
    /// the step-length model (the default Weinberg model when `None`).
    ///
    /// Errors: a configuration out of range, a prepared map made with another `[wifi]` or `[magnetic]`
    /// section, a start pose that is not finite, a WiFi start or a WiFi strategy on a map without WiFi RPs.
    pub fn new(
        map: Arc<PreparedMap>,
        strategy: Strategy,
        cfg: &Config,
        init: Option<StartPose>,
        model: Option<StepModel>,
    ) -> Result<Engine> {
        cfg.validate()?;
        map.check_config(cfg)?;
        let plan = Plan::new(strategy, cfg)?;
        let fc = cfg.fusion.clone();
        let model = model.unwrap_or_else(|| StepModel::default_weinberg(&cfg.pdr));
        let front = Frontend::new(cfg, model.clone(), None)?;
        if let Some(p) = &init {
            if !p.is_finite() {
                return Err(Error::invalid("start pose", format!("not finite: {p:?}")));
            }
        }
        let wifi_start = init.is_none() && plan.runs_estimator;
        if (plan.uses_wifi() || wifi_start) && map.radio().rp_count() < 2 {
            let why = if wifi_start { "the WiFi start" } else { "this strategy" };
            return Err(Error::insufficient(
                "site map",
                format!("{why} needs WiFi reference points; the map has {}", map.radio().rp_count()),
            ));
        }
        let wifi =
            if plan.uses_wifi() || wifi_start { Some(WifiLocator::new(&cfg.wifi, plan.wifi_method)?) } else { None };
        let mag = match plan.mm {
            Some(_) => Some(MagPipe::new(&cfg.magnetic, fc.mm_every_steps)?),
            None => None,
        };
        let mapped_floors = crate::floor::wifi::mapped_floors(map.radio());
        let multi_floor = mapped_floors.len() > 1;
        // Without a start: the one floor with a radio map when there is one (a plan may name other floors).
        let first_floor = match mapped_floors.as_slice() {
            [only] => *only,
            _ => map.floors().first().copied().unwrap_or(0),
        };
        let floors = FloorTracker::new(&mapped_floors, init.map(|p| p.floor), &cfg.floor);
        let (start, floor, start_t_s) = match init {
            Some(p) => (Start::Pose(p), p.floor, p.t_s),
            None if plan.runs_estimator && plan.estimator == EstimatorKind::Particle => {
                (Start::FirstScan, first_floor, f64::NEG_INFINITY)
            }
            None if plan.runs_estimator => (Start::Wifi(Box::default()), first_floor, f64::NEG_INFINITY),
            None => (Start::Done, first_floor, f64::NEG_INFINITY),
        };
        Ok(Engine {
            reorder: Reorder::new(fc.reorder_window_s),
            map,
            plan,
            cfg: cfg.clone(),
            fc,
            front,
            model,
            start,
            start_t_s,
            wifi,
            mag,
            estimator: None,
            prev_heading_rad: 0.0,
            floor,
            floors,
            multi_floor,
            baro: if multi_floor { Some(BaroFloorDetector::new(cfg.floor.baro.clone())?) } else { None },
            provisional_floor: None,
            floor_lik: Vec::new(),
            odometry: Odometry::default(),
            links: Vec::new(),
            rp_rms_db: Vec::new(),
            last_wifi_fix: None,
            last_wifi_scan_s: f64::NEG_INFINITY,
            last_good_mag_s: f64::NEG_INFINITY,
            last_saturated_s: f64::NEG_INFINITY,
            last_fix_used_s: f64::NEG_INFINITY,
            in_dr_only: false,
            gate_rejections: 0,
            wifi_bias: wifi::WifiBias::default(),
            recent: WifiStart::default(),
            last_step_s: f64::NEG_INFINITY,
            outside: false,
            latest: None,
            last_out_t_s: f64::NEG_INFINITY,
            now_s: f64::NEG_INFINITY,
            out: Output::default(),
            diag: Diagnostics::default(),
            scratch: Vec::new(),
        })
    }

    /// Tells the engine where its gyro samples come from (an Android `TYPE_GYROSCOPE` stream is already
    /// calibrated by the OS: `GyroBiasPrior::OsCalibrated`), overriding `attitude.gyro_bias_prior_mode`.
    /// Only before the first event. Errors: events were pushed already.
    pub fn set_gyro_bias_prior(&mut self, prior: GyroBiasPrior) -> Result<()> {
        let d = &self.diag;
        let events = d.accel_events + d.gyro_events + d.mag_events + d.wifi_events + d.pressure_events + d.ble_events;
        if events + d.invalid_time_events > 0 {
            return Err(Error::invalid("gyro bias prior", "set it before the first event"));
        }
        self.front = Frontend::new(&self.cfg, self.model.clone(), Some(prior))?;
        Ok(())
    }

    /// The strategy.
    pub fn strategy(&self) -> Strategy {
        self.plan.strategy
    }

    /// What the strategy does.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The prepared map.
    pub fn map(&self) -> &Arc<PreparedMap> {
        &self.map
    }

    /// One accelerometer sample (m/s^2, device frame).
    pub fn push_accel(&mut self, t_s: f64, f_mps2: [f64; 3]) {
        self.diag.accel_events += 1;
        self.push(t_s, Payload::Accel(f_mps2));
    }

    /// One gyroscope sample (rad/s, device frame).
    pub fn push_gyro(&mut self, t_s: f64, w_rps: [f64; 3]) {
        self.diag.gyro_events += 1;
        self.push(t_s, Payload::Gyro(w_rps));
    }

    /// One magnetometer sample (uT, device frame).
    pub fn push_mag(&mut self, t_s: f64, m_ut: [f64; 3]) {
        self.diag.mag_events += 1;
        self.push(t_s, Payload::Mag(m_ut));
    }

    /// One WiFi scan: (AP index in the prepared map, see [`PreparedMap::ap_index`], RSS dBm).
    /// An AP read twice keeps its strongest reading (counted in `Diagnostics::health`).
    pub fn push_wifi(&mut self, t_s: f64, scan: &[(u32, f64)]) {
        self.diag.wifi_events += 1;
        let mut scan = scan.to_vec();
        self.clean_scan(&mut scan);
        self.push(t_s, Payload::Wifi(scan));
    }

    /// One barometer sample (hPa).
    pub fn push_pressure(&mut self, t_s: f64, pressure_hpa: f64) {
        self.diag.pressure_events += 1;
        self.push(t_s, Payload::Pressure(pressure_hpa));
    }

    /// One BLE advertisement: the beacon (the caller's own index) and its RSS (dBm). No strategy positions
    /// with BLE yet: the advertisements are put in time order and counted.
    pub fn push_ble(&mut self, t_s: f64, beacon: u32, rss_dbm: f64) {
        self.diag.ble_events += 1;
        self.push(t_s, Payload::Ble(beacon, rss_dbm));
    }

    fn push(&mut self, t_s: f64, payload: Payload) {
        if !t_s.is_finite() {
            self.diag.invalid_time_events += 1;
            return;
        }
        self.reorder.push(t_s, payload);
        while let Some(ev) = self.reorder.pop_ready() {
            self.process(ev);
        }
        while self.reorder.len() > MAX_PENDING_EVENTS {
            // A stream stuck at one time would grow the buffer without bound: release the oldest.
            self.diag.overflow_events += 1;
            if let Some(ev) = self.reorder.pop() {
                self.process(ev);
            }
        }
        let st = self.reorder.stats();
        self.diag.reordered_events = st.reordered;
        self.diag.late_events = st.dropped_late;
    }

    /// Processes every buffered event (the end of a stream, or before reading an estimate that must not lag
    /// by the reorder window).
    pub fn flush(&mut self) {
        while let Some(ev) = self.reorder.pop() {
            self.process(ev);
        }
    }

    /// Takes the epochs, fixes and steps produced since the last call.
    pub fn drain(&mut self) -> Output {
        std::mem::take(&mut self.out)
    }

    /// Diagnostics so far.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The current estimate (`None` before the first one).
    pub fn estimate(&self) -> Option<Estimate> {
        let now = self.now_s;
        let since_fix = if self.last_fix_used_s.is_finite() { now - self.last_fix_used_s } else { f64::INFINITY };
        let conditions = self.conditions();
        let fixes_only = |l: Epoch| (l, Mode::FixesOnly);
        // The estimator's state now, made by what was output last.
        let kind = self.latest.map_or(EpochKind::Start, |l| l.kind);
        let (epoch, mode) = match (&self.estimator, self.plan.output) {
            (Some(e), OutputOf::Estimator) => {
                let tracking = self.plan.estimator_takes_fixes && since_fix <= self.fc.dr_only_after_s;
                (e.epoch(self.floor, kind), if tracking { Mode::Tracking } else { Mode::DeadReckoning })
            }
            (Some(e), _) => self.latest.map(fixes_only).unwrap_or((e.epoch(self.floor, kind), Mode::DeadReckoning)),
            (None, _) => self.latest.map(fixes_only)?,
        };
        let mode = match mode {
            Mode::Tracking | Mode::DeadReckoning if self.diag.health.inertial_stale() => {
                if self.plan.estimator_takes_fixes && self.plan.uses_wifi() {
                    Mode::WifiOnly
                } else {
                    Mode::Holding
                }
            }
            m => m,
        };
        Some(Estimate { epoch, mode, conditions, now_s: now, since_fix_s: since_fix })
    }

    fn conditions(&self) -> u32 {
        use condition::*;
        let now = self.now_s;
        let window = self.fc.dr_only_after_s;
        let mut c = 0;
        if !self.front.attitude().is_aligned() {
            c |= NOT_ALIGNED;
        }
        if self.plan.runs_estimator && self.estimator.is_none() {
            c |= NOT_STARTED;
        }
        if self.wifi.is_some() && self.plan.uses_wifi() {
            if now - self.last_wifi_scan_s > window {
                c |= NO_WIFI_SCANS;
            } else if self.diag.wifi.last_used_s.is_none_or(|t| now - t > window) {
                c |= WIFI_REJECTED;
            }
        }
        if self.mag.is_some() {
            if now - self.last_saturated_s <= window {
                c |= MAG_SATURATED;
            }
            if now - self.last_good_mag_s > window {
                c |= MAG_MISSING;
            }
            if self.diag.mm.last_used_s.is_none_or(|t| now - t > window) {
                c |= MM_REJECTED;
            }
        }
        if self.outside {
            c |= OUTSIDE_MAP;
        }
        c | self.health_conditions()
    }

    /// Ends the stream: flushes the buffer, takes the steps still waiting, and returns the whole output
    /// (epochs and fixes as the trajectory, with the run's notes; the steps) and the diagnostics (for a
    /// batch run; a streaming app drains as it goes).
    pub fn finish(self) -> (Trajectory, Vec<Step>, Diagnostics) {
        let (traj, _, steps, diag) = self.finish_with_smoothed();
        (traj, steps, diag)
    }

    /// [`finish`](Self::finish), and the offline smoother's trajectory when the estimator kept its past
    /// (`particle.enable_smoothing`): the causal trajectory's epochs, each from the start on at the smoothed
    /// position of the last state kept no later than it. Never mixed with the causal one.
    pub fn finish_with_smoothed(mut self) -> (Trajectory, Option<Trajectory>, Vec<Step>, Diagnostics) {
        self.flush();
        for step in self.front.finish() {
            self.on_step(step);
        }
        self.diag.step_stats = self.front.step_stats();
        let ad = self.front.attitude().diagnostics();
        let ctx = NoteContext {
            map_notes: self.map.notes(),
            aligned_at_s: ad.aligned_at_s,
            alignment_used_mag: ad.alignment_used_mag,
            needs_start: self.plan.runs_estimator,
            start_t_s: self.start_t_s,
            wifi_method: self.plan.wifi_method.name(),
            outside_map_m: self.fc.outside_map_m,
            step_model: self.model.describe(),
            heading_source: self.cfg.pdr.heading_source_mode,
        };
        let mut notes = notes(&self.diag, &ctx);
        if let (true, Some(m)) = (self.mm_off_by_survey(), self.mm_survey_model()) {
            notes.push(format!(
                "magnetic matching was not used on floor {}: there the survey's own magnetic fixes (leave one walk \
                 out) had a median error of {:.1} m in a {:.0} m search circle, no better than chance ({:.1} m)",
                m.floor,
                m.median_error_m,
                m.search_radius_m,
                m.chance_median_error_m()
            ));
        }
        let out = std::mem::take(&mut self.out);
        let traj =
            Trajectory { strategy: self.plan.strategy.name().into(), epochs: out.epochs, fixes: out.fixes, notes };
        let smoothed = self
            .estimator
            .as_ref()
            .and_then(|e| e.smoothed_track())
            .map(|track| crate::fusion::smoother::smoothed_trajectory(&traj, &track));
        (traj, smoothed, out.steps, self.diag)
    }

    // --- processing ----------------------------------------------------------------------------------------

    fn process(&mut self, ev: Event) {
        self.now_s = self.now_s.max(ev.t_s);
        let t = ev.t_s;
        let source = match ev.payload {
            Payload::Accel(_) => health::Source::Accel,
            Payload::Gyro(_) => health::Source::Gyro,
            Payload::Mag(_) => health::Source::Mag,
            Payload::Wifi(_) => health::Source::Wifi,
            Payload::Pressure(_) | Payload::Ble(..) => health::Source::Other,
        };
        self.health_event(source, t);
        match ev.payload {
            Payload::Gyro(w) => {
                self.front.gyro(t, w);
                if self.diag.aligned_at_s.is_none() {
                    self.diag.aligned_at_s = self.front.aligned_at_s();
                }
                self.try_start_pose(t);
            }
            Payload::Accel(a) => {
                if let Some(step) = self.front.accel(t, a) {
                    self.on_step(step);
                }
            }
            Payload::Mag(m) => self.on_mag(t, m),
            Payload::Wifi(scan) => {
                self.health_before_fix(t);
                if !self.wifi_alone(t, &scan) {
                    self.on_wifi(t, &scan);
                }
            }
            Payload::Pressure(p) => {
                if p.is_finite() {
                    self.diag.last_pressure_hpa = Some(p);
                }
                self.on_pressure(t, p);
            }
            Payload::Ble(..) => {}
        }
    }

    /// Starts the estimator at `init` (the known pose or a WiFi fit). The first epoch is output for a known
    /// pose (every strategy: the given start is where the output begins) and, from WiFi, by the strategies
    /// that output the estimator.
    fn start_estimator(&mut self, init: &FilterInit, kind: StartKind) -> bool {
        let est: Box<dyn Estimator> = match self.plan.estimator {
            EstimatorKind::Kalman => match KalmanEstimator::new(init, &self.cfg.filter) {
                Ok(k) => Box::new(k),
                Err(_) => return false,
            },
            EstimatorKind::Particle => {
                match ParticleFilter::at_pose(init, &self.cfg.particle, &self.cfg.filter, self.map.walkable()) {
                    Ok(p) => Box::new(p),
                    Err(_) => return false,
                }
            }
        };
        self.started(est, init, kind);
        true
    }

    /// Takes a started estimator: the output begins here (a known pose is output by every strategy; a start
    /// from WiFi by the strategies that output the estimator).
    fn started(&mut self, est: Box<dyn Estimator>, init: &FilterInit, kind: StartKind) {
        self.estimator = Some(est);
        self.prev_heading_rad = init.heading_rad;
        self.start = Start::Done;
        self.start_t_s = init.t_s;
        self.floor = if self.multi_floor { self.floors.floor().unwrap_or(init.floor) } else { init.floor };
        self.diag.started_at_s = Some(init.t_s);
        self.diag.start = kind;
        self.diag.heading_offset_rad = self.front.heading_offset_rad();
        if kind == StartKind::KnownPose || self.plan.output == OutputOf::Estimator {
            self.emit_estimate(EpochKind::Start);
        }
    }

    fn try_start_pose(&mut self, t_s: f64) {
        let Start::Pose(p) = self.start else { return };
        if !self.front.attitude().is_aligned() || t_s < p.t_s || self.front.aligned_at_s().is_none() {
            return;
        }
        // Walking heading = attitude track + offset; the pose gives it at its time.
        let raw = self.front.raw_heading_rad();
        self.front.set_heading_offset(p.heading_rad - raw);
        if !self.start_estimator(&p, StartKind::KnownPose) {
            // Checked finite in `new`; a filter that cannot start leaves the engine without a start.
            self.start = Start::Done;
        }
    }

    fn on_mag(&mut self, t_s: f64, m_ut: [f64; 3]) {
        let sample = self.front.mag(t_s, m_ut);
        self.diag.mag_saturated = self.front.mag_saturated;
        self.diag.mag_missing = self.front.mag_missing;
        let features = match sample {
            MagSample::Good(f) => {
                self.last_good_mag_s = t_s;
                f
            }
            MagSample::Saturated(f) => {
                self.last_saturated_s = t_s;
                f
            }
            MagSample::Missing => None,
        };
        if let (Some(pipe), Some(f)) = (self.mag.as_mut(), features) {
            pipe.features(t_s, f);
        }
    }

    /// A barometer sample: the detector's confirmed floor changes go to the floor tracker.
    fn on_pressure(&mut self, t_s: f64, pressure_hpa: f64) {
        let Some(baro) = self.baro.as_mut() else { return };
        // A refused sample (not finite, out of range, out of order) is counted by the detector and skipped.
        if baro.push_pressure(t_s, pressure_hpa).is_err() {
            return;
        }
        self.floors.set_barometer(true);
        // The storey height the survey measured, else the configured one.
        let height_m = self.map.storey_height_m().unwrap_or(baro.config().storey_height_m);
        for c in baro.take_changes() {
            self.floors.observe_floor_change(c.altitude_change_m, height_m);
            self.diag.baro_floor_changes += 1;
        }
        // A change under way: once the altitude has moved by a floor change's least size, show the floor it
        // leads to now rather than when the new level has lasted long enough to confirm it (landmarks sit at
        // the foot and head of stairs).
        let min_m = baro.config().min_change_floor_ratio * height_m;
        self.provisional_floor = baro
            .pending_change_m()
            .filter(|dh| dh.abs() >= min_m)
            .and_then(|dh| self.floors.floor_after_change(dh, height_m));
        self.apply_tracked_floor();
    }

    fn on_step(&mut self, step: Step) {
        if let Some(baro) = self.baro.as_mut() {
            let _ = baro.push_step(step.event.t_s); // an out-of-order step is skipped
        }
        self.diag.steps += 1;
        self.diag.steps_before_start += self.estimator.is_none() as u64;
        self.out.steps.push(step);
        let t = step.event.t_s;
        let prev_step_s = self.last_step_s;
        self.last_step_s = self.last_step_s.max(t);
        let mut scale = 1.0;
        if let Some(est) = self.estimator.as_mut() {
            scale = 1.0 + est.step_scale();
            let share = time_share(&step.event, self.start_t_s, f64::INFINITY);
            let dpsi = step.heading_rad - self.prev_heading_rad;
            self.prev_heading_rad = step.heading_rad;
            if t > est.t_s() && share > 0.0 && est.predict_step(t, share * step.length_m, dpsi) {
                if self.fc.reset_after_rejections_count > 0 {
                    self.recent.step(t, share * step.length_m, step.heading_rad);
                }
                let length_m = share * step.length_m * (1.0 + est.step_scale());
                self.odometry.step(t, length_m, est.heading_rad(), self.fc.profile_links_steps);
                if self.plan.output == OutputOf::Estimator {
                    self.emit_estimate(EpochKind::Step);
                }
                self.after_step(t, prev_step_s);
            }
        } else if let Start::Wifi(ws) = &mut self.start {
            ws.step(t, step.length_m, step.heading_rad);
        }
        if self.mag.is_some() {
            self.mag_step(t, step.length_m * scale, step.heading_rad);
        }
    }

    /// Bookkeeping after an estimator step: the dead-reckoning-only stretches and the mapped-area check.
    fn after_step(&mut self, t_s: f64, prev_step_s: f64) {
        let Some(est) = &self.estimator else { return };
        let [x, y] = est.position_m();
        self.outside =
            self.map.has_rps() && !self.map.is_mapped_near(x, y, self.floor, self.fc.outside_map_m, &mut self.scratch);
        if self.outside {
            self.diag.outside_map_steps += 1;
        }
        if !self.plan.estimator_takes_fixes || self.plan.output != OutputOf::Estimator {
            return;
        }
        let since = t_s - self.last_fix_used_s.max(self.start_t_s);
        if since > self.fc.dr_only_after_s {
            if !self.in_dr_only {
                self.in_dr_only = true;
                self.diag.dr_only_spans += 1;
            }
            self.diag.conditions_seen |= self.conditions();
        }
        if self.in_dr_only {
            self.diag.dr_only_s += if prev_step_s.is_finite() { (t_s - prev_step_s).max(0.0) } else { 0.0 };
        }
    }

    /// A fix was used at `t_s`: the dead-reckoning-only stretch ends, and an estimator strategy outputs its
    /// new state.
    fn fix_used(&mut self, t_s: f64, kind: EpochKind) {
        self.last_fix_used_s = self.last_fix_used_s.max(t_s);
        if self.in_dr_only {
            self.in_dr_only = false;
            self.diag.recoveries += 1;
        }
        if self.plan.output == OutputOf::Estimator {
            self.emit_estimate_at(kind, t_s);
        }
    }

    /// Outputs the estimator's state on the current floor.
    fn emit_estimate(&mut self, kind: EpochKind) {
        self.emit_estimate_at(kind, f64::NEG_INFINITY);
    }

    /// Outputs the estimator's state after a measurement at `t_s`: the epoch carries the measurement's
    /// time when it is later than the last step (someone standing still keeps being corrected, and the
    /// corrections must not all pile up at the time of the last step).
    fn emit_estimate_at(&mut self, kind: EpochKind, t_s: f64) {
        if let Some(mut e) = self.estimator.as_ref().map(|e| e.epoch(self.floor, kind)) {
            if t_s > e.t_s {
                e.t_s = t_s;
            }
            self.emit(e);
        }
    }

    fn emit(&mut self, mut e: Epoch) {
        if e.t_s < self.last_out_t_s {
            e.t_s = self.last_out_t_s;
        }
        self.last_out_t_s = e.t_s;
        self.latest = Some(e);
        self.out.epochs.push(e);
    }

    /// Records a fix offered and counts it under its source.
    fn record(&mut self, r: FixRecord) {
        match r.source {
            FixSource::Mm => self.diag.mm.count(&r),
            _ => self.diag.wifi.count(&r),
        }
        self.out.fixes.push(r);
    }
}
