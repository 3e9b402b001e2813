"""Test doubles for the evaluation harness (tests only, never shipped). Logs are read by the real readers.

- :func:`truth_plus_noise`: a strategy that returns the truth (linearly interpolated, 1 Hz) plus seeded Gaussian
  noise, and WiFi fixes of which every fourth is 20 m off; its errors are known in distribution.
- :func:`fails_on_some`: a strategy that raises on purpose on walks whose file name matches a marker.
- :func:`recording_map_builder` / :func:`map_user`: a map "built" from the training walks that only remembers
  their identities, and a strategy that uses it and writes those identities into its notes (leak checks).

All are module-level functions so they pickle into worker processes.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from indoornav import InsufficientDataError
from indoornav.trajectory import Trajectory

def _seed(recording) -> int:
    return zlib.crc32(Path(recording.path).name.encode())


NOISE_SIGMA_M = 1.5


def truth_plus_noise(site_map, recording, config, init) -> Trajectory:
    """Truth at 1 Hz plus N(0, sigma^2) per axis, seeded by the file name; four WiFi fixes per truth segment."""
    t = np.asarray(recording.truth_t_s, dtype=float)
    xy = np.asarray(recording.truth_xy_m, dtype=float)
    if len(t) < 2:
        raise InsufficientDataError(f"{recording.path}: fewer than 2 truth points")
    rng = np.random.default_rng(_seed(recording))
    te = np.arange(t[0], t[-1], 1.0)
    te = np.append(te, t[-1])
    x = np.interp(te, t, xy[:, 0]) + rng.normal(0, NOISE_SIGMA_M, te.size)
    y = np.interp(te, t, xy[:, 1]) + rng.normal(0, NOISE_SIGMA_M, te.size)
    n = te.size
    cov = np.tile(np.eye(2) * NOISE_SIGMA_M**2, (n, 1, 1))
    tf = np.linspace(t[0], t[-1], 4 * (len(t) - 1))
    fx = np.interp(tf, t, xy[:, 0])
    fy = np.interp(tf, t, xy[:, 1])
    far = np.arange(tf.size) % 4 == 3
    fx = fx + np.where(far, 20.0, 1.0)
    used = ~far
    return Trajectory(
        strategy="fake",
        t_s=te,
        x_m=x,
        y_m=y,
        floor=np.full(n, int(np.asarray(recording.truth_floor)[0]), dtype=np.int32),
        heading_rad=np.zeros(n),
        cov_xy_m2=cov,
        fix_t_s=tf,
        fix_source=["wifi"] * tf.size,
        fix_x_m=fx,
        fix_y_m=fy,
        fix_sigma_m=np.full(tf.size, 10.0),
        fix_used=used,
        fix_reason=["used" if u else "innovation_above_gate" for u in used],
        fix_innovation_m=np.where(far, 20.0, 1.0),
        fix_cost=np.full(tf.size, np.nan),
        notes=[f"init {init.kind}"],
    )


FAIL_MARKER = "repetition02"


def fails_on_some(site_map, recording, config, init) -> Trajectory:
    """Fails on walks whose file name contains FAIL_MARKER (or the first ILC walk), else as truth_plus_noise."""
    name = Path(recording.path).name
    if FAIL_MARKER in name or name.startswith("5dd36cb8"):
        raise InsufficientDataError(f"{name}: deliberate failure of the test double")
    return truth_plus_noise(site_map, recording, config, init)


def raises_bug(site_map, recording, config, init) -> Trajectory:
    raise ZeroDivisionError("division by zero inside a buggy strategy")


@dataclass(frozen=True)
class IdentityMap:
    walk_ids: frozenset


def recording_map_builder(train_walks, config) -> IdentityMap:
    return IdentityMap(frozenset(w.id for w in train_walks))


def map_user(site_map, recording, config, init) -> Trajectory:
    traj = truth_plus_noise(None, recording, config, init)
    traj.notes.append("map:" + ",".join(sorted(site_map.walk_ids)))
    return traj


def write_ilc_log(path, device=("OPPO", "PBCM10"), waypoints=((0.0, 10.0, 10.0), (5.0, 15.0, 10.0))) -> Path:
    """A minimal Microsoft ILC 2.0 path file: header, a few sensor lines and TYPE_WAYPOINT lines
    (time in s from the start, x, y in metres)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    start_ms = 1574135867970
    lines = [
        f"#\tstartTime:{start_ms}",
        "#\tSiteID:test\tSiteName:test site\tFloorId:f\tFloorName:F2",
        f"#\tBrand:{device[0]}\tModel:{device[1]}\tAndroidName:8.1.0\tAPILevel:27\t",
    ]
    duration_s = max([t for t, _, _ in waypoints] + [2.0])
    for k in range(int(duration_s) + 1):
        lines.append(f"{start_ms + 1000 * k}\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3")
    for t, x, y in waypoints:
        lines.append(f"{start_ms + int(round(t * 1000))}\tTYPE_WAYPOINT\t{x}\t{y}")
    end = start_ms + int(round(duration_s * 1000)) + 500
    lines.append(f"#\tendTime:{end}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_ilc_floor_geojson(folder, lon0_deg=120.0, lat0_deg=30.0, width_m=80.0, height_m=60.0) -> Path:
    """A Microsoft floor's ``geojson_map.json`` (the outline: a box with its south-west corner at lon0, lat0
    and the given size in metres, in the competition's plan frame) and the matching ``floor_info.json``."""
    import json
    import math

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    m_per_deg_lat = 6_378_137.0 * math.pi / 180.0
    lat1 = lat0_deg + height_m / m_per_deg_lat
    lon1 = lon0_deg + width_m / (m_per_deg_lat * math.cos(math.radians(0.5 * (lat0_deg + lat1))))
    ring = [[lon0_deg, lat0_deg], [lon1, lat0_deg], [lon1, lat1], [lon0_deg, lat1], [lon0_deg, lat0_deg]]
    outline = {"type": "Feature", "properties": {"floor": "F1"}, "geometry": {"type": "MultiPolygon", "coordinates": [[ring]]}}
    (folder / "geojson_map.json").write_text(json.dumps({"type": "FeatureCollection", "features": [outline]}))
    (folder / "floor_info.json").write_text(json.dumps({"map_info": {"width": width_m, "height": height_m}}))
    return folder / "geojson_map.json"


def write_ipin_log(path, model="SM-A520F", landmarks=((61.0, 49.4613, 11.1109, 0), (70.0, 49.4612, 11.1110, 0))):
    """A minimal IPIN GetSensorData logfile with POSI landmarks (app time s, lat, lon, floor)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [
        "% LogFile data created by the 'GetSensorData' App for Android",
        "% Phone used for this logfile:",
        "% Manufacturer:            \tsamsung",
        f"% Model:                   \t{model}",
        "ACCE;0.01;100.0;0.1;0.2;9.8;3",
    ]
    for k, (t, lat, lon, floor) in enumerate(landmarks, start=1):
        lines.append(f"POSI;{t};{k};{lat};{lon};{floor};100")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def truth_offset(site_map, recording, config, init) -> Trajectory:
    """The truth shifted by (3, 4) m: exactly 5 m off at every truth point, no fixes."""
    t = np.asarray(recording.truth_t_s, dtype=float)
    xy = np.asarray(recording.truth_xy_m, dtype=float)
    if len(t) == 0:
        raise InsufficientDataError(f"{recording.path}: no truth points")
    # Epochs at 1 Hz and at every truth time, so the estimate at a truth time is exactly truth + (3, 4).
    te = np.union1d(np.arange(t[0], t[-1], 1.0), t)
    n = te.size
    return Trajectory(
        strategy="offset",
        t_s=te,
        x_m=np.interp(te, t, xy[:, 0]) + 3.0,
        y_m=np.interp(te, t, xy[:, 1]) + 4.0,
        floor=np.full(n, int(np.asarray(recording.truth_floor)[0]), dtype=np.int32),
        heading_rad=np.zeros(n),
        cov_xy_m2=np.tile(np.eye(2), (n, 1, 1)),
    )


def returns_nan(site_map, recording, config, init) -> Trajectory:
    """A broken strategy: a trajectory with a NaN position (must be caught, never scored as a number)."""
    traj = truth_offset(site_map, recording, config, init)
    traj.x_m[len(traj.x_m) // 2] = np.nan
    return traj
