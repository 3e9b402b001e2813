#!/usr/bin/env python3
"""The floor from WiFi on the shared buildings: one site map per building from every floor's survey walks, then
each walk's scans classified against the other walks' RPs (leave one walk out inside the map,
``indoornav_core::floor::wifi``).

Buildings: Microsoft site1 (F1, F2), Microsoft site2 (F1-F4; F2 from ``ilc2020-site2-F2``), IPIN Nuremberg
(levels 0 and -2, without the multi-floor trial 52). Printed per building and floor (and written with
``--json``): walks, scans, the share of single scans on the right floor, the share of scans at which the floor
tracker (the scans of the walk in order, from a uniform start, with the hysteresis of ``[floor]``) was on the
right floor, and the share of walks whose whole-walk vote is right.

    python scripts/floors_from_wifi.py [--buildings site1,site2,ipin] [--data DIR] [--cache DIR] [--json OUT]

The building maps are cached in ``--cache`` (default ``out/floors``; site2 takes about 2 minutes to survey on two
cores). Absent data is skipped with a message.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Iterator

sys.path.insert(0, str(Path(__file__).resolve().parent))

from wifi_floor_common import default_data_root  # noqa: E402

from indoornav import _core, datasets, survey  # noqa: E402
from indoornav._progress import Progress  # noqa: E402

BUILDINGS = {
    "site1": ("ilc2020-sites/data/site1/F1", "ilc2020-sites/data/site1/F2"),
    "site2": (
        "ilc2020-sites/data/site2/F1",
        "ilc2020-site2-F2",
        "ilc2020-sites/data/site2/F3",
        "ilc2020-sites/data/site2/F4",
    ),
    "ipin": ("ipin2023-floor0", "ipin2023-floor-2-and-multifloor"),
}
# The multi-floor walk is a test walk, never a survey walk.
EXCLUDE = ("Trial52_",)


def building_map(name: str, root: Path, cache: Path):
    path = cache / f"{name}.db"
    if path.is_file():
        return survey.load_site_map(path)
    walks = []
    for rel in BUILDINGS[name]:
        d = root / rel
        if not d.is_dir():
            print(f"{name}: {d} is missing, skipped", file=sys.stderr)
            return None
        walks += [w for w in datasets.discover(d).walks if not any(x in w.path.name for x in EXCLUDE)]
    t0 = time.monotonic()
    bar = Progress(len(walks), f"survey {name}", sys.stderr, True)
    site = survey.build_site_map([w.path for w in walks], progress=lambda done, _total, _name: bar.update(done))
    print(f"{name}: {len(walks)} walks surveyed in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    cache.mkdir(parents=True, exist_ok=True)
    survey.save_site_map(site, path)
    return site


def add_building_options(ap: argparse.ArgumentParser, json_out: bool = True) -> None:
    """The options every building-floor script shares: which buildings, where the data and the map cache
    are, and (``json_out``) where to write the rows as JSON."""
    ap.add_argument("--buildings", default="site1,site2,ipin")
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--cache", type=Path, default=Path("out/floors"))
    if json_out:
        ap.add_argument("--json", type=Path, default=None)


def building_maps(args: argparse.Namespace) -> Iterator[tuple[str, object]]:
    """(name, site map) of each building in ``args.buildings`` whose data is there (the rest are skipped
    with a message by ``building_map``)."""
    root = args.data or default_data_root()
    for name in args.buildings.split(","):
        site = building_map(name, root, args.cache)
        if site is not None:
            yield name, site


def write_json(path: Path, result: object) -> None:
    """The result (rows, or a mapping of them) as JSON, written whole or not at all (a temporary file beside
    it, then renamed)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(path)


def rows_of(name: str, checks: list[dict]) -> list[dict]:
    rows = []
    for floor in sorted({c["floor"] for c in checks}) + [None]:
        cs = [c for c in checks if floor is None or c["floor"] == floor]
        scans = sum(c["scans"] for c in cs)
        rows.append(
            {
                "building": name,
                "floor": "all" if floor is None else floor,
                "walks": len(cs),
                "scans": scans,
                "scan_hit": sum(c["scan_hits"] for c in cs) / scans if scans else None,
                "tracked_hit": sum(c["tracked_hits"] for c in cs) / scans if scans else None,
                "walk_vote_hit": sum(c["walk_floor"] == c["floor"] for c in cs) / len(cs) if cs else None,
            }
        )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_building_options(ap)
    args = ap.parse_args()
    rows = []
    for name, site in building_maps(args):
        rows += rows_of(name, _core.survey_floor_check(site))
    pct = lambda v: "-" if v is None else f"{100 * v:.1f} %"  # noqa: E731
    print("| building | floor | walks | scans | single scan | tracked | walk vote |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['building']} | {r['floor']} | {r['walks']} | {r['scans']} | {pct(r['scan_hit'])} | "
            f"{pct(r['tracked_hit'])} | {pct(r['walk_vote_hit'])} |"
        )
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
