"""The position-tracking filter from Python: invariants under arbitrary step and fix sequences (hypothesis),
growth between fixes and shrinkage at fixes, and gating of a fix far outside the covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import indoornav
from indoornav.pdr import PositionFilter

REASONS = {"used", "invalid_fix", "innovation_above_gate", "nis_above_gate", "singular_innovation"}


def assert_spd(f: PositionFilter) -> None:
    p = np.array(f.covariance)
    assert np.all(np.isfinite(p))
    assert np.allclose(p, p.T, rtol=0, atol=1e-9 * (1 + np.abs(p).max()))
    assert np.all(np.linalg.eigvalsh(p) > 0)


events = st.lists(
    st.one_of(
        st.tuples(st.just("step"), st.floats(0.0, 1.5), st.floats(-math.pi, math.pi)),
        st.tuples(
            st.just("fix"),
            st.floats(-200, 200),
            st.floats(-200, 200),
            st.floats(0.1, 50.0),
            st.sampled_from([(math.inf, math.inf), (15.0, math.inf), (math.inf, 13.8), (15.0, 13.8)]),
            st.booleans(),
        ),
    ),
    min_size=1,
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(events)
def test_covariance_stays_symmetric_positive_definite(evs: list) -> None:
    f = PositionFilter(0.0, 0.0, 0.0, 0.0)
    t = 0.0
    for ev in evs:
        if ev[0] == "step":
            t += 0.5
            f.predict_step(t, ev[1], ev[2])
        else:
            _, x, y, sigma, (max_m, max_nis), adaptive = ev
            out = f.update_position(
                t, x, y, sigma_m=sigma, source="wifi", max_innovation_m=max_m, max_nis=max_nis, adaptive=adaptive
            )
            assert out["reason"] in REASONS
            assert out["used"] == (out["reason"] == "used")
            assert math.isfinite(out["innovation_m"]) and out["nis"] >= 0
        assert all(math.isfinite(v) for v in (*f.position_m, f.heading_rad, f.step_scale))
        assert -math.pi < f.heading_rad <= math.pi
        assert_spd(f)


def test_covariance_grows_between_fixes_and_shrinks_at_fixes() -> None:
    f = PositionFilter(0.0, 5.0, 5.0, 0.5)
    trace = np.trace(f.cov_xy_m2)
    t = 0.0
    for _ in range(4):
        for _ in range(15):
            t += 0.5
            f.predict_step(t, 0.7, 0.05)
            assert np.trace(f.cov_xy_m2) > trace
            trace = np.trace(f.cov_xy_m2)
        x, y = f.position_m
        out = f.update_position(t, x + 1.0, y, sigma_m=3.0, source="wifi")
        assert out["used"] and abs(out["innovation_e_m"] - 1.0) < 1e-9
        assert np.trace(f.cov_xy_m2) < trace
        trace = np.trace(f.cov_xy_m2)


def test_a_fix_far_outside_the_covariance_is_reported() -> None:
    f = PositionFilter(0.0, 0.0, 0.0, 0.0)
    for k in range(10):
        f.predict_step(0.5 * (k + 1), 0.7, 0.0)
    before = f.position_m
    out = f.update_position(5.0, 40.0, 7.0, sigma_m=2.0, source="mm", max_innovation_m=15.0)
    assert not out["used"] and out["reason"] == "innovation_above_gate"
    assert out["innovation_m"] == pytest.approx(40.0, abs=1e-6) and out["nis"] > 100
    assert f.position_m == before
    out = f.update_position(5.0, 8.0, 7.0, sigma_m=0.3, source="mm", max_nis=13.8)
    assert out["reason"] == "nis_above_gate" and f.position_m == before
    # Without a gate (the default) the filter takes it, and the outcome still shows how unlikely it was.
    out = f.update_position(5.0, 8.0, 7.0, sigma_m=0.3, source="mm")
    assert out["used"] and out["nis"] > 13.8 and f.position_m != before


def test_bad_inputs_are_clear_errors() -> None:
    f = PositionFilter(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(indoornav.InputError):
        f.predict_step(1.0, float("nan"), 0.0)
    with pytest.raises(indoornav.InputError):
        f.predict_step(1.0, -1.0, 0.0)
    with pytest.raises(indoornav.InputError):
        f.update_position(0.0, 1.0, 1.0, source="gps", sigma_m=1.0)
    with pytest.raises(indoornav.InputError):
        f.update_position(0.0, 1.0, 1.0)
    out = f.update_position(0.0, 1.0, 1.0, cov_m2=[[1.0, 3.0], [3.0, 1.0]])
    assert out["reason"] == "invalid_fix" and not out["used"]
    with pytest.raises(indoornav.InputError):
        PositionFilter(0.0, float("inf"), 0.0, 0.0)
    assert f.steps == 0
