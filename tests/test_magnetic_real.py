"""Magnetic matching on the real Microsoft site2/F2 walks (ilc2020-site2-F2), leave one walk out.

No PDR and no survey builder yet: positions and distances come from the truth waypoints (straight lines at
constant speed between them, the walk-survey assumption of 4.2.1), for the map paths and for the test walk's
distance alike, with synthetic step boundaries every 0.7 m of that distance. So this measures the magnetic
matching itself (features from the real magnetometer and accelerometer, real field, real phone) with an
ideal step length; the strategies on dead-reckoned distances come with the fusion engine.

Figures asserted here (regression bounds with margin) and quoted in docs/algorithms/magnetic-matching.md;
`python -m pytest tests/test_magnetic_real.py -s` prints them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from indoornav import Config
from indoornav.io import read
from indoornav.magnetic import MagneticMap, MeasuredProfile, level1_check, mag_features

STEP_M = 0.7


def read_walk(path: Path) -> dict | None:
    """Features along the truth distance of one Microsoft log, read with the project's reader."""
    rec = read(path)
    if len(rec.truth_t_s) < 2 or len(rec.mag_t_s) < 50 or len(rec.accel_t_s) < 50:
        return None
    t_mag, t_acc = rec.mag_t_s, rec.accel_t_s
    # Up direction: the accelerometer averaged over 1 s (gravity dominates), at the magnetometer times.
    k = max(1, int(round(len(t_acc) / max(t_acc[-1] - t_acc[0], 1e-3))))
    kernel = np.ones(k) / k
    acc = rec.accel_mps2
    up = np.stack([np.interp(t_mag, t_acc, np.convolve(acc[:, j], kernel, mode="same")) for j in range(3)], axis=1)
    feats = mag_features(rec.mag_ut, up)
    t_wp, wp = rec.truth_t_s, rec.truth_xy_m
    s_wp = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(wp[:, 0]), np.diff(wp[:, 1])))])
    inside = (t_mag >= t_wp[0]) & (t_mag <= t_wp[-1])
    if inside.sum() < 50 or s_wp[-1] < 10.0:
        return None
    t = t_mag[inside]
    s = np.interp(t, t_wp, s_wp)
    xy = np.stack([np.interp(t, t_wp, wp[:, 0]), np.interp(t, t_wp, wp[:, 1])], axis=1)
    return {"name": path.stem, "s": s, "xy": xy, "f": feats[inside], "s_wp": s_wp, "wp": wp}


def survey_path(w: dict) -> np.ndarray:
    """RPs every 0.1 m along the truth distance (4-1): position and features interpolated."""
    s_grid = np.arange(0.0, w["s"][-1], 0.1)
    keep = np.concatenate([[True], np.diff(w["s"]) > 1e-6])
    s, xy, f = w["s"][keep], w["xy"][keep], w["f"][keep]
    cols = [np.interp(s_grid, s, xy[:, 0]), np.interp(s_grid, s, xy[:, 1]), s_grid]
    cols += [np.interp(s_grid, s, f[:, j]) for j in range(3)]
    return np.stack(cols, axis=1)


def position_at(w: dict, s: float) -> np.ndarray:
    return np.array([np.interp(s, w["s_wp"], w["wp"][:, 0]), np.interp(s, w["s_wp"], w["wp"][:, 1])])


@pytest.fixture(scope="module")
def walks(shared_data: Path) -> list[dict]:
    files = sorted((shared_data / "ilc2020-site2-F2" / "data" / "site2" / "F2" / "path_data_files").glob("*.txt"))
    if not files:
        pytest.skip("ilc2020-site2-F2 walks not found")
    out = [w for w in (read_walk(f) for f in files) if w is not None]
    assert len(out) >= 40
    return out


def test_leave_one_walk_out_matching_on_site2(walks):
    # The matcher's own refusing checks (cost, ambiguity) off: the matching as the thesis has it. The defaults,
    # with them, are measured on the same circles below.
    cfg = Config.from_toml("[magnetic]\nmax_match_rms_ut = 1000.0\nmax_ambiguity_ratio = 1.0\n")
    default = Config.default()
    paths = [survey_path(w) for w in walks]
    rng = np.random.default_rng(2020)
    rows = []  # (walk, whole-map error, circle error, how far the profile's stretch is from other walks)
    flat = 0
    profiles = 0
    e_checked = []  # circle errors with the default checks
    for i, w in enumerate(walks):
        others = np.concatenate([p[:, :2] for j, p in enumerate(paths) if j != i])
        m = MagneticMap(paths[:i] + paths[i + 1:], config=cfg)
        m_default = MagneticMap(paths[:i] + paths[i + 1:], config=default)
        steps = np.arange(0.0, w["s"][-1], STEP_M)
        # A profile every third step once ten steps are walked.
        for k in range(10, len(steps), 3):
            p = MeasuredProfile.from_samples(w["s"], w["f"], steps[: k + 1], cfg)
            assert p.fault is None, p.fault
            profiles += 1
            truth = position_at(w, steps[k])
            if level1_check(p.b_range_ut, p.b_std_ut, cfg) is not None:
                flat += 1
                continue
            whole = m.match(p)
            # A WiFi-like centre: the truth moved 5 m in a random direction, 15 m circle (5.5).
            a = rng.uniform(0, 2 * np.pi)
            centre = truth + 5.0 * np.array([np.cos(a), np.sin(a)])
            near = m.match(p, circle=(centre[0], centre[1], 15.0))
            checked = m_default.match(p, circle=(centre[0], centre[1], 15.0))
            if checked.matched:
                e_checked.append(float(np.hypot(*(np.asarray(checked.position_m) - truth))))
            e_whole = float(np.hypot(*(np.asarray(whole.position_m) - truth))) if whole.matched else np.nan
            e_near = float(np.hypot(*(np.asarray(near.position_m) - truth))) if near.matched else np.nan
            # Coverage: the farthest point of the profile's 7 m from any RP of the other walks. Where no other
            # walk went, the place is not in the map and no matcher can find it.
            stretch = np.array([position_at(w, s) for s in np.linspace(steps[k - 10], steps[k], 15)])
            gap = float(np.sqrt(((stretch[:, None, :] - others[None, :, :]) ** 2).sum(axis=2).min(axis=1)).max())
            rows.append((i, e_whole, e_near, gap))
    e_whole = np.array([r[1] for r in rows])
    e_near = np.array([r[2] for r in rows])
    covered = np.array([r[3] for r in rows]) < 2.0
    pass_rate = 1.0 - flat / profiles
    whole_ok = e_whole[np.isfinite(e_whole)]
    near_ok = e_near[np.isfinite(e_near)]
    mis_whole = float(np.mean(whole_ok > 10.0))
    mis_near = float(np.mean(near_ok > 10.0))
    print(
        f"\nsite2/F2 LOO, {len(walks)} walks, {profiles} profiles, level 1 passed {pass_rate:.1%}\n"
        f"  mm (whole map): {len(whole_ok)} fixes, median {np.median(whole_ok):.1f} m, RMS "
        f"{np.sqrt(np.mean(whole_ok ** 2)):.1f} m, p75 {np.percentile(whole_ok, 75):.1f} m, mismatch (>10 m) {mis_whole:.1%}\n"
        f"  mm in a 15 m circle: {len(near_ok)} fixes, median {np.median(near_ok):.1f} m, RMS "
        f"{np.sqrt(np.mean(near_ok ** 2)):.1f} m, p75 {np.percentile(near_ok, 75):.1f} m, mismatch (>10 m) {mis_near:.1%}"
    )
    cov_near = e_near[covered & np.isfinite(e_near)]
    cov_whole = e_whole[covered & np.isfinite(e_whole)]
    mis_cov = float(np.mean(cov_near > 10.0))
    print(
        f"  covered by other walks within 2 m: {covered.mean():.0%} of matched profiles; there mm in the circle: "
        f"median {np.median(cov_near):.1f} m, mismatch {mis_cov:.1%}; mm whole map: median {np.median(cov_whole):.1f} m, "
        f"mismatch {np.mean(cov_whole > 10.0):.1%}"
    )
    e_checked = np.array(e_checked)
    mis_checked = float(np.mean(e_checked > 10.0))
    print(
        f"  same circles with the default cost and ambiguity checks: {len(e_checked)} fixes, median "
        f"{np.median(e_checked):.1f} m, mismatch {mis_checked:.1%}"
    )
    assert profiles > 300
    # The checks keep fewer, better fixes.
    assert 20 < len(e_checked) < len(near_ok) and mis_checked < mis_near and np.median(e_checked) < np.median(near_ok)
    # Regression bounds, with margin over the measured figures in the docs.
    assert 0.25 < pass_rate < 0.9
    assert mis_near < mis_whole
    assert np.median(near_ok) < 7.0
    assert len(cov_near) > 80 and mis_cov < 0.25 and np.median(cov_near) < 5.0
