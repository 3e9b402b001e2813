//! A recorded log opened as a stream of the events an app would push: the same sequence the batch replay
//! pushes (`fusion::RecordingEvents`), WiFi entries with their BSSIDs as text so the caller goes through
//! the same BSSID lookup as an app; plus what the batch replay knows besides the events (the known start
//! of `--init truth`, the gyro kind, the absolute start time).
//!
//! Every event is made once, at open (about 100 bytes per sample: 5 MB for a 4-minute walk), so handing
//! one out is a copy: a replay measures the engine and the push calls, not the stream.

use std::ffi::CString;
use std::path::Path;

use indoornav_core::attitude::GyroBiasPrior;
use indoornav_core::fusion::{gyro_prior, truth_start_pose, RecordingEvents, ReplayEvent, StartPose};
use indoornav_core::{Config, Recording};
use indoornav_io::{read_recording, ReadOptions};

use crate::status::{Failure, Res, INDOORNAV_ERR_FORMAT};
use crate::types::*;

pub(crate) struct LogObj {
    rec: Recording,
    cfg: Config,
    events: Vec<indoornav_event>,
    next: usize,
    /// Owners of what the events point to: every scan's entries one after the other, whose BSSIDs point
    /// into `_bssids`; the beacon ids.
    _entries: Vec<indoornav_wifi_entry>,
    _bssids: Vec<CString>,
    _ble_ids: Vec<CString>,
    device: CString,
    format: CString,
}

// SAFETY: the raw pointers in `events` and `_entries` point into this object's own `_entries`, `_bssids`
// and `_ble_ids`, which never change after construction (heap storage: moving the object keeps the addresses);
// the registry's mutex keeps two threads from using the object at once.
unsafe impl Send for LogObj {}

fn event(kind: i32, t_s: f64, values: [f64; 3]) -> indoornav_event {
    indoornav_event {
        struct_size: 0,
        kind,
        t_s,
        values,
        wifi: std::ptr::null(),
        wifi_count: 0,
        ble_id: std::ptr::null(),
    }
}

impl LogObj {
    pub fn open(path: &Path, cfg: Config) -> Res<LogObj> {
        let opts = ReadOptions { strict: true, format: None, reader: cfg.reader.clone() };
        let rec = read_recording(path, &opts)?;
        rec.validate().map_err(|e| Failure::new(INDOORNAV_ERR_FORMAT, format!("{}: {e}", path.display())))?;
        let bssids: Vec<CString> = rec.bssids.iter().map(|b| c_string(b)).collect();
        let ble_ids: Vec<CString> = rec.ble_ids.iter().map(|b| c_string(b)).collect();
        // All entries first (so the vector never moves again), then the events pointing into it.
        let mut entries = Vec::with_capacity(rec.wifi.iter().map(|s| s.obs.len()).sum());
        let mut first = Vec::with_capacity(rec.wifi.len());
        for scan in &rec.wifi {
            first.push(entries.len());
            // `validate` checked every AP index against `bssids`.
            entries.extend(scan.obs.iter().map(|o| indoornav_wifi_entry {
                bssid: bssids[o.ap as usize].as_ptr(),
                rss_dbm: o.rss_dbm,
                frequency_mhz: o.freq_mhz,
                t_s: o.last_seen_s.unwrap_or(f64::NAN),
            }));
        }
        let mut events = Vec::new();
        let mut scans = 0;
        for (t, ev) in RecordingEvents::new(&rec) {
            events.push(match ev {
                ReplayEvent::Gyro(v) => event(INDOORNAV_EVENT_GYRO, t, v),
                ReplayEvent::Accel(v) => event(INDOORNAV_EVENT_ACCEL, t, v),
                ReplayEvent::Mag(v) => event(INDOORNAV_EVENT_MAG, t, v),
                ReplayEvent::Pressure(p) => event(INDOORNAV_EVENT_PRESSURE, t, [p, 0.0, 0.0]),
                ReplayEvent::Wifi(scan) => {
                    // The scans come in their order: this is scan number `scans`.
                    let mut e = event(INDOORNAV_EVENT_WIFI, t, [0.0; 3]);
                    e.wifi_count = scan.obs.len();
                    if e.wifi_count > 0 {
                        e.wifi = entries[first[scans]..].as_ptr();
                    }
                    scans += 1;
                    e
                }
                ReplayEvent::Ble(b) => {
                    let mut e = event(INDOORNAV_EVENT_BLE, t, [b.rss_dbm, 0.0, 0.0]);
                    // `validate` checked every beacon index against `ble_ids`.
                    e.ble_id = ble_ids[b.beacon as usize].as_ptr();
                    e
                }
            });
        }
        Ok(LogObj {
            device: c_string(&rec.meta.device),
            format: c_string(rec.meta.source_format.name()),
            rec,
            cfg,
            events,
            next: 0,
            _entries: entries,
            _bssids: bssids,
            _ble_ids: ble_ids,
        })
    }

    pub fn info(&self) -> indoornav_log_info {
        indoornav_log_info {
            struct_size: 0,
            gyro_prior: match gyro_prior(&self.rec, &self.cfg) {
                GyroBiasPrior::Raw => INDOORNAV_GYRO_RAW,
                GyroBiasPrior::OsCalibrated => INDOORNAV_GYRO_OS_CALIBRATED,
            },
            start_unix_ns: self.rec.meta.start_unix_ns,
            duration_s: self.rec.duration_s(),
            event_count: self.events.len() as u64,
            truth_points: self.rec.truth.len() as u64,
            device: self.device.as_ptr(),
            format: self.format.as_ptr(),
        }
    }

    /// The known start of `--init truth` (the engine's front end over the start of the log: a few ms).
    pub fn start_pose(&self) -> Res<StartPose> {
        Ok(truth_start_pose(&self.rec, &self.cfg, None)?.pose)
    }

    /// Back to the first event.
    pub fn rewind(&mut self) {
        self.next = 0;
    }

    /// The next event, or `None` at the end.
    pub fn next_event(&mut self) -> Option<&indoornav_event> {
        let e = self.events.get(self.next)?;
        self.next += 1;
        Some(e)
    }
}
