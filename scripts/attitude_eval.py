#!/usr/bin/env python3
"""Real-data evaluation of the attitude filter (issue 3, thesis ch. 3): the figures of
docs/algorithms/attitude.md.

    python scripts/attitude_eval.py [--data ../shared/data] [--config FILE] [--no-compare] [--json OUT]

1. Injected biases (+3, -3, +3 deg/s on the gyro of every walk of ipin2023-floor0 and ilc2020-site2-F2):
   recovered injection = estimate with injection - estimate without, 60 s after the start (at the end of
   shorter walks); RMS per axis per phone. Both runs take the raw gyro prior (a stream with an added bias is a
   raw gyro); on the Microsoft walks also with the injection in the raw (uncalibrated) stream.
2. References: the mean gyro over each IPIN log's static period (detected: the longest stretch, before the
   first landmark, whose 1 s windows have a gyro spread below 12 deg/s), compared with our estimate at the end
   of that period; Android's own bias (Microsoft TYPE_GYROSCOPE_UNCALIBRATED lines) compared with our estimate
   on the uncalibrated gyro at the end of each walk.
3. Heading on the truth segments: the change of the mean heading between consecutive segments against the
   change of the truth direction ("local"), and the heading relative to the first segment against the truth
   direction relative to the first segment ("drift"), with and without calibration (use_gyro_bias = false),
   with and without the injection; also for the gyro heading (gyro_heading_rad: the heading without the
   updates' corrections about the vertical, what PDR uses).
4. The same bias and heading figures for x-io Fusion (imufusion: Ahrs + Bias) and for ahrs' Madgwick filter
   (no bias state) on the same samples (the latest accelerometer and magnetometer sample at each gyro sample).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

REPO = Path(__file__).resolve().parents[1]
INJ_DPS = np.array([3.0, -3.0, 3.0])
DATASETS = ("ipin2023-floor0", "ilc2020-site2-F2")


def static_period(rec, std_dps: float = 12.0, window_s: float = 1.0, step_s: float = 0.5) -> tuple[float, float]:
    """The IPIN calibration phase's static period: the longest run of 1 s windows (0.5 s steps) between 15 s and
    1 s before the first landmark whose gyro spread (root of the summed per-axis variances) is below
    ``std_dps``. Returns (start, end) in seconds; the phone is held in the hand, so "static" means hand sway
    of a few deg/s."""
    t = rec.gyro_t_s
    g = np.degrees(rec.gyro_rps)
    first = float(rec.truth_t_s[0]) if len(rec.truth_t_s) else float(t[-1])
    edges = np.arange(15.0, first - window_s, step_s)
    ok = []
    for e in edges:
        s = (t >= e) & (t < e + window_s)
        ok.append(bool(s.sum() > 10 and np.sqrt(g[s].var(axis=0).sum()) < std_dps))
    best = (0, 0)
    i = 0
    while i < len(ok):
        if ok[i]:
            j = i
            while j < len(ok) and ok[j]:
                j += 1
            if j - i > best[1] - best[0]:
                best = (i, j)
            i = j
        else:
            i += 1
    if best[1] == best[0]:
        raise ValueError(f"{rec.path}: no static period found")
    return float(edges[best[0]]), float(edges[best[1] - 1] + window_s)


def forward_heading(q: np.ndarray) -> np.ndarray:
    """Heading (clockwise from north) of up x device-x for quaternions (n, 4), w first, device to ENU: the
    engine's definition away from the landscape pose (docs/algorithms/attitude.md)."""
    w, x, y, z = q.T
    xn_e = 1 - 2 * (y * y + z * z)
    xn_n = 2 * (x * y + w * z)
    return np.arctan2(-xn_n, xn_e)


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def circmean(a: np.ndarray) -> float:
    return float(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))


def heading_errors(rec, t: np.ndarray, h: np.ndarray, min_len_m: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(local, drift) heading errors over the truth segments (see the module docs), radians."""
    tt = rec.truth_t_s
    xy = rec.truth_xy_m
    segs: list[Optional[tuple[float, float]]] = []
    for k in range(len(tt) - 1):
        d = xy[k + 1] - xy[k]
        s = (t >= tt[k]) & (t < tt[k + 1])
        if np.hypot(*d) < min_len_m or s.sum() < 3:
            segs.append(None)
            continue
        segs.append((math.atan2(d[0], d[1]), circmean(h[s])))
    local = [
        wrap((b[1] - a[1]) - (b[0] - a[0])) for a, b in zip(segs[:-1], segs[1:]) if a is not None and b is not None
    ]
    valid = [s for s in segs if s is not None]
    drift = [wrap((s[1] - valid[0][1]) - (s[0] - valid[0][0])) for s in valid[1:]] if valid else []
    return np.array(local), np.array(drift)


def rms(v) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.sqrt(np.mean(a**2, axis=0)) if len(a) else np.full(3, np.nan)


def held_inputs(rec, gyro_rps: np.ndarray):
    """Accelerometer and magnetometer values held at each gyro sample (the latest sample at or before it)."""
    tg = rec.gyro_t_s
    ia = np.clip(np.searchsorted(rec.accel_t_s, tg, side="right") - 1, 0, len(rec.accel_t_s) - 1)
    im = np.clip(np.searchsorted(rec.mag_t_s, tg, side="right") - 1, 0, len(rec.mag_t_s) - 1)
    return tg, gyro_rps, rec.accel_mps2[ia], rec.mag_ut[im]


def run_fusion(rec, gyro_rps: np.ndarray, stationary_dps: float = 3.0):
    """x-io Fusion (imufusion): Bias (gyro offset while stationary) feeding Ahrs, ENU convention. Returns
    times, quaternions (device to ENU, w first) and the offset estimate (rad/s) per gyro sample."""
    import imufusion

    tg, g, a, m = held_inputs(rec, gyro_rps)
    rate = 1.0 / float(np.median(np.diff(tg)))
    s = imufusion.AhrsSettings()
    s.convention = imufusion.CONVENTION_ENU
    s.gain = 0.5
    s.gyroscope_range = 2000.0
    s.acceleration_rejection = 10.0
    s.magnetic_rejection = 10.0
    s.rejection_timeout = int(5 * rate)
    s.sample_rate = rate
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(s)
    bs = imufusion.BiasSettings()
    bs.sample_rate = rate
    bs.stationary_threshold = stationary_dps
    bias = imufusion.Bias()
    bias.set_settings(bs)
    gd = np.degrees(g)
    ag = a / 9.80665
    q = np.empty((len(tg), 4))
    off = np.empty((len(tg), 3))
    for i in range(len(tg)):
        corrected = bias.update(gd[i])
        ahrs.update(corrected, ag[i], m[i])
        q[i] = ahrs.get_quaternion()
        off[i] = bias.get_offset()
    return tg, q, np.radians(off)


def run_madgwick(rec, gyro_rps: np.ndarray):
    """ahrs' Madgwick MARG filter (no gyro bias state) on the held inputs."""
    from ahrs.filters import Madgwick

    tg, g, a, m = held_inputs(rec, gyro_rps)
    rate = 1.0 / float(np.median(np.diff(tg)))
    f = Madgwick(gyr=g, acc=a, mag=m, frequency=rate, gain=0.041)
    return tg, f.Q


def at_time(t: np.ndarray, v: np.ndarray, tq: float) -> np.ndarray:
    return v[min(int(np.searchsorted(t, tq)), len(t) - 1)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("INDOORNAV_SHARED_DATA", str(REPO.parent / "shared" / "data")))
    ap.add_argument("--config", help="TOML file overriding the defaults")
    ap.add_argument("--no-compare", action="store_true", help="skip imufusion and ahrs")
    ap.add_argument("--json", help="write every figure as JSON")
    args = ap.parse_args(argv)

    import indoornav
    from indoornav import io
    from indoornav.attitude import attitude

    cfg = indoornav.load_config(args.config)
    nocal = indoornav.Config.from_toml("[attitude]\nuse_gyro_bias = false\n")
    if args.config:
        print("note: the no-calibration runs use the defaults with use_gyro_bias = false", file=sys.stderr)
    inj_rps = tuple(np.radians(INJ_DPS))
    out: dict[str, Any] = {"injection": {}, "static": {}, "android": {}, "heading": {}}
    inj: dict[tuple[str, str], list] = {}
    static_d, static_d_noqs, static_half, android_d = [], [], [], []
    head: dict[tuple[str, str, str], list] = {}
    noqs = indoornav.Config.from_toml("[attitude]\nuse_quasi_static = false\n")
    t0 = time.time()

    def add_heading(ds, name, rec, t, h):
        loc, drift = heading_errors(rec, t, h)
        k = (ds, name)
        head.setdefault(k + ("local",), []).extend(loc)
        head.setdefault(k + ("drift",), []).extend(drift)

    for ds in DATASETS:
        for log in io.list_logs(Path(args.data) / ds):
            rec = io.read(log)
            rec_inj = rec.with_gyro_bias(inj_rps)
            a = attitude(rec, cfg)
            # The injection test runs the raw prior on both sides: an injected stream is a raw gyro.
            ar = attitude(rec, cfg, bias_prior="raw")
            b = attitude(rec_inj, cfg, bias_prior="raw")
            tq = min(60.0, float(a["t_s"][-1]))
            d = np.degrees(at_time(b["t_s"], b["gyro_bias_rps"], tq) - at_time(ar["t_s"], ar["gyro_bias_rps"], tq))
            inj.setdefault(("ours", rec.device), []).append(d - INJ_DPS)
            if len(rec.gyro_uncal_t_s):
                ua = attitude(rec, cfg, gyro="uncalibrated")
                ub = attitude(rec_inj, cfg, gyro="uncalibrated")
                d = np.degrees(at_time(ub["t_s"], ub["gyro_bias_rps"], tq) - at_time(ua["t_s"], ua["gyro_bias_rps"], tq))
                inj.setdefault(("ours, uncalibrated stream", rec.device), []).append(d - INJ_DPS)
            add_heading(ds, "ours, calibrated", rec, a["t_s"], a["heading_rad"])
            add_heading(ds, "ours, calibrated, injected", rec, b["t_s"], b["heading_rad"])
            add_heading(ds, "ours, gyro heading", rec, a["t_s"], a["gyro_heading_rad"])
            add_heading(ds, "ours, gyro heading, injected", rec, b["t_s"], b["gyro_heading_rad"])
            for name, r in (("ours, no calibration", rec), ("ours, no calibration, injected", rec_inj)):
                c = attitude(r, nocal)
                add_heading(ds, name, rec, c["t_s"], c["heading_rad"])
                add_heading(ds, name.replace("ours,", "ours, gyro heading,"), rec, c["t_s"], c["gyro_heading_rad"])
            if len(rec.orientation_t_s):
                add_heading(ds, "phone's own orientation", rec, rec.orientation_t_s,
                            forward_heading(rec.orientation_q_nav_device))
            if ds.startswith("ipin"):
                s0, s1 = static_period(rec)
                m = (rec.gyro_t_s >= s0) & (rec.gyro_t_s < s1)
                ref = rec.gyro_rps[m].mean(axis=0)
                h = 0.5 * (s0 + s1)
                m1 = (rec.gyro_t_s >= s0) & (rec.gyro_t_s < h)
                m2 = (rec.gyro_t_s >= h) & (rec.gyro_t_s < s1)
                static_half.append(np.degrees(rec.gyro_rps[m1].mean(axis=0) - rec.gyro_rps[m2].mean(axis=0)) / 2)
                static_d.append(np.degrees(at_time(a["t_s"], a["gyro_bias_rps"], s1) - ref))
                n = attitude(rec, noqs)
                static_d_noqs.append(np.degrees(at_time(n["t_s"], n["gyro_bias_rps"], s1) - ref))
            else:
                u = attitude(rec, cfg, gyro="uncalibrated")
                android_d.append(np.degrees(u["gyro_bias_rps"][-1] - rec.gyro_uncal_bias_rps[-1]))
            if not args.no_compare:
                for thr, label in ((3.0, "Fusion"), (8.0, "Fusion (stationary 8 deg/s)")):
                    fa = run_fusion(rec, rec.gyro_rps, thr)
                    fb = run_fusion(rec, rec_inj.gyro_rps, thr)
                    d = np.degrees(at_time(fb[0], fb[2], tq) - at_time(fa[0], fa[2], tq))
                    inj.setdefault((label, rec.device), []).append(d - INJ_DPS)
                    add_heading(ds, label, rec, fa[0], forward_heading(fa[1]))
                    add_heading(ds, label + ", injected", rec, fb[0], forward_heading(fb[1]))
                ma = run_madgwick(rec, rec.gyro_rps)
                mb = run_madgwick(rec, rec_inj.gyro_rps)
                inj.setdefault(("Madgwick (ahrs; no bias state)", rec.device), []).append(-INJ_DPS)
                add_heading(ds, "Madgwick (ahrs)", rec, ma[0], forward_heading(ma[1]))
                add_heading(ds, "Madgwick (ahrs), injected", rec, mb[0], forward_heading(mb[1]))
            print(f"  {time.time() - t0:6.1f} s  {log[-60:]}", file=sys.stderr, flush=True)

    print("## Recovered injection (+3, -3, +3 deg/s) after 60 s: RMS error per axis, deg/s\n")
    print("| filter | phone | walks | x | y | z |\n|---|---|---|---|---|---|")
    for (flt, dev), v in sorted(inj.items(), key=lambda kv: (kv[0][0] != "ours", kv[0])):
        r = rms(v)
        out["injection"][f"{flt} / {dev}"] = {"walks": len(v), "rms_dps": r.round(4).tolist()}
        print(f"| {flt} | {dev} | {len(v)} | {r[0]:.3f} | {r[1]:.3f} | {r[2]:.3f} |")
    print("\n## References, deg/s (RMS per axis of our estimate minus the reference)\n")
    rs, rq, rh, ra = rms(static_d), rms(static_d_noqs), rms(static_half), rms(android_d)
    print(f"- IPIN static period, mean gyro ({len(static_d)} logs): {rs.round(3).tolist()}; "
          f"with quasi-static updates off: {rq.round(3).tolist()}; the reference's own half-to-half spread "
          f"(RMS of half the difference between the two halves' means): {rh.round(3).tolist()}")
    print(f"- Microsoft, Android TYPE_GYROSCOPE_UNCALIBRATED bias ({len(android_d)} walks, our filter on the "
          f"uncalibrated gyro, end of walk): {ra.round(3).tolist()}")
    out["static"] = {"rms_dps": rs.round(4).tolist(), "rms_no_quasi_static_dps": rq.round(4).tolist(),
                     "reference_half_spread_dps": rh.round(4).tolist()}
    out["android"] = {"rms_dps": ra.round(4).tolist()}
    print("\n## Heading on the truth segments: RMS error, deg\n")
    print("| data | filter | local (consecutive segments) | drift (relative to the first segment) | n |")
    print("|---|---|---|---|---|")
    keys = sorted({(k[0], k[1]) for k in head})
    for ds, name in keys:
        loc = np.degrees(rms(head[(ds, name, "local")]))
        dr = np.degrees(rms(head[(ds, name, "drift")]))
        out["heading"][f"{ds} / {name}"] = {"local_deg": round(float(loc), 2), "drift_deg": round(float(dr), 2)}
        print(f"| {ds} | {name} | {float(loc):.1f} | {float(dr):.1f} | {len(head[(ds, name, 'local')])} |")
    print(f"\n({time.time() - t0:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
