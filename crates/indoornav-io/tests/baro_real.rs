//! The barometric floor-change detector on the IPIN 2023 logs in `../shared/data` (skipped with a message
//! when absent): no change on the 32 one-floor walks, the four changes of trial 52 (0 -> -2 -> 0 -> -2 -> 0)
//! between the right landmarks, and the floor height they give. `docs/algorithms/barometer.md` quotes the
//! table this prints (`cargo test -p indoornav-io --test baro_real -- --nocapture`).

mod common;

use std::path::{Path, PathBuf};

use common::shared_data;

use indoornav_core::floor::baro::{detect_floor_changes, learn_storey_height_m, BaroConfig, BaroTrack, SurveyWalk};
use indoornav_core::fusion::replay_steps;
use indoornav_core::{Config, Recording};
use indoornav_io::{list_logs, read_recording, ReadOptions};

const TRAINING: &str = "01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)";
const MULTIFLOOR: &str = "IPIN2023_T3_TrainingTrial52_repetition01.txt";

struct Walk {
    name: String,
    rec: Recording,
    track: BaroTrack,
    steps: usize,
}

fn run(path: &Path, cfg: &Config, baro: &BaroConfig) -> Walk {
    let rec = read_recording(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let steps: Vec<f64> = replay_steps(&rec, cfg, None).unwrap().iter().map(|s| s.event.t_s).collect();
    let p = &rec.pressure_hpa;
    assert!(p.len() > 200, "{path:?}: {} pressure samples", p.len());
    let track = detect_floor_changes(&p.t_s, &p.value, &steps, baro).unwrap();
    let name = path.file_name().unwrap().to_string_lossy().replace("IPIN2023_T3_Training", "").replace(".txt", "");
    Walk { name, rec, track, steps: steps.len() }
}

fn logs(root: &Path, folder: &str) -> Vec<PathBuf> {
    list_logs(&root.join(folder).join(TRAINING)).unwrap()
}

#[test]
fn barometer_floor_changes_on_the_ipin_logs() {
    let Some(root) = shared_data() else { return };
    let cfg = Config::default();
    let baro = BaroConfig::default();
    let mut paths = logs(&root, "ipin2023-floor0");
    paths.extend(logs(&root, "ipin2023-floor-2-and-multifloor"));
    assert_eq!(paths.len(), 33);
    let walks: Vec<Walk> = paths.iter().map(|p| run(p, &cfg, &baro)).collect();

    eprintln!("{:<24} {:>6} {:>6} {:>8} {:>8} {:>7}", "walk", "dur_s", "steps", "alt_min", "alt_max", "changes");
    let (mut false_changes, mut flat_s) = (0, 0.0);
    for w in &walks {
        let dur = w.rec.pressure_hpa.t_s.last().unwrap() - w.rec.pressure_hpa.t_s[0];
        let lo = w.track.altitude_m.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = w.track.altitude_m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let n = w.track.changes.len();
        eprintln!("{:<24} {dur:>6.1} {:>6} {lo:>8.2} {hi:>8.2} {n:>7}", w.name, w.steps);
        if !w.name.starts_with("Trial52") {
            assert!(w.rec.truth.iter().all(|p| p.floor == w.rec.truth[0].floor), "{}", w.name);
            false_changes += n;
            flat_s += dur;
        }
    }
    let per_hour = false_changes as f64 / (flat_s / 3600.0);
    eprintln!(
        "one-floor walks: {} walks, {:.1} min, {false_changes} false changes, {per_hour:.2} per hour",
        walks.len() - 1,
        flat_s / 60.0
    );

    let multi = walks.iter().find(|w| MULTIFLOOR.starts_with(&format!("IPIN2023_T3_Training{}", w.name))).unwrap();
    let truth = &multi.rec.truth;
    let changes = &multi.track.changes;
    eprintln!("\ntrial 52 (floor height {} m):", baro.storey_height_m);
    eprintln!(
        "{:>7} {:>7} {:>7} {:>6} {:>6} {:>5}  landmarks around it (t_s: floor)",
        "start_s", "end_s", "dalt_m", "floors", "kind", "steps"
    );
    let mut truth_signs = Vec::new();
    for c in changes {
        let before = truth.iter().rev().find(|p| p.t_s <= c.start_t_s).unwrap();
        let after = truth.iter().find(|p| p.t_s >= c.end_t_s).unwrap();
        eprintln!(
            "{:>7.1} {:>7.1} {:>7.2} {:>6} {:>6} {:>5}  #{} {:.1}: {} -> #{} {:.1}: {}",
            c.start_t_s,
            c.end_t_s,
            c.altitude_change_m,
            c.floors_changed,
            format!("{:?}", c.kind),
            c.steps_count,
            truth.iter().position(|p| std::ptr::eq(p, before)).unwrap() + 1,
            before.t_s,
            before.floor,
            truth.iter().position(|p| std::ptr::eq(p, after)).unwrap() + 1,
            after.t_s,
            after.floor
        );
        // Between the last landmark on the old floor and the first on the new: consecutive landmarks on
        // different floors, the change in their direction.
        let (ib, ia) = (
            truth.iter().position(|p| std::ptr::eq(p, before)).unwrap(),
            truth.iter().position(|p| std::ptr::eq(p, after)).unwrap(),
        );
        assert_eq!(ia, ib + 1, "a landmark inside the change {c:?}");
        assert_ne!(before.floor, after.floor, "{c:?}");
        assert_eq!(c.floors_changed.signum(), (after.floor - before.floor).signum(), "{c:?}");
        truth_signs.push(after.floor - before.floor);
    }
    assert_eq!(truth_signs, [-2, 2, -2, 2], "{changes:?}");
    // Levels 0 and -2 are 5.5-6.3 m apart: 1.4-1.6 default floor heights of 4 m, so with the default the
    // rounding gives 1 or 2 floors by chance (measured: -2, 1, -1, 1). Only the sizes are asserted here; the
    // floor counts with the learned height below.
    for c in changes {
        assert!(c.altitude_change_m.abs() > 5.0 && c.altitude_change_m.abs() < 7.0, "{c:?}");
    }

    let h = learn_storey_height_m(&[SurveyWalk { track: &multi.track, truth }]).unwrap();
    eprintln!("floor height learned from trial 52: {h:.2} m per level number");
    assert!(h > 2.0 && h < 4.0, "{h}");
    // Each change in floors from the height learned on the other three (no change counts itself).
    for (i, c) in changes.iter().enumerate() {
        let others = BaroTrack { changes: [&changes[..i], &changes[i + 1..]].concat(), ..multi.track.clone() };
        let h_i = learn_storey_height_m(&[SurveyWalk { track: &others, truth }]).unwrap();
        let floors = (c.altitude_change_m / h_i).round() as i32;
        eprintln!("change {}: height from the others {h_i:.2} m -> {floors} floors", i + 1);
        assert_eq!(floors, truth_signs[i]);
    }
    // And the whole walk again with the learned height: the floor counts match the level numbers.
    let learned = BaroConfig { storey_height_m: h, ..baro.clone() };
    let p = &multi.rec.pressure_hpa;
    let steps: Vec<f64> = replay_steps(&multi.rec, &cfg, None).unwrap().iter().map(|s| s.event.t_s).collect();
    let again = detect_floor_changes(&p.t_s, &p.value, &steps, &learned).unwrap();
    let floors: Vec<i32> = again.changes.iter().map(|c| c.floors_changed).collect();
    eprintln!("with the learned height: floors {floors:?}");
    assert_eq!(floors, truth_signs);

    // The learned height lowers the change threshold (0.6 x 2.92 = 1.75 m): the one-floor walks again.
    let mut false_learned = 0;
    for w in &walks {
        if std::ptr::eq(w, multi) {
            continue;
        }
        let p = &w.rec.pressure_hpa;
        let steps: Vec<f64> = replay_steps(&w.rec, &cfg, None).unwrap().iter().map(|s| s.event.t_s).collect();
        let n = detect_floor_changes(&p.t_s, &p.value, &steps, &learned).unwrap().changes.len();
        if n > 0 {
            eprintln!("{}: {n} false changes with the learned height", w.name);
        }
        false_learned += n;
    }
    eprintln!(
        "one-floor walks with the learned height: {false_learned} false changes, {:.2} per hour",
        false_learned as f64 / (flat_s / 3600.0)
    );

    assert_eq!(false_changes, 0);
    assert_eq!(false_learned, 0);
}
