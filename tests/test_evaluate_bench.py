"""Benchmarks of the scoring path (pytest-benchmark; measured, never asserted on time)."""

from __future__ import annotations

import numpy as np
import pytest

from indoornav.evaluate import check_fixes, error_stats, score
from indoornav.trajectory import Trajectory


def _long_walk(n_epochs: int, n_truth: int, n_fixes: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 3600, n_epochs))
    x, y = np.cumsum(rng.normal(0, 0.7, n_epochs)), np.cumsum(rng.normal(0, 0.7, n_epochs))
    tf = np.sort(rng.uniform(0, 3600, n_fixes))
    traj = Trajectory(
        "bench", t, x, y, np.zeros(n_epochs, dtype=np.int32), np.zeros(n_epochs), np.tile(np.eye(2), (n_epochs, 1, 1)),
        fix_t_s=tf, fix_source=["wifi"] * n_fixes, fix_x_m=rng.normal(0, 5, n_fixes), fix_y_m=rng.normal(0, 5, n_fixes),
        fix_sigma_m=np.full(n_fixes, 10.0), fix_used=np.ones(n_fixes, dtype=bool), fix_reason=["used"] * n_fixes,
        fix_innovation_m=np.zeros(n_fixes), fix_cost=np.zeros(n_fixes),
    )  # fmt: skip
    tt = np.sort(rng.uniform(0, 3600, n_truth))
    return traj, tt, np.column_stack([np.interp(tt, t, x), np.interp(tt, t, y)]) + 1.0


@pytest.mark.benchmark(max_time=0.3)
def test_bench_score_an_hour_long_walk(benchmark):
    # One hour at 2 steps/s, a truth point every 0.36 s: 7,200 epochs, 10,000 truth points, 1,800 fixes.
    traj, tt, txy = _long_walk(7200, 10_000, 1800)

    def run():
        s = score(traj, tt, txy, np.zeros(tt.size, dtype=np.int32))
        return s.stats(), check_fixes(traj, tt, txy)

    st, fixes = benchmark(run)
    assert st["n"] > 9000 and np.isfinite(st["rms_m"])
    assert np.isfinite(fixes.truth_distance_m).sum() > 1700


@pytest.mark.benchmark(max_time=0.3)
def test_bench_pooled_stats_of_a_million_errors(benchmark):
    e = np.abs(np.random.default_rng(1).normal(0, 3, 1_000_000))
    s = benchmark(error_stats, e)
    assert s["n"] == 1_000_000 and s["p50_m"] < s["p75_m"] < s["p80_m"] < s["p95_m"] < s["max_m"]
