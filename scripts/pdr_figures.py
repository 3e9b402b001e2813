#!/usr/bin/env python3
"""The PDR figures of docs/algorithms/pdr.md on the shared walking datasets.

    python scripts/pdr_figures.py [--data ../shared/data] [--json OUT.json]
                                  [--only steps|fit|dr|ablation|error-sources|step-length] [--config FILE]

1. Step counts: per walk, the truth path length against the detected steps; per device median and spread of
   the implied step length; implausible walks flagged.
2. Step-length fit per device (linear 2-7 and Weinberg), leave one walk out: distance error between truth
   points as a share of the distance.
3. Strategy dr on every walk, started from the first truth point, with the per-device linear model fitted on
   the other walks of the same device (leave one walk out) and with the default Weinberg model: error at every
   truth point (mean, p75, max) and drift as a share of the distance travelled.
4. (--only ablation) dr with the linear leave-one-walk-out models under the heading settings of
   docs/algorithms/pdr.md: the settings before the heading work, each change added in turn, and the defaults
   with each change taken back.
5. (--only error-sources) where the dr error (linear leave-one-walk-out models, --config applied) comes from:
   each walk rebuilt from the dead-reckoned direction of every truth segment with the true segment lengths
   (heading only) and from the true directions with the dead-reckoned lengths (length only); the best rotation
   and scale per walk in hindsight; the direction error per truth segment, and what is left of it after an
   offset and a constant rate fitted per walk (the rate is what a vertical gyro-bias error would cause).
6. (--only turning-points) the stands: where a walk has two consecutive truth points at one place (the walker stood
   there, e.g. the 30-40 s turn at the far end of every IPIN walk), the stand's duration, the steps detected and
   the dead-reckoned travel during it, the heading error the turn on the spot added (the length-weighted mean
   direction error of the truth segments over the 10 m of path after the stand minus that over the 10 m before
   it), and the drift with that error removed in hindsight (what a perfect turn would give).
7. (--only step-length) the step-length work: for each step-length setting of STEP_LENGTH_ROWS (the turn term
   off and on, its cap), the leave-one-walk-out walk-length error per phone, dr with those models (mean, p75,
   max, drift) and the length-only part of the drift (true directions, dead-reckoned segment lengths).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

import indoornav
from indoornav import io
from indoornav.pdr import fit_step_model, loo_distance_error, pdr, step_length_survey, step_segments

DATASETS = ["ipin2023-floor0", "ilc2020-site2-F2"]

# The heading settings before the heading work (issue 3/4 follow-up) and the changes since, as TOML overlays.
BEFORE = """
[attitude]
qsmf_reference_walk_static_ut = 1.0
gyro_bias_prior_mode = "raw"
[pdr]
heading_source_mode = "attitude"
init_baseline_m = 2.0
"""
CHANGES = [
    ("gyro heading", "[pdr]\nheading_source_mode = \"gyro\"\n", "[pdr]\nheading_source_mode = \"attitude\"\n"),
    ("still-field reference", "[attitude]\nqsmf_reference_walk_static_ut = 0.1\n",
     "[attitude]\nqsmf_reference_walk_static_ut = 1.0\n"),
    ("OS-calibrated prior", "[attitude]\ngyro_bias_prior_mode = \"auto\"\n",
     "[attitude]\ngyro_bias_prior_mode = \"raw\"\n"),
    ("start chord 8 m", "[pdr]\ninit_baseline_m = 8.0\n", "[pdr]\ninit_baseline_m = 2.0\n"),
]


# The step-length settings compared by --only step-length (overlays on --config).
STEP_LENGTH_ROWS = [
    ("plain (2-7), no turn term", "[pdr]\nturn_cap_rad = 0.0\n"),
    ("turn term, cap 0.5 rad", "[pdr]\nturn_cap_rad = 0.5\n"),
    ("turn term, cap 1 rad (default)", "[pdr]\nturn_cap_rad = 1.0\n"),
    ("turn term, cap 3 rad", "[pdr]\nturn_cap_rad = 3.0\n"),
]


def merged(*overlays: str) -> str:
    """TOML overlays merged key by key (later ones win), as one overlay."""
    import tomllib

    table: dict = {}
    for text in overlays:
        for sec, keys in tomllib.loads(text).items():
            table.setdefault(sec, {}).update(keys)
    lines = []
    for sec, keys in table.items():
        lines.append(f"[{sec}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in keys.items()]
    return "\n".join(lines) + "\n"



def loo_models(recs: list, config: indoornav.Config) -> list:
    """Per walk, the linear step model fitted on the other walks of the same device (leave one walk out)."""
    segs = step_segments(recs, config)
    devices = np.array([recs[int(w)].device for w in segs["walk"]])
    return [
        fit_step_model({k: v[(segs["walk"] != w) & (devices == r.device)] for k, v in segs.items()},
                       law="linear", device=r.device, config=config)
        for w, r in enumerate(recs)
    ]


def dr_errors(recs: list, config: indoornav.Config, model_for) -> dict:
    """dr on each recording; errors at the truth points after the first."""
    per_walk = []
    for w, rec in enumerate(recs):
        out = pdr(rec, config, model_for(w, rec))
        tr = out["trajectory"]
        tt = np.asarray(rec.truth_t_s)
        xy = np.asarray(rec.truth_xy_m)
        ex = np.interp(tt, tr["t_s"], tr["x_m"])
        ey = np.interp(tt, tr["t_s"], tr["y_m"])
        err = np.hypot(ex - xy[:, 0], ey - xy[:, 1])[1:]
        dist = np.cumsum(np.hypot(*np.diff(xy, axis=0).T))
        per_walk.append(
            {
                "walk": Path(rec.path).name,
                "device": rec.device,
                "points": int(err.size),
                "distance_m": float(dist[-1]) if dist.size else 0.0,
                "mean_m": float(err.mean()) if err.size else float("nan"),
                "max_m": float(err.max()) if err.size else float("nan"),
                "end_m": float(err[-1]) if err.size else float("nan"),
                "end_percent": float(100 * err[-1] / dist[-1]) if dist.size and dist[-1] > 0 else float("nan"),
                "errors_m": err.tolist(),
                "dist_m": dist.tolist(),
            }
        )
    def summary(rows: list) -> dict:
        e = np.concatenate([r["errors_m"] for r in rows]) if rows else np.zeros(0)
        d = np.concatenate([r["dist_m"] for r in rows]) if rows else np.zeros(0)
        endp = np.array([r["end_percent"] for r in rows])
        return {
            "walks": len(rows),
            "points": int(e.size),
            "mean_m": float(e.mean()),
            "p75_m": float(np.percentile(e, 75)),
            "max_m": float(e.max()),
            "rms_m": float(np.sqrt(np.mean(e**2))),
            # Pooled drift: sum of errors over sum of distances travelled to each truth point.
            "drift_percent": float(100 * e.sum() / d.sum()),
            "end_percent_median": float(np.nanmedian(endp)),
            "end_percent_mean": float(np.nanmean(endp)),
        }
    devs = sorted({r["device"] for r in per_walk})
    return {
        "overall": summary(per_walk),
        "per_device": {d: summary([r for r in per_walk if r["device"] == d]) for d in devs},
        "per_walk": [{k: v for k, v in r.items() if k not in ("errors_m", "dist_m")} for r in per_walk],
    }


def _positions_at_truth(rec, traj) -> tuple[np.ndarray, np.ndarray]:
    """Dead-reckoned and true positions at the truth times, as complex numbers (east + i north)."""
    tt = np.asarray(rec.truth_t_s)
    xy = np.asarray(rec.truth_xy_m)
    p = np.interp(tt, traj["t_s"], traj["x_m"]) + 1j * np.interp(tt, traj["t_s"], traj["y_m"])
    return p, xy[:, 0] + 1j * xy[:, 1]


def error_sources(recs: list, config: indoornav.Config, model_for) -> dict:
    """Split the dr drift into heading and step-length parts (see the module docstring, item 5)."""
    sums = {k: [0.0, 0.0] for k in ("full", "heading_only", "length_only", "best_rotation", "best_scale",
                                     "best_rotation_and_scale")}
    seg_err, resid, rates = [], [], []
    for w, rec in enumerate(recs):
        p, q = _positions_at_truth(rec, pdr(rec, config, model_for(w, rec))["trajectory"])
        if p.size < 2:
            continue
        dp, dq = np.diff(p), np.diff(q)
        dist = np.cumsum(np.abs(dq))
        unit = lambda z: z / np.where(np.abs(z) > 0, np.abs(z), 1.0)
        # A segment the dead reckoning did not move along keeps the true direction (no direction to take).
        dir_dr = np.where(np.abs(dp) > 0.5, unit(dp), unit(dq))
        rel_p, rel_q = p - p[0], q - q[0]
        z = np.vdot(rel_p, rel_q) / max(np.vdot(rel_p, rel_p).real, 1e-12)
        scale = np.real(np.vdot(rel_p, rel_q)) / max(np.vdot(rel_p, rel_p).real, 1e-12)
        rebuilt = {
            "full": p[1:],
            "heading_only": q[0] + np.cumsum(np.abs(dq) * dir_dr),
            "length_only": q[0] + np.cumsum(np.abs(dp) * unit(dq)),
            "best_rotation": q[0] + (rel_p * (z / abs(z) if abs(z) > 0 else 1.0))[1:],
            "best_scale": q[0] + (rel_p * scale)[1:],
            "best_rotation_and_scale": q[0] + (rel_p * z)[1:],
        }
        for k, e in rebuilt.items():
            sums[k][0] += float(np.abs(e - q[1:]).sum())
            sums[k][1] += float(dist.sum())
        ok = (np.abs(dp) > 1.0) & (np.abs(dq) > 1.0)
        a = np.degrees(np.angle(dp[ok] / dq[ok]))
        tm = (0.5 * (np.asarray(rec.truth_t_s)[1:] + np.asarray(rec.truth_t_s)[:-1]))[ok] - rec.truth_t_s[0]
        seg_err += a.tolist()
        if a.size >= 3:
            design = np.c_[np.ones_like(tm), tm]
            c, *_ = np.linalg.lstsq(design, a, rcond=None)
            resid += (a - design @ c).tolist()
            rates.append({"walk": Path(rec.path).name, "device": rec.device, "offset_deg": float(c[0]),
                          "rate_dps": float(c[1])})
    seg = np.asarray(seg_err)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")
    return {
        "drift_percent": {k: 100 * a / b for k, (a, b) in sums.items()},
        "segment_direction_error_deg": {"rms": rms(seg), "median_abs": float(np.median(np.abs(seg)))},
        "residual_after_offset_and_rate_deg_rms": rms(resid),
        "per_walk_rate": rates,
    }


def _direction_errors(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per truth segment: direction of the dead-reckoned displacement minus the true one (rad, counter-clockwise
    in east/north) and the true length."""
    dp, dq = np.diff(p), np.diff(q)
    return np.angle(dp / np.where(np.abs(dq) > 0, dq, 1.0)), np.abs(dq)


def turning_points(recs: list, config: indoornav.Config, model_for, stand_radius_m: float = 0.5,
                   min_stand_s: float = 5.0, window_m: float = 10.0) -> dict:
    """The stands of every walk (see the module docstring, item 6)."""
    rows, sums = [], {"full": [0.0, 0.0], "exact_turns": [0.0, 0.0]}
    for w, rec in enumerate(recs):
        out = pdr(rec, config, model_for(w, rec))
        tr, st = out["trajectory"], out["steps"]
        t = np.asarray(tr["t_s"])
        z = np.asarray(tr["x_m"]) + 1j * np.asarray(tr["y_m"])
        tt = np.asarray(rec.truth_t_s)
        p, q = _positions_at_truth(rec, tr)
        err, seg_len = _direction_errors(p, q)
        stands = [k for k in range(len(tt) - 1) if seg_len[k] < stand_radius_m and tt[k + 1] - tt[k] >= min_stand_s]
        corr = np.zeros(t.size - 1)
        for n, k in enumerate(stands):
            # The truth segments next to the stand, at least `window_m` of path on either side (not past the
            # neighbouring stands or the walk's ends), so drift elsewhere in the walk stays out of the figure.
            lo_limit = stands[n - 1] + 1 if n > 0 else 0
            hi_limit = stands[n + 1] if n + 1 < len(stands) else len(seg_len)
            lo = k
            while lo > lo_limit and seg_len[lo:k].sum() < window_m:
                lo -= 1
            hi = k + 1
            while hi < hi_limit and seg_len[k + 1:hi].sum() < window_m:
                hi += 1
            mean = lambda a, b: np.angle(np.sum(seg_len[a:b] * np.exp(1j * err[a:b])))
            turn_err = float(np.angle(np.exp(1j * (mean(k + 1, hi) - mean(lo, k)))))
            corr[t[1:] > tt[k + 1]] += turn_err
            inside = (st["t_s"] >= tt[k]) & (st["t_s"] <= tt[k + 1])
            rows.append({"walk": Path(rec.path).name, "device": rec.device, "stand_s": float(tt[k + 1] - tt[k]),
                         "steps": int(inside.sum()), "travel_m": float(abs(p[k + 1] - p[k])),
                         # Clockwise heading error, as the headings are counted.
                         "turn_error_deg": float(-np.degrees(turn_err))})
        dist = np.cumsum(seg_len)
        fixed = np.r_[z[0], z[0] + np.cumsum(np.diff(z) * np.exp(-1j * corr))]
        p_fixed = np.interp(tt, t, fixed.real) + 1j * np.interp(tt, t, fixed.imag)
        for key, pp in (("full", p), ("exact_turns", p_fixed)):
            sums[key][0] += float(np.abs(pp - q)[1:].sum())
            sums[key][1] += float(dist.sum())
    te = np.array([r["turn_error_deg"] for r in rows])
    return {
        "stands": rows,
        "turn_error_deg_rms": float(np.sqrt(np.mean(te**2))) if te.size else float("nan"),
        "steps_in_stands": int(sum(r["steps"] for r in rows)),
        "travel_in_stands_m_median": float(np.median([r["travel_m"] for r in rows])) if rows else float("nan"),
        "drift_percent": {k: (100 * a / b if b > 0 else float("nan")) for k, (a, b) in sums.items()},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = Path(__file__).resolve().parents[1]
    # The shared data sits beside the repository (or beside its parent, for a git worktree).
    found = next((p for p in (here.parent / "shared" / "data", here.parent.parent / "shared" / "data") if p.is_dir()),
                 here.parent / "shared" / "data")
    ap.add_argument("--data", default=os.environ.get("INDOORNAV_SHARED_DATA", str(found)))
    ap.add_argument("--json", help="write every figure as JSON here")
    ap.add_argument("--only", choices=["steps", "fit", "dr", "ablation", "error-sources", "turning-points",
                                       "step-length"])
    ap.add_argument("--config", help="TOML overriding the defaults")
    args = ap.parse_args()
    config = indoornav.load_config(args.config)
    out: dict = {}
    for name in DATASETS:
        recs = io.read_many(Path(args.data) / name, config=config)
        res: dict = {}
        if args.only in (None, "steps"):
            s = step_length_survey(recs, config)
            res["steps"] = s
            print(f"\n== {name}: steps against the truth path ({len(recs)} walks)")
            for dev, v in s["per_device"].items():
                print(
                    f"  {dev:18s} walks {v['walks']:2d}  median {v['median_m']:.3f} m/step  IQR {v['iqr_m']:.3f}"
                    f"  range {v['min_m']:.3f}-{v['max_m']:.3f}  implausible {v['implausible']}"
                )
            for w in s["walks"]:
                if not w["plausible"]:
                    print(f"  flagged: {w['walk']} ({w['device']}): {w['path_m']:.1f} m / {w['steps']:.1f} steps"
                          f" = {w['step_length_m']:.3f} m")
        if args.only in (None, "fit"):
            res["fit"] = {}
            print(f"\n== {name}: step-length fit per device, leave one walk out")
            for law in ("linear", "weinberg"):
                loo = loo_distance_error(recs, config, law=law)
                res["fit"][law] = loo
                for dev, v in loo["per_device"].items():
                    print(
                        f"  {law:8s} {dev:18s} segments |err| {v['abs_percent']:5.2f} % of {v['distance_m']:.0f} m;"
                        f" walk length |err| median {v['total_abs_percent_median']:.2f} %, max"
                        f" {v['total_abs_percent_max']:.2f} %"
                    )
            segs = step_segments(recs, config)
            res["models"] = {}
            for dev in sorted({r.device for r in recs}):
                idx = [i for i, r in enumerate(recs) if r.device == dev]
                m = np.isin(segs["walk"], idx)
                model = fit_step_model({k: v[m] for k, v in segs.items()}, law="linear", device=dev, config=config)
                res["models"][dev] = {"params": model.params, "fit": model.fit}
                p = model.params
                print(f"  model {dev}: SL = {p['a_m_per_hz']:.4f} f + {p['b_m_per_m2s4']:.4f} v + {p['c_m']:.4f}"
                      f" + {p['d_m_per_rad']:.4f} |dpsi| (all walks; residual {model.fit['residual_percent']:.2f} %)")
        if args.only in (None, "dr"):
            models = loo_models(recs, config)
            res["dr"] = {"linear_loo": dr_errors(recs, config, lambda w, r: models[w]),
                         "weinberg_default": dr_errors(recs, config, lambda w, r: None)}
            print(f"\n== {name}: strategy dr from the first truth point (errors at the later truth points)")
            for label, r in res["dr"].items():
                for dev, v in list(r["per_device"].items()) + [("overall", r["overall"])]:
                    print(
                        f"  {label:16s} {dev:18s} n {v['points']:4d}  mean {v['mean_m']:5.2f}  p75 {v['p75_m']:5.2f}"
                        f"  max {v['max_m']:5.2f}  rms {v['rms_m']:5.2f} m  drift {v['drift_percent']:5.2f} %"
                        f"  end {v['end_percent_median']:5.2f} % (median)"
                    )
        if args.only == "ablation":
            models = loo_models(recs, config)
            rows = [("before", BEFORE)]
            for k in range(len(CHANGES)):
                rows.append(("before + " + " + ".join(c[0] for c in CHANGES[: k + 1]),
                             merged(BEFORE, *(c[1] for c in CHANGES[: k + 1]))))
            rows += [(f"defaults without {c[0]}", c[2]) for c in CHANGES]
            res["ablation"] = {}
            print(f"\n== {name}: dr (linear LOO) under the heading settings")
            for label, overlay in rows:
                cfg = indoornav.Config.from_toml(overlay)
                v = dr_errors(recs, cfg, lambda w, r: models[w])["overall"]
                res["ablation"][label] = v
                print(f"  {label:70s} mean {v['mean_m']:5.2f}  p75 {v['p75_m']:5.2f}  max {v['max_m']:5.2f} m"
                      f"  drift {v['drift_percent']:5.2f} %")
        if args.only == "error-sources":
            models = loo_models(recs, config)
            v = error_sources(recs, config, lambda w, r: models[w])
            res["error_sources"] = v
            print(f"\n== {name}: where the dr drift comes from (linear LOO), % of distance")
            for k, x in v["drift_percent"].items():
                print(f"  {k:26s} {x:5.2f} %")
            e = v["segment_direction_error_deg"]
            print(f"  direction error per truth segment: RMS {e['rms']:.1f} deg, median |.| {e['median_abs']:.1f} deg;"
                  f" after an offset and a rate per walk: RMS {v['residual_after_offset_and_rate_deg_rms']:.1f} deg")
            for r in v["per_walk_rate"]:
                print(f"    {r['walk'][:44]:44s} {r['device']:18s} offset {r['offset_deg']:6.1f} deg"
                      f"  rate {r['rate_dps']:+.3f} deg/s")
        if args.only == "turning-points":
            models = loo_models(recs, config)
            v = turning_points(recs, config, lambda w, r: models[w])
            res["turning_points"] = v
            print(f"\n== {name}: stands (two truth points at one place), dr with linear LOO models")
            for r in v["stands"]:
                print(f"  {r['walk'][:44]:44s} {r['device']:18s} stand {r['stand_s']:5.1f} s  steps {r['steps']:2d}"
                      f"  travel {r['travel_m']:5.2f} m  turn error {r['turn_error_deg']:+6.1f} deg")
            d = v["drift_percent"]
            print(f"  {len(v['stands'])} stands, {v['steps_in_stands']} steps in them, median travel"
                  f" {v['travel_in_stands_m_median']:.2f} m; turn error RMS {v['turn_error_deg_rms']:.1f} deg;"
                  f" drift {d['full']:.2f} %, with exact turns (hindsight) {d['exact_turns']:.2f} %")
        if args.only == "step-length":
            res["step_length"] = {}
            print(f"\n== {name}: step-length settings (linear leave-one-walk-out models)")
            base = Path(args.config).read_text() if args.config else ""
            for label, overlay in STEP_LENGTH_ROWS:
                cfg = indoornav.Config.from_toml(merged(base, overlay))
                loo = loo_distance_error(recs, cfg, law="linear")
                models = loo_models(recs, cfg)
                v = dr_errors(recs, cfg, lambda w, r: models[w])["overall"]
                es = error_sources(recs, cfg, lambda w, r: models[w])["drift_percent"]
                res["step_length"][label] = {"loo": loo["per_device"], "dr": v, "error_sources": es}
                walk_len = "  ".join(f"{d} {x['total_abs_percent_median']:.1f}/{x['total_abs_percent_max']:.1f} %"
                                     for d, x in loo["per_device"].items())
                print(f"  {label:32s} walk-length |err| median/max: {walk_len}")
                print(f"  {'':32s} dr mean {v['mean_m']:5.2f}  p75 {v['p75_m']:5.2f}  max {v['max_m']:5.2f} m"
                      f"  drift {v['drift_percent']:5.2f} %  (length only {es['length_only']:5.2f} %,"
                      f" heading only {es['heading_only']:5.2f} %)")
        out[name] = res
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
