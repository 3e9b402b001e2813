"""Error statistics: n, mean, RMS, p50, p75, p80, p95, max, the empirical CDF, and the thesis's "general" row.

Percentiles use linear interpolation between order statistics (numpy's default ``method="linear"``, type 7 of
Hyndman and Fan): for n sorted errors e_0 <= ... <= e_{n-1}, the q-th percentile sits at rank
h = (n - 1) q / 100 and is e_floor(h) + (h - floor(h)) (e_floor(h)+1 - e_floor(h)). So p50 of [1, 2, 3, 4] is 2.5
and p75 of [0, 10] is 7.5. The CDF is the empirical step function F(e_(i)) = (i + 1) / n.

The "general" row (thesis table 3-5 footnote, tables 4-1, 5-2, 5-3) is, for each statistic, the RMS of that
statistic over the groups (the thesis's motion modes; our devices): sqrt(mean_g(v_g^2)).
"""

from __future__ import annotations

from typing import Iterable, Mapping, Optional

import numpy as np

PERCENTILES = (50, 75, 80, 95)
METRIC_KEYS = ("mean_m", "rms_m", "p50_m", "p75_m", "p80_m", "p95_m", "max_m")
STAT_KEYS = ("n", "coverage") + METRIC_KEYS


def percentile(values: np.ndarray, q: float) -> float:
    """The q-th percentile (0..100) by linear interpolation between order statistics; needs a non-empty input."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise ValueError("percentile of an empty set")
    return float(np.percentile(v, q, method="linear"))


def error_stats(errors_m: np.ndarray) -> dict[str, Optional[float]]:
    """n and the metric keys of a set of (finite) errors; metrics are None when there is no error."""
    e = np.asarray(errors_m, dtype=float)
    out: dict[str, Optional[float]] = {"n": int(e.size)}
    if e.size == 0:
        out.update({k: None for k in METRIC_KEYS})
        return out
    if not np.all(np.isfinite(e)):
        raise ValueError("errors must be finite")
    ps = np.percentile(e, PERCENTILES, method="linear")
    out["mean_m"] = float(np.mean(e))
    out["rms_m"] = float(np.sqrt(np.mean(e * e)))
    for q, p in zip(PERCENTILES, ps):
        out[f"p{q}_m"] = float(p)
    out["max_m"] = float(np.max(e))
    return out


def stats(errors_m: np.ndarray, n_truth: int) -> dict[str, Optional[float]]:
    """:func:`error_stats` plus ``coverage``: scored truth points / all truth points (0 when there are none)."""
    out = error_stats(errors_m)
    out["coverage"] = float(out["n"]) / n_truth if n_truth > 0 else 0.0
    return {k: out[k] for k in STAT_KEYS}


def cdf(errors_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The empirical CDF: sorted errors and the fraction of errors at or below each."""
    e = np.sort(np.asarray(errors_m, dtype=float))
    return e, np.arange(1, e.size + 1, dtype=float) / max(e.size, 1)


def rms_over_groups(values: Iterable[Optional[float]]) -> Optional[float]:
    """sqrt(mean(v^2)) over the values that exist; None when none does."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return None
    return float(np.sqrt(np.mean(v * v)))


def general_row(groups: Mapping[str, Mapping[str, Optional[float]]]) -> dict[str, object]:
    """The thesis's "general" row: each metric as the RMS of its per-group values (groups without data are
    left out), with the groups it was computed over."""
    used = [g for g, s in groups.items() if s.get("n")]
    out: dict[str, object] = {k: rms_over_groups(groups[g].get(k) for g in used) for k in METRIC_KEYS}
    out["groups"] = used
    return out
