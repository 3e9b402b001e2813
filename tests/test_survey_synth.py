"""Synthetic survey walks shared by the survey and site-map tests (no tests here): a walker with a known path,
known magnetic field and known APs, written as canonical recordings and read back through the real reader."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from indoornav import io as inio


def field_ut(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A smooth known field over the floor: columns B, B_D, B_H in microtesla."""
    b = 48.0 + 6.0 * np.sin(0.31 * x) * np.cos(0.17 * y)
    bd = 36.0 + 4.0 * np.sin(0.23 * y)
    return np.stack([b, bd, np.sqrt(b * b - bd * bd)], axis=1)


APS = {
    "aa:00:00:00:00:01": (0.0, 0.0),
    "aa:00:00:00:00:02": (30.0, 5.0),
    "aa:00:00:00:00:03": (10.0, 25.0),
}


def rss_dbm(bssid: str, x: float, y: float, n: float = 2.5, a_db: float = 35.0) -> float:
    ax, ay = APS[bssid]
    d = max(1.0, float(np.hypot(x - ax, y - ay)))
    return -10.0 * n * np.log10(d) - a_db


class Walk:
    """A walker along ``corners`` at 0.6 m per step, one step every 0.55 s, truth at every corner."""

    def __init__(self, corners: list[tuple[float, float]], step_m: float = 0.6, period_s: float = 0.55, t0_s: float = 2.0):
        self.corners = np.asarray(corners, dtype=float)
        t = [t0_s]
        p = [self.corners[0]]
        truth_t = [t0_s]
        step_t, step_h = [], []
        for a, b in zip(self.corners[:-1], self.corners[1:]):
            length = float(np.hypot(*(b - a)))
            n = max(1, int(round(length / step_m)))
            heading = float(np.arctan2(b[0] - a[0], b[1] - a[1]))  # clockwise from north
            for j in range(1, n + 1):
                t.append(t[-1] + period_s)
                p.append(a + (b - a) * j / n)
                step_t.append(t[-1])
                step_h.append(heading)
            truth_t.append(t[-1])
        self.knot_t = np.asarray(t)
        self.knot_xy = np.asarray(p)
        self.truth_t = np.asarray(truth_t)
        self.step_t = np.asarray(step_t)
        self.step_heading = np.asarray(step_h)
        self.t_end = t[-1] + 2.0

    def position(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, self.knot_t, self.knot_xy[:, 0]), np.interp(t, self.knot_t, self.knot_xy[:, 1])], 1)

    def write_canonical(self, d: Path, site: str = "synthetic", floors: Callable[[int], int] = lambda i: 0) -> Path:
        d.mkdir(parents=True, exist_ok=True)
        (d / "meta.toml").write_text(
            f'format = "indoornav-canonical"\nversion = 1\ndevice = "synthetic phone"\nsite = "{site}"\n'
            '[frame]\ndescription = "synthetic plan frame"\n'
        )
        with open(d / "truth.csv", "w") as f:
            f.write("t_s,x_m,y_m,floor\n")
            for i, (t, (x, y)) in enumerate(zip(self.truth_t, self.corners)):
                f.write(f"{float(t)!r},{float(x)!r},{float(y)!r},{floors(i)}\n")
        with open(d / "wifi.csv", "w") as f:
            f.write("t_s,bssid,rss_dbm,scan,freq_mhz\n")
            for k, t in enumerate(np.arange(self.truth_t[0] + 0.3, self.truth_t[-1], 2.0)):
                x, y = self.position([t])[0]
                for bssid in APS:
                    f.write(f"{float(t)!r},{bssid},{float(rss_dbm(bssid, x, y))!r},{k},2437\n")
        with open(d / "accel.csv", "w") as f:
            f.write("t_s,x_mps2,y_mps2,z_mps2\n")
            for t in np.arange(0.0, self.t_end, 0.02):
                f.write(f"{float(t)!r},0.0,0.0,9.81\n")
        return d

    def mag_features(self, rate_hz: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(0.0, self.t_end, 1.0 / rate_hz)
        p = self.position(t)
        return t, field_ut(p[:, 0], p[:, 1])


def read(d: Path):
    return inio.read(d)
