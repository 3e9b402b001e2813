//! A recorded log opened as a stream of the events an app would push: the same sequence the batch replay
//! pushes (`fusion::RecordingEvents`), WiFi entries with their BSSIDs as text so the caller goes through
//! the same BSSID lookup as an app; plus what the batch replay knows besides the events (the known start
//! of `--init truth`, the gyro kind, the absolute start time).

use std::ffi::CString;
use std::path::Path;

use indoornav_core::attitude::GyroBiasPrior;
use indoornav_core::fusion::{gyro_prior, truth_start_pose, RecordingEvents, ReplayEvent, StartPose};
use indoornav_core::{Config, Recording};
use indoornav_io::{read_recording, ReadOptions};

use crate::status::{Failure, Res, INDOORNAV_ERR_FORMAT};
use crate::types::*;

/// Which stream an event comes from, and its index in that stream.
#[derive(Clone, Copy)]
enum Slot {
    Gyro(u32),
    Accel(u32),
    Mag(u32),
    Wifi(u32),
    Pressure(u32),
    Ble(u32),
}

pub(crate) struct LogObj {
    rec: Recording,
    cfg: Config,
    order: Vec<Slot>,
    next: usize,
    bssids: Vec<CString>,
    ble_ids: Vec<CString>,
    device: CString,
    format: CString,
    /// The entries of the newest WiFi event handed out (their BSSIDs point into `bssids`).
    entries: Vec<indoornav_wifi_entry>,
    start: Option<Result<StartPose, (i32, String)>>,
}

// SAFETY: the raw pointers in `entries` point into this object's own `bssids`, which never change after
// construction; moving the object to another thread moves those strings with it (heap storage, so the
// addresses stay valid), and the registry's mutex keeps two threads from using it at once.
unsafe impl Send for LogObj {}

impl LogObj {
    pub fn open(path: &Path, cfg: Config) -> Res<LogObj> {
        let opts = ReadOptions { strict: true, format: None, reader: cfg.reader.clone() };
        let rec = read_recording(path, &opts)?;
        rec.validate().map_err(|e| Failure::new(INDOORNAV_ERR_FORMAT, format!("{}: {e}", path.display())))?;
        // The order of the batch replay, kept as stream indices (each stream's samples come in order).
        let mut order = Vec::new();
        let mut n = [0u32; 6];
        for (_, ev) in RecordingEvents::new(&rec) {
            let (k, slot): (usize, fn(u32) -> Slot) = match ev {
                ReplayEvent::Gyro(_) => (0, Slot::Gyro),
                ReplayEvent::Accel(_) => (1, Slot::Accel),
                ReplayEvent::Mag(_) => (2, Slot::Mag),
                ReplayEvent::Wifi(_) => (3, Slot::Wifi),
                ReplayEvent::Pressure(_) => (4, Slot::Pressure),
                ReplayEvent::Ble(_) => (5, Slot::Ble),
            };
            order.push(slot(n[k]));
            n[k] += 1;
        }
        Ok(LogObj {
            bssids: rec.bssids.iter().map(|b| c_string(b)).collect(),
            ble_ids: rec.ble_ids.iter().map(|b| c_string(b)).collect(),
            device: c_string(&rec.meta.device),
            format: c_string(rec.meta.source_format.name()),
            rec,
            cfg,
            order,
            next: 0,
            entries: Vec::new(),
            start: None,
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
            event_count: self.order.len() as u64,
            truth_points: self.rec.truth.len() as u64,
            device: self.device.as_ptr(),
            format: self.format.as_ptr(),
        }
    }

    /// The known start of `--init truth` (computed once).
    pub fn start_pose(&mut self) -> Res<StartPose> {
        let (rec, cfg) = (&self.rec, &self.cfg);
        let r = self.start.get_or_insert_with(|| {
            truth_start_pose(rec, cfg, None).map(|k| k.pose).map_err(|e| {
                let f = Failure::from(e);
                (f.code, f.message)
            })
        });
        r.clone().map_err(|(code, message)| Failure::new(code, message))
    }

    /// Back to the first event.
    pub fn rewind(&mut self) {
        self.next = 0;
    }

    /// The next event, or `None` at the end.
    pub fn next_event(&mut self) -> Option<indoornav_event> {
        let slot = *self.order.get(self.next)?;
        self.next += 1;
        let r = &self.rec;
        let mut ev = indoornav_event {
            struct_size: 0,
            kind: 0,
            t_s: 0.0,
            values: [0.0; 3],
            wifi: std::ptr::null(),
            wifi_count: 0,
            ble_id: std::ptr::null(),
        };
        let vec3 = |ev: &mut indoornav_event, kind, t: &[f64], v: &[[f64; 3]], i: u32| {
            ev.kind = kind;
            ev.t_s = t[i as usize];
            ev.values = v[i as usize];
        };
        match slot {
            Slot::Gyro(i) => vec3(&mut ev, INDOORNAV_EVENT_GYRO, &r.gyro_rps.t_s, &r.gyro_rps.xyz, i),
            Slot::Accel(i) => vec3(&mut ev, INDOORNAV_EVENT_ACCEL, &r.accel_mps2.t_s, &r.accel_mps2.xyz, i),
            Slot::Mag(i) => vec3(&mut ev, INDOORNAV_EVENT_MAG, &r.mag_ut.t_s, &r.mag_ut.xyz, i),
            Slot::Pressure(i) => {
                ev.kind = INDOORNAV_EVENT_PRESSURE;
                ev.t_s = r.pressure_hpa.t_s[i as usize];
                ev.values[0] = r.pressure_hpa.value[i as usize];
            }
            Slot::Wifi(i) => {
                let scan = &r.wifi[i as usize];
                self.entries.clear();
                self.entries.extend(scan.obs.iter().map(|o| indoornav_wifi_entry {
                    bssid: self.bssids[o.ap as usize].as_ptr(),
                    rss_dbm: o.rss_dbm,
                    frequency_mhz: o.freq_mhz,
                    t_s: o.last_seen_s.unwrap_or(f64::NAN),
                }));
                ev.kind = INDOORNAV_EVENT_WIFI;
                ev.t_s = scan.t_s;
                ev.wifi = if self.entries.is_empty() { std::ptr::null() } else { self.entries.as_ptr() };
                ev.wifi_count = self.entries.len();
            }
            Slot::Ble(i) => {
                let b = &r.ble[i as usize];
                ev.kind = INDOORNAV_EVENT_BLE;
                ev.t_s = b.t_s;
                ev.values[0] = b.rss_dbm;
                ev.ble_id = self.ble_ids[b.beacon as usize].as_ptr();
            }
        }
        Some(ev)
    }
}
