"""Synthetic survey walks shared by the survey and site-map tests (no tests here): a walker with a known path,
known magnetic field and known APs, written as canonical recordings and read back through the real reader.

The walker holds the phone flat, screen up, its top pointing where it walks (device frame = x right, y
forward, z up), stands still for a moment at the start, at every corner (turning on the spot) and at the end,
and steps at a constant rate along straight legs. The accelerometer shows one bounce per step, the gyroscope
the turns, and the magnetometer the known field at the true position, rotated into the device frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from indoornav import io as inio

G_MPS2 = 9.81
RATE_HZ = 50.0


def field_ut(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A smooth known field over the floor: columns B, B_D, B_H in microtesla."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    bh = 26.0 + 5.0 * np.sin(0.31 * x) * np.cos(0.17 * y)
    bd = 36.0 + 4.0 * np.sin(0.23 * y)
    return np.stack([np.hypot(bh, bd), bd, bh], axis=1)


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
    """A walker along ``corners``: ``step_m`` per step, one step every ``period_s``, ``stop_s`` standing (and
    turning) at every corner, truth at every corner (the moment it arrives)."""

    def __init__(
        self,
        corners: list[tuple[float, float]],
        step_m: float = 0.6,
        period_s: float = 0.55,
        t0_s: float = 3.0,
        stop_s: float = 1.5,
    ):
        self.corners = np.asarray(corners, dtype=float)
        legs = list(zip(self.corners[:-1], self.corners[1:]))
        headings = [float(np.arctan2(b[0] - a[0], b[1] - a[1])) for a, b in legs]  # clockwise from north
        t = t0_s
        kt, kp, kh = [0.0, t], [self.corners[0], self.corners[0]], [headings[0], headings[0]]
        truth_t = [t]
        step_t, step_h = [], []
        for i, ((a, b), h) in enumerate(zip(legs, headings)):
            n = max(1, int(round(float(np.hypot(*(b - a))) / step_m)))
            for j in range(1, n + 1):
                t += period_s
                kt.append(t)
                kp.append(a + (b - a) * j / n)
                kh.append(h)
                step_t.append(t)
                step_h.append(h)
            truth_t.append(t)
            # Stand and turn to the next leg (unwrapped: the shorter way round).
            nxt = headings[i + 1] if i + 1 < len(headings) else h
            turn = (nxt - h + np.pi) % (2 * np.pi) - np.pi
            t += stop_s
            kt.append(t)
            kp.append(b)
            kh.append(kh[-1] + turn)
        self.t_end = t + 2.0
        kt.append(self.t_end)
        kp.append(self.corners[-1])
        kh.append(kh[-1])
        self.knot_t = np.asarray(kt)
        self.knot_xy = np.asarray(kp)
        self.knot_heading = np.asarray(kh)
        self.truth_t = np.asarray(truth_t)
        self.step_t = np.asarray(step_t)
        self.step_heading = np.asarray(step_h)
        self.period_s = period_s

    def position(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, self.knot_t, self.knot_xy[:, 0]), np.interp(t, self.knot_t, self.knot_xy[:, 1])], 1)

    def heading(self, t: np.ndarray) -> np.ndarray:
        """Heading, clockwise from north; turns follow a smooth (cosine) profile during each stop."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.knot_t, t, side="right"), 1, len(self.knot_t) - 1)
        t0, t1 = self.knot_t[k - 1], self.knot_t[k]
        h0, h1 = self.knot_heading[k - 1], self.knot_heading[k]
        u = np.clip((t - t0) / np.maximum(t1 - t0, 1e-9), 0.0, 1.0)
        return h0 + (h1 - h0) * 0.5 * (1.0 - np.cos(np.pi * u))

    def _imu(self):
        t = np.arange(0.0, self.t_end, 1.0 / RATE_HZ)
        psi = self.heading(t)
        # One bounce per step: the specific force dips at the start of each step and peaks in its middle.
        bounce = np.zeros_like(t)
        for ts in self.step_t:
            inside = (t > ts - self.period_s) & (t <= ts)
            u = (t[inside] - (ts - self.period_s)) / self.period_s
            bounce[inside] = -2.5 * np.cos(2.0 * np.pi * u)
        # A small deterministic jitter, as real sensors never read a constant.
        jitter = 0.02 * np.sin(37.0 * t) * np.cos(11.0 * t)
        accel = np.stack([jitter, 0.5 * jitter, G_MPS2 + bounce + jitter], 1)
        # Flat phone, rotation about the up axis only: the device z rate is minus the heading rate. A jitter far
        # below any gyro bias on x: a stream repeating one exact sample for 5 s is a frozen sensor to the readers.
        gyro = np.zeros((len(t), 3))
        gyro[:, 0] = 1e-5 * np.sin(29.0 * t)
        gyro[:, 2] = -np.gradient(psi, t)
        # The field in the navigation frame (east, north, up), rotated into the device frame.
        p = self.position(t)
        f = field_ut(p[:, 0], p[:, 1])
        m_nav = np.stack([np.zeros(len(t)), f[:, 2], -f[:, 1]], 1)
        c, s = np.cos(psi), np.sin(psi)
        # device x = (cos psi, -sin psi) in (east, north); device y = (sin psi, cos psi).
        mag = np.stack([c * m_nav[:, 0] - s * m_nav[:, 1], s * m_nav[:, 0] + c * m_nav[:, 1], m_nav[:, 2]], 1)
        return t, accel, gyro, mag

    def write_canonical(
        self,
        d: Path,
        site: str = "synthetic",
        floors: Callable[[int], int] = lambda i: 0,
        imu: bool = True,
        rss_noise_db: float = 0.0,
        seed: int = 0,
    ) -> Path:
        """Writes the walk as a canonical recording; ``rss_noise_db`` adds seeded Gaussian shadowing to the
        RSS (rounded to whole dBm, as phones report it) when non-zero."""
        rng = np.random.default_rng(seed)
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
                    rss = float(rss_dbm(bssid, x, y))
                    if rss_noise_db:
                        rss = float(np.round(rss + rng.normal(0.0, rss_noise_db)))
                    f.write(f"{float(t)!r},{bssid},{rss!r},{k},2437\n")
        t, accel, gyro, mag = self._imu()
        streams = [("accel.csv", "x_mps2,y_mps2,z_mps2", accel)]
        if imu:
            streams += [("gyro.csv", "x_rps,y_rps,z_rps", gyro), ("mag.csv", "x_ut,y_ut,z_ut", mag)]
        for name, cols, v in streams:
            with open(d / name, "w") as f:
                f.write(f"t_s,{cols}\n")
                for ti, row in zip(t, v):
                    f.write(f"{float(ti)!r},{float(row[0])!r},{float(row[1])!r},{float(row[2])!r}\n")
        return d

    def mag_features(self, rate_hz: float = RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(0.0, self.t_end, 1.0 / rate_hz)
        p = self.position(t)
        return t, field_ut(p[:, 0], p[:, 1])


def read(d: Path):
    return inio.read(d)
