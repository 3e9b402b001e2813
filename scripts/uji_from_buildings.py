#!/usr/bin/env python3
"""Single-scan fingerprinting on the shared buildings in the UJIIndoorLoc layout: building, then floor, then
position, for ``indoornav fingerprint-eval`` and a scikit-learn kNN peer on the same rows.

The building site maps of ``floors_from_wifi.py`` (Microsoft site1 F1-F2, site2 F1-F4, IPIN levels 0 and -2;
cached in ``--cache``) become two tables (``indoornav.wifi.write_uji_tables``): one row per survey scan, the
building's every ``--test-every``-th walk in the test table, the other walks in the training table, so a test
row never has a training row of its own walk. Then:

- ``wifi`` (and the other ``--methods``): ``indoornav fingerprint-eval`` (building and floor by the weighted vote
  of the neighbours, position within the floor), scored over its accepted fixes;
- ``knn-peer``: the usual UJIIndoorLoc baseline with scikit-learn, every test row: RSS with 100 ("not detected")
  at -105 dBm, ``KNeighborsClassifier(n_neighbors=3, weights="distance")`` for the building, then for the floor
  among that building's training rows, then ``KNeighborsRegressor`` with the same settings for the position among
  that floor's rows.

Printed (and written with ``--json``): rows, located rows, building hit, floor hit and mean/p75 error, overall and
per building and floor (rows of the true building and floor).

    python scripts/uji_from_buildings.py [--buildings site1,site2,ipin] [--test-every 4] [--methods wifi]
        [--data DIR] [--cache out/floors] [--tables out/uji] [--json OUT]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floors_from_wifi import add_building_options, building_maps, write_json  # noqa: E402

from indoornav import wifi  # noqa: E402

PEER_MISSING_DBM = -105.0


def knn_peer(train: wifi.UjiTable, test: wifi.UjiTable, k: int = 3) -> dict[str, np.ndarray]:
    from sklearn.neighbors import KNeighborsClassifier, KNeighborsRegressor

    def dense(t: wifi.UjiTable) -> np.ndarray:
        return np.where(np.isnan(t.rss_dbm), PEER_MISSING_DBM, t.rss_dbm)

    xtr, xte = dense(train), dense(test)
    building = KNeighborsClassifier(n_neighbors=k, weights="distance").fit(xtr, train.building).predict(xte)
    floor = np.zeros(len(test), dtype=np.int32)
    xy = np.zeros((len(test), 2))
    for b in np.unique(building):
        q = building == b
        rows = train.building == b
        floor[q] = KNeighborsClassifier(n_neighbors=k, weights="distance").fit(xtr[rows], train.floor[rows]).predict(xte[q])
        for f in np.unique(floor[q]):
            qf = q & (floor == f)
            rf = rows & (train.floor == f)
            reg = KNeighborsRegressor(n_neighbors=min(k, int(rf.sum())), weights="distance")
            xy[qf] = reg.fit(xtr[rf], np.column_stack([train.x_m[rf], train.y_m[rf]])).predict(xte[qf])
    return {"building": building, "floor": floor, "x_m": xy[:, 0], "y_m": xy[:, 1], "accepted": np.ones(len(test), bool)}


def scores(test: wifi.UjiTable, fx: dict, names: list[str]) -> list[dict]:
    ok = np.asarray(fx["accepted"], dtype=bool)
    err = np.hypot(np.asarray(fx["x_m"]) - test.x_m, np.asarray(fx["y_m"]) - test.y_m)
    out = []
    groups = [("all", "all", np.ones(len(test), bool))]
    for b in np.unique(test.building):
        for f in np.unique(test.floor[test.building == b]):
            groups.append((names[b], int(f), (test.building == b) & (test.floor == f)))
    for b, f, g in groups:
        a = g & ok
        n = int(a.sum())
        good = a & (np.asarray(fx["building"]) == test.building)
        out.append(
            {
                "building": b,
                "floor": f,
                "rows": int(g.sum()),
                "located": n,
                "building_hit": float(np.mean(np.asarray(fx["building"])[a] == test.building[a])) if n else math.nan,
                "floor_hit": float(np.mean(np.asarray(fx["floor"])[a] == test.floor[a])) if n else math.nan,
                # Position error only where the building is right: other buildings are other frames.
                "mean_m": float(np.mean(err[good])) if good.any() else math.nan,
                "p75_m": float(np.percentile(err[good], 75)) if good.any() else math.nan,
            }
        )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_building_options(ap)
    ap.add_argument("--test-every", type=int, default=4)
    ap.add_argument("--methods", default="wifi")
    ap.add_argument("--tables", type=Path, default=Path("out/uji"))
    args = ap.parse_args()
    names, maps = [], []
    for name, site in building_maps(args):
        names.append(name)
        maps.append(site)
    if not maps:
        print("no building could be surveyed", file=sys.stderr)
        return 1
    train_path, test_path = args.tables / "train.csv", args.tables / "test.csv"
    counts = wifi.write_uji_tables(maps, train_path, test_path, args.test_every)
    print(f"tables {train_path} ({counts['train_rows']} rows), {test_path} ({counts['test_rows']} rows), "
          f"{counts['waps']} WAPs", file=sys.stderr)
    train, test = wifi.read_uji_table(train_path), wifi.read_uji_table(test_path)
    results = {}
    for method in args.methods.split(","):
        results[method] = scores(test, wifi.fingerprint_eval(train_path, test_path, method).fixes, names)
    results["knn-peer"] = scores(test, knn_peer(train, test), names)
    fmt = lambda v, pct=False: "-" if isinstance(v, float) and math.isnan(v) else (f"{100 * v:.1f} %" if pct else f"{v:.2f}")  # noqa: E731
    print("| method | building | floor | rows | located | building hit | floor hit | mean (m) | p75 (m) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for method, rows in results.items():
        for r in rows:
            print(
                f"| {method} | {r['building']} | {r['floor']} | {r['rows']} | {r['located']} | "
                f"{fmt(r['building_hit'], True)} | {fmt(r['floor_hit'], True)} | {fmt(r['mean_m'])} | {fmt(r['p75_m'])} |"
            )
    if args.json:
        clean = {m: [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]
                 for m, rows in results.items()}
        write_json(args.json, clean)
    return 0


if __name__ == "__main__":
    sys.exit(main())
