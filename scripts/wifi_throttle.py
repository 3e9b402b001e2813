"""What Android's WiFi scan throttling costs in accuracy (docs/embedding.md).

Since Android 9 a foreground app may start at most four WiFi scans in any two minutes. This script replays the
shipped IPIN walks (trial 01, four repetitions; each positioned against a map surveyed from the other three)
with their WiFi scans thinned the way an app would see them, and scores the engine at the truth points:

- ``full``: every scan of the log (about one per 2-4 s, what the logging app got before throttling);
- ``30s``: one scan per 30 s, evenly spread (the best an app can do within the budget);
- ``burst``: four scans in a row at the log's own rate, then nothing until the two-minute window reopens
  (an app that scans as fast as it may and then hits the throttle).

The thinning is done here, on copies of the logs (canonical directories with scans left out of wifi.csv), not
in the engine.

    python scripts/wifi_throttle.py [--json OUT.json] [--strategies dr+wifi+mm@dr+wifi,dr+wifi,dr]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

import indoornav
from indoornav import io
from indoornav import strategies as strat
from indoornav.evaluate.scoring import score

REPO = Path(__file__).resolve().parents[1]
IPIN = REPO / "data" / "ipin2023-floor0" / "01 Logfiles" / "01 IPIN2023_T3_TrainingTrials (training)"
MODES = ("full", "30s", "burst")


def kept_scans(times: list[float], mode: str) -> set[float]:
    """The scan times an app would get under ``mode`` (see the module docstring)."""
    if mode == "full":
        return set(times)
    kept: list[float] = []
    for t in sorted(times):
        if mode == "30s":
            if not kept or t - kept[-1] >= 30.0:
                kept.append(t)
        elif mode == "burst":
            # At most four scans in any window of 120 s.
            if len([k for k in kept if t - k < 120.0]) < 4:
                kept.append(t)
        else:
            raise ValueError(mode)
    return set(kept)


def thinned(rec, mode: str, tmp: Path):
    """A copy of ``rec`` with only the scans of ``mode`` (through the canonical format)."""
    if mode == "full":
        return rec
    d = tmp / f"{Path(rec.path).name}-{mode}"
    io.write_canonical(rec, d)
    path = d / "wifi.csv"
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    t_col = head.index("t_s")
    keep = kept_scans(sorted({float(r[t_col]) for r in body}), mode)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(head)
        w.writerows(r for r in body if float(r[t_col]) in keep)
    return io.read(d)


def scan_period_s(rec) -> float:
    t = np.unique(np.asarray(rec.wifi["scan_t_s"], dtype=float))
    return float(np.median(np.diff(t))) if t.size > 1 else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strategies", default="dr+wifi+mm@dr+wifi,dr+wifi,dr")
    ap.add_argument("--json", metavar="OUT.json")
    a = ap.parse_args(argv)
    names = a.strategies.split(",")
    paths = sorted(IPIN.glob("*.txt.gz"))
    recs = [io.read(p) for p in paths]
    config = indoornav.load_config(None)
    errors: dict = {}  # (mode, strategy, init) -> errors pooled over the walks
    scans: dict = {m: [] for m in MODES}
    with tempfile.TemporaryDirectory() as tmp:
        for i, rec in enumerate(recs):
            others = [r for j, r in enumerate(recs) if j != i]
            prepared = indoornav.locate.prepare(indoornav.survey.build_site_map(others))
            for mode in MODES:
                test = thinned(rec, mode, Path(tmp))
                scans[mode].append((len(np.unique(test.wifi["scan_t_s"])), scan_period_s(test)))
                for name in names:
                    for init in ("truth", "none"):
                        try:
                            traj = indoornav.locate(prepared, test, name, init=init)
                        except indoornav.IndoornavError as e:
                            print(f"{Path(rec.path).name} {mode} {name} {init}: {e}", file=sys.stderr)
                            continue
                        k = strat.scored_from(test, init, config)
                        s = score(traj, test.truth_t_s[k:], test.truth_xy_m[k:], test.truth_floor[k:])
                        e = errors.setdefault((mode, name, init), {"errors": [], "truth": 0})
                        e["errors"].extend(s.errors.tolist())
                        e["truth"] += s.n_truth
    print("IPIN trial 01, 4 walks (map from the other 3 each); errors at the truth points, m")
    for mode in MODES:
        n = [c for c, _ in scans[mode]]
        per = [p for _, p in scans[mode]]
        print(f"  {mode:5s}: {sum(n)} scans in all, median period {np.nanmedian(per):.1f} s")
    print(f"{'strategy':22s} {'init':5s} " + " ".join(f"{m + ' mean/p75 (cov)':>22s}" for m in MODES))
    out = []
    for name in names:
        for init in ("truth", "none"):
            cells = []
            for mode in MODES:
                e = errors.get((mode, name, init))
                if not e or not e["errors"]:
                    cells.append(f"{'-':>22s}")
                    continue
                v = np.asarray(e["errors"])
                mean, p75, cov = float(np.mean(v)), float(np.percentile(v, 75)), v.size / max(e["truth"], 1)
                cells.append(f"{mean:9.2f} / {p75:5.2f} ({cov:4.0%})")
                out.append({"strategy": name, "init": init, "mode": mode, "mean_m": mean, "p75_m": p75,
                            "covered": cov, "n": int(v.size)})
            print(f"{name:22s} {init:5s} " + " ".join(cells))
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": out}, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
