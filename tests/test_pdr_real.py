"""PDR on the real recordings: step counts against the truth path length, the per-device step-length fit
(leave one walk out), as regression figures. The shipped sample in data/ is always there; the full shared
datasets run when ../shared/data is present."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from indoornav import io
from indoornav.pdr import fit_step_model, loo_distance_error, step_length_survey

IPIN = "ipin2023-floor0"
ILC = "ilc2020-site2-F2"


def _read(root: Path, name: str) -> list:
    return io.read_many(root / name)


@pytest.fixture(scope="module")
def shared_recs(shared_data: Path) -> dict[str, list]:
    return {IPIN: _read(shared_data, IPIN), ILC: _read(shared_data, ILC)}


def test_step_lengths_implied_by_truth_are_human(shared_recs: dict[str, list]) -> None:
    # Measured (docs/algorithms/pdr.md): per-device medians 0.56 (SM-A520F), 0.56 (SM-G930F), 0.69 (OPPO)
    # m per step; two ILC walks are flagged (their truth polylines are much shorter than the steps walked).
    for name, recs in shared_recs.items():
        s = step_length_survey(recs)
        assert len(s["walks"]) == len(recs)
        for dev, v in s["per_device"].items():
            assert 0.5 <= v["median_m"] <= 0.75, (name, dev, v)
            assert v["iqr_m"] < 0.12, (name, dev, v)
        flagged = [w["walk"] for w in s["walks"] if not w["plausible"]]
        assert len(flagged) <= (0 if name == IPIN else 3), flagged


def test_loo_step_length_fit_distance_error(shared_recs: dict[str, list]) -> None:
    # Regression figures of the per-device linear fit (2-7), leave one walk out: per-segment |error| as a
    # share of the distance. Measured: 6.4 % (SM-A520F), 5.6 % (SM-G930F), 12.8 % (OPPO, short 2-12 m
    # segments between hand-clicked waypoints).
    limits = {"samsung SM-A520F": 8.0, "samsung SM-G930F": 7.5, "OPPO PBCM10": 14.5}
    for recs in shared_recs.values():
        loo = loo_distance_error(recs, law="linear")
        for dev, v in loo["per_device"].items():
            assert v["abs_percent"] < limits[dev], (dev, v)
            assert v["total_abs_percent_median"] < 7.0, (dev, v)


def test_step_model_on_the_shipped_sample(sample_data: Path) -> None:
    recs = io.read_many(sample_data / ILC)
    model = fit_step_model(recs, law="linear")
    assert model.device == "OPPO PBCM10"
    fit = model.fit
    assert fit is not None and fit["walks_count"] >= 15 and fit["residual_percent"] < 15.0, fit
    # A sensible length at a typical gait (1.9 Hz, the sample's median variance).
    sl = model.lengths_m([1.9], [np.median([1.0])], [3.0])[0]
    assert 0.5 < sl < 0.9


def test_turn_term_shortens_turning_steps_and_helps_the_loo_fit(shared_recs: dict[str, list]) -> None:
    # The turn term d |dpsi| (pdr.turn_cap_rad = 1): fitted d is negative on every phone (measured -0.46,
    # -0.39, -0.60 m/rad), and the leave-one-walk-out walk-length error on IPIN falls from 5.3 / 3.7 % (plain
    # 2-7, turn_cap_rad = 0) to 1.9 / 2.9 % (median, SM-A520F / SM-G930F); OPPO 4.9 to 4.6 %.
    from indoornav import Config
    from indoornav.pdr import fit_step_models

    plain = Config.from_toml("[pdr]\nturn_cap_rad = 0.0\n")
    for name, recs in shared_recs.items():
        for dev, m in fit_step_models(recs).items():
            assert -1.0 < m.params["d_m_per_rad"] < -0.2, (dev, m.params)
        for dev, m in fit_step_models(recs, config=plain).items():
            assert m.params["d_m_per_rad"] == 0.0, (dev, m.params)
    with_turn = loo_distance_error(shared_recs[IPIN], law="linear")["per_device"]
    without = loo_distance_error(shared_recs[IPIN], plain, law="linear")["per_device"]
    for dev in with_turn:
        assert with_turn[dev]["total_abs_percent_median"] < 3.5, (dev, with_turn[dev])
        assert with_turn[dev]["total_abs_percent_median"] < without[dev]["total_abs_percent_median"], dev
        assert with_turn[dev]["abs_percent"] < without[dev]["abs_percent"], dev
