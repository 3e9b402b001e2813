"""Pedestrian dead reckoning: steps, step-length models and the strategy ``dr`` (thesis 2.3.2, 4.3.1).

- :func:`detect_steps`: the steps of a recording (time, frequency f_k and acceleration variance v_k of 2-8).
- :func:`step_segments` and :func:`fit_step_model`: truth segments of walks and the least-squares fit of the
  linear step-length model SL = a f + b v + c (2-7) plus a turn term d |dpsi| (``pdr.turn_cap_rad``), or of
  the Weinberg constant, per device.
- :func:`pdr`: the strategy ``dr`` (PDR alone from the known start pose) on one recording, through the
  streaming engine like every strategy (:mod:`indoornav.locate`).
- :func:`step_length_survey` and :func:`loo_distance_error`: the figures of ``docs/algorithms/pdr.md``.

The return shape of :func:`pdr` (what ``indoornav evaluate`` consumes)::

    {
      "trajectory": dict,      # Trajectory.from_dict(...) accepts it: t_s, x_m, y_m, floor, heading_rad,
                               # cov_xy_m2 (n, 2, 2), fix_* (empty for dr), strategy "dr", notes
      "steps": {               # every detected step of the recording (also before the start), walking
                               # heading in the site frame
        "t_s", "period_s", "f_hz", "accel_var_m2s4", "swing_mps2", "first_of_bout",
        "length_m", "heading_rad", "dheading_rad": np.ndarray,
      },
      "first_used_step": int,  # steps confirmed before the start (the trajectory's epoch 1 is the next)
      "heading_offset_rad": float,
      "step_model": StepModel,
      "stats": dict,           # step-detector counters (samples, peaks, merged_too_fast, bouts, ...)
    }
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Optional, Sequence, Union

import numpy as np

from . import _core
from ._core import Config, PositionFilter, Recording, StepModel

__all__ = [
    "PositionFilter",
    "StepModel",
    "detect_steps",
    "step_segments",
    "fit_step_model",
    "fit_step_models",
    "pdr",
    "step_length_survey",
    "loo_distance_error",
]

Segments = dict[str, np.ndarray]


def detect_steps(recording: Recording, config: Optional[Config] = None) -> dict[str, Any]:
    """Steps of ``recording``: arrays ``t_s``, ``period_s``, ``f_hz``, ``accel_var_m2s4``, ``swing_mps2``,
    ``first_of_bout`` and the detector counters in ``stats``."""
    return _core.detect_steps(recording, config)


def step_segments(recordings: Sequence[Recording], config: Optional[Config] = None) -> Segments:
    """One row per pair of consecutive truth points of each recording (``walk`` is the list position):
    ``t0_s``, ``t1_s``, ``distance_m`` (straight distance), ``steps`` (fractional step count), and the sums
    of f, v, swing^(1/4) and the turn feature (``sum_turn_rad``: each step's heading change as ``dr`` sees
    it, capped at ``pdr.turn_cap_rad``; zero for a walk without a gyroscope) over the steps the fit uses.
    Runs the attitude module on each walk for the heading changes."""
    return {k: np.asarray(v) for k, v in _core.step_segments(list(recordings), config).items()}


def _subset(segments: Segments, mask: np.ndarray) -> Segments:
    return {k: np.asarray(v)[mask] for k, v in segments.items()}


def fit_step_model(
    data: Union[Sequence[Recording], Segments],
    law: str = "linear",
    device: Optional[str] = None,
    config: Optional[Config] = None,
) -> StepModel:
    """Fits a step-length model (``law`` = ``linear`` for 2-7 or ``weinberg``) by least squares from
    recordings with truth points, or from segments returned by :func:`step_segments`. ``device`` defaults to
    the device of the first recording. Raises :class:`indoornav.InsufficientDataError` with too few usable
    segments."""
    if isinstance(data, dict):
        segments = data
        dev = device or ""
    else:
        recs = list(data)
        segments = step_segments(recs, config)
        dev = device if device is not None else (recs[0].device if recs else "")
    return _core.fit_step_model_segments(segments, law, dev, config)


def pdr(
    recording: Recording,
    config: Optional[Config] = None,
    step_model: Optional[StepModel] = None,
    start_pose: Optional[tuple[float, float, float, float, int]] = None,
) -> dict[str, Any]:
    """The strategy ``dr`` on one recording: PDR alone, started at the first truth point with the heading
    from the chord to the first truth point ``pdr.init_baseline_m`` away (the known start pose), headings
    from the attitude filter, run by the streaming engine. ``step_model`` defaults to Weinberg with
    ``pdr.k_weinberg``; pass the device's fitted model (:func:`fit_step_models`). ``start_pose`` = (t_s, x_m,
    y_m, heading_rad, floor) starts there instead. See the module docstring for the returned dict. Raises
    :class:`indoornav.InsufficientDataError` without a gyroscope, accelerometer or truth point (for the known
    start pose), or when the attitude alignment never completes."""
    init: Any = "truth"
    if start_pose is not None:
        t_s, x_m, y_m, heading_rad, floor = start_pose
        init = {"t_s": t_s, "x_m": x_m, "y_m": y_m, "heading_rad": heading_rad, "floor": floor}
    out = _core.locate(_core.PreparedMap(None, config), recording, "dr", config, init, step_model)
    diagnostics = out.pop("diagnostics")
    steps = out.pop("steps")
    out.pop("truth_points_used", None)
    return {
        "trajectory": out,
        "steps": steps,
        "first_used_step": int(diagnostics["steps_before_start"]),
        "heading_offset_rad": float(diagnostics["heading_offset_rad"]),
        "step_model": step_model if step_model is not None else StepModel.default(config),
        "stats": diagnostics["step_stats"],
    }


def fit_step_models(
    recordings: Sequence[Recording], law: str = "linear", config: Optional[Config] = None
) -> dict[str, StepModel]:
    """One fitted model per device of ``recordings`` (devices with too few usable segments are left out), for
    ``pdr(..., step_model=models.get(rec.device))``."""
    recs = list(recordings)
    segs = step_segments(recs, config)
    out: dict[str, StepModel] = {}
    for dev in sorted({r.device for r in recs}):
        idx = [i for i, r in enumerate(recs) if r.device == dev]
        try:
            out[dev] = fit_step_model(_subset(segs, np.isin(segs["walk"], idx)), law=law, device=dev, config=config)
        except _core.InsufficientDataError:
            pass
    return out


def _walk_name(rec: Recording) -> str:
    p = rec.path.replace("\\", "/").rstrip("/")
    name = p.rsplit("/", 1)[-1]
    for ext in (".gz", ".txt", ".csv"):
        if name.endswith(ext):
            name = name[: -len(ext)]
    return name


def step_length_survey(
    recordings: Sequence[Recording],
    config: Optional[Config] = None,
    plausible_m: tuple[float, float] = (0.45, 0.95),
) -> dict[str, Any]:
    """Detected steps against the truth path length, per walk and per device.

    Per walk: the truth path length (sum of straight segments between consecutive truth points), the
    (fractional) number of steps between the first and the last truth point, and their ratio, the mean step
    length implied by the truth. A walk is flagged implausible when that ratio is outside ``plausible_m``
    (adult walking steps are 0.5-0.9 m; outside means missed or phantom steps, or a truth path far from
    straight). Per device: count, median, and spread (interquartile range, min, max) of the per-walk ratio.
    """
    recs = list(recordings)
    segs = step_segments(recs, config)
    walks = []
    for w, rec in enumerate(recs):
        m = segs["walk"] == w
        dist = float(np.sum(segs["distance_m"][m]))
        steps = float(np.sum(segs["steps"][m]))
        sl = dist / steps if steps > 0 else float("nan")
        walks.append(
            {
                "walk": _walk_name(rec),
                "device": rec.device,
                "truth_points": int(len(rec.truth_t_s)),
                "path_m": dist,
                "steps": steps,
                "step_length_m": sl,
                "plausible": bool(np.isfinite(sl) and plausible_m[0] <= sl <= plausible_m[1]),
            }
        )
    per_device: dict[str, dict[str, float]] = {}
    by_dev: dict[str, list[float]] = defaultdict(list)
    for row in walks:
        if np.isfinite(row["step_length_m"]):
            by_dev[row["device"]].append(row["step_length_m"])
    for dev, vals in sorted(by_dev.items()):
        v = np.asarray(vals)
        q25, q50, q75 = np.percentile(v, [25, 50, 75])
        per_device[dev] = {
            "walks": int(len(v)),
            "median_m": float(q50),
            "iqr_m": float(q75 - q25),
            "min_m": float(v.min()),
            "max_m": float(v.max()),
            "implausible": int(sum(1 for r in walks if r["device"] == dev and not r["plausible"])),
        }
    return {"walks": walks, "per_device": per_device}


def loo_distance_error(
    recordings: Sequence[Recording],
    config: Optional[Config] = None,
    law: str = "linear",
) -> dict[str, Any]:
    """Leave-one-walk-out check of the per-device step-length fit.

    For each walk, the model is fitted on the segments of the other walks of the same device and applied to
    the left-out walk's segments. Reported per walk and per device: the distance error sum |model - truth|
    over segments as a percentage of the truth distance (``abs_percent``), and the signed error of the total
    (``total_percent``: how far the walk's length comes out). Segments with an implausible implied step
    length are skipped in both the fit and the score (as the fit does).
    """
    recs = list(recordings)
    cfg = config or Config.default()
    segs = step_segments(recs, cfg)
    devices = np.array([recs[int(w)].device for w in segs["walk"]]) if len(segs["walk"]) else np.array([])
    per_walk = []
    for w, rec in enumerate(recs):
        test = segs["walk"] == w
        if not np.any(test):
            continue
        train = (devices == rec.device) & ~test
        try:
            model = fit_step_model(_subset(segs, train), law=law, device=rec.device, config=cfg)
        except _core.InsufficientDataError:
            continue
        ts = _subset(segs, test)
        ok = _plausible_mask(ts, cfg)
        if not np.any(ok):
            continue
        pred = model.segment_distances_m(_subset(ts, ok))
        truth = ts["distance_m"][ok]
        per_walk.append(
            {
                "walk": _walk_name(rec),
                "device": rec.device,
                "distance_m": float(truth.sum()),
                "abs_percent": float(100.0 * np.sum(np.abs(pred - truth)) / truth.sum()),
                "total_percent": float(100.0 * (pred.sum() - truth.sum()) / truth.sum()),
            }
        )
    per_device: dict[str, dict[str, float]] = {}
    for dev in sorted({r["device"] for r in per_walk}):
        rows = [r for r in per_walk if r["device"] == dev]
        d = np.array([r["distance_m"] for r in rows])
        a = np.array([r["abs_percent"] for r in rows])
        t = np.array([r["total_percent"] for r in rows])
        per_device[dev] = {
            "walks": len(rows),
            "distance_m": float(d.sum()),
            "abs_percent": float(np.sum(a * d) / d.sum()),
            "total_abs_percent_median": float(np.median(np.abs(t))),
            "total_abs_percent_max": float(np.max(np.abs(t))),
        }
    return {"law": law, "per_walk": per_walk, "per_device": per_device}


def _plausible_mask(segs: Segments, config: Config) -> np.ndarray:
    """The rule the fit applies to segments (enough steps and distance, implied step length in bounds)."""
    return np.asarray(_core.plausible_segments(segs, config), dtype=bool)

