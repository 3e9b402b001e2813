"""PDR from Python on synthetic, seeded recordings with known steps (written in the canonical format)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import io
from indoornav.pdr import (
    StepModel,
    detect_steps,
    fit_step_model,
    loo_distance_error,
    pdr,
    step_length_survey,
    step_segments,
)

G = 9.80665


def synth_walk(
    tmp: Path,
    name: str,
    step_times: np.ndarray,
    step_lengths: np.ndarray,
    headings: np.ndarray,
    t_end: float,
    truth_every: int = 8,
    rate_hz: float = 50.0,
    seed: int = 0,
    device: str = "synthetic phone",
    with_gyro: bool = True,
) -> Path:
    """A phone held flat in front: gravity on z plus an impact pulse per step, gyro z = heading rate, truth
    points every `truth_every` steps. Returns the canonical directory."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end, 1.0 / rate_hz)
    vert = np.zeros_like(t)
    for ts in step_times:
        d = t - ts
        vert += 3.0 * np.exp(-((d / 0.07) ** 2)) - 1.4 * np.exp(-(((d - 0.18) / 0.1) ** 2))
    acc = np.stack([0.15 * rng.standard_normal(t.size), 0.15 * rng.standard_normal(t.size), G + vert], 1)
    acc[:, 2] += 0.15 * rng.standard_normal(t.size)
    # Heading as a function of time (changes at the steps), gyro z = -d(heading)/dt (heading is clockwise).
    psi = np.interp(t, step_times, headings, left=headings[0], right=headings[-1])
    gz = -np.gradient(psi, t)
    e = np.cumsum(step_lengths * np.sin(headings))
    n = np.cumsum(step_lengths * np.cos(headings))
    idx = np.arange(truth_every - 1, len(step_times), truth_every)
    truth_t = np.concatenate([[step_times[0] - 0.55], step_times[idx]])
    truth_e = np.concatenate([[0.0], e[idx]])
    truth_n = np.concatenate([[0.0], n[idx]])
    d = tmp / name
    d.mkdir(parents=True)
    np.savetxt(d / "accel.csv", np.column_stack([t, acc]), delimiter=",", header="t_s,x_mps2,y_mps2,z_mps2", comments="")
    if with_gyro:
        gyro = np.column_stack([t, np.zeros_like(t), np.zeros_like(t), gz])
        np.savetxt(d / "gyro.csv", gyro, delimiter=",", header="t_s,x_rps,y_rps,z_rps", comments="")
    np.savetxt(
        d / "truth.csv", np.column_stack([truth_t, truth_e, truth_n]), delimiter=",", header="t_s,x_m,y_m", comments=""
    )
    (d / "meta.toml").write_text(f'device = "{device}"\n')
    return d


def regular(t0: float, period: float, count: int) -> np.ndarray:
    return t0 + period * np.arange(count)


@pytest.fixture
def straight_walk(tmp_path: Path) -> Path:
    st = regular(2.0, 0.55, 60)
    return synth_walk(tmp_path, "walk", st, np.full(60, 0.7), np.full(60, 0.3), 38.0, seed=1)


def test_steps_of_a_synthetic_walk_are_counted(straight_walk: Path) -> None:
    rec = io.read(straight_walk)
    s = detect_steps(rec)
    assert len(s["t_s"]) == 60, s["stats"]
    truth = regular(2.0, 0.55, 60)
    assert np.all(np.min(np.abs(s["t_s"][:, None] - truth[None, :]), axis=1) < 0.15)
    assert s["first_of_bout"][0] and not s["first_of_bout"][1:].any()
    assert np.allclose(s["f_hz"][1:], 1 / 0.55, atol=0.15)
    assert np.all(s["accel_var_m2s4"] > 0) and np.all(np.isfinite(s["swing_mps2"]))
    assert s["stats"]["bouts"] == 1


def test_fit_recovers_a_known_linear_law(tmp_path: Path) -> None:
    # Steps whose lengths follow SL = a f + c exactly (variance constant): the fitted model must reproduce the
    # truth distances; the law itself is seen through the detector's f, so compare distances.
    rng = np.random.default_rng(4)
    recs = []
    for w in range(4):
        periods = rng.uniform(0.45, 0.65, 80)
        st = 2.0 + np.cumsum(periods)
        f = 1.0 / periods
        sl = 0.3 * f + 0.1
        recs.append(io.read(synth_walk(tmp_path, f"w{w}", st, sl, np.full(80, 1.0), st[-1] + 3.0, seed=w)))
    segs = step_segments(recs)
    assert set(np.unique(segs["walk"])) == {0, 1, 2, 3}
    model = fit_step_model(recs, law="linear")
    assert model.law == "linear" and model.device == "synthetic phone"
    assert model.fit is not None and model.fit["walks_count"] == 4
    assert model.fit["residual_percent"] < 3.0, model.fit
    # A constant model is clearly worse on these variable steps than the linear one.
    loo = loo_distance_error(recs, law="linear")
    assert loo["per_device"]["synthetic phone"]["abs_percent"] < 4.0, loo
    w = fit_step_model(segs, law="weinberg", device="x")
    assert w.law == "weinberg" and w.params["k"] > 0


def test_step_model_round_trip_and_lengths() -> None:
    m = StepModel.linear(0.25, 0.05, 0.2, device="SM-A520F")
    again = StepModel.from_toml(m.to_toml())
    assert again.params == m.params and again.device == "SM-A520F"
    lengths = m.lengths_m(np.array([1.8, 2.0]), np.array([1.0, 2.0]), np.array([2.0, 3.0]))
    assert np.allclose(lengths, [0.25 * 1.8 + 0.05 + 0.2, 0.25 * 2.0 + 0.1 + 0.2])
    # Clamped to the configured bounds.
    assert StepModel.linear(-5.0, 0.0, 0.0).lengths_m([2.0], [1.0], [1.0])[0] == pytest.approx(0.25)
    with pytest.raises(indoornav.InputError):
        StepModel.weinberg(float("nan"))
    with pytest.raises(indoornav.InputError):
        StepModel.from_toml("law = 3")
    d = StepModel.default()
    assert d.law == "weinberg" and d.fit is None


def test_turn_term_of_the_linear_model() -> None:
    # SL = a f + b v + c + d |dpsi|, |dpsi| capped at pdr.turn_cap_rad (1 rad by default).
    m = StepModel.linear(0.25, 0.05, 0.2, device="x", d_m_per_rad=-0.2)
    assert m.params["d_m_per_rad"] == -0.2
    assert StepModel.from_toml(m.to_toml()).params == m.params
    f, v, sw = np.array([2.0, 2.0, 2.0, 2.0]), np.ones(4), np.ones(4)
    straight = 0.25 * 2.0 + 0.05 + 0.2
    got = m.lengths_m(f, v, sw, dheading_rad=np.array([0.0, 0.5, -0.5, 2.5]))
    assert np.allclose(got, [straight, straight - 0.1, straight - 0.1, straight - 0.2])
    # Without heading changes the lengths are those of (2-7); a plain linear model ignores turns.
    assert np.allclose(m.lengths_m(f, v, sw), straight)
    plain = StepModel.linear(0.25, 0.05, 0.2)
    assert plain.params["d_m_per_rad"] == 0.0
    assert np.allclose(plain.lengths_m(f, v, sw, dheading_rad=np.full(4, 0.7)), straight)
    with pytest.raises(indoornav.InputError):
        m.lengths_m(f, v, sw, dheading_rad=np.zeros(3))


def test_segments_carry_turns_and_fit_without_them(tmp_path: Path) -> None:
    # A walk around a square: the steps through the corners turn, the others do not.
    rng = np.random.default_rng(3)
    recs = []
    for w in range(3):
        periods = rng.uniform(0.5, 0.6, 80)
        st = 2.0 + np.cumsum(periods)
        heading = np.repeat(np.arange(4) * np.pi / 2, 20)
        recs.append(io.read(synth_walk(tmp_path, f"sq{w}", st, np.full(80, 0.6), heading, st[-1] + 3.0, seed=w)))
    segs = step_segments(recs)
    assert "sum_turn_rad" in segs and np.all(segs["sum_turn_rad"] >= 0.0)
    assert np.all(np.isfinite(segs["sum_turn_rad"]))
    # The three right-angle corners of each walk show as turns.
    assert segs["sum_turn_rad"].sum() > 0.5 * 3 * 3 * np.pi / 2, segs["sum_turn_rad"].sum()
    # A segment dict without the turn sums (written before the turn term) still fits, as straight steps.
    old = {k: v for k, v in segs.items() if k != "sum_turn_rad"}
    m = fit_step_model(old, law="linear", device="x")
    assert m.params["d_m_per_rad"] == 0.0
    # The turn term off (pdr.turn_cap_rad = 0): no turn sums, plain (2-7).
    off = indoornav.Config.from_toml("[pdr]\nturn_cap_rad = 0.0\n")
    assert np.all(step_segments(recs, off)["sum_turn_rad"] == 0.0)


def test_survey_flags_implausible_walks(tmp_path: Path) -> None:
    st = regular(2.0, 0.55, 40)
    good = io.read(synth_walk(tmp_path, "good", st, np.full(40, 0.7), np.zeros(40), 28.0, seed=2))
    # Truth points say 2.0 m per step: missed steps or a wrong truth path.
    bad = io.read(synth_walk(tmp_path, "bad", st, np.full(40, 2.0), np.zeros(40), 28.0, seed=3))
    s = step_length_survey([good, bad])
    rows = {r["walk"]: r for r in s["walks"]}
    assert rows["good"]["plausible"] and abs(rows["good"]["step_length_m"] - 0.7) < 0.05
    assert not rows["bad"]["plausible"]
    assert s["per_device"]["synthetic phone"]["implausible"] == 1


def test_standing_and_shaking_give_clear_outcomes(tmp_path: Path) -> None:
    stand = io.read(synth_walk(tmp_path, "stand", np.array([100.0]), np.array([0.7]), np.zeros(1), 30.0, truth_every=1))
    s = detect_steps(stand)
    assert len(s["t_s"]) == 0 and s["stats"]["samples"] == 1500
    # A vibrating phone: peaks at 6 Hz, far faster than anyone walks.
    d = tmp_path / "shake"
    d.mkdir()
    t = np.arange(0, 10, 0.01)
    acc = np.column_stack([t, 0 * t, 0 * t, G + 6.0 * np.sin(2 * np.pi * 6.0 * t)])
    np.savetxt(d / "accel.csv", acc, delimiter=",", header="t_s,x_mps2,y_mps2,z_mps2", comments="")
    (d / "meta.toml").write_text('device = "shaker"\n')
    s = detect_steps(io.read(d))
    assert np.all(np.diff(s["t_s"]) >= 0.3 - 1e-9)
    assert s["stats"]["merged_too_fast"] > 0


def test_shuffles_at_a_turning_point_are_not_steps(tmp_path: Path) -> None:
    # 20 steps out, a 30 s stand with three isolated shuffles, 20 steps back: the shuffles are dropped and
    # counted, and dr does not move during the stand (pdr.min_bout_steps = 2); with 1 they are steps again.
    out_t, back_t = regular(2.0, 0.55, 20), regular(45.0, 0.55, 20)
    shuffles = np.array([20.0, 27.0, 34.0])
    st = np.concatenate([out_t, shuffles, back_t])
    headings = np.concatenate([np.zeros(20), np.full(3, np.pi), np.full(20, np.pi)])
    d = synth_walk(tmp_path, "stand", st, np.full(st.size, 0.7), headings, 60.0, truth_every=5, seed=3)
    rec = io.read(d)
    s = detect_steps(rec)
    assert len(s["t_s"]) == 40, s["stats"]
    assert (s["stats"]["short_bouts"], s["stats"]["short_bout_steps"]) == (3, 3)
    assert np.all(np.min(np.abs(s["t_s"][:, None] - shuffles[None, :]), axis=0) > 0.5)
    out = pdr(rec)
    tr = out["trajectory"]
    during = (np.asarray(tr["t_s"]) > out_t[-1] + 0.5) & (np.asarray(tr["t_s"]) < back_t[0] - 0.5)
    assert not during.any(), "no epoch (step) while standing"
    assert any("3 steps in 3 bouts shorter than pdr.min_bout_steps" in n for n in tr["notes"]), tr["notes"]
    every = indoornav.Config.from_toml("[pdr]\nmin_bout_steps = 1\n")
    assert len(detect_steps(rec, every)["t_s"]) == 43
