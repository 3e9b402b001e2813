"""Scoring and statistics against hand-computed cases and the thesis's published tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from indoornav.evaluate import (
    cdf,
    check_fixes,
    error_stats,
    fix_summary,
    general_row,
    interpolate_positions,
    percentile,
    rms_over_groups,
    score,
    stats,
)
from indoornav.evaluate.scoring import CHI2_2DOF_MEDIAN
from indoornav.trajectory import Trajectory


def traj(t, x, y, floor=None, **fixes) -> Trajectory:
    t = np.asarray(t, dtype=float)
    n = t.size
    return Trajectory(
        strategy="hand",
        t_s=t,
        x_m=np.asarray(x, dtype=float),
        y_m=np.asarray(y, dtype=float),
        floor=np.asarray(floor if floor is not None else [0] * n, dtype=np.int32),
        heading_rad=np.zeros(n),
        cov_xy_m2=np.tile(np.eye(2), (n, 1, 1)),
        **fixes,
    )


# --- interpolation -----------------------------------------------------------------------------------------


def test_estimate_is_interpolated_linearly_to_the_truth_times():
    # Estimate moves east 2 m/s from t=0 to t=10; truth at t=2.5 and 7.25 sits 3 m north of the track.
    tr = traj([0, 5, 10], [0, 10, 20], [0, 0, 0])
    s = score(tr, [2.5, 7.25], [[5.0, 3.0], [14.5, 3.0]], [0, 0])
    np.testing.assert_allclose(s.est_xy_m, [[5.0, 0.0], [14.5, 0.0]])
    np.testing.assert_allclose(s.errors, [3.0, 3.0])


def test_interpolation_between_unequal_epochs_by_hand():
    # Between (t=1, x=2, y=4) and (t=4, x=8, y=-2) at t=2: a third of the way: (4, 2). Truth (1, 6): error 5.
    s = score(traj([1, 4], [2, 8], [4, -2]), [2.0], [[1.0, 6.0]], [0])
    np.testing.assert_allclose(s.est_xy_m[0], [4.0, 2.0])
    assert s.errors[0] == pytest.approx(5.0)


def test_truth_before_the_first_epoch_is_not_covered_and_the_last_estimate_holds():
    tr = traj([10, 20], [0, 10], [0, 0])
    s = score(tr, [5, 10, 15, 20, 25], np.zeros((5, 2)), [0] * 5)
    assert s.covered.tolist() == [False, True, True, True, True]
    assert s.n_truth == 5 and s.errors.size == 4
    st = s.stats()
    assert st["n"] == 4 and st["coverage"] == pytest.approx(0.8)
    # at t=25, after the last epoch, the estimate is still (10, 0)
    np.testing.assert_allclose(s.errors, [0.0, 5.0, 10.0, 10.0])
    np.testing.assert_allclose(s.est_xy_m[4], [10.0, 0.0])
    assert math.isnan(s.error_m[0])


def test_interpolation_without_hold_covers_only_the_span():
    x, _, inside = interpolate_positions(np.array([10.0, 20.0]), np.array([0.0, 10.0]), np.zeros(2), [5, 15, 25])
    assert inside.tolist() == [False, True, False]
    assert math.isnan(x[0]) and x[1] == 5.0 and math.isnan(x[2])


def test_equal_epoch_times_use_the_last_estimate():
    # Two epochs at t=5 (before and after a fix): the later one (x=9) counts.
    x, y, inside = interpolate_positions(np.array([0, 5, 5, 10.0]), np.array([0, 5, 9, 14.0]), np.zeros(4), [5, 7.5])
    assert inside.all()
    np.testing.assert_allclose(x, [9.0, 11.5])


def test_empty_trajectory_covers_nothing_and_gives_no_statistic():
    s = score(traj([], [], []), [1.0, 2.0], [[0, 0], [1, 1]], [0, 0])
    st = s.stats()
    assert st["n"] == 0 and st["coverage"] == 0.0
    assert all(st[k] is None for k in ("mean_m", "rms_m", "p75_m", "max_m"))
    assert st["floor_hit"] is None and st["ipin_score_m"] is None


def test_unsorted_truth_is_scored_in_time_order():
    tr = traj([0, 10], [0, 10], [0, 0])
    s = score(tr, [8.0, 2.0], [[8.0, 1.0], [2.0, 2.0]], [0, 0])
    np.testing.assert_allclose(s.truth_t_s, [2.0, 8.0])
    np.testing.assert_allclose(s.errors, [2.0, 1.0])


def test_floor_hit_uses_the_nearest_epoch():
    # Floors 0 until t=4, then 1; truth at t=1 (floor 0), t=4.6 (nearest epoch t=5: floor 1), t=9 (floor 0: miss).
    tr = traj([0, 4, 5, 10], [0, 0, 0, 0], [0, 0, 0, 0], floor=[0, 0, 1, 1])
    s = score(tr, [1.0, 4.6, 9.0], np.zeros((3, 2)), [0, 1, 0])
    assert s.floor_hit.tolist() == [True, True, False]
    assert s.floor_hit_share == pytest.approx(2 / 3)


def test_ipin_score_adds_15_m_per_floor_of_difference_then_takes_p75():
    # Estimate at the truth positions' x + 1 m; floors right, one off, two off (floor 2 against truth 0).
    tr = traj([0, 10], [1, 1], [0, 0], floor=[0, 2])
    s = score(tr, [1.0, 5.0, 9.0, 9.5], np.zeros((4, 2)), [0, 1, 0, 2])
    # Nearest epochs: t=0 (floor 0), t=5 -> tie goes to the earlier (floor 0), t=9 and 9.5 -> floor 2.
    assert s.floor_miss.tolist() == [0, -1, 2, 0]
    np.testing.assert_allclose(s.ipin_errors, [1.0, 16.0, 31.0, 1.0])
    # p75 of [1, 1, 16, 31] with rank h = 2.25: 16 + 0.25 * 15.
    assert s.stats()["ipin_score_m"] == pytest.approx(19.75)
    assert s.stats()["floor_hit"] == pytest.approx(0.5)


# --- statistics --------------------------------------------------------------------------------------------


def test_percentiles_by_linear_interpolation_hand_cases():
    # rank h = (n - 1) q / 100 between order statistics.
    assert percentile([1, 2, 3, 4], 50) == pytest.approx(2.5)  # h = 1.5
    assert percentile([0, 10], 75) == pytest.approx(7.5)  # h = 0.75
    assert percentile([4, 1, 3, 2, 5], 80) == pytest.approx(4.2)  # sorted 1..5, h = 3.2
    assert percentile([7.0], 95) == 7.0
    # 0..100 in steps of 1: percentile q is q itself.
    assert percentile(np.arange(101), 75) == pytest.approx(75.0)
    with pytest.raises(ValueError):
        percentile([], 50)


def test_error_stats_hand_case():
    e = np.array([3.0, 4.0, 0.0, 5.0, 8.0])
    s = error_stats(e)
    assert s["n"] == 5
    assert s["mean_m"] == pytest.approx(4.0)
    assert s["rms_m"] == pytest.approx(math.sqrt((9 + 16 + 0 + 25 + 64) / 5))
    # sorted [0, 3, 4, 5, 8]: p50 h=2 -> 4; p75 h=3 -> 5; p80 h=3.2 -> 5.6; p95 h=3.8 -> 7.4
    assert s["p50_m"] == pytest.approx(4.0)
    assert s["p75_m"] == pytest.approx(5.0)
    assert s["p80_m"] == pytest.approx(5.6)
    assert s["p95_m"] == pytest.approx(7.4)
    assert s["max_m"] == 8.0


def test_stats_coverage_and_non_finite_errors():
    assert stats(np.array([1.0, 2.0]), 4)["coverage"] == 0.5
    assert stats(np.zeros(0), 0)["coverage"] == 0.0
    with pytest.raises(ValueError):
        error_stats(np.array([1.0, np.nan]))


def test_cdf_is_the_empirical_step_function():
    x, p = cdf(np.array([3.0, 1.0, 2.0, 2.0]))
    np.testing.assert_allclose(x, [1, 2, 2, 3])
    np.testing.assert_allclose(p, [0.25, 0.5, 0.75, 1.0])


def test_general_row_reproduces_thesis_table_4_1():
    # Table 4-1 (RMS at E, per motion mode): the "General" row is the RMS of the column.
    columns = {
        "DR": ([11.4, 12.2, 17.2, 24.4], 17.1),
        "MM1": ([20.9, 25.4, 13.7, 18.2], 20.0),
        "MM2": ([5.8, 7.5, 5.7, 7.7], 6.7),
        "DR/MM1": ([8.1, 6.5, 7.4, 10.2], 8.2),
        "DR/MM2": ([2.9, 4.4, 3.4, 5.8], 4.3),
        "DR/MM3": ([3.4, 6.0, 3.6, 4.9], 4.6),
    }
    for name, (values, general) in columns.items():
        assert round(rms_over_groups(values), 1) == pytest.approx(general), name


def test_general_row_reproduces_thesis_table_5_2_column_a():
    # Table 5-2, column A (DR): mean, RMS and 80 % per motion, general row 13.8 / 17.1 / 19.9.
    groups = {
        "handheld": {"n": 1, "mean_m": 10.1, "rms_m": 11.4, "p80_m": 14.8},
        "phoning": {"n": 1, "mean_m": 10.6, "rms_m": 12.2, "p80_m": 16.3},
        "dangling": {"n": 1, "mean_m": 15.0, "rms_m": 17.2, "p80_m": 22.9},
        "pocket": {"n": 1, "mean_m": 18.0, "rms_m": 24.4, "p80_m": 24.1},
    }
    g = general_row(groups)
    assert round(g["mean_m"], 1) == 13.8
    assert round(g["rms_m"], 1) == 17.1
    assert round(g["p80_m"], 1) == 19.9
    assert g["p75_m"] is None  # no group has it
    assert g["groups"] == ["handheld", "phoning", "dangling", "pocket"]


def test_general_row_skips_groups_without_data():
    g = general_row({"a": {"n": 2, "mean_m": 3.0}, "b": {"n": 0, "mean_m": None}, "c": {"n": 1, "mean_m": 4.0}})
    assert g["mean_m"] == pytest.approx(math.sqrt((9 + 16) / 2))
    assert g["groups"] == ["a", "c"]


# --- fixes -------------------------------------------------------------------------------------------------


def test_fix_share_compares_with_truth_interpolated_at_the_fix_time():
    # Truth walks east 1 m/s from (0, 0) at t=0 to (20, 0) at t=20.
    truth_t, truth_xy = [0.0, 20.0], [[0.0, 0.0], [20.0, 0.0]]
    fixes = dict(
        fix_t_s=np.array([5.0, 10.0, 15.0, 30.0]),
        fix_source=["wifi", "wifi", "mm", "wifi"],
        fix_x_m=np.array([5.0, 10.0, 15.0, 0.0]),
        fix_y_m=np.array([9.0, 11.0, 0.0, 0.0]),  # 9 m off, 11 m off, exact, outside truth span
        fix_sigma_m=np.full(4, 10.0),
        fix_used=np.array([True, False, True, False]),
        fix_reason=["used", "innovation_above_gate", "used", "innovation_above_gate"],
        fix_innovation_m=np.zeros(4),
        fix_cost=np.full(4, np.nan),
    )
    tr = traj([0, 30], [0, 0], [0, 0], **fixes)
    c = check_fixes(tr, truth_t, truth_xy)
    np.testing.assert_allclose(c.truth_distance_m[:3], [9.0, 11.0, 0.0])
    assert math.isnan(c.truth_distance_m[3])
    s = fix_summary([c, c])
    assert s["wifi"] == {
        "n": 6,
        "used": 2,
        "rejected": 4,
        "share_over_10m": pytest.approx(0.5),  # of the 4 compared wifi fixes, 2 are 11 m off
        "compared": 4,
        "used_compared": 2,  # the used one 9 m off, twice
        "used_over_10m": 0,
        "rejected_by": {"innovation_above_gate": 4},
    }
    assert s["mm"]["share_over_10m"] == 0.0 and s["mm"]["used"] == 2


def test_fix_summary_without_fixes_is_empty():
    assert fix_summary([]) == {}


# --- honesty of the covariance and convergence ----------------------------------------------------------------


def test_within_95_ellipse_by_mahalanobis_distance_hand_cases():
    # Covariance diag(4, 1) m^2: an error of (4.8, 0) m gives d^2 = 5.76 (inside), (0, 2.5) m gives 6.25
    # (outside), (3, 1.5) m gives 2.25 + 2.25 = 4.5 (inside).
    t = np.array([0.0, 10.0])
    tr = traj(t, [0.0, 0.0], [0.0, 0.0])
    tr.cov_xy_m2 = np.tile(np.diag([4.0, 1.0]), (2, 1, 1))
    s = score(tr, [1.0, 2.0, 3.0], [[4.8, 0.0], [0.0, 2.5], [3.0, 1.5]])
    assert list(s.in_ellipse_95) == [True, False, True]
    assert s.stats()["within_95_ellipse"] == pytest.approx(2 / 3)


def test_within_95_ellipse_of_a_gaussian_cloud_is_near_0_95():
    rng = np.random.default_rng(20261220)
    cov = np.array([[9.0, 2.0], [2.0, 1.0]])
    n = 4000
    err = rng.multivariate_normal([0.0, 0.0], cov, size=n)
    t = np.arange(n, dtype=float)
    tr = traj(t, np.zeros(n), np.zeros(n))
    tr.cov_xy_m2 = np.tile(cov, (n, 1, 1))
    share = score(tr, t, err).stats()["within_95_ellipse"]
    assert 0.94 < share < 0.96


def test_median_nees_by_hand_and_of_gaussian_clouds():
    # The hand cases above: d^2 = 5.76, 6.25, 4.5, so the median NEES is 5.76.
    t = np.array([0.0, 10.0])
    tr = traj(t, [0.0, 0.0], [0.0, 0.0])
    tr.cov_xy_m2 = np.tile(np.diag([4.0, 1.0]), (2, 1, 1))
    s = score(tr, [1.0, 2.0, 3.0], [[4.8, 0.0], [0.0, 2.5], [3.0, 1.5]])
    assert list(s.nees) == pytest.approx([5.76, 6.25, 4.5])
    assert s.stats()["median_nees"] == pytest.approx(5.76)
    # Errors drawn from the reported covariance: the median NEES is the chi-square median, 2 ln 2. A
    # covariance reported four times too large (sigma twice too large) gives a quarter of it, while the
    # share inside the 95 % ellipse sits near 1 and cannot tell how wide it is.
    rng = np.random.default_rng(7)
    cov = np.array([[4.0, -1.0], [-1.0, 2.0]])
    n = 4000
    err = rng.multivariate_normal([0.0, 0.0], cov, size=n)
    t = np.arange(n, dtype=float)
    honest = traj(t, np.zeros(n), np.zeros(n))
    honest.cov_xy_m2 = np.tile(cov, (n, 1, 1))
    assert score(honest, t, err).stats()["median_nees"] == pytest.approx(CHI2_2DOF_MEDIAN, rel=0.05)
    wide = traj(t, np.zeros(n), np.zeros(n))
    wide.cov_xy_m2 = np.tile(4.0 * cov, (n, 1, 1))
    st = score(wide, t, err).stats()
    assert st["median_nees"] == pytest.approx(CHI2_2DOF_MEDIAN / 4.0, rel=0.05)
    assert st["within_95_ellipse"] > 0.999


def test_median_nees_skips_points_without_a_usable_covariance():
    tr = traj([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    tr.cov_xy_m2 = np.zeros((2, 2, 2))
    s = score(tr, [0.5, 5.0], [[1.0, 0.0], [0.0, 1.0]])
    assert np.all(np.isnan(s.nees)) and s.stats()["median_nees"] is None
    # Before the first epoch a point is not covered and has no NEES either.
    tr.cov_xy_m2 = np.tile(np.eye(2), (2, 1, 1))
    s = score(tr, [-1.0, 0.5], [[0.0, 0.0], [1.0, 1.0]])
    assert np.isnan(s.nees[0]) and s.nees[1] == pytest.approx(2.0)
    assert s.stats()["median_nees"] == pytest.approx(2.0)


def test_a_singular_covariance_counts_as_outside():
    tr = traj([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    tr.cov_xy_m2 = np.zeros((2, 2, 2))
    s = score(tr, [0.5], [[0.0, 0.0]])
    assert s.covered[0] and not s.in_ellipse_95[0]


def test_settled_time_and_first_estimate():
    tr = traj([2.0, 60.0], [0.0, 0.0], [0.0, 0.0])
    truth_t = [0.0, 5.0, 15.0, 25.0, 35.0]
    # Errors 8 (not covered: before the first epoch), 8, 6, 3, 1 m.
    s = score(tr, truth_t, [[8.0, 0.0], [8.0, 0.0], [6.0, 0.0], [3.0, 0.0], [1.0, 0.0]])
    st = s.stats()
    assert st["first_estimate_s"] == 2.0
    assert st["settled_after_s"] == 25.0
    assert s.stays_under_after(10.0) is False
    assert s.stays_under_after(20.0) is True
    assert s.stays_under_after(40.0) is None
    # A walk whose last error is large never settles.
    late = score(tr, [10.0, 20.0], [[1.0, 0.0], [7.0, 0.0]])
    assert late.settled_after_s() is None
