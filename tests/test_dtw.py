"""DTW of the engine against a plain numpy reference and against dtaidistance (C implementation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from indoornav import InputError
from indoornav.magnetic import dtw_cost, dtw_cost_many


def reference(a: np.ndarray, b: np.ndarray, band: int | None = None) -> float:
    """Full-matrix DTW (4-7, 4-8 / 5-16) written the obvious way; the band as documented: row i keeps the
    columns within `band` of i (m-1)/(n-1), widened so consecutive rows stay connected."""
    a = a.reshape(len(a), -1)
    b = b.reshape(len(b), -1)
    n, m = len(a), len(b)
    lo = np.zeros(n, dtype=int)
    hi = np.full(n, m - 1)
    if band is not None and n > 1:
        c = np.arange(n) * (m - 1) / (n - 1)
        lo = np.maximum(np.floor(c).astype(int) - band, 0)
        hi = np.minimum(np.ceil(c).astype(int) + band, m - 1)
        hi[-1] = m - 1
        for i in range(n - 1):
            hi[i] = max(hi[i], lo[i + 1] - 1)
    d = np.full((n + 1, m + 1), np.inf)
    d[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(lo[i - 1] + 1, hi[i - 1] + 2):
            cost = float(np.sum((a[i - 1] - b[j - 1]) ** 2))
            d[i, j] = cost + min(d[i - 1, j], d[i, j - 1], d[i - 1, j - 1])
    return float(d[n, m])


def profiles(rng: np.random.Generator, n: int, dim: int = 1) -> np.ndarray:
    """Smooth random sequences like magnetic profiles (a random walk, then a moving average)."""
    x = np.cumsum(rng.normal(size=(n + 6, dim)), axis=0)
    k = np.ones(7) / 7
    return np.stack([np.convolve(x[:, j], k, mode="valid") for j in range(dim)], axis=1)[:n].squeeze()


def test_matches_the_reference_with_and_without_band():
    rng = np.random.default_rng(1)
    for n, m, dim, band in [(30, 30, 1, None), (25, 33, 1, 3), (40, 31, 3, 4), (12, 40, 2, 0), (1, 9, 3, None), (20, 20, 3, 2)]:
        a = profiles(rng, n, dim)
        b = profiles(rng, m, dim)
        a = a.reshape(n, -1) if dim > 1 else a.reshape(n)
        b = b.reshape(m, -1) if dim > 1 else b.reshape(m)
        want = reference(np.asarray(a), np.asarray(b), band)
        assert dtw_cost(a, b, band=band) == pytest.approx(want, rel=1e-12, abs=1e-12), (n, m, dim, band)


def test_equals_dtaidistance_on_the_same_profiles():
    dtw = pytest.importorskip("dtaidistance.dtw")
    dtw_ndim = pytest.importorskip("dtaidistance.dtw_ndim")
    rng = np.random.default_rng(2)
    for _ in range(20):
        n, m = rng.integers(20, 120, size=2)
        a, b = profiles(rng, int(n)), profiles(rng, int(m))
        # dtaidistance returns sqrt of the accumulated squared cost; its C and Python paths agree.
        assert dtw_cost(a, b) == pytest.approx(dtw.distance_fast(a, b) ** 2, rel=1e-10)
        assert dtw_cost(a, b) == pytest.approx(dtw.distance(a, b, use_c=False) ** 2, rel=1e-10)
        # Banded: for equal lengths our |i - j| <= band is dtaidistance's window = band + 1. (For unequal
        # lengths dtaidistance widens its window around two diagonals instead of following the rescaled one,
        # so banded costs are compared on equal lengths only.)
        c = profiles(rng, int(n))
        for band in (0, 2, 7):
            # use_pruning=False: its default Euclidean upper bound can round below the exact cost with window=1
            # (the diagonal alone, cost == Euclidean) and then returns inf.
            want = dtw.distance_fast(a, c, window=band + 1, use_pruning=False) ** 2
            assert dtw_cost(a, c, band=band) == pytest.approx(want, rel=1e-10)
        # MD-DTW (5-16) on three features.
        a3, b3 = profiles(rng, int(n), 3), profiles(rng, int(m), 3)
        assert dtw_cost(a3, b3) == pytest.approx(dtw_ndim.distance_fast(a3, b3) ** 2, rel=1e-10)
        c3 = profiles(rng, int(n), 3)
        assert dtw_cost(a3, c3, band=5) == pytest.approx(dtw_ndim.distance_fast(a3, c3, window=6) ** 2, rel=1e-10)


def test_batch_equals_pairs_and_abandoning_gives_inf():
    rng = np.random.default_rng(3)
    q = profiles(rng, 50, 3)
    cands = [profiles(rng, int(k), 3) for k in rng.integers(40, 60, size=25)]
    many = dtw_cost_many(q, cands, band=6)
    assert many.shape == (25,)
    for c, v in zip(cands, many):
        assert v == pytest.approx(dtw_cost(q, c, band=6), rel=1e-12)
    assert math.isinf(dtw_cost(q, q + 50.0, abandon_above=1.0))
    assert dtw_cost(q, q) == 0.0


def test_bad_input_is_a_typed_error():
    with pytest.raises(InputError, match="not finite"):
        dtw_cost(np.array([1.0, np.nan, 2.0]), np.array([1.0, 2.0]))
    with pytest.raises(InputError, match="dimensions differ"):
        dtw_cost(np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(InputError, match="empty"):
        dtw_cost(np.zeros(0), np.zeros(3))
    with pytest.raises(InputError):
        dtw_cost(np.zeros((2, 2, 2)), np.zeros(3))
    with pytest.raises(InputError, match="candidate 1"):
        dtw_cost_many(np.zeros((5, 3)), [np.zeros((4, 3)), np.zeros((4, 2))])
