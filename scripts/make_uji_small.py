#!/usr/bin/env python3
"""Writes tests/data/uji_small.csv: a small synthetic fingerprint table in the UJIIndoorLoc layout.

Two buildings side by side, three floors each, six APs per floor (plus four WAP columns never detected, as
in the real table). APs follow the log-distance model (5-1) with 4 dB log-normal shadowing, 15 dB per floor
crossed and 20 dB more from the other building; RSS is whole dBm, 100 where below -100 dBm. Training rows
(USERID 1-3, one phone each) on a 6 m grid on every floor; test rows (USERID 0, like the validation set) at
random places. Coordinates look like UJIIndoorLoc's projected metres. Seeded: rerunning gives the same file.

    python scripts/make_uji_small.py [OUT]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SEED = 20240615
X0, Y0 = -7600.0, 4864900.0  # projected metres, as UJIIndoorLoc's LONGITUDE/LATITUDE
WIDTH, HEIGHT, GAP = 48.0, 30.0, 30.0
BUILDINGS, FLOORS, APS_PER_FLOOR, DEAD_WAPS = 2, 3, 6, 4
SPACING = 6.0
TEST_ROWS = 60


def main(out: Path) -> None:
    rng = np.random.default_rng(SEED)
    aps = []  # (building, floor, x, y, n, A)
    for b in range(BUILDINGS):
        for f in range(FLOORS):
            for _ in range(APS_PER_FLOOR):
                x = X0 + b * (WIDTH + GAP) + rng.uniform(0, WIDTH)
                y = Y0 + rng.uniform(0, HEIGHT)
                aps.append((b, f, x, y, rng.uniform(2.5, 3.5), rng.uniform(30.0, 40.0)))
    n_waps = len(aps) + DEAD_WAPS
    order = rng.permutation(n_waps)  # WAP columns in no particular order, dead ones mixed in

    def scan(b: int, f: int, x: float, y: float, offset_db: float) -> np.ndarray:
        row = np.full(n_waps, 100.0)
        for i, (ab, af, ax, ay, n, a) in enumerate(aps):
            d = max(1.0, float(np.hypot(ax - x, ay - y)))
            rss = -10 * n * np.log10(d) - a - 15.0 * abs(af - f) - (20.0 if ab != b else 0.0)
            rss = round(rss + rng.normal(0.0, 4.0) + offset_db)
            if rss >= -100:
                row[order[i]] = min(rss, -1)
        return row

    rows = []
    t = 1371713733
    phone_offset = {1: 0.0, 2: 2.0, 3: -2.0}
    for b in range(BUILDINGS):
        for f in range(FLOORS):
            for gx in np.arange(0.0, WIDTH + 1e-9, SPACING):
                for gy in np.arange(0.0, HEIGHT + 1e-9, SPACING):
                    user = 1 + (len(rows) % 3)
                    x, y = X0 + b * (WIDTH + GAP) + gx, Y0 + gy
                    rows.append((scan(b, f, x, y, phone_offset[user]), x, y, f, b, 100 + int(gx // 12), 2, user, user, t))
                    t += 7
    for _ in range(TEST_ROWS):
        b, f = int(rng.integers(BUILDINGS)), int(rng.integers(FLOORS))
        x, y = X0 + b * (WIDTH + GAP) + rng.uniform(0, WIDTH), Y0 + rng.uniform(0, HEIGHT)
        rows.append((scan(b, f, x, y, 0.0), x, y, f, b, 0, 0, 0, 4, t))
        t += 11
    header = [f"WAP{i + 1:03d}" for i in range(n_waps)] + [
        "LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID", "SPACEID", "RELATIVEPOSITION", "USERID", "PHONEID", "TIMESTAMP",
    ]
    with open(out, "w", encoding="ascii", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        for rss, x, y, f, b, space, rel, user, phone, ts in rows:
            vals = [str(int(v)) for v in rss] + [f"{x:.4f}", f"{y:.4f}", str(f), str(b), str(space), str(rel), str(user), str(phone), str(ts)]
            fh.write(",".join(vals) + "\n")
    print(f"wrote {out}: {len(rows)} rows ({len(rows) - TEST_ROWS} training, {TEST_ROWS} test), {n_waps} WAP columns")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "tests" / "data" / "uji_small.csv")
