#!/usr/bin/env python3
"""WiFi positioning per scan on the real walks, by protocol: maps from the fold's training walks only.

For every fold of a protocol (``indoornav.evaluate.protocols``), the site map is built by the survey module
(``indoornav.survey.build_site_map``) from the fold's training walks, and its radio map taken with
``RadioMap.from_site_map`` (WiFi RPs at the walk-survey position of each scan, AP models from the survey's AP
localization). Each test walk is then run scan by scan through a streaming ``WifiLocator`` per method, and
every scan between the walk's first and last truth point is scored against the truth interpolated in time at
the scan (straight lines between landmarks: an approximation of the true path, good to a metre or two on
these walks). Profile matching gets its links from the PDR module: ``indoornav.pdr(recording)`` started at
the first truth point with the step-length model fitted on the fold's training walks of the same device
(the default model when the fold has none, as in cross-device), the displacement from each earlier scan
within the last ``--profile-steps`` steps to the current one read off the dead-reckoned track.

Printed per protocol (and per cross-device direction) and method: scans scored, accepted share, and over the
accepted fixes mean, p50, p75 and the share above 10 m; then the reasons of the refused scans. This script is
for tuning and the figures of ``docs/algorithms/wifi-fingerprinting.md``; ``indoornav evaluate`` gives the
official tables.

    python scripts/wifi_eval.py [--ipin DIR] [--ilc DIR] [--protocols folds,cross-device,loo]
        [--methods wifi,wifi-diff,wifi-profile,wifi-trilat] [--config FILE] [--set wifi.key=value ...]
        [--json OUT]

Defaults: the shared data at ``$INDOORNAV_SHARED_DATA`` (else ``../shared/data``), every protocol that applies,
every method, the engine's default configuration. A run of everything takes about a minute.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

import indoornav
import indoornav.io as nio
from indoornav import datasets, survey
from indoornav._core import Config, RadioMap, WifiLocator
from indoornav.evaluate import protocols

METHODS = ("wifi", "wifi-diff", "wifi-profile", "wifi-trilat")


@dataclass
class TestScan:
    t_s: float
    true_x_m: float
    true_y_m: float
    bssids: List[str]
    rss_dbm: List[float]
    # (t_s of an earlier scan, dx_m, dy_m) from the dead-reckoned track; empty without PDR.
    links: List[Tuple[float, float, float]] = field(default_factory=list)


@dataclass
class TestWalk:
    walk_id: str
    device: str
    scans: List[TestScan]


@dataclass
class PreparedFold:
    protocol: str
    name: str
    site_map: Any
    walks: List[TestWalk]


def default_data_root() -> Path:
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parent.parent
    # Beside the repository, or beside its parent folder (a worktree under wt/NAME).
    for base in (repo.parent, repo.parent.parent):
        if (base / "shared" / "data").is_dir():
            return base / "shared" / "data"
    return repo.parent / "shared" / "data"


def _interp_track(t: np.ndarray, t_q: float, v: np.ndarray) -> float:
    return float(np.interp(t_q, t, v))


def test_walk(rec: Any, walk_id: str, step_model: Any, config: Config, profile_steps: int) -> TestWalk:
    """The scored scans of one test walk with their truth and their PDR links."""
    tt, txy = rec.truth_t_s, rec.truth_xy_m
    w = rec.wifi
    dr_t = dr_x = dr_y = step_t = None
    try:
        dr = indoornav.pdr(rec, config, step_model)
        tr = dr["trajectory"]
        dr_t, dr_x, dr_y = np.asarray(tr["t_s"]), np.asarray(tr["x_m"]), np.asarray(tr["y_m"])
        step_t = np.asarray(dr["steps"]["t_s"])
    except indoornav.IndoornavError as e:  # no PDR for this walk: profile falls back to the single scan
        print(f"  note: no PDR for {walk_id}: {e}", file=sys.stderr)
    order = np.argsort(w["row_scan"], kind="stable")
    bounds = np.searchsorted(w["row_scan"][order], np.arange(len(w["scan_t_s"]) + 1))
    scans: List[TestScan] = []
    for s, t in enumerate(w["scan_t_s"]):
        t = float(t)
        rows = order[bounds[s] : bounds[s + 1]]
        if len(tt) < 2 or t < tt[0] or t > tt[-1] or len(rows) == 0:
            continue
        names = [rec.bssids[a] for a in w["row_ap"][rows]]
        scan = TestScan(t, float(np.interp(t, tt, txy[:, 0])), float(np.interp(t, tt, txy[:, 1])), names,
                        [float(v) for v in w["row_rss_dbm"][rows]])
        if dr_t is not None and len(dr_t) >= 2 and dr_t[0] <= t <= dr_t[-1]:
            x_now, y_now = _interp_track(dr_t, t, dr_x), _interp_track(dr_t, t, dr_y)
            for p in reversed(scans):
                if p.t_s < dr_t[0]:
                    break
                steps_between = int(np.count_nonzero((step_t > p.t_s) & (step_t <= t)))
                if steps_between > profile_steps:
                    break
                scan.links.append((p.t_s, x_now - _interp_track(dr_t, p.t_s, dr_x),
                                   y_now - _interp_track(dr_t, p.t_s, dr_y)))
        scans.append(scan)
    return TestWalk(walk_id, rec.device, scans)


def prepare(
    root: Path,
    protocol: str,
    config: Config,
    profile_steps: int = 10,
    recordings: Optional[Dict[str, Any]] = None,
) -> List[PreparedFold]:
    """Site maps from each fold's training walks and the test walks with truth and PDR links."""
    ds = datasets.discover(root)
    if recordings is None:
        recordings = {}
    for w in ds.walks:
        if w.id not in recordings:
            recordings[w.id] = nio.read(w.path, config=config)
    out = []
    for fold in protocols.make_folds(protocol, ds.walks):
        train = [recordings[w.id] for w in fold.train]
        site = survey.build_site_map(train, config=config)
        models = indoornav.pdr.fit_step_models(train, config=config)
        walks = [
            test_walk(recordings[w.id], w.id, models.get(recordings[w.id].device), config, profile_steps)
            for w in fold.test
        ]
        out.append(PreparedFold(protocol, fold.name, site, walks))
    return out


def radio_map(site: Any, config: Config) -> RadioMap:
    return RadioMap.from_site_map(site, config)


def run_fold(
    fold: PreparedFold, method: str, config: Config, rmap: Optional[RadioMap] = None, links: bool = True
) -> List[Dict[str, Any]]:
    """Every scored scan of the fold's test walks through one streaming locator per walk. With ``links`` the
    PDR links go to every method (profile history, DR-aligned averaging); without, to none."""
    rmap = rmap or radio_map(fold.site_map, config)
    index = {n: i for i, n in enumerate(rmap.ap_names)}
    rows = []
    for walk in fold.walks:
        loc = WifiLocator(rmap, method, config)
        for s in walk.scans:
            aps = [index.get(b, -1) for b in s.bssids]
            f = loc.locate(s.t_s, aps, s.rss_dbm, s.links if links else [])
            has = f["x_m"] is not None
            err = math.hypot(f["x_m"] - s.true_x_m, f["y_m"] - s.true_y_m) if has else math.nan
            rows.append(
                {
                    "fold": fold.name,
                    "walk": walk.walk_id,
                    "device": walk.device,
                    "t_s": s.t_s,
                    "method": method,
                    "accepted": bool(f["accepted"]),
                    "reason": f["reason"],
                    "error_m": err,
                    "cost": f["cost"],
                    "profile_scans": f["profile_scans"],
                    "device_offset_db": f["device_offset_db"],
                }
            )
    return rows


def summary(rows: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Accepted share and error statistics of the accepted fixes (percentiles: numpy's linear rule)."""
    n = len(rows)
    e = np.array([r["error_m"] for r in rows if r["accepted"]], dtype=float)
    reasons = collections.Counter(r["reason"] for r in rows if not r["accepted"])
    out: Dict[str, Any] = {"scans": n, "accepted": int(e.size), "accepted_share": e.size / n if n else math.nan}
    if e.size:
        out.update(
            mean_m=float(e.mean()),
            rms_m=float(np.sqrt(np.mean(e**2))),
            p50_m=float(np.percentile(e, 50)),
            p75_m=float(np.percentile(e, 75)),
            over_10m_share=float(np.mean(e > 10.0)),
        )
    else:
        out.update(mean_m=math.nan, rms_m=math.nan, p50_m=math.nan, p75_m=math.nan, over_10m_share=math.nan)
    out["refused"] = dict(reasons.most_common())
    return out


def groups(protocol: str, rows: Sequence[Dict[str, Any]]) -> Dict[str, List[Dict[str, Any]]]:
    """The rows of a protocol, and for cross-device also per direction."""
    g: Dict[str, List[Dict[str, Any]]] = {protocol: list(rows)}
    if protocol == "cross-device":
        for r in rows:
            g.setdefault(f"  {r['fold']}", []).append(r)
    return g


def fmt_row(label: str, method: str, s: Dict[str, Any]) -> str:
    def f(v: float) -> str:
        return f"{v:6.2f}" if np.isfinite(v) else "   nan"

    return (
        f"{label:42s} {method:13s} {s['accepted']:4d}/{s['scans']:<4d} {100 * s['accepted_share']:5.1f} %  "
        f"mean {f(s['mean_m'])}  p50 {f(s['p50_m'])}  p75 {f(s['p75_m'])}  "
        f">10 m {100 * s['over_10m_share']:5.1f} %"
    )


def profile_against_single(single: Sequence[Dict[str, Any]], prof: Sequence[Dict[str, Any]]) -> Dict[str, int]:
    """Errors above 10 m among the accepted fixes: removed by the profile (single > 10 m, profile accepted
    within 10 m or refused) and added (single within 10 m or refused, profile accepted above 10 m)."""
    key = lambda r: (r["fold"], r["walk"], r["t_s"])  # noqa: E731
    a = {key(r): r for r in single}
    removed = added = both = 0
    for r in prof:
        s = a.get(key(r))
        if s is None:
            continue
        big_s = s["accepted"] and s["error_m"] > 10.0
        big_p = r["accepted"] and r["error_m"] > 10.0
        removed += big_s and not big_p
        added += big_p and not big_s
        both += big_s and big_p
    return {"removed": removed, "added": added, "kept": both}


def parse_set(items: Iterable[str]) -> str:
    """``section.key=value`` items as a TOML overlay."""
    sections: Dict[str, List[str]] = collections.defaultdict(list)
    for it in items:
        key, _, value = it.partition("=")
        sec, _, k = key.strip().partition(".")
        if not k or not value:
            raise SystemExit(f"--set expects section.key=value, got {it!r}")
        sections[sec].append(f"{k} = {value.strip()}")
    return "".join(f"[{s}]\n" + "\n".join(v) + "\n" for s, v in sections.items())


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    data = default_data_root()
    ap.add_argument("--ipin", type=Path, default=data / "ipin2023-floor0")
    ap.add_argument("--ilc", type=Path, default=data / "ilc2020-site2-F2")
    ap.add_argument("--protocols", default="folds,cross-device,loo")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--config", type=Path, help="TOML overlay on the defaults")
    ap.add_argument("--set", action="append", default=[], help="section.key=value (repeatable)")
    ap.add_argument("--profile-steps", type=int, default=10, help="earlier scans within this many steps link")
    ap.add_argument("--no-links", action="store_true", help="no PDR links (profile falls back to single scans)")
    ap.add_argument("--json", type=Path, help="write the summaries here")
    args = ap.parse_args(argv)
    text = args.config.read_text(encoding="utf-8") if args.config else ""
    text += parse_set(args.set)
    config = Config.from_toml(text, "wifi_eval overlay") if text else Config.default()
    methods = [m for m in args.methods.split(",") if m]
    plan = []
    for p in args.protocols.split(","):
        if p in ("folds", "cross-device"):
            plan.append((p, args.ipin))
        elif p == "loo":
            plan.append((p, args.ilc))
        elif p:
            raise SystemExit(f"unknown protocol {p}")
    results: Dict[str, Any] = {}
    recs: Dict[Path, Dict[str, Any]] = {}
    for protocol, root in plan:
        if not root.is_dir():
            print(f"skipping {protocol}: {root} not found", file=sys.stderr)
            continue
        folds = prepare(root, protocol, config, args.profile_steps, recs.setdefault(root, {}))
        by_method = {}
        for m in methods:
            rows: List[Dict[str, Any]] = []
            for fold in folds:
                rows.extend(run_fold(fold, m, config, links=not args.no_links))
            by_method[m] = rows
        label = f"{root.name} {protocol}"
        results[label] = {}
        for m in methods:
            for g, rows in groups(protocol, by_method[m]).items():
                s = summary(rows)
                results[label].setdefault(g.strip(), {})[m] = s
        print(f"\n{label}: {len(folds)} folds")
        for g in groups(protocol, by_method[methods[0]]):
            for m in methods:
                s = results[label][g.strip()][m]
                print(fmt_row(g, m, s))
        for m in methods:
            print(f"  refused ({m}): {summary(by_method[m])['refused']}")
        if "wifi" in by_method and "wifi-profile" in by_method:
            pa = profile_against_single(by_method["wifi"], by_method["wifi-profile"])
            results[label]["profile_against_single"] = pa
            print(f"  profile vs single, accepted fixes > 10 m: removed {pa['removed']}, added {pa['added']}, "
                  f"in both {pa['kept']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
