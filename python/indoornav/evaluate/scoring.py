"""Scoring a trajectory against sparse ground truth.

The estimate is interpolated to each truth time, never the truth to the estimate (between truth points the true
path is unknown). Linear interpolation in time of east and north between the two estimate epochs around the
truth time. After the last epoch the last estimate holds (it is the strategy's current estimate until the
recording ends: PDR's last epoch is the last step, and walkers stop on the last waypoint, which on the ILC walks
comes 0.01-1.8 s after it); a truth time before the first epoch has no estimate yet and is *not covered*. Where
several epochs share one time the last one counts (the state after every update at that time). The floor of the
estimate at a truth time is the floor of the nearest epoch (floors are not interpolated; ties go to the earlier
epoch).

The one place truth is interpolated is the check of position fixes: each fix is compared with the truth
position linearly interpolated in time at the fix time (fixes outside the truth's time span are counted but not
compared), giving the share of fixes more than :data:`FAR_FIX_M` from the truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..trajectory import Trajectory
from .stats import stats

#: A fix further than this from the truth-interpolated position counts in ``share_over_10m``.
FAR_FIX_M = 10.0

#: Chi-square quantile of 2 degrees of freedom at 0.95: a truth point is inside the 95 % error ellipse of the
#: estimate when its squared Mahalanobis distance under the reported covariance is at most this.
CHI2_2DOF_95 = 5.991464547107979

#: Median of the chi-square law of 2 degrees of freedom (2 ln 2): the median NEES of an honest Gaussian
#: covariance. A median NEES well below it says the reported covariance is too wide (the share inside the 95 %
#: ellipse then sits at 1 and cannot say by how much); above it, too narrow.
CHI2_2DOF_MEDIAN = 2.0 * np.log(2.0)

#: The error under which a walk counts as settled (``settled_after_s``, ``settled_share``), m.
SETTLED_M = 5.0

#: The times after the start of a walk at which ``settled_share`` is reported, s.
SETTLED_AFTER_S = (10.0, 20.0, 30.0)


def _last_of_equal_times(t_s: np.ndarray) -> np.ndarray:
    """Mask keeping the last sample of every run of equal times (t_s non-decreasing)."""
    keep = np.ones(t_s.shape, dtype=bool)
    if t_s.size > 1:
        keep[:-1] = t_s[1:] != t_s[:-1]
    return keep


def interpolate_positions(
    t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, query_t_s: np.ndarray, hold_after: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions linearly interpolated in time at ``query_t_s``: (x, y, inside), NaN where not inside
    [t_s[0], t_s[-1]] (or, with ``hold_after``, before t_s[0]: later queries get the last position).
    ``t_s`` must be non-decreasing."""
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(query_t_s, dtype=float)
    x_out = np.full(q.shape, np.nan)
    y_out = np.full(q.shape, np.nan)
    if t.size == 0 or q.size == 0:
        return x_out, y_out, np.zeros(q.shape, dtype=bool)
    keep = _last_of_equal_times(t)
    t, x, y = t[keep], np.asarray(x_m, dtype=float)[keep], np.asarray(y_m, dtype=float)[keep]
    inside = (q >= t[0]) & ((q <= t[-1]) | hold_after)
    x_out[inside] = np.interp(q[inside], t, x)  # np.interp holds the end values beyond the last sample
    y_out[inside] = np.interp(q[inside], t, y)
    return x_out, y_out, inside


def nearest_values(t_s: np.ndarray, values: np.ndarray, query_t_s: np.ndarray) -> np.ndarray:
    """The value of the epoch nearest in time to each query (ties to the earlier); needs at least one epoch."""
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(query_t_s, dtype=float)
    v = np.asarray(values)
    hi = np.clip(np.searchsorted(t, q, side="left"), 0, t.size - 1)
    lo = np.clip(hi - 1, 0, t.size - 1)
    pick_hi = np.abs(t[hi] - q) < np.abs(q - t[lo])
    return np.where(pick_hi, v[hi], v[lo])


@dataclass
class WalkScore:
    """Errors of one trajectory at the truth points of one walk (arrays aligned with the truth points)."""

    truth_t_s: np.ndarray
    truth_xy_m: np.ndarray
    truth_floor: np.ndarray
    est_xy_m: np.ndarray  # (n, 2), NaN where not covered
    covered: np.ndarray  # (n,) bool
    error_m: np.ndarray  # (n,), NaN where not covered
    floor_hit: np.ndarray  # (n,) bool, False where not covered
    # Time of the trajectory's first epoch, s (None: no epoch).
    first_estimate_s: Optional[float] = None
    # (n,) int: floors between the estimate's floor and the truth's (0 where not covered).
    floor_miss: Optional[np.ndarray] = None
    # (n,) float: the normalised estimation error squared (squared Mahalanobis distance of the error under
    # the reported covariance), NaN where not covered or where the covariance is not positive definite.
    nees: Optional[np.ndarray] = None

    @property
    def in_ellipse_95(self) -> Optional[np.ndarray]:
        """(n,) bool: the truth point lies inside the 95 % ellipse of the estimate's covariance, from its NEES
        (False where not covered or where the covariance is not positive definite; None without NEES)."""
        if self.nees is None:
            return None
        with np.errstate(invalid="ignore"):
            return self.nees <= CHI2_2DOF_95  # NaN is outside

    @property
    def scored_nees(self) -> np.ndarray:
        """The finite NEES values of the covered truth points."""
        if self.nees is None:
            return np.zeros(0)
        v = self.nees[self.covered]
        return v[np.isfinite(v)]

    @property
    def within_95_ellipse_count(self) -> int:
        return 0 if self.in_ellipse_95 is None else int(np.count_nonzero(self.in_ellipse_95[self.covered]))

    def settled_after_s(self, threshold_m: float = SETTLED_M) -> Optional[float]:
        """The earliest truth time from which every scored error stays under ``threshold_m`` (None: the last
        scored error is not under it, or nothing is scored)."""
        t, e = self.truth_t_s[self.covered], self.error_m[self.covered]
        if e.size == 0 or not e[-1] < threshold_m:
            return None
        bad = np.flatnonzero(~(e < threshold_m))
        return float(t[0] if bad.size == 0 else t[bad[-1] + 1])

    def stays_under_after(self, after_s: float, threshold_m: float = SETTLED_M) -> Optional[bool]:
        """Whether every scored error at truth times from ``after_s`` on is under ``threshold_m`` (None: no
        scored point that late, the walk says nothing)."""
        late = self.covered & (self.truth_t_s >= after_s)
        if not np.any(late):
            return None
        return bool(np.all(self.error_m[late] < threshold_m))

    @property
    def n_truth(self) -> int:
        return int(self.truth_t_s.size)

    @property
    def errors(self) -> np.ndarray:
        """Errors at the covered truth points, in time order."""
        return self.error_m[self.covered]

    @property
    def floor_hit_share(self) -> Optional[float]:
        n = int(np.count_nonzero(self.covered))
        return float(np.count_nonzero(self.floor_hit[self.covered])) / n if n else None

    @property
    def ipin_errors(self) -> np.ndarray:
        """The IPIN competition's error at the covered truth points: the horizontal error plus
        ``IPIN_FLOOR_PENALTY_M`` per floor of difference."""
        miss = np.zeros(self.error_m.shape) if self.floor_miss is None else np.abs(self.floor_miss)
        return (self.error_m + IPIN_FLOOR_PENALTY_M * miss)[self.covered]

    def stats(self) -> dict[str, Any]:
        out = stats(self.errors, self.n_truth)
        out["floor_hit"] = self.floor_hit_share
        out["ipin_score_m"] = ipin_score_m(self.ipin_errors)
        n = int(np.count_nonzero(self.covered))
        out["within_95_ellipse"] = self.within_95_ellipse_count / n if n and self.in_ellipse_95 is not None else None
        out["median_nees"] = median_nees(self.scored_nees)
        out["first_estimate_s"] = self.first_estimate_s
        out["settled_after_s"] = self.settled_after_s()
        return out


# The IPIN competitions add this much to a point's error for every floor the estimate is off by.
IPIN_FLOOR_PENALTY_M = 15.0


def median_nees(nees: np.ndarray) -> Optional[float]:
    """Median of the NEES values (None: none); an honest covariance gives :data:`CHI2_2DOF_MEDIAN`."""
    v = np.asarray(nees, dtype=float)
    return float(np.median(v)) if v.size else None


def ipin_score_m(ipin_errors: np.ndarray) -> Optional[float]:
    """The IPIN competition score: p75 of the errors with the floor penalty (None: nothing scored). The
    percentile is the same linear interpolation as every other pNN here."""
    e = np.asarray(ipin_errors, dtype=float)
    return float(np.percentile(e, 75)) if e.size else None


def _sorted_truth(truth_t_s, truth_xy_m, truth_floor):
    t = np.asarray(truth_t_s, dtype=float).reshape(-1)
    xy = np.asarray(truth_xy_m, dtype=float).reshape(-1, 2)
    fl = np.asarray(truth_floor).reshape(-1)
    if fl.size != t.size:
        fl = np.zeros(t.shape, dtype=np.int32)
    if t.size > 1 and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t, xy, fl = t[order], xy[order], fl[order]
    return t, xy, fl


def score(traj: Trajectory, truth_t_s, truth_xy_m, truth_floor=None) -> WalkScore:
    """Scores ``traj`` at every truth point (see the module doc for the rules)."""
    t, xy, fl = _sorted_truth(truth_t_s, truth_xy_m, [] if truth_floor is None else truth_floor)
    ex, ey, covered = interpolate_positions(traj.t_s, traj.x_m, traj.y_m, t, hold_after=True)
    err = np.hypot(ex - xy[:, 0], ey - xy[:, 1])
    err[~covered] = np.nan
    if len(traj.t_s) and t.size:
        est_floor = nearest_values(traj.t_s, traj.floor, t)
        floor_hit = covered & (est_floor == fl)
        floor_miss = np.where(covered, np.asarray(est_floor, dtype=np.int64) - fl.astype(np.int64), 0)
    else:
        floor_hit = np.zeros(t.shape, dtype=bool)
        floor_miss = np.zeros(t.shape, dtype=np.int64)
    nees = _nees(traj, t, np.column_stack([ex - xy[:, 0], ey - xy[:, 1]]), covered)
    first = float(traj.t_s[0]) if len(traj.t_s) else None
    return WalkScore(t, xy, fl, np.column_stack([ex, ey]), covered, err, floor_hit, first, floor_miss, nees)


def _nees(traj: Trajectory, t: np.ndarray, err_xy: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Per truth point: the squared Mahalanobis distance of the error under the covariance interpolated
    (element by element, which keeps it positive semi-definite) at the truth time like the position; NaN
    where not covered or where that covariance is not positive definite."""
    out = np.full(t.shape, np.nan)
    if not len(traj.t_s) or not np.any(covered):
        return out
    cov = np.asarray(traj.cov_xy_m2, dtype=float).reshape(-1, 4)
    comps = []
    for j in (0, 1, 3):
        c, _, _ = interpolate_positions(traj.t_s, cov[:, j], cov[:, j], t, hold_after=True)
        comps.append(c)
    cxx, cxy, cyy = comps
    det = cxx * cyy - cxy * cxy
    ok = covered & np.isfinite(det) & (det > 0) & (cxx > 0)
    ex, ey = err_xy[:, 0], err_xy[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        d2 = (cyy * ex * ex - 2 * cxy * ex * ey + cxx * ey * ey) / det
    out[ok] = d2[ok]
    return out


def score_recording(traj: Trajectory, recording: Any) -> WalkScore:
    return score(traj, recording.truth_t_s, recording.truth_xy_m, recording.truth_floor)


@dataclass
class FixCheck:
    """Per fix: distance to the truth-interpolated position at the fix time (NaN outside the truth span)."""

    source: list[str]
    used: np.ndarray
    reason: list[str]
    truth_distance_m: np.ndarray


def check_fixes(traj: Trajectory, truth_t_s, truth_xy_m) -> FixCheck:
    t, xy, _ = _sorted_truth(truth_t_s, truth_xy_m, [])
    tx, ty, inside = interpolate_positions(t, xy[:, 0], xy[:, 1], traj.fix_t_s)
    d = np.hypot(np.asarray(traj.fix_x_m, dtype=float) - tx, np.asarray(traj.fix_y_m, dtype=float) - ty)
    d[~inside] = np.nan
    return FixCheck(list(traj.fix_source), np.asarray(traj.fix_used, dtype=bool), list(traj.fix_reason), d)


def fix_summary(checks: list[FixCheck]) -> dict[str, dict[str, Any]]:
    """Per fix source: ``n`` offered, ``used``, ``rejected``, ``share_over_10m`` (of the fixes inside the truth
    span; None when none is), plus ``compared`` (fixes inside the truth span), ``used_compared`` and
    ``used_over_10m`` (the used ones among them, and how many of those were more than 10 m off) and
    ``rejected_by`` (reason counts)."""
    by: dict[str, dict[str, Any]] = {}
    for c in checks:
        for k, src in enumerate(c.source):
            s = by.setdefault(
                src,
                {"n": 0, "used": 0, "rejected": 0, "compared": 0, "over": 0, "used_compared": 0, "used_over": 0,
                 "rejected_by": {}},
            )  # fmt: skip
            s["n"] += 1
            if c.used[k]:
                s["used"] += 1
            else:
                s["rejected"] += 1
                reason = c.reason[k] if k < len(c.reason) else "unknown"
                s["rejected_by"][reason] = s["rejected_by"].get(reason, 0) + 1
            d = c.truth_distance_m[k]
            if np.isfinite(d):
                s["compared"] += 1
                s["over"] += int(d > FAR_FIX_M)
                if c.used[k]:
                    s["used_compared"] += 1
                    s["used_over"] += int(d > FAR_FIX_M)
    out = {}
    for src in sorted(by):
        s = by[src]
        out[src] = {
            "n": s["n"],
            "used": s["used"],
            "rejected": s["rejected"],
            "share_over_10m": s["over"] / s["compared"] if s["compared"] else None,
            "compared": s["compared"],
            "used_compared": s["used_compared"],
            "used_over_10m": s["used_over"],
            "rejected_by": dict(sorted(s["rejected_by"].items())),
        }
    return out
