"""Site survey: build a site map from survey walks, save and load it, and describe it.

A survey walk is a log with a few truth points (waypoints, landmarks). Each walk is labelled by the
walk-survey method of the thesis (4.2.1): every moment between two truth points gets a position from the
detected steps and the heading change, fitted onto both truth points. The labelled walks give magnetic
reference points along the paths (every step and every 0.1 m between, with B, B_D, B_H) and WiFi reference
points (one per scan); APs are collected with their statistics and, where the survey allows, localised.

>>> from indoornav.survey import build_site_map, save_site_map, load_site_map, map_statistics
>>> site = build_site_map(["walk1.txt", "walk2.txt"])          # doctest: +SKIP
>>> save_site_map(site, "site.db")                             # doctest: +SKIP
>>> map_statistics(load_site_map("site.db"), "site.db")        # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Iterable, Optional, Union

import numpy as np

from . import _core
from ._core import Config, Recording, SiteMap, SurveyBuilder

PathLike = Union[str, "os.PathLike[str]"]
#: ``progress(done, total, name)``: called after each walk; ``total`` is None for an iterator of unknown length.
Progress = Callable[[int, Optional[int], str], None]

__all__ = [
    "SiteMap",
    "SurveyBuilder",
    "build_site_map",
    "label_walk",
    "load_site_map",
    "save_site_map",
    "map_statistics",
    "survey_quality",
    "magnetic_windows",
    "magnetic_error_model",
    "weighted_ap_counts",
    "schema_version",
]


def _as_recording(item: Union[Recording, PathLike], config: Optional[Config], strict: bool = True) -> Recording:
    if isinstance(item, Recording):
        return item
    from . import io as _io  # the readers; imported lazily so this module loads without them

    return _io.read(os.fspath(item), config=config, strict=strict)


def build_site_map(
    recordings: Iterable[Union[Recording, PathLike]],
    config: Optional[Config] = None,
    progress: Optional[Progress] = None,
    localize_aps: bool = True,
    reports: Optional[list[dict[str, Any]]] = None,
    skip_bad_walks: bool = False,
    skipped: Optional[list[tuple[str, str]]] = None,
    strict: bool = True,
) -> SiteMap:
    """Builds a site map from survey walks (``Recording`` objects or log paths, read one at a time).

    ``progress(done, total, name)`` is called after each walk. When ``reports`` is a list, each walk's
    report (labelling residual per link, RP counts, notes) is appended to it. Raises
    :class:`indoornav.InsufficientDataError` for a walk with fewer than two truth points (naming it),
    :class:`indoornav.ReadError` for a log that cannot be read and :class:`indoornav.InputError` for walks
    from different sites or frames; with ``skip_bad_walks`` such a walk is left out instead and
    ``(walk, reason)`` appended to ``skipped``. ``strict=False`` reads log paths leniently (malformed lines
    skipped and counted, as ``--lenient``).
    """
    try:
        total: Optional[int] = len(recordings)  # type: ignore[arg-type]
    except TypeError:
        total = None
    builder = SurveyBuilder(config)
    for done, item in enumerate(recordings, start=1):
        label = item.path if isinstance(item, Recording) else os.fspath(item)
        try:
            report = builder.add_recording(_as_recording(item, config, strict))
        except _core.IndoornavError as e:
            if not skip_bad_walks:
                raise
            if skipped is not None:
                skipped.append((label, str(e)))
            if progress is not None:
                progress(done, total, f"skipped {Path(label).name}")
            continue
        if reports is not None:
            reports.append(report)
        if progress is not None:
            progress(done, total, report["name"])
    if builder.walk_count == 0:
        raise _core.InsufficientDataError("insufficient data: survey: no walk could be surveyed")
    return builder.finish(localize_aps=localize_aps)


def label_walk(
    recording: Recording,
    step_t_s: np.ndarray,
    step_heading_rad: np.ndarray,
    step_length_m: Optional[np.ndarray] = None,
    t_s: Optional[np.ndarray] = None,
    config: Optional[Config] = None,
) -> dict[str, Any]:
    """Walk-survey labelling of one walk from given steps (time, walking heading, optional PDR length).

    Returns the labelling (per-link residuals and modes, segments with their knots, heading offset) and,
    when ``t_s`` is given, the labelled ``x_m``, ``y_m`` (NaN where unlabelled) and ``floor`` at those times.
    """
    return _core.label_walk(
        recording,
        np.ascontiguousarray(step_t_s, dtype=np.float64),
        np.ascontiguousarray(step_heading_rad, dtype=np.float64),
        None if step_length_m is None else np.ascontiguousarray(step_length_m, dtype=np.float64),
        None if t_s is None else np.ascontiguousarray(t_s, dtype=np.float64),
        config,
    )


def load_site_map(path: PathLike) -> SiteMap:
    """Reads a site-map file. Raises :class:`indoornav.ReadError` (with ``path``) for a missing, foreign,
    corrupt or newer-version file."""
    return _core.read_site_map(os.fspath(path))


def save_site_map(map: SiteMap, path: PathLike, progress: Optional[Callable[[float], None]] = None) -> None:
    """Writes ``map`` to ``path`` atomically: an interrupted or failed write leaves no partial file there
    (an existing map stays as it was). ``progress(fraction)`` is called now and then."""
    _core.write_site_map(os.fspath(path), map, progress)


def schema_version() -> int:
    """The site-map schema version this build writes (and the newest it reads)."""
    return _core.site_map_schema_version()


def survey_quality(map: SiteMap, config: Optional[Config] = None) -> dict[str, Any]:
    """The survey-quality report: coverage and thin cells per floor, RP density, APs per scan (plain and
    weighted as in thesis fig. 5-12), magnetic distinctiveness over 10-step windows (as fig. 4-5)."""
    return _core.survey_quality(map, config)


def magnetic_error_model(map: SiteMap, config: Optional[Config] = None) -> list[dict[str, Any]]:
    """How wrong the survey's own magnetic fixes are, per floor (docs/algorithms/magnetic-matching.md, "The
    survey's magnetic error model"): every survey walk's 10-step profiles matched against the other walks'
    paths on its floor in structure 2's search circle around where they were. One dict per floor with at
    least two walks and enough matches (``floor``, ``sigma_m`` per axis, ``median_error_m``,
    ``over_10m_ratio``, ``matched``, ``tried``, ``walks``, ``search_radius_m``, ``chance_median_error_m``,
    ``beats_chance``). Structures 1, 2 and ``pf`` do not match on a floor whose fixes do not beat chance."""
    return _core.survey_magnetic_check(map, config)


def magnetic_windows(map: SiteMap, window_steps: int = 10) -> dict[str, np.ndarray]:
    """Range and standard deviation of B, B_D, B_H over every window of ``window_steps`` steps."""
    return _core.magnetic_windows(map, window_steps)


def weighted_ap_counts(map: SiteMap) -> np.ndarray:
    """Weighted AP count of each WiFi RP (thesis 5.5.1 bands: > -60 dBm 1, -70..-60 0.75, -85..-70 0.5)."""
    return _core.weighted_ap_counts(map)


def _jsonable(value: Any) -> Any:
    """Plain JSON types: arrays become lists, NaN becomes None."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return None if not np.isfinite(f) else f
    if isinstance(value, np.integer):
        return int(value)
    return value


def map_statistics(
    map: SiteMap,
    path: Optional[PathLike] = None,
    config: Optional[Config] = None,
    quality: bool = True,
    cells: bool = False,
) -> dict[str, Any]:
    """What ``indoornav map-info`` prints: counts of walks, floors, RPs and APs by flag, size on disk (when
    ``path`` is given), frame, floor plan, version and the configuration the map was built with, plus the
    survey-quality report (``quality=True``; with ``cells=True`` including every thin cell and hull corner).
    JSON-ready (no NaN, no numpy types)."""
    from .config import config_as_dict

    aps = map.aps
    wifi = map.wifi
    mag = map.mag
    flags: dict[str, int] = {}
    for f in aps["flag"]:
        key = f or "unflagged"
        flags[key] = flags.get(key, 0) + 1
    walks = map.walks
    resid = np.array([w["labelling_residual_rms_m"] for w in walks], dtype=float)
    stats: dict[str, Any] = {
        "site": map.site,
        "schema_version": schema_version(),
        "software_version": map.software_version,
        "frame": map.frame,
        "floor_plan": map.floor_plan,
        "floors": map.floors,
        "floor_transitions": map.floor_transitions,
        "storey_height_m": map.storey_height_m,
        "walks": len(walks),
        "devices": sorted({w["device"] for w in walks if w["device"]}),
        "truth_points": int(sum(w["truth_points"] for w in walks)),
        "labelling_residual_rms_m": {
            "median": float(np.nanmedian(resid)) if np.isfinite(resid).any() else None,
            "max": float(np.nanmax(resid)) if np.isfinite(resid).any() else None,
            "per_walk": {w["name"]: w["labelling_residual_rms_m"] for w in walks},
        },
        "mag_paths": int(len(mag["path_start"])),
        "mag_rps": map.mag_rp_count,
        "mag_rps_at_steps": int(np.count_nonzero(mag["at_step"])),
        "wifi_rps": map.wifi_rp_count,
        "rss_entries": int(len(wifi["row_ap"])),
        "aps": map.ap_count,
        "aps_by_flag": dict(sorted(flags.items())),
        "mag_b_ut": {
            "min": float(mag["b_ut"].min()) if len(mag["b_ut"]) else None,
            "max": float(mag["b_ut"].max()) if len(mag["b_ut"]) else None,
        },
    }
    if path is not None:
        stats["path"] = os.fspath(path)
        stats["size_bytes"] = Path(path).stat().st_size
    try:
        stats["config"] = config_as_dict(Config.from_toml(map.config_toml, "the map's configuration"))
    except _core.IndoornavError as e:  # a map from another build may carry keys this one does not know
        stats["config"] = {"unreadable": str(e), "toml": map.config_toml}
    if quality:
        q = survey_quality(map, config)
        if not cells:
            for f in q["floors"]:
                for k in ("thin_cells_x_m", "thin_cells_y_m", "hull_x_m", "hull_y_m"):
                    f.pop(k, None)
        q["magnetic_error_model"] = magnetic_error_model(map, config)
        stats["survey_quality"] = q
    return _jsonable(stats)
