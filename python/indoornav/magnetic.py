"""Magnetic matching and DTW (thesis 4.2, 4.3.3, 5.3), typed wrappers over the engine.

- :func:`dtw_cost`, :func:`dtw_cost_many`: the DTW cost of (4-7, 4-8), multi-dimensional as in (5-16):
  the accumulated sum of squared differences along the best warping path (``sqrt`` of it is what
  ``dtaidistance`` calls the distance).
- :func:`mag_features`, :func:`mag_features_from_attitude`: B, B_D (positive down) and B_H per sample
  (4-2..4-4).
- :class:`MeasuredProfile`: the measured profile of the last N steps, resampled along the dead-reckoned
  distance and differenced from its first point (4-5), with its level-1 features and data faults.
- :class:`MagneticMap`: survey paths (or a site map's, :meth:`MagneticMap.from_site_map`) prepared for
  matching; :meth:`MagneticMap.match` returns a :class:`MagMatch` (KNN position of 4-9, the candidates, the
  work done and why it did or did not match).
- :func:`feature_series`: B, B_D, B_H of every magnetometer sample of a recording, levelled exactly as the
  survey levels its walks; :func:`walk_profiles`: the measured profile after every step of a walk, through
  the engine's streaming profile buffer.
- :func:`level1_check`, :func:`level2_threshold_rule`, :func:`dr_search_radius_m`: quality control
  (4.3.3, 5.4) as pure functions; :class:`MagConsistency`: ours, a fix confirmed by an earlier one carried
  forward by the dead-reckoned displacement.

Units: microtesla, metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from . import _core
from ._core import Config, MagConsistency, MeasuredProfile

__all__ = [
    "OUTCOMES",
    "Level2Outcome",
    "MagConsistency",
    "MagCandidate",
    "MagMatch",
    "MagneticMap",
    "MeasuredProfile",
    "dr_search_radius_m",
    "dtw_cost",
    "dtw_cost_many",
    "HardIron",
    "feature_series",
    "hard_iron",
    "level1_check",
    "level2_threshold_rule",
    "mag_features",
    "mag_features_from_attitude",
    "survey_steps",
    "walk_profiles",
]

F64 = npt.NDArray[np.float64]

#: Every outcome code a match can have (``matched`` and the reasons for not matching).
OUTCOMES: Tuple[str, ...] = tuple(_core.mag_outcome_names())


def _f64(a: Any) -> F64:
    return np.ascontiguousarray(a, dtype=np.float64)


def dtw_cost(a: Any, b: Any, band: Optional[int] = None, abandon_above: float = math.inf) -> float:
    """DTW cost between two sequences, (n,) or (n, dim) arrays.

    ``band`` is the Sakoe-Chiba half-width in columns of ``b`` around the diagonal from the first to the
    last cell (``|i - j| <= band`` for equal lengths, i.e. ``window = band + 1`` in dtaidistance). Returns
    ``inf`` when abandoned (every cell of a row above ``abandon_above``).
    """
    return float(_core.dtw_cost(_f64(a), _f64(b), band, abandon_above))


def dtw_cost_many(query: Any, candidates: Sequence[Any], band: Optional[int] = None) -> F64:
    """DTW cost of ``query`` against each candidate, in one call."""
    return _core.dtw_cost_many(_f64(query), [_f64(c) for c in candidates], band)


def mag_features(mag_ut: Any, up_device: Any) -> F64:
    """(n, 3) features ``[B, B_D, B_H]`` from magnetometer samples and up directions (e.g. the
    accelerometer's specific force at rest), both (n, 3) in the device frame."""
    return _core.mag_features(_f64(mag_ut), _f64(up_device))


def mag_features_from_attitude(mag_ut: Any, q_nav_device: Any) -> F64:
    """(n, 3) features from magnetometer samples (n, 3) and attitudes ``q_nav_device`` (n, 4), w first."""
    return _core.mag_features_from_attitude(_f64(mag_ut), _f64(q_nav_device))


@dataclass(frozen=True)
class MagCandidate:
    """One selected candidate profile: its end point, cost and direction."""

    x_m: float
    y_m: float
    floor: int
    cost_ut2: float
    #: End point in the magnetic index.
    point: int
    path: int
    walk: int
    reversed: bool
    length_points: int
    heading_rad: float


@dataclass(frozen=True)
class MagMatch:
    """The result of one match. ``outcome`` is ``matched`` or the reason there is no position."""

    outcome: str
    position_m: Optional[Tuple[float, float]]
    floor: Optional[int]
    candidates: Tuple[MagCandidate, ...]
    best_cost_ut2: float
    best_rms_ut: float
    spread_m: float
    b_range_ut: float
    b_std_ut: float
    profile_points: int
    profile_length_m: float
    stats: dict = field(default_factory=dict)
    #: The KNN position also when a check after the search refused the match (cost, ambiguity).
    knn_position_m: Optional[Tuple[float, float]] = None
    #: Cost of the best candidate at another place (``magnetic.ambiguity_separation_m``); inf when unknown.
    runner_up_cost_ut2: float = math.inf
    #: best cost / runner-up cost, when the ambiguity check ran.
    ambiguity_ratio: Optional[float] = None

    @property
    def matched(self) -> bool:
        return self.outcome == "matched"

    @staticmethod
    def _from_dict(d: dict) -> "MagMatch":
        """From the engine's match (``_core``: the same fields, serialized)."""

        def xy(v: Any) -> Optional[Tuple[float, float]]:
            return None if v is None else (float(v[0]), float(v[1]))

        return MagMatch(
            **{
                **d,
                "candidates": tuple(MagCandidate(**c) for c in d["candidates"]),
                "position_m": xy(d["position_m"]),
                "knn_position_m": xy(d["knn_position_m"]),
                "stats": dict(d["stats"]),
            }
        )


class MagneticMap:
    """Survey paths prepared for matching.

    ``paths``: one (n, 6) array per survey path in walking order, columns ``x_m, y_m, s_m, b_ut, b_d_ut,
    b_h_ut`` (``s_m`` the distance along the path, non-decreasing). ``floors``: one per path (default 0).
    """

    def __init__(self, paths: Sequence[Any], floors: Optional[Sequence[int]] = None, config: Optional[Config] = None):
        self._inner = _core.MagneticMap([_f64(p) for p in paths], None if floors is None else list(floors), config)

    @classmethod
    def from_site_map(cls, site_map: Any, config: Optional[Config] = None) -> "MagneticMap":
        """The magnetic paths of a :class:`indoornav.SiteMap`, prepared as the engine prepares them."""
        m = cls.__new__(cls)
        m._inner = _core.MagneticMap.from_site_map(site_map, config)
        return m

    @property
    def point_count(self) -> int:
        return int(self._inner.point_count)

    @property
    def segment_count(self) -> int:
        return int(self._inner.segment_count)

    def set_pruning(self, lower_bounds: bool = True, early_abandoning: bool = True) -> None:
        """Switches the exact speed-ups; the result of a match does not change."""
        self._inner.set_pruning(lower_bounds, early_abandoning)

    def match(
        self,
        profile: MeasuredProfile,
        circle: Optional[Tuple[float, float, float]] = None,
        floor: Optional[int] = None,
    ) -> MagMatch:
        """Matches ``profile`` against the candidates ending inside ``circle`` = (x_m, y_m, radius_m), or the
        whole map, on ``floor`` when given."""
        c = None if circle is None else (float(circle[0]), float(circle[1]), float(circle[2]))
        return MagMatch._from_dict(self._inner.match_profile(profile, c, floor))


def feature_series(recording: Any, config: Optional[Config] = None, offset_ut: Any = None) -> dict:
    """B, B_D, B_H of every magnetometer sample of ``recording``, levelled with the attitude filter exactly as
    the survey levels its walks: ``t_s``, ``feat_ut`` (n, 3) and the counts ``used``, ``no_attitude``,
    ``out_of_range``, ``invalid``. ``offset_ut`` (device frame, e.g. from :func:`hard_iron`) is removed from
    every reading first."""
    off = None if offset_ut is None else tuple(float(v) for v in offset_ut)
    return _core.mag_feature_series(recording, config, off)


class HardIron(NamedTuple):
    """A residual magnetometer offset (device frame): subtract ``offset_ut`` from every reading."""

    offset_ut: Tuple[float, float, float]
    observability: float
    samples: int


def hard_iron(
    recording: Any,
    config: Optional[Config] = None,
    t_from_s: Optional[float] = None,
    t_to_s: Optional[float] = None,
    ridge_ratio: float = 0.01,
) -> HardIron:
    """The residual device-frame offset of the magnetometer over ``[t_from_s, t_to_s]``: the part of the readings
    that turns with the phone, which differencing (4-5) cannot cancel. ``recording`` is one recording or a list
    of recordings of one phone (pooled: one offset for all). ``observability`` (0-1) says how much it turned."""
    recs = list(recording) if isinstance(recording, (list, tuple)) else [recording]
    o, obs, n = _core.mag_hard_iron(recs, config, t_from_s, t_to_s, ridge_ratio)
    return HardIron(tuple(o), float(obs), int(n))


def survey_steps(recording: Any, config: Optional[Config] = None) -> dict:
    """The steps the survey labels ``recording`` with (time, raw walking heading, PDR length), to give
    ``SurveyBuilder.add_walk_with_inputs`` features of one's own (e.g. after :func:`hard_iron`)."""
    return _core.mag_survey_steps(recording, config)


def walk_profiles(
    mag_t_s: Any,
    feat_ut: Any,
    step_t_s: Any,
    step_distance_m: Any,
    step_heading_rad: Any = None,
    config: Optional[Config] = None,
) -> list:
    """The measured profile after every step of a walk (one :class:`MeasuredProfile` per step, faults
    included), replayed through the engine's streaming buffer: magnetometer features at their times, steps
    at their times with the cumulative dead-reckoned distance and, optionally, their walking heading (which
    gives each profile its dead-reckoned shape for the shape check)."""
    return _core.mag_walk_profiles(
        _f64(mag_t_s),
        _f64(feat_ut),
        _f64(step_t_s),
        _f64(step_distance_m),
        None if step_heading_rad is None else _f64(step_heading_rad),
        config,
    )


def level1_check(b_range_ut: float, b_std_ut: float, config: Optional[Config] = None) -> Optional[str]:
    """Level 1 (4.3.3): ``None`` when the profile has distinct features, else ``level1_flat_profile``."""
    return _core.mag_level1_check(b_range_ut, b_std_ut, config)


class Level2Outcome(NamedTuple):
    used: bool
    sigma_m: float
    reason: str


def level2_threshold_rule(d_m: float, config: Optional[Config] = None) -> Level2Outcome:
    """Level-2 threshold rule (4.3.3) on the distance between a fix and the current estimate."""
    return Level2Outcome(*_core.mag_level2_threshold_rule(d_m, config))


def dr_search_radius_m(cov_xy_m2: Any, config: Optional[Config] = None) -> float:
    """Search radius around a DR/WiFi estimate from its 2x2 position covariance (5.4)."""
    c = np.asarray(cov_xy_m2, dtype=np.float64).reshape(2, 2)
    return float(_core.mag_dr_search_radius_m([[c[0, 0], c[0, 1]], [c[1, 0], c[1, 1]]], config))
