#!/usr/bin/env python3
"""Magnetic matching on the real walks, by protocol and search area: mismatch rate and accuracy per fix.

For every fold of a protocol (``indoornav.evaluate.protocols``):

- the site map is built from the fold's training walks only (``indoornav.survey.build_site_map``) and
  prepared for matching as the engine prepares it (``MagneticMap.from_site_map``);
- each test walk is dead-reckoned by the PDR module (``indoornav.pdr`` with the step-length models fitted on
  the fold's training walks, as the harness's ``dr`` does); its magnetometer is levelled exactly as the
  survey levels its walks (``indoornav.magnetic.feature_series``), and the measured profile after every step
  comes from the engine's streaming buffer fed with the PDR steps (``walk_profiles``): dead-reckoned
  distances, never the truth;
- every profile is matched in each search area:

  ``mm``           the whole map;
  ``mm@wifi``      a ``magnetic.wifi_search_radius_m`` circle (15 m) around the latest accepted WiFi fix of
                   the WiFi locator (``WifiLocator``, method ``wifi``) on the walk's own scans against the
                   fold's radio map (the fix at most ``--wifi-max-age`` seconds old);
  ``mm@wifi-sim``  the same circle around the truth moved by a WiFi-like error: a random direction and a
                   length drawn from the errors the WiFi locator made on this dataset (seeded);
  ``mm@dr``        a ``magnetic.dr_search_radius_m`` circle (10 m) around the dead-reckoned position;

- each fix is scored against the position interpolated in time between the truth points at the step's time
  (only steps inside the truth span are scored).

Per (protocol, configuration, variant) it prints: profiles offered (steps with a profile free of data faults),
the share accepted (matched and passing every check), mean / p50 / p75 / RMS error of the accepted fixes and
the mismatch rate (share of accepted fixes more than 10 m off).

Usage (from the worktree, after ``maturin develop --release``)::

    python scripts/mm_eval.py --dataset ilc --protocol loo
    python scripts/mm_eval.py --dataset ipin --protocol cross-device --config raw:profile_mode=raw
    python scripts/mm_eval.py --dataset both --config tuned:max_turn_difference_deg=30,max_match_rms_ut=3

``--config NAME:key=value,...`` (repeatable) overrides ``[magnetic]`` keys; ``base`` (the defaults) always
runs first. ``--dump FILE.npz`` writes every fix for post-hoc analysis (``--analyse FILE.npz`` prints
threshold sweeps from such a dump without matching again).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import tomllib
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

import indoornav
from indoornav import Config
from indoornav import io as nio
from indoornav import magnetic as mag
from indoornav import strategies, survey
from indoornav._core import RadioMap, WifiLocator
from indoornav.datasets import discover
from indoornav.evaluate.protocols import make_folds

DATASETS = {"ilc": "ilc2020-site2-F2", "ipin": "ipin2023-floor0"}
DEFAULT_PROTOCOLS = {"ilc": ["loo"], "ipin": ["loo", "cross-device"]}
VARIANTS = ("mm", "mm@wifi", "mm@wifi-sim", "mm@dr")
MISMATCH_M = 10.0


def default_data_root() -> Path:
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    if env:
        return Path(env)
    # <workspace root>/../shared/data, also from a worktree one level deeper (/work/wt/NAME).
    here = Path(__file__).resolve().parents[1]
    for cand in (here.parent / "shared" / "data", here.parent.parent / "shared" / "data"):
        if cand.is_dir():
            return cand
    return here.parent / "shared" / "data"


def config_with(overrides: dict[str, str]) -> Config:
    if not overrides:
        return Config.default()
    lines = ["[magnetic]"] + [f"{k} = {v}" for k, v in overrides.items()]
    return Config.from_toml("\n".join(lines) + "\n", "mm_eval --config")


def parse_config(text: str) -> tuple[str, dict[str, str]]:
    name, _, body = text.partition(":")
    out: dict[str, str] = {}
    for item in filter(None, body.split(",")):
        k, _, v = item.partition("=")
        k = k.strip().removeprefix("magnetic.")
        v = v.strip()
        try:
            float(v)
        except ValueError:
            if v not in ("true", "false") and not v.startswith('"'):
                v = f'"{v}"'
        out[k] = v
    return name, out


@dataclass
class TrainWalk:
    """What ``strategies.train_dr`` needs of a training walk."""

    id: str
    device: str
    recording: Any


@dataclass
class TestWalk:
    """A walk prepared once: recording, levelled features (hard-iron corrected or not), truth."""

    walk: Any
    rec: Any
    feat_t_s: np.ndarray
    feat_ut: np.ndarray
    hard_iron: Optional[Any] = None


def load(root: Path, hard_iron: str) -> tuple[Any, dict[str, TestWalk]]:
    ds = discover(root)
    out = {}
    for w in ds.walks:
        rec = nio.read(w.path)
        hi = None
        if hard_iron == "walk":
            hi = mag.hard_iron(rec)
        fs = mag.feature_series(rec, offset_ut=None if hi is None else hi.offset_ut)
        out[w.id] = TestWalk(w, rec, np.asarray(fs["t_s"]), np.asarray(fs["feat_ut"]), hi)
    return ds, out


def build_map(train: list[TestWalk], cfg: Config, own_features: bool) -> Any:
    """The fold's site map from its training walks: ``survey.build_site_map`` as the harness builds it, or
    (``own_features``) the same survey fed the walks' own features (e.g. hard-iron corrected) through
    ``SurveyBuilder.add_walk_with_inputs`` with the survey's own steps."""
    if not own_features:
        return survey.build_site_map([t.rec for t in train], config=cfg, localize_aps=False)
    b = survey.SurveyBuilder(cfg)
    for t in train:
        st = mag.survey_steps(t.rec, cfg)
        b.add_walk_with_inputs(t.rec, st["t_s"], st["heading_rad"], st["length_m"], t.feat_t_s, t.feat_ut)
    return b.finish(localize_aps=False)


def radio_map(site: Any, cfg: Config) -> tuple[Any, dict[str, int]]:
    wifi = site.wifi
    names = list(site.aps["bssid"])
    n_rp = len(wifi["x_m"])
    rss = np.full((n_rp, len(names)), np.nan)
    rss[wifi["row_rp"], wifi["row_ap"]] = wifi["row_rss_dbm"]
    xy = np.stack([wifi["x_m"], wifi["y_m"]], axis=1)
    rmap = RadioMap.from_dense(xy, rss, ap_names=names, floor=np.asarray(wifi["floor"], dtype=np.int32), config=cfg)
    return rmap, {b: i for i, b in enumerate(names)}


def wifi_fixes(rec: Any, rmap: Any, ap_index: dict[str, int], cfg: Config) -> np.ndarray:
    """(t_s, x_m, y_m) of every accepted WiFi fix of the walk, in time order."""
    loc = WifiLocator(rmap, "wifi", cfg)
    w = rec.wifi
    bssids = rec.bssids
    rows_of = defaultdict(list)
    for r, s in enumerate(w["row_scan"]):
        rows_of[int(s)].append(r)
    out = []
    for s, t in enumerate(w["scan_t_s"]):
        aps, rss = [], []
        for r in rows_of.get(s, []):
            a = ap_index.get(bssids[int(w["row_ap"][r])])
            if a is not None:
                aps.append(a)
                rss.append(float(w["row_rss_dbm"][r]))
        f = loc.locate(float(t), aps, rss, [])
        if f["accepted"] and f["x_m"] is not None:
            out.append((float(t), float(f["x_m"]), float(f["y_m"])))
    return np.array(out).reshape(-1, 3)


def truth_at(rec: Any, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Truth interpolated in time at ``t_s`` and a mask of the times inside the truth span."""
    tt, xy = np.asarray(rec.truth_t_s), np.asarray(rec.truth_xy_m)
    order = np.argsort(tt, kind="stable")
    tt, xy = tt[order], xy[order]
    inside = (t_s >= tt[0]) & (t_s <= tt[-1])
    pos = np.stack([np.interp(t_s, tt, xy[:, 0]), np.interp(t_s, tt, xy[:, 1])], axis=1)
    return pos, inside


@dataclass
class Fix:
    dataset: str
    protocol: str
    config: str
    variant: str
    fold: str
    walk: str
    t_s: float
    outcome: str
    error_m: float  # of the accepted position (NaN when not accepted)
    knn_error_m: float  # of the would-be position, also when a post-check refused it
    best_rms_ut: float
    ambiguity_ratio: float
    spread_m: float
    b_range_ut: float
    centre_error_m: float  # how far the search centre was from the truth (NaN for the whole map)
    coverage_m: float  # farthest point of the profile's true stretch from any map RP (truth-based, analysis only)
    x_m: float = math.nan  # the would-be (KNN) position
    y_m: float = math.nan
    truth_x_m: float = math.nan
    truth_y_m: float = math.nan
    dr_x_m: float = math.nan  # dead-reckoned position at the step
    dr_y_m: float = math.nan
    step: int = -1  # index of the step in the walk's PDR steps


def run_protocol(
    dataset: str,
    protocol: str,
    ds: Any,
    walks: dict[str, TestWalk],
    configs: list[tuple[str, dict[str, str]]],
    variants: tuple[str, ...],
    every: int,
    wifi_max_age_s: float,
    rng: np.random.Generator,
    wifi_errors: Optional[np.ndarray],
    timing: dict[str, list[float]],
    own_features: bool = False,
) -> tuple[list[Fix], np.ndarray]:
    base_cfg = Config.default()
    cfgs = [(name, config_with(ov)) for name, ov in configs]
    folds = make_folds(protocol, ds.walks)
    fixes: list[Fix] = []
    wifi_err_seen = []
    for fold in folds:
        train = [walks[w.id] for w in fold.train]
        site = build_map(train, base_cfg, own_features)
        models = strategies.train_dr([TrainWalk(t.walk.id, t.walk.device, t.rec) for t in train], base_cfg)
        rmap, ap_index = radio_map(site, base_cfg)
        mmaps = {name: mag.MagneticMap.from_site_map(site, cfg) for name, cfg in cfgs}
        tree = _tree(np.stack([site.mag["x_m"], site.mag["y_m"]], axis=1))
        for tw in fold.test:
            test = walks[tw.id]
            rec = test.rec
            if len(rec.truth_t_s) < 2:
                continue
            model, _ = models.for_device(rec.device)
            dr = indoornav.pdr(rec, base_cfg, model)
            steps = dr["steps"]
            st = np.asarray(steps["t_s"])
            dist = np.cumsum(np.asarray(steps["length_m"]))
            heading = np.asarray(steps["heading_rad"])
            traj = dr["trajectory"]
            tr_t = np.asarray(traj["t_s"])
            dr_xy = np.stack([np.interp(st, tr_t, traj["x_m"]), np.interp(st, tr_t, traj["y_m"])], axis=1)
            truth, inside = truth_at(rec, st)
            wf = wifi_fixes(rec, rmap, ap_index, base_cfg)
            if len(wf):
                wt, _ = truth_at(rec, wf[:, 0])
                wifi_err_seen.extend(np.hypot(wf[:, 1] - wt[:, 0], wf[:, 2] - wt[:, 1]).tolist())
            profile_steps = int(_cfg_float(base_cfg, "profile_length_steps"))
            for name, cfg in cfgs:
                mcfg_radius = {
                    "mm@wifi": _cfg_float(cfg, "wifi_search_radius_m"),
                    "mm@wifi-sim": _cfg_float(cfg, "wifi_search_radius_m"),
                    "mm@dr": _cfg_float(cfg, "dr_search_radius_m"),
                }
                profiles = mag.walk_profiles(test.feat_t_s, test.feat_ut, st, dist, heading, cfg)
                mmap = mmaps[name]
                # One consistency check per variant along the walk, fed every match that passed the matcher.
                consistency = {v: mag.MagConsistency(cfg) for v in variants}
                for k in range(0, len(st), every):
                    if not inside[k]:
                        continue
                    p = profiles[k]
                    if p.fault is not None:
                        continue
                    cover = _coverage(tree, rec, st, k, profile_steps)
                    for v in variants:
                        centre = None
                        if v == "mm@wifi":
                            j = np.searchsorted(wf[:, 0], st[k], side="right") - 1 if len(wf) else -1
                            if j < 0 or st[k] - wf[j, 0] > wifi_max_age_s:
                                f = _fix(dataset, protocol, name, v, fold.name, tw.id, st[k], "no_wifi_fix")
                                f.coverage_m = cover
                                fixes.append(f)
                                continue
                            centre = wf[j, 1:3]
                        elif v == "mm@wifi-sim":
                            e = rng.choice(wifi_errors) if wifi_errors is not None and len(wifi_errors) else 5.0
                            a = rng.uniform(0.0, 2.0 * math.pi)
                            centre = truth[k] + e * np.array([math.cos(a), math.sin(a)])
                        elif v == "mm@dr":
                            centre = dr_xy[k]
                        circle = None if centre is None else (float(centre[0]), float(centre[1]), mcfg_radius[v])
                        t0 = time.perf_counter()
                        m = mmap.match(p, circle=circle)
                        timing[v].append(time.perf_counter() - t0)
                        outcome = m.outcome
                        if m.matched and consistency[v].enabled:
                            ok, _, _, why = consistency[v].check(
                                float(dist[k]), float(dr_xy[k][0]), float(dr_xy[k][1]), *m.position_m
                            )
                            if not ok:
                                outcome = why
                        accepted = outcome == "matched"
                        err = float(np.hypot(*(np.asarray(m.position_m) - truth[k]))) if accepted else math.nan
                        knn = m.knn_position_m
                        kerr = float(np.hypot(*(np.asarray(knn) - truth[k]))) if knn is not None else math.nan
                        cerr = float(np.hypot(*(centre - truth[k]))) if centre is not None else math.nan
                        fixes.append(
                            Fix(
                                dataset, protocol, name, v, fold.name, tw.id, float(st[k]), outcome, err, kerr,
                                m.best_rms_ut, m.ambiguity_ratio if m.ambiguity_ratio is not None else math.nan,
                                m.spread_m, p.b_range_ut, cerr, cover,
                                knn[0] if knn is not None else math.nan, knn[1] if knn is not None else math.nan,
                                float(truth[k][0]), float(truth[k][1]), float(dr_xy[k][0]), float(dr_xy[k][1]), k,
                            )
                        )
    return fixes, np.asarray(wifi_err_seen)


def _tree(xy: np.ndarray) -> Any:
    try:
        from scipy.spatial import cKDTree  # analysis only; the coverage column stays NaN without scipy
    except ImportError:
        return None
    return cKDTree(xy) if len(xy) else None


def _coverage(tree: Any, rec: Any, st: np.ndarray, k: int, steps: int) -> float:
    """Farthest point of the true stretch of the last ``steps`` steps from the map's RPs (truth-based)."""
    if tree is None:
        return math.nan
    ts = np.linspace(st[max(0, k - steps)], st[k], 15)
    pos, _ = truth_at(rec, ts)
    d, _ = tree.query(pos)
    return float(np.max(d))


def _cfg_float(cfg: Config, key: str) -> float:
    return float(tomllib.loads(cfg.to_toml())["magnetic"][key])


def _fix(dataset, protocol, config, variant, fold, walk, t_s, outcome) -> Fix:
    nan = math.nan
    return Fix(dataset, protocol, config, variant, fold, walk, float(t_s), outcome, nan, nan, nan, nan, nan, nan, nan, nan)


def summarise(fixes: list[Fix]) -> list[dict[str, Any]]:
    groups: dict[tuple, list[Fix]] = defaultdict(list)
    for f in fixes:
        groups[(f.dataset, f.protocol, f.config, f.variant)].append(f)
    rows = []
    for key, fs in groups.items():
        e = np.array([f.error_m for f in fs if f.outcome == "matched"])
        reasons: dict[str, int] = defaultdict(int)
        for f in fs:
            if f.outcome != "matched":
                reasons[f.outcome] += 1
        row = {
            "dataset": key[0],
            "protocol": key[1],
            "config": key[2],
            "variant": key[3],
            "offered": len(fs),
            "accepted": len(e),
            "accepted_share": len(e) / len(fs) if fs else 0.0,
            "mean_m": float(e.mean()) if len(e) else math.nan,
            "p50_m": float(np.median(e)) if len(e) else math.nan,
            "p75_m": float(np.percentile(e, 75)) if len(e) else math.nan,
            "rms_m": float(np.sqrt(np.mean(e**2))) if len(e) else math.nan,
            "mismatch": float(np.mean(e > MISMATCH_M)) if len(e) else math.nan,
            "refused": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
        }
        rows.append(row)
    return rows


def print_table(rows: list[dict[str, Any]], out=sys.stdout) -> None:
    head = "| dataset | protocol | config | variant | offered | accepted | mean m | p50 m | p75 m | RMS m | > 10 m | refused (most) |"
    print(head, file=out)
    print("|" + "---|" * 12, file=out)
    for r in rows:
        ref = ", ".join(f"{k} {v}" for k, v in list(r["refused"].items())[:3])
        print(
            f"| {r['dataset']} | {r['protocol']} | {r['config']} | {r['variant']} | {r['offered']} | "
            f"{r['accepted_share'] * 100:.1f} % | {r['mean_m']:.1f} | {r['p50_m']:.1f} | {r['p75_m']:.1f} | "
            f"{r['rms_m']:.1f} | {r['mismatch'] * 100:.1f} % | {ref} |",
            file=out,
        )


FIELDS = list(Fix.__dataclass_fields__)


def dump(fixes: list[Fix], path: Path) -> None:
    cols = {k: np.array([getattr(f, k) for f in fixes]) for k in FIELDS}
    np.savez_compressed(path, **cols)


def load_dump(path: Path) -> list[Fix]:
    d = np.load(path, allow_pickle=False)
    n = len(d["dataset"])
    return [Fix(*[d[k][i].item() for k in FIELDS]) for i in range(n)]


def analyse(fixes: list[Fix]) -> None:
    """Post-hoc sweeps over the recorded diagnostics: what a cost or ambiguity threshold would keep."""
    groups: dict[tuple, list[Fix]] = defaultdict(list)
    for f in fixes:
        if not math.isnan(f.knn_error_m):
            groups[(f.dataset, f.protocol, f.config, f.variant)].append(f)
    for key, fs in sorted(groups.items()):
        offered = sum(1 for f in fixes if (f.dataset, f.protocol, f.config, f.variant) == key)
        e = np.array([f.knn_error_m for f in fs])
        rms = np.array([f.best_rms_ut for f in fs])
        amb = np.array([f.ambiguity_ratio for f in fs])
        cov = np.array([f.coverage_m for f in fs])
        print(f"\n{' '.join(key)}: {len(fs)} with a position of {offered} offered")
        if np.isfinite(cov).any():
            for lo, hi in ((0, 2), (2, 5), (5, np.inf)):
                sel = (cov >= lo) & (cov < hi)
                if sel.any():
                    print(
                        f"  profile's true stretch within [{lo}, {hi}) m of the map: {sel.sum()} fixes, p50 "
                        f"{np.median(e[sel]):5.1f} m, > 10 m {np.mean(e[sel] > MISMATCH_M) * 100:5.1f} %"
                    )
        for lim in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, np.inf):
            keep = rms <= lim
            if keep.any():
                print(
                    f"  best RMS <= {lim:4.1f} uT: kept {keep.sum() / offered * 100:5.1f} %, p50 "
                    f"{np.median(e[keep]):5.1f} m, > 10 m {np.mean(e[keep] > MISMATCH_M) * 100:5.1f} %"
                )
        if np.isfinite(amb).any():
            for lim in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0):
                keep = amb <= lim
                if keep.any():
                    print(
                        f"  ambiguity <= {lim:.1f}: kept {keep.sum() / offered * 100:5.1f} %, p50 "
                        f"{np.median(e[keep]):5.1f} m, > 10 m {np.mean(e[keep] > MISMATCH_M) * 100:5.1f} %"
                    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="shared data folder (default $INDOORNAV_SHARED_DATA)")
    ap.add_argument("--dataset", choices=["ilc", "ipin", "both"], default="both")
    ap.add_argument("--protocol", action="append", help="loo, cross-device, folds (default per dataset)")
    ap.add_argument("--config", action="append", default=[], help="NAME:key=value,... over [magnetic]")
    ap.add_argument("--no-base", action="store_true", help="skip the default configuration")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--every", type=int, default=1, help="match the profile after every N-th step")
    ap.add_argument("--wifi-max-age", type=float, default=10.0, help="oldest WiFi fix used as a centre, s")
    ap.add_argument("--seed", type=int, default=2015)
    ap.add_argument("--hard-iron", choices=["none", "walk", "check"], default="none",
                    help="remove each walk's residual magnetometer offset (whole-walk estimate) from survey and "
                    "test walks alike; 'check' feeds the survey builder the uncorrected features the same way")
    ap.add_argument("--dump", type=Path, help="write every fix to this .npz")
    ap.add_argument("--analyse", type=Path, help="print threshold sweeps from a dump and exit")
    args = ap.parse_args()
    if args.analyse:
        analyse(load_dump(args.analyse))
        return
    root = args.data or default_data_root()
    configs = ([] if args.no_base else [("base", {})]) + [parse_config(c) for c in args.config]
    variants = tuple(v for v in args.variants.split(",") if v)
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown variant {v}; known: {', '.join(VARIANTS)}")
    datasets = ["ilc", "ipin"] if args.dataset == "both" else [args.dataset]
    all_fixes: list[Fix] = []
    timing: dict[str, list[float]] = defaultdict(list)
    for dsn in datasets:
        path = root / DATASETS[dsn]
        if not path.is_dir():
            print(f"skipping {dsn}: {path} not found", file=sys.stderr)
            continue
        t0 = time.time()
        ds, walks = load(path, args.hard_iron)
        print(f"{dsn}: {len(walks)} walks read and levelled in {time.time() - t0:.1f} s", file=sys.stderr)
        wifi_errors = None
        for protocol in args.protocol or DEFAULT_PROTOCOLS[dsn]:
            t0 = time.time()
            if "mm@wifi-sim" in variants and wifi_errors is None:
                # The WiFi error distribution of this dataset: one pass with the real locator first.
                _, wifi_errors = run_protocol(
                    dsn, protocol, ds, walks, [("base", {})], (), 1, args.wifi_max_age,
                    np.random.default_rng(args.seed), None, timing, args.hard_iron != "none",
                )
                print(
                    f"{dsn}: WiFi fixes {len(wifi_errors)}, error p50 {np.median(wifi_errors):.1f} m, p75 "
                    f"{np.percentile(wifi_errors, 75):.1f} m (the mm@wifi-sim centre offsets)",
                    file=sys.stderr,
                )
            fixes, _ = run_protocol(
                dsn, protocol, ds, walks, configs, variants, args.every, args.wifi_max_age,
                np.random.default_rng(args.seed), wifi_errors, timing, args.hard_iron != "none",
            )
            print(f"{dsn} {protocol}: {len(fixes)} matches in {time.time() - t0:.1f} s", file=sys.stderr)
            all_fixes.extend(fixes)
    print_table(summarise(all_fixes))
    for v, ts in timing.items():
        if ts:
            print(f"{v}: match time median {np.median(ts) * 1e3:.2f} ms, p95 {np.percentile(ts, 95) * 1e3:.2f} ms "
                  f"(Python call included)", file=sys.stderr)
    if args.dump:
        dump(all_fixes, args.dump)


if __name__ == "__main__":
    main()
