"""The strategy dr from Python: a seeded synthetic walk with turns is reproduced, bad input gives clear
outcomes, and the real walks of both datasets stay within their measured error figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import io
from indoornav.pdr import StepModel, fit_step_models, pdr
from indoornav.trajectory import Trajectory

G = 9.80665


def synth_turning_walk(
    tmp: Path,
    name: str,
    legs: list[tuple[int, float]],
    step_m: float = 0.7,
    period_s: float = 0.55,
    lead_s: float = 12.0,
    seed: int = 0,
    gyro: bool = True,
    truth: bool = True,
) -> tuple[Path, np.ndarray]:
    """A phone held flat in front, standing still for `lead_s` (attitude alignment), then walking legs of
    (steps, turn after the leg in rad), starting north-east. 100 Hz accelerometer and gyro, 50 Hz
    magnetometer (a plain Earth field), truth at each corner. Returns the directory and the true positions
    at every step."""
    rng = np.random.default_rng(seed)
    rate = 100.0
    psi0 = 0.7
    step_t, headings = [], []
    t, psi = lead_s, psi0
    corners = [(t - period_s, psi)]
    for count, turn in legs:
        for _ in range(count):
            t += period_s
            step_t.append(t)
            headings.append(psi)
        corners.append((t, psi))
        psi += turn
    step_t = np.array(step_t)
    headings = np.array(headings)
    t_end = (step_t[-1] if step_t.size else lead_s) + 3.0
    ts = np.arange(0.0, t_end, 1.0 / rate)
    vert = np.zeros_like(ts)
    for st in step_t:
        d = ts - st
        vert += 3.0 * np.exp(-((d / 0.07) ** 2)) - 1.4 * np.exp(-(((d - 0.18) / 0.1) ** 2))
    # Heading over time: constant within a leg, the turn spread over the 0.3 s after each corner.
    psi_t = np.full_like(ts, psi0)
    p = psi0
    for (tc, _), (count, turn) in zip(corners[1:], legs):
        psi_t = np.where(ts >= tc, p + turn * np.clip((ts - tc) / 0.3, 0, 1), psi_t)
        p += turn
    acc = np.column_stack([0.1 * rng.standard_normal(ts.size), 0.1 * rng.standard_normal(ts.size), G + vert])
    # Flat phone: device z is up, so the turn rate about up is gyro z (counter-clockwise positive).
    gz = -np.gradient(psi_t, ts) + 0.002 * rng.standard_normal(ts.size)
    gyr = np.column_stack([0.002 * rng.standard_normal(ts.size), 0.002 * rng.standard_normal(ts.size), gz])
    # Earth field (north, down) seen by a flat phone with heading psi: device x = east rotated, y = north rotated.
    bn, bd = 20.0, 40.0
    mag = np.column_stack([-bn * np.sin(psi_t), bn * np.cos(psi_t), -bd * np.ones_like(ts)])
    mag += 0.3 * rng.standard_normal(mag.shape)
    e = np.cumsum(step_m * np.sin(headings))
    n = np.cumsum(step_m * np.cos(headings))
    d = tmp / name
    d.mkdir(parents=True)
    hdr = dict(delimiter=",", comments="")
    np.savetxt(d / "accel.csv", np.column_stack([ts, acc]), header="t_s,x_mps2,y_mps2,z_mps2", **hdr)
    if gyro:
        np.savetxt(d / "gyro.csv", np.column_stack([ts, gyr]), header="t_s,x_rps,y_rps,z_rps", **hdr)
    np.savetxt(d / "mag.csv", np.column_stack([ts[::2], mag[::2]]), header="t_s,x_ut,y_ut,z_ut", **hdr)
    if truth:
        idx = np.cumsum([c for c, _ in legs]) - 1
        idx = idx[idx >= 0]
        tt = np.concatenate([[lead_s], step_t[idx], [t_end - 1.0]])
        te = np.concatenate([[0.0], e[idx], [e[-1] if e.size else 0.0]])
        tn = np.concatenate([[0.0], n[idx], [n[-1] if n.size else 0.0]])
        np.savetxt(d / "truth.csv", np.column_stack([tt, te, tn]), header="t_s,x_m,y_m", **hdr)
    (d / "meta.toml").write_text('device = "synthetic phone"\n')
    return d, np.column_stack([step_t, e, n])


LEGS = [(20, np.pi / 2), (16, -np.pi / 2), (24, np.pi), (20, 0.0)]


def test_a_simulated_walk_with_turns_is_reproduced(tmp_path: Path) -> None:
    d, path = synth_turning_walk(tmp_path, "turns", LEGS, seed=3)
    rec = io.read(d)
    # Calibrate Weinberg's K to the synthetic gait (what a fit from survey walks would do).
    swing = indoornav.pdr.detect_steps(rec)["swing_mps2"]
    model = StepModel.weinberg(0.7 / np.mean(swing**0.25), device="synthetic phone")
    out = pdr(rec, step_model=model)
    tr = Trajectory.from_dict(out["trajectory"])
    tr.validate()
    assert tr.strategy == "dr"
    assert len(out["steps"]["t_s"]) == 80
    assert len(tr) == 81 and out["first_used_step"] == 0
    ex = np.interp(path[:, 0], tr.t_s, tr.x_m)
    ey = np.interp(path[:, 0], tr.t_s, tr.y_m)
    err = np.hypot(ex - path[:, 1], ey - path[:, 2])
    assert err.max() < 2.0, f"max error {err.max():.2f} m over {80 * 0.7:.0f} m"
    # Without fixes the covariance grows along the first leg and over the walk. (Not at every step: after
    # the U-turn the part due to a constant heading error shrinks again, as it should.)
    tr_cov = np.trace(tr.cov_xy_m2, axis1=1, axis2=2)
    assert np.all(np.diff(tr_cov[:21]) > 0)
    assert tr_cov[-1] > 3 * tr_cov[1]
    assert np.all(np.linalg.eigvalsh(tr.cov_xy_m2) > 0)
    assert any("steps detected" in n for n in tr.notes)


def test_bad_input_gives_clear_outcomes(tmp_path: Path) -> None:
    d, _ = synth_turning_walk(tmp_path, "nogyro", LEGS[:1], gyro=False)
    with pytest.raises(indoornav.InsufficientDataError, match="gyroscope"):
        pdr(io.read(d))
    d, _ = synth_turning_walk(tmp_path, "notruth", LEGS[:1], truth=False)
    with pytest.raises(indoornav.InsufficientDataError, match="truth"):
        pdr(io.read(d))
    # Standing still for the whole log (the one "leg" has no steps).
    d, _ = synth_turning_walk(tmp_path, "stand", [(0, 0.0)], lead_s=20.0)
    out = pdr(io.read(d))
    assert len(out["trajectory"]["t_s"]) == 1
    assert any("stood still" in n for n in out["trajectory"]["notes"])
    # A very short walk: three steps.
    d, _ = synth_turning_walk(tmp_path, "short", [(3, 0.0)])
    out = pdr(io.read(d))
    assert len(out["trajectory"]["t_s"]) >= 2
    assert np.all(np.isfinite(out["trajectory"]["x_m"]))
    # An explicit start pose instead of the truth.
    d, _ = synth_turning_walk(tmp_path, "pose", LEGS[:1], truth=False)
    out = pdr(io.read(d), start_pose=(12.0, 5.0, 6.0, 0.7, 0))
    assert out["trajectory"]["x_m"][0] == 5.0 and out["trajectory"]["y_m"][-1] > 6.0


def test_dr_on_the_real_walks(shared_data: Path) -> None:
    # Regression figures (docs/algorithms/pdr.md, defaults, per-device linear model fitted on all walks of the
    # dataset): mean error at the truth points 1.42 m and drift 3.00 % of the distance on IPIN, 2.45 m and
    # 8.90 % on ILC (before the short-bout rule 1.56 m / 3.28 % and 2.45 m / 8.90 %; without the step-length
    # turn term too 1.60 m / 3.36 % and 2.46 m / 8.95 %; before the gyro heading, the still-field reference,
    # the OS-calibrated prior and the 8 m start chord: 3.1 m / 6.5 % and 5.5 m / 20 %). The bounds leave room
    # for small changes, not for the heading to fall back or the false steps at the IPIN turning points to
    # return.
    limits = {"ipin2023-floor0": (1.7, 3.5), "ilc2020-site2-F2": (2.9, 10.5)}
    for name, (limit_m, limit_percent) in limits.items():
        recs = io.read_many(shared_data / name)
        models = fit_step_models(recs)
        assert set(models) == {r.device for r in recs}
        errs = []
        dists = []
        short_bout_notes = 0
        for r in recs:
            out = pdr(r, step_model=models[r.device])
            tr = Trajectory.from_dict(out["trajectory"])
            tr.validate()
            assert np.all(np.linalg.eigvalsh(tr.cov_xy_m2) > 0)
            xy = np.asarray(r.truth_xy_m)
            ex = np.interp(r.truth_t_s, tr.t_s, tr.x_m)
            ey = np.interp(r.truth_t_s, tr.t_s, tr.y_m)
            errs.append(np.hypot(ex - xy[:, 0], ey - xy[:, 1])[1:])
            dists.append(np.cumsum(np.hypot(*np.diff(xy, axis=0).T)))
            assert any("walking heading: the gyro" in n for n in tr.notes), tr.notes
            short_bout_notes += any("shorter than pdr.min_bout_steps were dropped" in n for n in tr.notes)
        e = np.concatenate(errs)
        mean = float(np.mean(e))
        drift = float(100 * e.sum() / np.concatenate(dists).sum())
        assert mean < limit_m and drift < limit_percent, (name, mean, drift)
        if name == "ipin2023-floor0":
            # Every IPIN walk stands 29-43 s at its far end; most of those stands make isolated peaks.
            assert short_bout_notes >= 10, short_bout_notes


def test_dr_on_the_shipped_sample(sample_data: Path) -> None:
    recs = io.read_many(sample_data / "ipin2023-floor0")
    for r in recs:
        out = pdr(r)
        tr = out["trajectory"]
        assert tr["strategy"] == "dr" and len(tr["t_s"]) == 1 + len(out["steps"]["t_s"]) - out["first_used_step"]
        assert np.all(np.isfinite(tr["x_m"])) and np.all(np.isfinite(tr["heading_rad"]))
        # About 100 m of walking in 140-190 steps.
        assert 120 < len(tr["t_s"]) < 260, len(tr["t_s"])
