//! One survey walk turned into reference points: the labelling, the magnetic RPs per floor segment and the
//! labelled WiFi scans, still with the walk's own AP numbering (the [`super::SiteMapBuilder`] renumbers).

use crate::config::Config;
use crate::error::{Error, Result};
use crate::magnetic::heading::CompassStep;
use crate::recording::{FloorPlan, Recording, SiteFrame, TruthPoint};
use crate::sitemap::{MagRp, SurveyWalk};
use crate::survey::label::{label_walk, Labelling, SurveyStep};
use crate::survey::magrps::mag_rps_for_segment;

pub use crate::survey::magrps::MagFeatureSeries;

/// One WiFi scan at its labelled position (thesis 5.2: one WiFi RP per scan).
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledScan {
    /// Scan time, seconds from the recording start.
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Floor.
    pub floor: i32,
    /// (AP index into [`WalkSurvey::bssids`], RSS dBm), one entry per AP.
    pub rss: Vec<(u32, f64)>,
}

/// Everything one survey walk contributes to a site map.
#[derive(Clone, Debug, PartialEq)]
pub struct WalkSurvey {
    /// The walk as the map records it (name, device, source, truth count, labelling residual).
    pub walk: SurveyWalk,
    /// Site name from the recording.
    pub site: String,
    /// Site frame of the truth points.
    pub frame: SiteFrame,
    /// Floor plan of the recording, when it has one.
    pub floor_plan: Option<FloorPlan>,
    /// The labelling, with its per-link report.
    pub labelling: Labelling,
    /// Magnetic RPs per labelled segment: (floor, RPs in walking order).
    pub mag_paths: Vec<(i32, Vec<MagRp>)>,
    /// Labelled WiFi scans in time order.
    pub scans: Vec<LabelledScan>,
    /// BSSID per AP index of this walk.
    pub bssids: Vec<String>,
    /// SSID per AP index of this walk.
    pub ssids: Vec<String>,
    /// Channel frequency per AP index of this walk, MHz (the first non-zero value seen, else 0).
    pub freqs_mhz: Vec<f64>,
    /// Scans that fell outside every labelled segment (before the first or after the last truth point, or
    /// across a floor change) or heard no AP, and were not used.
    pub unlabelled_scans: usize,
    /// The walk's steps as the site's compass learns from them (empty without a magnetometer).
    pub compass: Vec<CompassStep>,
    /// The walk's truth points.
    pub truth: Vec<TruthPoint>,
    /// Where the walk changed floor (walk index 0: the map builder sets its own), with the barometer's
    /// altitude change when [`crate::survey::survey_recording`] could measure it.
    pub floor_transitions: Vec<crate::sitemap::FloorTransition>,
    /// Diagnostics in plain words.
    pub notes: Vec<String>,
}

/// The walk's name: the file stem of its source path (`walk` when it has none).
pub fn walk_name(rec: &Recording) -> String {
    let p = std::path::Path::new(&rec.meta.path);
    p.file_stem().map(|s| s.to_string_lossy().into_owned()).filter(|s| !s.is_empty()).unwrap_or_else(|| "walk".into())
}

/// The labelling's floor changes as transitions, placed at the truth points on either side.
pub(crate) fn transitions_of(labelling: &Labelling, truth: &[TruthPoint]) -> Vec<crate::sitemap::FloorTransition> {
    let at = |t: f64| truth.iter().find(|p| p.t_s == t).map_or([f64::NAN; 2], |p| [p.x_m, p.y_m]);
    labelling
        .floor_changes
        .iter()
        .map(|fc| crate::sitemap::FloorTransition {
            walk: 0,
            floor_from: fc.floor_from,
            floor_to: fc.floor_to,
            t_from_s: fc.t_from_s,
            t_to_s: fc.t_to_s,
            from_xy_m: at(fc.t_from_s),
            to_xy_m: at(fc.t_to_s),
            altitude_change_m: None,
        })
        .collect()
}

/// Labels one survey walk and derives its reference points. `steps` are the walk's detected steps with
/// walking heading and PDR length; `mag` the magnetic features per magnetometer sample (`None` when the
/// recording has no magnetometer: the walk then gives WiFi RPs only).
pub fn survey_walk(
    rec: &Recording,
    steps: &[SurveyStep],
    mag: Option<&MagFeatureSeries>,
    config: &Config,
) -> Result<WalkSurvey> {
    let cfg = &config.survey;
    let name = walk_name(rec);
    let labelling = label_walk(&name, &rec.truth, steps, cfg)?;
    let mut notes = labelling.notes.clone();
    for fc in &labelling.floor_changes {
        notes.push(format!(
            "floor change {} -> {} between {:.2} s and {:.2} s: that stretch is not labelled",
            fc.floor_from, fc.floor_to, fc.t_from_s, fc.t_to_s
        ));
    }

    let mut mag_paths = Vec::new();
    match mag {
        Some(m) => {
            if m.t_s.len() != m.feat_ut.len() {
                return Err(Error::invalid(
                    format!("walk `{name}` magnetic features"),
                    format!("{} times but {} feature rows", m.t_s.len(), m.feat_ut.len()),
                ));
            }
            for seg in &labelling.segments {
                let rps = mag_rps_for_segment(seg, m, cfg.mag_rp_spacing_m, cfg.max_mag_gap_s);
                if rps.len() >= 2 {
                    mag_paths.push((seg.floor, rps));
                }
            }
        }
        None => notes.push("no magnetometer: no magnetic RPs from this walk".into()),
    }

    let mut freqs_mhz = vec![0.0; rec.bssids.len()];
    let mut scans = Vec::with_capacity(rec.wifi.len());
    let mut unlabelled = 0;
    for scan in &rec.wifi {
        let Some(pos) = labelling.position_at(scan.t_s) else {
            unlabelled += 1;
            continue;
        };
        let mut rss: Vec<(u32, f64)> = Vec::with_capacity(scan.obs.len());
        for o in &scan.obs {
            if (o.ap as usize) < rec.bssids.len() && o.rss_dbm.is_finite() {
                rss.push((o.ap, o.rss_dbm));
                let f = &mut freqs_mhz[o.ap as usize];
                if *f == 0.0 && o.freq_mhz.is_finite() && o.freq_mhz > 0.0 {
                    *f = o.freq_mhz;
                }
            }
        }
        // One entry per AP: should a reader ever deliver a repeat, the strongest reading stands.
        rss.sort_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)));
        rss.dedup_by_key(|e| e.0);
        if rss.is_empty() {
            unlabelled += 1;
            continue;
        }
        scans.push(LabelledScan { t_s: scan.t_s, x_m: pos.x_m, y_m: pos.y_m, floor: pos.floor, rss });
    }
    if unlabelled > 0 {
        notes.push(format!("{unlabelled} WiFi scan(s) outside the labelled span or empty: not used"));
    }

    let ssids =
        if rec.ssids.len() == rec.bssids.len() { rec.ssids.clone() } else { vec![String::new(); rec.bssids.len()] };
    let floor_transitions = transitions_of(&labelling, &rec.truth);
    Ok(WalkSurvey {
        walk: SurveyWalk {
            name,
            device: rec.meta.device.clone(),
            source_path: rec.meta.path.clone(),
            truth_points: rec.truth.len(),
            labelling_residual_rms_m: labelling.residual_rms_m,
        },
        site: rec.meta.site.clone(),
        frame: rec.meta.frame.clone(),
        floor_plan: rec.meta.floor_plan.clone(),
        labelling,
        mag_paths,
        scans,
        bssids: rec.bssids.clone(),
        ssids,
        freqs_mhz,
        unlabelled_scans: unlabelled,
        compass: Vec::new(),
        truth: rec.truth.clone(),
        floor_transitions,
        notes,
    })
}
