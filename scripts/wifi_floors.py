#!/usr/bin/env python3
"""WiFi per floor: the engine's `wifi` against a plain weighted kNN on the same radio map, and what its fixes do
to dead reckoning in the Kalman structures.

For every shared floor (six Microsoft floors, IPIN level 0 and level -2) and protocol (leave one walk out;
on IPIN also cross-device), the evaluation harness (``indoornav.evaluate.evaluate``, ``--init truth``) runs:

- ``wifi``, ``wifi-profile``: the engine's WiFi strategies (B), their accepted fixes as the trajectory;
- ``knn-plain``: registered here for this run only. The fold's site map is the one the engine strategies get
  (the same trainer, so the same cached map object: the survey's WiFi RPs of the fold's training walks). Its
  RPs become a dense matrix over the map's APs with -100 dBm where an RP did not hear an AP, and
  scikit-learn's ``KNeighborsRegressor(n_neighbors=4, weights="distance")`` locates every scan of the test
  walk from the start on (the recording's scans as the reader delivers them, the engine's input; APs the map
  does not know are ignored, no threshold, no quality control). Like the engine's WiFi strategies, its
  trajectory is the given start followed by one epoch per fix, so the harness scores it the same way:
  positions interpolated linearly in time between fixes at each truth time, the last fix held to the end;
- ``dr``, ``dr+wifi`` (C) and structure 2 (``dr+wifi+mm@dr+wifi``, H): does fusing the WiFi fixes ever make
  dead reckoning worse, and how many of the WiFi fixes structure 2 used were more than 10 m off (the harness's
  ``fixes.wifi.used_over_10m`` over ``used_compared``).

Printed and written (``--out`` markdown, ``--json``): per floor and protocol the walks, the scored truth
points, the means of ``wifi`` and ``knn-plain`` and their ratio, the means of ``dr``, ``dr+wifi`` and
structure 2, S2 / dr, and the share of structure 2's used WiFi fixes more than 10 m off; the mean of each
column over the floors (every floor weighs the same; ratios: the mean of the ratios). ``wifi-profile`` runs
only when named in ``--strategies`` (its columns then appear in the JSON).

    python scripts/wifi_floors.py [--floors site1-F1,...] [--quick] [--jobs 2] [--data DIR]
        [--strategies wifi,knn-plain,dr,dr+wifi,dr+wifi+mm@dr+wifi] [--set KEY=VALUE ...]
        [--json OUT.json] [--out OUT.md]
    python scripts/wifi_floors.py --table-from OUT.json     (the table of an earlier run)

``--set wifi.k_nearest=3`` (repeatable) overrides a configuration key for the run, as ``indoornav evaluate
--set`` does.

``--quick``: four small floors (site2-F3, site2-F4, both IPIN floors). All floors take about 20 minutes on
two cores (18 minutes measured, site1-F1 and -F2 and site2-F1 take 4-6 each). Absent data is skipped
with a message.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import wifi_floor_common as common  # noqa: E402

from indoornav import strategies as strat  # noqa: E402
from indoornav._core import Config  # noqa: E402
from indoornav.evaluate import evaluate, strategy_result  # noqa: E402
from indoornav.trajectory import Trajectory  # noqa: E402

KNN = "knn-plain"
S2 = "dr+wifi+mm@dr+wifi"
STRATEGIES = ("wifi", KNN, "dr", "dr+wifi", S2)
#: Filled in where an RP did not hear an AP (below anything a phone reports).
KNN_MISSING_DBM = -100.0
KNN_K = 4

_KNN_CACHE: dict[int, tuple[Any, Any, dict[str, int]]] = {}


def _knn_model(site_map: Any) -> tuple[Any, dict[str, int]]:
    """The fitted regressor and BSSID -> column of a site map, once per map (the harness reuses the fold's map
    object for every test walk of the fold). The map is kept with its entry so its id cannot be reused."""
    from sklearn.neighbors import KNeighborsRegressor

    hit = _KNN_CACHE.get(id(site_map))
    if hit is not None and hit[0] is site_map:
        return hit[1], hit[2]
    w = site_map.wifi
    n_rp, n_ap = len(w["x_m"]), len(site_map.aps["bssid"])
    x = np.full((n_rp, n_ap), KNN_MISSING_DBM)
    x[w["row_rp"], w["row_ap"]] = w["row_rss_dbm"]
    pos = np.column_stack([w["x_m"], w["y_m"]])
    model = KNeighborsRegressor(n_neighbors=min(KNN_K, n_rp), weights="distance").fit(x, pos)
    index = {str(b).lower(): i for i, b in enumerate(site_map.aps["bssid"])}
    while len(_KNN_CACHE) >= 2:
        _KNN_CACHE.pop(next(iter(_KNN_CACHE)))
    _KNN_CACHE[id(site_map)] = (site_map, model, index)
    return model, index


def knn_fixes(site_map: Any, rec: Any, t_from_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Plain kNN fix of every scan at or after ``t_from_s`` that hears an AP of the map: (t_s, xy_m)."""
    model, index = _knn_model(site_map)
    w = rec.wifi
    cols = np.array([index.get(str(b).lower(), -1) for b in rec.bssids], dtype=np.int64)
    scan_t = np.asarray(w["scan_t_s"], dtype=float)
    row_col = cols[w["row_ap"]] if len(w["row_ap"]) else np.zeros(0, dtype=np.int64)
    keep_row = (row_col >= 0) & (scan_t[w["row_scan"]] >= t_from_s)
    scans = np.unique(w["row_scan"][keep_row])
    if scans.size == 0:
        return np.zeros(0), np.zeros((0, 2))
    q = np.full((scans.size, model.n_features_in_), KNN_MISSING_DBM)
    q[np.searchsorted(scans, w["row_scan"][keep_row]), row_col[keep_row]] = w["row_rss_dbm"][keep_row]
    return scan_t[scans], model.predict(q)


def run_knn_plain(model: Any, rec: Any, config: Any, init: strat.Init) -> Trajectory:
    """Strategy ``knn-plain``: the given start, then the plain kNN fix of every scan (see the module doc)."""
    if init.kind != "truth":
        raise strat.StrategyError("knn-plain is measured from the known start only")
    if isinstance(model, strat.FusionModel):
        # The fold's map, built on first use by whichever strategy of the fold runs first.
        model.prepared(config)
        site_map = model.site_map
    else:
        site_map = model
    # The known start: the first truth point, as the engine's strategies get it.
    t0 = float(rec.truth_t_s[0])
    x0, y0 = (float(v) for v in rec.truth_xy_m[0])
    floor = int(rec.truth_floor[0])
    t, xy = knn_fixes(site_map, rec, t0)
    tt = np.concatenate([[t0], t])
    n = tt.size
    return Trajectory(
        strategy=KNN,
        t_s=tt,
        x_m=np.concatenate([[x0], xy[:, 0]]),
        y_m=np.concatenate([[y0], xy[:, 1]]),
        floor=np.full(n, floor, dtype=np.int32),
        heading_rad=np.full(n, np.nan),
        cov_xy_m2=np.zeros((n, 2, 2)),
        fix_t_s=t,
        fix_source=[KNN] * t.size,
        fix_x_m=xy[:, 0].copy(),
        fix_y_m=xy[:, 1].copy(),
        fix_sigma_m=np.full(t.size, np.nan),
        fix_used=np.ones(t.size, dtype=bool),
        fix_reason=["accepted"] * t.size,
        fix_innovation_m=np.full(t.size, np.nan),
        fix_cost=np.full(t.size, np.nan),
    )


def register_knn() -> None:
    # The engine strategies' trainer, so the harness hands every strategy of a fold the same cached site map.
    strat.register(
        KNN,
        run_knn_plain,
        description="plain weighted kNN (scikit-learn, k = 4, 1/d, -100 dBm gaps) on the fold's WiFi RPs",
        needs_map=True,
        trainer=strat.train_fusion,
    )


def _stat(res: dict[str, Any], name: str, key: str) -> Optional[float]:
    v = res[name]["overall"].get(key) if name in res else None
    return None if v is None else float(v)


def run_case(
    floor: common.Floor, ds: Any, protocol: str, jobs: int, config: Config, strategies: Sequence[str] = STRATEGIES
) -> dict[str, Any]:
    t0 = time.monotonic()
    ev = evaluate(
        ds,
        protocol,
        list(strategies),
        init="truth",
        config=config,
        jobs=jobs,
        reader=common.cached_reader,
        progress=True,
    )
    res = {name: strategy_result(ev, name) for name in strategies}
    # Per fold only across devices (two directions); leave-one-out folds are single walks.
    keep = ("overall", "fixes", "failed_walks") + (("per_fold",) if protocol == "cross-device" else ())
    out: dict[str, Any] = {
        "floor": floor.name,
        "protocol": protocol,
        "walks": len(ds.walks),
        "devices": ds.devices,
        "folds": len(ev.folds),
        "elapsed_s": time.monotonic() - t0,
        "failures": ev.failures,
        "strategies": {n: {k: res[n][k] for k in keep if k in res[n]} for n in strategies},
    }
    first = next(iter(res.values()))
    out["truth_points"] = (res["dr"] if "dr" in res else first)["overall"]["n"]
    wm, km = _stat(res, "wifi", "mean_m"), _stat(res, KNN, "mean_m")
    wp, kp = _stat(res, "wifi", "p75_m"), _stat(res, KNN, "p75_m")
    out["ratio_wifi_knn_mean"] = wm / km if wm is not None and km else None
    out["ratio_wifi_knn_p75"] = wp / kp if wp is not None and kp else None
    return out


HEADER = [
    "floor", "protocol", "walks", "truth pts", "wifi mean", "kNN mean", "wifi/kNN", "dr mean", "dr+wifi mean",
    "S2 mean", "S2/dr", "S2 WiFi used >10 m",
]


def used_over_10m(c: dict[str, Any], strategy: str) -> tuple[Optional[int], Optional[int]]:
    """(used fixes more than 10 m off, used fixes inside the truth span) of the WiFi fixes of ``strategy``."""
    f = c["strategies"].get(strategy, {}).get("fixes", {}).get("wifi")
    if not f:
        return None, None
    return f.get("used_over_10m"), f.get("used_compared")


def table_row(c: dict[str, Any]) -> list[str]:
    s = c["strategies"]
    f = common.fmt

    def g(name: str, key: str = "mean_m") -> Optional[float]:
        return s[name]["overall"].get(key) if name in s else None

    def ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
        return a / b if a is not None and b else None

    over, used = used_over_10m(c, S2)
    share = f(100.0 * over / used, 5, 1) + " %" if over is not None and used else "-"
    return [
        c["floor"], c["protocol"], str(c["walks"]), str(c["truth_points"]),
        f(g("wifi")), f(g(KNN)), f(ratio(g("wifi"), g(KNN))), f(g("dr")), f(g("dr+wifi")),
        f(g(S2)), f(ratio(g(S2), g("dr"))), share,
    ]


def mean_row(cases: list[dict[str, Any]], protocol: str) -> Optional[list[str]]:
    """Each column's mean over the floors of one protocol (every floor weighs the same)."""
    sel = [c for c in cases if c["protocol"] == protocol]
    if not sel:
        return None
    cols = [[None if v.strip() == "-" else float(v.replace("%", "")) for v in table_row(c)[4:]] for c in sel]
    means = [np.mean([c[i] for c in cols if c[i] is not None]) if any(c[i] is not None for c in cols) else None
             for i in range(len(cols[0]))]
    cells = [common.fmt(m) for m in means]
    cells[-1] = cells[-1] + " %" if means[-1] is not None else cells[-1]
    return [f"mean of {len(sel)} floors", protocol, "", ""] + cells


def render(cases: list[dict[str, Any]]) -> str:
    rows = [table_row(c) for c in cases]
    for p in ("loo", "cross-device"):
        m = mean_row(cases, p)
        if m is not None:
            rows.append(m)
    return common.markdown_table(HEADER, rows)


def _overlay(items: Sequence[str]) -> str:
    """``section.key=value`` items (TOML values) as a TOML overlay on the defaults."""
    sections: dict[str, list[str]] = {}
    for it in items:
        key, _, value = it.partition("=")
        sec, _, k = key.strip().partition(".")
        if not k or not value:
            raise SystemExit(f"--set expects section.key=value, got {it!r}")
        sections.setdefault(sec, []).append(f"{k} = {value.strip()}")
    return "".join(f"[{s}]\n" + "\n".join(v) + "\n" for s, v in sections.items())


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=common.default_data_root(), help="the shared data folder")
    ap.add_argument("--floors", help="comma-separated floor names (default: all)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(common.QUICK_FLOORS_FAST)}")
    ap.add_argument("--protocols", default="loo,cross-device", help="those that apply to each floor are run")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (at most 2)")
    ap.add_argument("--strategies", default=",".join(STRATEGIES), help="comma-separated strategies to run")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--out", type=Path, help="write the markdown table here")
    ap.add_argument("--table-from", type=Path, help="only print the table of an earlier --json result")
    args = ap.parse_args(argv)
    if args.table_from:
        print(render(json.loads(args.table_from.read_text(encoding="utf-8"))["cases"]))
        return 0
    jobs = max(1, min(2, args.jobs))
    floors = common.select_floors(args.floors or (",".join(common.QUICK_FLOORS_FAST) if args.quick else None))
    wanted = {p.strip() for p in args.protocols.split(",") if p.strip()}
    register_knn()
    config = Config.from_toml(_overlay(args.set), "--set") if args.set else Config.default()
    strategies = [n.strip() for n in args.strategies.split(",") if n.strip()]
    cases = []
    for floor in floors:
        ds = common.load_dataset(floor, args.data)
        if ds is None:
            continue
        for protocol in floor.protocols:
            if protocol not in wanted:
                continue
            try:
                case = run_case(floor, ds, protocol, jobs, config, strategies)
            except Exception as e:  # one floor that cannot run must not hide the others
                print(f"{floor.name} {protocol}: failed: {type(e).__name__}: {e}", file=sys.stderr)
                continue
            cases.append(case)
            print(f"{floor.name} {protocol}: {case['elapsed_s']:.0f} s, {len(case['failures'])} failed runs",
                  file=sys.stderr)
            print(common.markdown_table(HEADER, [table_row(case)]).splitlines()[-1], file=sys.stderr)
    table = render(cases)
    print(table)
    if args.out:
        args.out.write_text(table + "\n", encoding="utf-8")
    if args.json:
        args.json.write_text(json.dumps({"cases": cases, "table_header": HEADER}, indent=1, default=float),
                             encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
