//! One engine handle: the streaming [`Engine`] plus what the C side needs around it (BSSID lookup, the
//! queues of output read one item at a time, the diagnostics already reported).

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use indoornav_core::attitude::GyroBiasPrior;
use indoornav_core::fusion::{Diagnostics, Engine, Estimate, Mode, StartKind, StartPose};
use indoornav_core::trajectory::{Epoch, FixRecord};
use indoornav_core::wifi::UNKNOWN_AP;

use crate::map::Prepared;
use crate::status::{Failure, Res, INDOORNAV_DONE, INDOORNAV_ERR_FINISHED, INDOORNAV_ERR_OUT_OF_ORDER, INDOORNAV_OK};
use crate::types::*;

/// Output waiting to be read is capped; beyond it the oldest goes (counted in `output_dropped`).
const MAX_QUEUED: usize = 1 << 16;
/// The engine's own output buffer is moved into the queues this often, so an app that reads nothing
/// still runs in bounded memory.
const PULL_EVERY_PUSHES: u32 = 4096;

const _: () = {
    // The registry shares engines across threads behind a mutex.
    const fn is_send<T: Send>() {}
    is_send::<Engine>();
};

/// Counts of one `Diagnostics`, for the differences since the previous report.
#[derive(Clone, Copy, Default)]
struct Counts([u64; 22]);

impl Counts {
    fn of(d: &Diagnostics, refused: u64, dropped: u64) -> Counts {
        Counts([
            d.accel_events,
            d.gyro_events,
            d.mag_events,
            d.wifi_events,
            d.pressure_events,
            d.ble_events,
            refused,
            d.late_events,
            d.reordered_events,
            d.overflow_events,
            d.steps,
            d.wifi.attempts,
            d.wifi.used,
            d.mm.attempts,
            d.mm.used,
            d.dr_only_spans,
            d.recoveries,
            d.resets,
            d.outside_map_steps,
            d.mag_saturated,
            d.mag_missing,
            dropped,
        ])
    }
}

/// A running engine, or what is left of it once finished: the final diagnostics and the estimate as it
/// stood.
enum State {
    Live(Box<Engine>),
    Finished { diag: Box<Diagnostics>, estimate: Option<Estimate> },
}

pub(crate) struct EngineObj {
    state: State,
    prepared: Arc<Prepared>,
    beacons: HashMap<String, u32>,
    window_s: f64,
    dr_only_after_s: f64,
    scan: Vec<(u32, f64)>,
    lower: String,
    epochs: VecDeque<Epoch>,
    fixes: VecDeque<FixRecord>,
    dropped: u64,
    refused: u64,
    pushes: u32,
    reported: Counts,
}

fn nan_if_none(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

fn finite(what: &str, v: f64) -> Res<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Failure::invalid(format!("{what} = {v} is not finite; the event was not pushed")))
    }
}

impl EngineObj {
    pub fn new(engine: Engine, prepared: Arc<Prepared>, window_s: f64, dr_only_after_s: f64) -> EngineObj {
        EngineObj {
            state: State::Live(Box::new(engine)),
            prepared,
            beacons: HashMap::new(),
            window_s,
            dr_only_after_s,
            scan: Vec::new(),
            lower: String::new(),
            epochs: VecDeque::new(),
            fixes: VecDeque::new(),
            dropped: 0,
            refused: 0,
            pushes: 0,
            reported: Counts::default(),
        }
    }

    fn live(&mut self) -> Res<&mut Engine> {
        match &mut self.state {
            State::Live(e) => Ok(e),
            State::Finished { .. } => {
                Err(Failure::new(INDOORNAV_ERR_FINISHED, "the engine was finished: it takes no more events"))
            }
        }
    }

    fn diagnostics(&self) -> &Diagnostics {
        match &self.state {
            State::Live(e) => e.diagnostics(),
            State::Finished { diag, .. } => diag,
        }
    }

    pub fn set_gyro_prior(&mut self, prior: i32) -> Res<i32> {
        let p = match prior {
            INDOORNAV_GYRO_RAW => GyroBiasPrior::Raw,
            INDOORNAV_GYRO_OS_CALIBRATED => GyroBiasPrior::OsCalibrated,
            _ => return Err(Failure::invalid(format!("gyro prior {prior} is not one of INDOORNAV_GYRO_*"))),
        };
        self.live()?.set_gyro_bias_prior(p)?;
        Ok(INDOORNAV_OK)
    }

    /// Counts an event refused before the engine saw it.
    pub fn refuse(&mut self, why: Failure) -> Res<i32> {
        self.live()?;
        self.refused += 1;
        Err(why)
    }

    /// Checks the time and the values, pushes, and tells a late (dropped) event apart.
    fn push_with(&mut self, t_s: f64, values: &[f64], push: impl FnOnce(&mut Engine)) -> Res<i32> {
        let checked = finite("t_s", t_s).and_then(|_| match values.iter().position(|v| !v.is_finite()) {
            Some(i) => finite(&format!("value {} of {}", i + 1, values.len()), values[i]),
            None => Ok(()),
        });
        let engine = self.live()?;
        if let Err(e) = checked {
            self.refused += 1;
            return Err(e);
        }
        let late = engine.diagnostics().late_events;
        push(engine);
        let dropped_late = engine.diagnostics().late_events > late;
        self.pushes += 1;
        if self.pushes >= PULL_EVERY_PUSHES {
            self.pull();
        }
        if dropped_late {
            return Err(Failure::new(
                INDOORNAV_ERR_OUT_OF_ORDER,
                format!(
                    "the event at t_s = {t_s} is older than events already processed (events wait \
                     fusion.reorder_window_s = {} s for late ones; this one came later): dropped",
                    self.window_s
                ),
            ));
        }
        Ok(INDOORNAV_OK)
    }

    pub fn push_accel(&mut self, t_s: f64, v: [f64; 3]) -> Res<i32> {
        self.push_with(t_s, &v, |e| e.push_accel(t_s, v))
    }

    pub fn push_gyro(&mut self, t_s: f64, v: [f64; 3]) -> Res<i32> {
        self.push_with(t_s, &v, |e| e.push_gyro(t_s, v))
    }

    pub fn push_mag(&mut self, t_s: f64, v: [f64; 3]) -> Res<i32> {
        self.push_with(t_s, &v, |e| e.push_mag(t_s, v))
    }

    pub fn push_pressure(&mut self, t_s: f64, hpa: f64) -> Res<i32> {
        self.push_with(t_s, &[hpa], |e| e.push_pressure(t_s, hpa))
    }

    pub fn push_ble(&mut self, t_s: f64, beacon: &str, rss_dbm: f64) -> Res<i32> {
        let next = self.beacons.len() as u32;
        let index = *self.beacons.entry(beacon.to_string()).or_insert(next);
        self.push_with(t_s, &[rss_dbm], |e| e.push_ble(t_s, index, rss_dbm))
    }

    /// The AP index of a BSSID as the readers store them (trimmed, lower case).
    fn ap_index(&mut self, bssid: &str) -> u32 {
        if let Some(i) = self.prepared.aps.get(bssid) {
            return *i;
        }
        self.lower.clear();
        self.lower.push_str(bssid.trim());
        self.lower.make_ascii_lowercase();
        self.prepared.aps.get(self.lower.as_str()).copied().unwrap_or(UNKNOWN_AP)
    }

    /// One scan; `entries` yields (BSSID, RSS) or why an entry is wrong.
    pub fn push_wifi<'a>(&mut self, t_s: f64, entries: impl Iterator<Item = Res<(&'a str, f64)>>) -> Res<i32> {
        self.live()?;
        let mut scan = std::mem::take(&mut self.scan);
        scan.clear();
        let mut bad = None;
        for (k, e) in entries.enumerate() {
            match e.and_then(|(b, rss)| finite("rss_dbm", rss).map(|_| (b, rss))) {
                Ok((bssid, rss)) => {
                    let ap = self.ap_index(bssid);
                    scan.push((ap, rss));
                }
                Err(f) => {
                    bad = Some(Failure::new(f.code, format!("entry {k}: {}", f.message)));
                    break;
                }
            }
        }
        let r = match bad {
            Some(f) => self.refuse(f),
            None => self.push_with(t_s, &[], |e| e.push_wifi(t_s, &scan)),
        };
        self.scan = scan;
        r
    }

    pub fn flush(&mut self) -> Res<i32> {
        if let State::Live(e) = &mut self.state {
            e.flush();
        }
        Ok(INDOORNAV_OK)
    }

    /// Moves the engine's output into the queues.
    fn pull(&mut self) {
        self.pushes = 0;
        let State::Live(e) = &mut self.state else { return };
        let out = e.drain();
        self.enqueue(out.epochs, out.fixes);
    }

    fn enqueue(&mut self, epochs: Vec<Epoch>, fixes: Vec<FixRecord>) {
        self.epochs.extend(epochs);
        self.fixes.extend(fixes);
        while self.epochs.len() > MAX_QUEUED {
            self.epochs.pop_front();
            self.dropped += 1;
        }
        while self.fixes.len() > MAX_QUEUED {
            self.fixes.pop_front();
            self.dropped += 1;
        }
    }

    pub fn finish(&mut self) -> Res<i32> {
        if matches!(self.state, State::Finished { .. }) {
            return Ok(INDOORNAV_OK);
        }
        self.pull();
        let placeholder = State::Finished { diag: Box::default(), estimate: None };
        let State::Live(mut engine) = std::mem::replace(&mut self.state, placeholder) else {
            return Ok(INDOORNAV_OK);
        };
        engine.flush();
        let before = engine.estimate();
        let (traj, _steps, diag) = engine.finish();
        // The end releases the steps the detector still held: the state is the last epoch's.
        let estimate = before.map(|mut est| {
            if let Some(last) = traj.epochs.last() {
                est.epoch = *last;
            }
            est
        });
        self.state = State::Finished { diag: Box::new(diag), estimate };
        self.enqueue(traj.epochs, traj.fixes);
        Ok(INDOORNAV_OK)
    }

    pub fn estimate(&self) -> (i32, indoornav_estimate) {
        let est = match &self.state {
            State::Live(e) => e.estimate(),
            State::Finished { estimate, .. } => *estimate,
        };
        let d = self.diagnostics();
        let Some(est) = est else {
            let none = indoornav_estimate {
                struct_size: 0,
                mode: INDOORNAV_MODE_NO_ESTIMATE,
                t_s: f64::NAN,
                x_m: f64::NAN,
                y_m: f64::NAN,
                heading_rad: f64::NAN,
                cov_ee_m2: f64::NAN,
                cov_en_m2: f64::NAN,
                cov_nn_m2: f64::NAN,
                floor: 0,
                kind: INDOORNAV_EPOCH_START,
                conditions: 0,
                sources_used: 0,
                now_s: f64::NAN,
                since_fix_s: f64::INFINITY,
                wifi_last_used_s: nan_if_none(d.wifi.last_used_s),
                mm_last_used_s: nan_if_none(d.mm.last_used_s),
            };
            return (INDOORNAV_DONE, none);
        };
        let recent = |t: Option<f64>| t.is_some_and(|t| est.now_s - t <= self.dr_only_after_s);
        let mut sources = 0;
        if recent(d.wifi.last_used_s) {
            sources |= INDOORNAV_SOURCE_WIFI;
        }
        if recent(d.mm.last_used_s) {
            sources |= INDOORNAV_SOURCE_MM;
        }
        let e = est.epoch;
        let out = indoornav_estimate {
            struct_size: 0,
            mode: match est.mode {
                Mode::NoEstimate => INDOORNAV_MODE_NO_ESTIMATE,
                Mode::FixesOnly => INDOORNAV_MODE_FIXES_ONLY,
                Mode::Tracking => INDOORNAV_MODE_TRACKING,
                Mode::DeadReckoning => INDOORNAV_MODE_DEAD_RECKONING,
                Mode::WifiOnly => INDOORNAV_MODE_WIFI_ONLY,
                Mode::Holding => INDOORNAV_MODE_HOLDING,
            },
            t_s: e.t_s,
            x_m: e.x_m,
            y_m: e.y_m,
            heading_rad: e.heading_rad,
            cov_ee_m2: e.cov_xy_m2[0][0],
            cov_en_m2: e.cov_xy_m2[0][1],
            cov_nn_m2: e.cov_xy_m2[1][1],
            floor: e.floor,
            kind: epoch_kind_code(e.kind),
            conditions: est.conditions,
            sources_used: sources,
            now_s: est.now_s,
            since_fix_s: est.since_fix_s,
            wifi_last_used_s: nan_if_none(d.wifi.last_used_s),
            mm_last_used_s: nan_if_none(d.mm.last_used_s),
        };
        (INDOORNAV_OK, out)
    }

    pub fn next_epoch(&mut self) -> Option<indoornav_epoch> {
        if self.epochs.is_empty() {
            self.pull();
        }
        let e = self.epochs.pop_front()?;
        Some(indoornav_epoch {
            struct_size: 0,
            kind: epoch_kind_code(e.kind),
            t_s: e.t_s,
            x_m: e.x_m,
            y_m: e.y_m,
            heading_rad: e.heading_rad,
            cov_ee_m2: e.cov_xy_m2[0][0],
            cov_en_m2: e.cov_xy_m2[0][1],
            cov_nn_m2: e.cov_xy_m2[1][1],
            floor: e.floor,
        })
    }

    pub fn next_fix(&mut self) -> Option<indoornav_fix> {
        if self.fixes.is_empty() {
            self.pull();
        }
        let f = self.fixes.pop_front()?;
        Some(indoornav_fix {
            struct_size: 0,
            source: fix_source_code(f.source),
            used: f.used as i32,
            t_s: f.t_s,
            x_m: f.x_m,
            y_m: f.y_m,
            sigma_m: f.sigma_m,
            innovation_m: f.innovation_m,
            cost: f.cost,
            reason: reason_ptr(f.reason),
        })
    }

    /// The counts since the previous call and the state now.
    pub fn diagnostics_since_last(&mut self) -> indoornav_diagnostics {
        let d = self.diagnostics();
        let now = Counts::of(d, self.refused, self.dropped);
        let prev = self.reported;
        let c: Vec<u64> = now.0.iter().zip(prev.0).map(|(a, b)| a.saturating_sub(b)).collect();
        let out = indoornav_diagnostics {
            struct_size: 0,
            start_kind: match d.start {
                StartKind::NotStarted => INDOORNAV_START_NONE,
                StartKind::KnownPose => INDOORNAV_START_KNOWN_POSE,
                StartKind::Wifi => INDOORNAV_START_WIFI,
            },
            accel_events: c[0],
            gyro_events: c[1],
            mag_events: c[2],
            wifi_events: c[3],
            pressure_events: c[4],
            ble_events: c[5],
            refused_events: c[6],
            late_events: c[7],
            reordered_events: c[8],
            overflow_events: c[9],
            steps: c[10],
            wifi_attempts: c[11],
            wifi_used: c[12],
            mm_attempts: c[13],
            mm_used: c[14],
            dr_only_spans: c[15],
            recoveries: c[16],
            resets: c[17],
            outside_map_steps: c[18],
            mag_saturated: c[19],
            mag_missing: c[20],
            output_dropped: c[21],
            conditions_seen: d.conditions_seen,
            reserved: 0,
            aligned_at_s: nan_if_none(d.aligned_at_s),
            started_at_s: nan_if_none(d.started_at_s),
            last_pressure_hpa: nan_if_none(d.last_pressure_hpa),
            last_search_radius_m: d.last_search_radius_m,
            wifi_last_reason: d.wifi.last_reason.map_or(std::ptr::null(), reason_ptr),
            mm_last_reason: d.mm.last_reason.map_or(std::ptr::null(), reason_ptr),
        };
        self.reported = now;
        out
    }

    /// Every diagnostic so far as JSON (the engine's `Diagnostics`, names as in the Python API).
    pub fn diagnostics_json(&self) -> Res<String> {
        serde_json::to_string(self.diagnostics())
            .map_err(|e| Failure::new(crate::status::INDOORNAV_ERR_PANIC, format!("diagnostics as JSON: {e}")))
    }
}

/// A start pose from the C struct (NaN sigmas: the configured defaults).
pub(crate) fn start_pose(p: &indoornav_start_pose) -> StartPose {
    let opt = |v: f64| v.is_finite().then_some(v);
    StartPose {
        t_s: p.t_s,
        x_m: p.x_m,
        y_m: p.y_m,
        heading_rad: p.heading_rad,
        floor: p.floor,
        position_sigma_m: opt(p.position_sigma_m),
        heading_sigma_rad: opt(p.heading_sigma_rad),
    }
}

/// The C struct of a start pose.
pub(crate) fn c_start_pose(p: &StartPose) -> indoornav_start_pose {
    indoornav_start_pose {
        struct_size: 0,
        floor: p.floor,
        t_s: p.t_s,
        x_m: p.x_m,
        y_m: p.y_m,
        heading_rad: p.heading_rad,
        position_sigma_m: p.position_sigma_m.unwrap_or(f64::NAN),
        heading_sigma_rad: p.heading_sigma_rad.unwrap_or(f64::NAN),
    }
}
