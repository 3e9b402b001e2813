#!/usr/bin/env python3
"""Site-map building on the shared survey walks: time per stage, map size, and peak memory.

    python scripts/bench_survey.py [DATA_DIR] [--repeat N]

DATA_DIR defaults to ``$INDOORNAV_SHARED_DATA`` or ``shared/data`` beside the repository (or its parent). For
each walking dataset (``ilc2020-site2-F2``, ``ipin2023-floor0``) it reads every log, surveys it (attitude,
PDR, magnetic features, labelling, RPs), finishes the map (AP statistics and localization), writes the
SQLite file and reads it back, and reports the best of ``--repeat`` passes per stage, the RP and AP counts,
the file size and the peak resident memory of the process (``ru_maxrss``, which includes Python and numpy).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from indoornav import io as nio
from indoornav.survey import SurveyBuilder, load_site_map, save_site_map

REPO = Path(__file__).resolve().parents[1]


def shared_dir(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    if os.environ.get("INDOORNAV_SHARED_DATA"):
        return Path(os.environ["INDOORNAV_SHARED_DATA"])
    for base in (REPO.parent, REPO.parent.parent):
        if (base / "shared" / "data").is_dir():
            return base / "shared" / "data"
    return REPO.parent / "shared" / "data"


def one_pass(logs: list[str], out: Path) -> dict:
    t = {}
    t0 = time.perf_counter()
    recs = [nio.read(p) for p in logs]
    t["read_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = SurveyBuilder()
    for r in recs:
        b.add_recording(r)
    t["survey_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    site = b.finish()
    t["finish_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    save_site_map(site, out)
    t["write_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    back = load_site_map(out)
    t["read_map_s"] = time.perf_counter() - t0
    assert back == site
    t["site"] = site
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", help="the shared data folder")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    root = shared_dir(args.data)
    if not root.is_dir():
        print(f"shared data not found at {root}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("ilc2020-site2-F2", "ipin2023-floor0"):
            logs = nio.list_logs(root / name)
            out = Path(tmp) / f"{name}.db"
            best: dict = {}
            for _ in range(args.repeat):
                t = one_pass(logs, out)
                for k, v in t.items():
                    if k.endswith("_s"):
                        best[k] = min(best.get(k, float("inf")), v)
                site = t["site"]
            total = sum(best.values())
            stages = ", ".join(f"{k[:-2]} {v:.3f} s" for k, v in best.items())
            print(
                f"{name}: {len(logs)} walks; {stages}; total {total:.2f} s; {site.mag_rp_count} magnetic RPs, "
                f"{site.wifi_rp_count} WiFi RPs, {site.ap_count} APs; {out.stat().st_size / 1e6:.2f} MB"
            )
    print(f"peak resident memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
