//! Streaming PDR over whole synthetic walks: steps, their lengths with the turn term, and the fit segments
//! of a walk. (The strategy `dr` over such walks is tested with the engine, `fusion::tests`.)

use super::steps::tests::{synth_accel, Carry, Rng};
use super::*;
use crate::recording::{Recording, TruthPoint};
use crate::Config;

/// A synthetic walk: legs of (steps, turn after the leg in rad), fixed step period and length. Returns the
/// recording (accelerometer, truth at each corner) and a heading track standing in for the attitude
/// module: the true heading plus a constant phone-to-walk offset and a little seeded noise.
fn synthetic_walk(legs: &[(usize, f64)], start_heading: f64, step_len: f64, seed: u64) -> (Recording, HeadingTrack) {
    let period = 0.55;
    let t_start = 3.0;
    let mut step_times = Vec::new();
    let mut truth = Vec::new();
    let (mut e, mut n, mut psi, mut t) = (10.0, -5.0, start_heading, t_start);
    truth.push(TruthPoint { t_s: t, x_m: e, y_m: n, floor: 0 });
    let mut headings = vec![(t_start - 3.0, psi)];
    for (count, turn) in legs {
        for _ in 0..*count {
            t += period;
            step_times.push(t);
            e += step_len * psi.sin();
            n += step_len * psi.cos();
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
    let mut rng = Rng(seed ^ 0x9e37);
    let mut track = HeadingTrack::default();
    let mut j = 0;
    for i in 0..(t_end * 50.0) as usize {
        let ti = i as f64 / 50.0;
        while j + 1 < headings.len() - 1 && headings[j + 1].0 <= ti {
            j += 1;
        }
        let (ta, pa) = headings[j];
        let (tb, pb) = headings[(j + 1).min(headings.len() - 1)];
        let u = if tb > ta { ((ti - ta) / (tb - ta)).clamp(0.0, 1.0) } else { 1.0 };
        track.t_s.push(ti);
        track.psi_rad.push(pa + u * (pb - pa) + 0.002 * rng.normal());
    }
    (rec, track)
}

/// The recording's steps through the streaming PDR with the heading track fed as a phone would see it.
fn stream_steps(rec: &Recording, track: &HeadingTrack, cfg: &Config, model: StepModel) -> Vec<Step> {
    let mut stream = PdrStream::new(&cfg.pdr, model);
    let mut steps = Vec::new();
    let mut j = 0;
    for (t, a) in rec.accel_mps2.t_s.iter().zip(&rec.accel_mps2.xyz) {
        while j < track.len() && track.t_s[j] <= *t {
            stream.push_heading(track.t_s[j], track.psi_rad[j]);
            j += 1;
        }
        steps.extend(stream.push_accel(*t, *a));
    }
    steps.extend(stream.finish());
    steps
}

fn linear(d_m_per_rad: f64) -> StepModel {
    StepModel {
        device: "synthetic".into(),
        law: StepLaw::Linear { a_m_per_hz: 0.1, b_m_per_m2s4: 0.0, c_m: 0.5, d_m_per_rad },
        fit: None,
    }
}

#[test]
fn the_turn_term_shortens_the_turning_steps_only() {
    // Two right-angle corners: with d = -0.3 m/rad the steps through them are shorter by 0.3 times their
    // capped heading change, every other step keeps the (2-7) length.
    let legs = [(15, std::f64::consts::FRAC_PI_2), (15, -std::f64::consts::FRAC_PI_2), (15, 0.0)];
    let (rec, track) = synthetic_walk(&legs, 0.0, 0.7, 5);
    let cfg = Config::default();
    let plain = stream_steps(&rec, &track, &cfg, linear(0.0));
    let turn = stream_steps(&rec, &track, &cfg, linear(-0.3));
    assert_eq!(plain.len(), 45);
    assert_eq!(plain.len(), turn.len());
    let mut turning = 0;
    for (p, t) in plain.iter().zip(&turn) {
        let expect = p.length_m - 0.3 * step_turn_rad(p.dheading_rad, &cfg.pdr);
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
}

#[test]
fn a_walk_without_a_gyroscope_still_gives_its_fit_segments_with_straight_steps() {
    let legs = [(15, std::f64::consts::FRAC_PI_2), (15, -std::f64::consts::FRAC_PI_2), (15, 0.0)];
    let (rec, _) = synthetic_walk(&legs, 0.0, 0.7, 5);
    let cfg = Config::default();
    let segs = crate::fusion::walk_truth_segments(&rec, &cfg, 0);
    assert_eq!(segs.len(), 3);
    assert!(segs.iter().all(|s| s.sum_turn_rad == 0.0 && s.steps > 10.0), "{segs:?}");
    let mut off = cfg.clone();
    off.pdr.turn_cap_rad = 0.0;
    assert_eq!(crate::fusion::walk_truth_segments(&rec, &off, 0), segs);
}

#[test]
fn standing_still_gives_no_steps() {
    let rec = Recording { accel_mps2: synth_accel(&[], 20.0, 50.0, Carry::InFront, 2), ..Default::default() };
    let track = HeadingTrack { t_s: vec![0.0, 20.0], psi_rad: vec![0.1, 0.1] };
    assert!(stream_steps(&rec, &track, &Config::default(), linear(0.0)).is_empty());
}
