//! Step length: the linear model of (2-7), SL = a f + b v + c with the frequency f and the acceleration
//! variance v of (2-8), fitted per device by least squares from walks with truth points; and the Weinberg
//! model SL = K (a_max - a_min)^(1/4) as the default when no fit exists.
//!
//! Truth points are sparse, so a fit cannot see single step lengths. It sees segments: between two
//! consecutive truth points the walker covered (at least) the straight distance between them, and the sum
//! of the modelled lengths of the steps in between must match it. A step that straddles a truth point counts
//! in each segment with the share of its duration that falls inside. For the linear model that makes each
//! segment one linear equation in (a, b, c); the fit stacks them and solves in the least-squares sense, with
//! a small ridge term on a and b (relative to the data's own spread) because f and v vary little within one
//! person's walking and would otherwise trade off against c.
//!
//! The linear law carries one term beyond (2-7): d times the step's turn |dpsi| (its heading change, capped
//! at `pdr.turn_cap_rad`). People shorten their steps through turns, and on the shared walks this is what
//! the leave-one-walk-out fits miss most (docs/algorithms/pdr.md, "The turn term"). With no headings (the
//! turn is zero) it is the plain (2-7).

use serde::{Deserialize, Serialize};

use super::{PdrConfig, StepEvent};
use crate::error::{Error, Result};
use crate::recording::TruthPoint;

/// The law of a step-length model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum StepLaw {
    /// SL = a f + b v + c (2-7).
    Linear {
        /// a, metres per hertz of step frequency.
        a_m_per_hz: f64,
        /// b, metres per (m/s^2)^2 of acceleration variance.
        b_m_per_m2s4: f64,
        /// c, metres.
        c_m: f64,
        /// d, metres per radian of the step's turn |dpsi| (capped at `pdr.turn_cap_rad`); zero is (2-7).
        #[serde(default, skip_serializing_if = "is_zero")]
        d_m_per_rad: f64,
    },
    /// SL = K (a_max - a_min)^(1/4) (Weinberg), with the swing of the filtered magnitude over the step.
    Weinberg {
        /// K, metres per (m/s^2)^(1/4).
        k: f64,
    },
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// The turn feature of one step: its heading change |dpsi| capped at `pdr.turn_cap_rad` (a heading jump
/// across a gap or a turn on the spot is not a longer or shorter walking step).
pub fn step_turn_rad(dheading_rad: f64, cfg: &PdrConfig) -> f64 {
    if dheading_rad.is_finite() {
        dheading_rad.abs().min(cfg.turn_cap_rad)
    } else {
        0.0
    }
}

/// How well a fitted model matched its training segments.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSummary {
    /// Walks that contributed segments.
    pub walks_count: usize,
    /// Segments used.
    pub segments_count: usize,
    /// Segments left out as implausible (no steps, or a step length outside the configured bounds).
    pub rejected_segments_count: usize,
    /// Truth distance covered by the segments used, metres.
    pub distance_m: f64,
    /// Steps (fractional) in the segments used.
    pub steps: f64,
    /// RMS of the segment residuals (modelled minus truth distance), metres.
    pub residual_rms_m: f64,
    /// Sum of absolute segment residuals as a share of the distance, percent.
    pub residual_percent: f64,
}

/// A step-length model, small and serialisable so a site map can store it per device and reuse it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepModel {
    /// Device model the parameters belong to (empty for the generic default).
    pub device: String,
    /// The law and its parameters.
    pub law: StepLaw,
    /// Training figures, when the model was fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitSummary>,
}

impl StepModel {
    /// One line saying which law with which parameters, and whether it was fitted (for run notes).
    pub fn describe(&self) -> String {
        let fitted =
            if self.fit.is_some() { format!("fitted for {:?}", self.device) } else { "default, no fit".into() };
        match self.law {
            StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
                format!("linear a={a_m_per_hz:.4} b={b_m_per_m2s4:.4} c={c_m:.4} d={d_m_per_rad:.4} ({fitted})")
            }
            StepLaw::Weinberg { k } => format!("weinberg K={k:.4} ({fitted})"),
        }
    }

    /// The default model when nothing was fitted: Weinberg with `pdr.k_weinberg`.
    pub fn default_weinberg(cfg: &PdrConfig) -> Self {
        StepModel { device: String::new(), law: StepLaw::Weinberg { k: cfg.k_weinberg }, fit: None }
    }

    /// The model's length for one step before clamping, metres, for a straight step (no turn term).
    pub fn raw_length_m(&self, ev: &StepEvent) -> f64 {
        self.raw_length_turning_m(ev, 0.0)
    }

    /// The model's length for one step with turn feature `turn_rad` ([`step_turn_rad`]) before clamping,
    /// metres.
    pub fn raw_length_turning_m(&self, ev: &StepEvent, turn_rad: f64) -> f64 {
        match self.law {
            StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
                a_m_per_hz * ev.f_hz + b_m_per_m2s4 * ev.accel_var_m2s4 + c_m + d_m_per_rad * turn_rad
            }
            StepLaw::Weinberg { k } => k * ev.swing_mps2.max(0.0).powf(0.25),
        }
    }

    /// The length of one straight step, clamped to `[pdr.min_step_length_m, pdr.max_step_length_m]` (a
    /// linear model extrapolated far outside its training data can otherwise go negative).
    pub fn length_m(&self, ev: &StepEvent, cfg: &PdrConfig) -> f64 {
        self.length_turning_m(ev, 0.0, cfg)
    }

    /// The length of one step whose heading changed by `dheading_rad` since the previous step (the turn term
    /// of the linear law sees it through [`step_turn_rad`]), clamped like [`StepModel::length_m`].
    pub fn length_turning_m(&self, ev: &StepEvent, dheading_rad: f64, cfg: &PdrConfig) -> f64 {
        let l = self.raw_length_turning_m(ev, step_turn_rad(dheading_rad, cfg));
        if l.is_finite() {
            l.clamp(cfg.min_step_length_m, cfg.max_step_length_m)
        } else {
            cfg.min_step_length_m
        }
    }

    /// Checks that the parameters are finite (a model read from a file).
    pub fn validate(&self) -> Result<()> {
        let ok = match self.law {
            StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
                a_m_per_hz.is_finite() && b_m_per_m2s4.is_finite() && c_m.is_finite() && d_m_per_rad.is_finite()
            }
            StepLaw::Weinberg { k } => k.is_finite() && k > 0.0,
        };
        if ok {
            Ok(())
        } else {
            Err(Error::invalid("step model", format!("parameters must be finite (and K > 0): {:?}", self.law)))
        }
    }

    /// The model as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# could not serialise the step model: {e}\n"))
    }

    /// Reads a model from TOML (as written by [`StepModel::to_toml`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        let m: StepModel = toml::from_str(text)
            .map_err(|e| Error::invalid("step model", format!("not a valid model: {}", e.message())))?;
        m.validate()?;
        Ok(m)
    }
}

/// One stretch between two consecutive truth points with the steps that fall in it (shares summed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSegment {
    /// Which walk it came from (the caller's numbering).
    pub walk: u32,
    /// Start time (first truth point), seconds.
    pub t0_s: f64,
    /// End time (second truth point), seconds.
    pub t1_s: f64,
    /// Straight distance between the truth points, metres.
    pub distance_m: f64,
    /// Sum of the step shares w (the number of steps, fractional at the ends).
    pub steps: f64,
    /// Sum of w * f_k, Hz.
    pub sum_f_hz: f64,
    /// Sum of w * v_k, (m/s^2)^2.
    pub sum_var_m2s4: f64,
    /// Sum of w * (a_max - a_min)^(1/4).
    pub sum_swing_qr: f64,
    /// Sum of w * the step's turn feature ([`step_turn_rad`]), radians (zero without headings).
    pub sum_turn_rad: f64,
}

impl TruthSegment {
    /// Distance the given model assigns to this segment (the fractional steps times their lengths, before
    /// clamping, since the sums are linear), metres.
    pub fn model_distance_m(&self, model: &StepModel) -> f64 {
        match model.law {
            StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } => {
                a_m_per_hz * self.sum_f_hz
                    + b_m_per_m2s4 * self.sum_var_m2s4
                    + c_m * self.steps
                    + d_m_per_rad * self.sum_turn_rad
            }
            StepLaw::Weinberg { k } => k * self.sum_swing_qr,
        }
    }
}

/// Cuts a walk into segments between consecutive truth points (on the same floor) and sums the steps that
/// fall into each. A step occupies [t_k - period_k, t_k]; its share in a segment is the part of that interval
/// inside the segment. Without headings every turn feature is zero (see [`truth_segments_turning`]).
pub fn truth_segments(events: &[StepEvent], truth: &[TruthPoint], walk: u32) -> Vec<TruthSegment> {
    truth_segments_turning(events, &[], truth, walk)
}

/// [`truth_segments`] with each step's turn feature (`turns_rad[k]` for `events[k]`, from [`step_turn_rad`]);
/// a missing entry counts as a straight step.
pub fn truth_segments_turning(
    events: &[StepEvent],
    turns_rad: &[f64],
    truth: &[TruthPoint],
    walk: u32,
) -> Vec<TruthSegment> {
    let mut out = Vec::with_capacity(truth.len().saturating_sub(1));
    let mut first = 0usize;
    for w in truth.windows(2) {
        let (p0, p1) = (w[0], w[1]);
        if p1.t_s <= p0.t_s || p0.floor != p1.floor {
            continue;
        }
        let mut seg = TruthSegment {
            walk,
            t0_s: p0.t_s,
            t1_s: p1.t_s,
            distance_m: (p1.x_m - p0.x_m).hypot(p1.y_m - p0.y_m),
            steps: 0.0,
            sum_f_hz: 0.0,
            sum_var_m2s4: 0.0,
            sum_swing_qr: 0.0,
            sum_turn_rad: 0.0,
        };
        // Steps are time-ordered: skip those that ended before this segment.
        while first < events.len() && events[first].t_s <= p0.t_s {
            first += 1;
        }
        for (k, ev) in events.iter().enumerate().skip(first) {
            let start = ev.t_s - ev.period_s;
            if start >= p1.t_s {
                break;
            }
            let overlap = ev.t_s.min(p1.t_s) - start.max(p0.t_s);
            if overlap <= 0.0 || ev.period_s <= 0.0 {
                continue;
            }
            let w = overlap / ev.period_s;
            seg.steps += w;
            seg.sum_f_hz += w * ev.f_hz;
            seg.sum_var_m2s4 += w * ev.accel_var_m2s4;
            seg.sum_swing_qr += w * ev.swing_mps2.max(0.0).powf(0.25);
            seg.sum_turn_rad += w * turns_rad.get(k).copied().unwrap_or(0.0);
        }
        out.push(seg);
    }
    out
}

/// Which law [`fit_step_model`] fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitLaw {
    /// SL = a f + b v + c (2-7).
    Linear,
    /// SL = K (a_max - a_min)^(1/4).
    Weinberg,
}

/// Whether a segment can inform a fit: at least one step and one metre, and an implied step length inside
/// `[pdr.min_step_length_m, pdr.max_step_length_m]`.
pub fn is_plausible_segment(seg: &TruthSegment, cfg: &PdrConfig) -> bool {
    // Very short segments say nothing about step length (and amplify truth-point errors); segments whose
    // implied step length is outside the configured bounds are missed or phantom steps, not gait.
    if seg.steps < 1.0 || seg.distance_m < 1.0 {
        return false;
    }
    let sl = seg.distance_m / seg.steps;
    sl >= cfg.min_step_length_m && sl <= cfg.max_step_length_m
}

/// Fits a step-length model to truth segments (from one device) by least squares.
///
/// Each plausible segment j gives one equation: sum over its steps of w (a f + b v + c) = d_j. For the
/// linear law the unknowns are centred on the mean f and v so that the ridge term (weight `fit_ridge_ratio`
/// times each column's own energy) only pulls the frequency and variance terms towards zero, never the mean
/// step length. Weinberg has one unknown, K.
pub fn fit_step_model(segments: &[TruthSegment], law: FitLaw, device: &str, cfg: &PdrConfig) -> Result<StepModel> {
    let used: Vec<&TruthSegment> = segments.iter().filter(|s| is_plausible_segment(s, cfg)).collect();
    let rejected = segments.len() - used.len();
    if used.len() < cfg.min_fit_segments_count {
        return Err(Error::insufficient(
            "step-length fit",
            format!(
                "{} usable truth segments ({} rejected as implausible), pdr.min_fit_segments_count is {}",
                used.len(),
                rejected,
                cfg.min_fit_segments_count
            ),
        ));
    }
    let law_out = match law {
        FitLaw::Weinberg => {
            let (mut xy, mut xx) = (0.0, 0.0);
            for s in &used {
                xy += s.sum_swing_qr * s.distance_m;
                xx += s.sum_swing_qr * s.sum_swing_qr;
            }
            if xx <= 0.0 {
                return Err(Error::insufficient("step-length fit", "every step has a zero swing"));
            }
            StepLaw::Weinberg { k: xy / xx }
        }
        FitLaw::Linear => fit_linear(&used, cfg.fit_ridge_ratio)?,
    };
    let mut model = StepModel { device: device.to_string(), law: law_out, fit: None };
    let mut walks: Vec<u32> = used.iter().map(|s| s.walk).collect();
    walks.sort_unstable();
    walks.dedup();
    let (mut ss, mut sa, mut dist, mut steps) = (0.0, 0.0, 0.0, 0.0);
    for s in &used {
        let r = s.model_distance_m(&model) - s.distance_m;
        ss += r * r;
        sa += r.abs();
        dist += s.distance_m;
        steps += s.steps;
    }
    model.fit = Some(FitSummary {
        walks_count: walks.len(),
        segments_count: used.len(),
        rejected_segments_count: rejected,
        distance_m: dist,
        steps,
        residual_rms_m: (ss / used.len() as f64).sqrt(),
        residual_percent: 100.0 * sa / dist,
    });
    model.validate()?;
    Ok(model)
}

fn fit_linear(used: &[&TruthSegment], ridge_ratio: f64) -> Result<StepLaw> {
    use nalgebra::{Matrix4, Vector4};
    let steps: f64 = used.iter().map(|s| s.steps).sum();
    let f_mean = used.iter().map(|s| s.sum_f_hz).sum::<f64>() / steps;
    let v_mean = used.iter().map(|s| s.sum_var_m2s4).sum::<f64>() / steps;
    let turn_mean = used.iter().map(|s| s.sum_turn_rad).sum::<f64>() / steps;
    // Rows [sum w (f - f_mean), sum w (v - v_mean), sum w (turn - turn_mean), sum w] . [a, b, d, c0] = d_j.
    let mut ata = Matrix4::<f64>::zeros();
    let mut aty = Vector4::<f64>::zeros();
    for s in used {
        let row = Vector4::new(
            s.sum_f_hz - f_mean * s.steps,
            s.sum_var_m2s4 - v_mean * s.steps,
            s.sum_turn_rad - turn_mean * s.steps,
            s.steps,
        );
        ata += row * row.transpose();
        aty += row * s.distance_m;
    }
    // Ridge on the three centred columns, relative to their own energy (1e-12 keeps a constant column
    // solvable: then a, b or d is simply zero, as d is without headings).
    for i in 0..3 {
        ata[(i, i)] += ridge_ratio * ata[(i, i)] + 1e-12;
    }
    let theta = ata
        .cholesky()
        .map(|c| c.solve(&aty))
        .ok_or_else(|| Error::insufficient("step-length fit", "the segment equations are degenerate"))?;
    let (a, b, d, c0) = (theta[0], theta[1], theta[2], theta[3]);
    Ok(StepLaw::Linear {
        a_m_per_hz: a,
        b_m_per_m2s4: b,
        c_m: c0 - a * f_mean - b * v_mean - d * turn_mean,
        d_m_per_rad: d,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pdr::steps::tests::Rng;
    use crate::Config;

    fn cfg() -> PdrConfig {
        Config::default().pdr
    }

    /// A walk of straight segments with known per-step lengths from a known linear law; truth points every
    /// `every` steps.
    fn synthetic_walk(
        rng: &mut Rng,
        law: (f64, f64, f64),
        n_steps: usize,
        every: usize,
    ) -> (Vec<StepEvent>, Vec<TruthPoint>) {
        let mut events = Vec::new();
        let mut truth = vec![TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 0 }];
        let (mut t, mut x) = (0.0, 0.0);
        for k in 0..n_steps {
            let period = 0.45 + 0.2 * rng.uniform();
            let var = 1.0 + 6.0 * rng.uniform();
            t += period;
            let f = 1.0 / period;
            let sl = law.0 * f + law.1 * var + law.2;
            x += sl;
            events.push(StepEvent {
                t_s: t,
                period_s: period,
                f_hz: f,
                accel_var_m2s4: var,
                swing_mps2: 2.0 + var,
                first_of_bout: k == 0,
            });
            if (k + 1) % every == 0 {
                truth.push(TruthPoint { t_s: t, x_m: x, y_m: 0.0, floor: 0 });
            }
        }
        (events, truth)
    }

    #[test]
    fn linear_fit_recovers_the_law_from_segments() {
        let mut rng = Rng(42);
        let law = (0.25, 0.03, 0.2);
        let mut segs = Vec::new();
        for w in 0..4 {
            let (ev, truth) = synthetic_walk(&mut rng, law, 120, 9);
            segs.extend(truth_segments(&ev, &truth, w));
        }
        let mut c = cfg();
        c.fit_ridge_ratio = 0.0;
        let m = fit_step_model(&segs, FitLaw::Linear, "phone", &c).unwrap();
        let StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } = m.law else { panic!("{m:?}") };
        assert!((a_m_per_hz - law.0).abs() < 1e-6, "{m:?}");
        assert!((b_m_per_m2s4 - law.1).abs() < 1e-6, "{m:?}");
        assert!((c_m - law.2).abs() < 1e-6, "{m:?}");
        // Without headings the turn column is zero and so is its coefficient.
        assert_eq!(d_m_per_rad, 0.0, "{m:?}");
        let fit = m.fit.unwrap();
        assert_eq!(fit.walks_count, 4);
        assert!(fit.residual_rms_m < 1e-6);
        // With ridge the law is shrunk but the distance over the segments stays right.
        let m = fit_step_model(&segs, FitLaw::Linear, "phone", &cfg()).unwrap();
        assert!(m.fit.unwrap().residual_percent < 2.0);
    }

    #[test]
    fn linear_fit_recovers_the_turn_term() {
        // Steps shortened through turns: SL = a f + b v + c + d |dpsi| with |dpsi| up to 0.8 rad on every
        // fourth step, walked along the truth distance (the fit sees distances only).
        let mut rng = Rng(77);
        let (a, b, c0, d) = (0.2, 0.02, 0.3, -0.15);
        let c = cfg();
        let mut segs = Vec::new();
        for w in 0..4 {
            let (mut events, mut turns, mut truth) = (Vec::new(), Vec::new(), vec![]);
            truth.push(TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 0 });
            let (mut t, mut x) = (0.0, 0.0);
            for k in 0..150 {
                let period = 0.45 + 0.2 * rng.uniform();
                let var = 1.0 + 6.0 * rng.uniform();
                let dpsi = if k % 4 == 0 { 0.8 * (rng.uniform() - 0.5) * 2.0 } else { 0.0 };
                t += period;
                let ev = StepEvent {
                    t_s: t,
                    period_s: period,
                    f_hz: 1.0 / period,
                    accel_var_m2s4: var,
                    swing_mps2: 2.0 + var,
                    first_of_bout: k == 0,
                };
                let turn = step_turn_rad(dpsi, &c);
                let model = StepModel {
                    device: String::new(),
                    law: StepLaw::Linear { a_m_per_hz: a, b_m_per_m2s4: b, c_m: c0, d_m_per_rad: d },
                    fit: None,
                };
                x += model.raw_length_turning_m(&ev, turn);
                assert!((model.length_turning_m(&ev, dpsi, &c) - model.raw_length_turning_m(&ev, turn)).abs() < 1e-12);
                events.push(ev);
                turns.push(turn);
                if (k + 1) % 7 == 0 {
                    truth.push(TruthPoint { t_s: t, x_m: x, y_m: 0.0, floor: 0 });
                }
            }
            segs.extend(truth_segments_turning(&events, &turns, &truth, w));
        }
        let mut c0cfg = c.clone();
        c0cfg.fit_ridge_ratio = 0.0;
        let m = fit_step_model(&segs, FitLaw::Linear, "phone", &c0cfg).unwrap();
        let StepLaw::Linear { a_m_per_hz, b_m_per_m2s4, c_m, d_m_per_rad } = m.law else { panic!("{m:?}") };
        assert!((a_m_per_hz - a).abs() < 1e-6 && (b_m_per_m2s4 - b).abs() < 1e-6, "{m:?}");
        assert!((c_m - c0).abs() < 1e-6 && (d_m_per_rad - d).abs() < 1e-6, "{m:?}");
        // The same walks without their turns: the plain (2-7) fit cannot explain the short turning steps.
        let plain: Vec<TruthSegment> = segs.iter().map(|s| TruthSegment { sum_turn_rad: 0.0, ..*s }).collect();
        let p = fit_step_model(&plain, FitLaw::Linear, "phone", &c0cfg).unwrap();
        assert!(p.fit.unwrap().residual_rms_m > 100.0 * m.fit.as_ref().unwrap().residual_rms_m.max(1e-9));
        // A turn beyond the cap counts as the cap, and a non-finite one as straight.
        assert_eq!(step_turn_rad(-3.0, &c), c.turn_cap_rad);
        assert_eq!(step_turn_rad(f64::NAN, &c), 0.0);
        // The turn term survives the TOML round trip; a model without it reads as d = 0.
        assert_eq!(StepModel::from_toml(&m.to_toml()).unwrap(), m);
        let old = "device = \"x\"\n[law]\nlaw = \"linear\"\na_m_per_hz = 0.1\nb_m_per_m2s4 = 0.0\nc_m = 0.4\n";
        assert!(
            matches!(StepModel::from_toml(old).unwrap().law, StepLaw::Linear { d_m_per_rad, .. } if d_m_per_rad == 0.0)
        );
    }

    #[test]
    fn segments_split_straddling_steps_by_time_share() {
        let ev = [StepEvent {
            t_s: 2.0,
            period_s: 1.0,
            f_hz: 1.0,
            accel_var_m2s4: 2.0,
            swing_mps2: 1.0,
            first_of_bout: false,
        }];
        let truth = [
            TruthPoint { t_s: 0.0, x_m: 0.0, y_m: 0.0, floor: 0 },
            TruthPoint { t_s: 1.25, x_m: 3.0, y_m: 4.0, floor: 0 },
            TruthPoint { t_s: 5.0, x_m: 3.0, y_m: 5.0, floor: 0 },
        ];
        let s = truth_segments(&ev, &truth, 0);
        assert_eq!(s.len(), 2);
        assert!((s[0].distance_m - 5.0).abs() < 1e-12);
        assert!((s[0].steps - 0.25).abs() < 1e-12 && (s[1].steps - 0.75).abs() < 1e-12);
        assert!((s[0].steps + s[1].steps - 1.0).abs() < 1e-12);
        assert!((s[1].sum_var_m2s4 - 1.5).abs() < 1e-12);
    }

    #[test]
    fn too_few_segments_is_a_clear_error() {
        let mut rng = Rng(1);
        let (ev, truth) = synthetic_walk(&mut rng, (0.3, 0.0, 0.1), 20, 10);
        let segs = truth_segments(&ev, &truth, 0);
        let e = fit_step_model(&segs, FitLaw::Linear, "x", &cfg()).unwrap_err();
        assert!(matches!(e, Error::InsufficientData { .. }), "{e}");
        assert!(e.to_string().contains("min_fit_segments_count"), "{e}");
    }

    #[test]
    fn weinberg_fit_and_model_round_trip_through_toml() {
        let mut rng = Rng(9);
        let (ev, truth) = synthetic_walk(&mut rng, (0.3, 0.02, 0.1), 100, 8);
        let segs = truth_segments(&ev, &truth, 0);
        let m = fit_step_model(&segs, FitLaw::Weinberg, "SM-A520F", &cfg()).unwrap();
        assert!(matches!(m.law, StepLaw::Weinberg { k } if k > 0.3 && k < 1.0), "{m:?}");
        let again = StepModel::from_toml(&m.to_toml()).unwrap();
        assert_eq!(m, again);
        let lin = fit_step_model(&segs, FitLaw::Linear, "SM-A520F", &cfg()).unwrap();
        assert_eq!(StepModel::from_toml(&lin.to_toml()).unwrap(), lin);
        assert!(StepModel::from_toml("device = \"x\"\n[law]\nlaw = \"weinberg\"\nk = -1.0\n").is_err());
        assert!(StepModel::from_toml("nonsense").is_err());
    }

    #[test]
    fn lengths_are_clamped() {
        let c = cfg();
        let m = StepModel {
            device: String::new(),
            law: StepLaw::Linear { a_m_per_hz: -5.0, b_m_per_m2s4: 0.0, c_m: 0.0, d_m_per_rad: 0.0 },
            fit: None,
        };
        let ev = StepEvent {
            t_s: 1.0,
            period_s: 0.5,
            f_hz: 2.0,
            accel_var_m2s4: 1.0,
            swing_mps2: 3.0,
            first_of_bout: false,
        };
        assert_eq!(m.length_m(&ev, &c), c.min_step_length_m);
        let w = StepModel::default_weinberg(&c);
        assert!((w.length_m(&ev, &c) - c.k_weinberg * 3f64.powf(0.25)).abs() < 1e-12);
    }
}
