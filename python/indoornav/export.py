"""Writing a trajectory for other tools: CSV (site-local metres), RFC 7946 GeoJSON (WGS84) and pandas.

>>> from indoornav.export import write_csv, write_geojson, to_geojson, to_dataframe
>>> write_csv(traj, "walk.csv")                               # doctest: +SKIP
>>> write_geojson(traj, "walk.geojson", georef_for(site_map, rec))   # doctest: +SKIP

The same are methods of :class:`indoornav.trajectory.Trajectory` (``to_csv``, ``to_geojson``,
``to_dataframe``). The CSV keeps every epoch, in the site frame, with a ``kind`` column (``start``, ``step``,
``wifi``, ``mm``: what made the epoch, so a step and a fix at the same ``t_s`` are told apart) and
``unix_time_s`` when the log's absolute start is known (docs/formats/trajectory.md).

GeoJSON is WGS84 longitude/latitude only (RFC 7946 has no other coordinate system), so it needs the site's
georeference (:func:`indoornav.geo.georef_for`); a site without one is refused with
:class:`indoornav.geo.NoGeoreferenceError`, and the CSV is the format for site-local metres.
"""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

from ._files import atomic_path
from .geo import Georef

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from .trajectory import Trajectory

__all__ = ["write_csv", "to_geojson", "write_geojson", "to_dataframe", "COORDINATE_DECIMALS"]

PathLike = Union[str, "os.PathLike[str]"]

#: Decimals of the GeoJSON degrees: 1e-8 deg is about 1 mm, finer than any indoor fix.
COORDINATE_DECIMALS = 8


def write_csv(traj: "Trajectory", path: PathLike) -> None:
    """Writes the epochs of ``traj`` as CSV (``Trajectory.to_csv``)."""
    traj.to_csv(path)


def _num(v: Any) -> Optional[float]:
    v = float(v)
    return v if np.isfinite(v) else None


def _position(lon: float, lat: float) -> list[float]:
    return [round(float(lon), COORDINATE_DECIMALS), round(float(lat), COORDINATE_DECIMALS)]


def to_geojson(traj: "Trajectory", georef: Georef) -> dict[str, Any]:
    """An RFC 7946 FeatureCollection in WGS84: the track as one LineString (the epochs with a position; its
    per-vertex ``t_s``, ``unix_time_s``, ``kind``, ``floor``, ``heading_rad`` and covariance
    ``cov_ee_m2``/``cov_en_m2``/``cov_nn_m2`` in the properties, in the order of the vertices), then one
    Point per fix offered to the filter with its outcome. A fix or track without a finite position has
    ``geometry: null`` (an unlocated Feature, as RFC 7946 3.2 allows), never null coordinates. The foreign
    member ``indoornav`` records the strategy and the georeference used."""
    lon, lat = georef.to_lonlat(traj.x_m, traj.y_m)
    ok = np.isfinite(lon) & np.isfinite(lat)
    idx = np.flatnonzero(ok)
    cov = traj.cov_xy_m2
    unix = [
        _num(traj.start_unix_ns * 1e-9 + float(traj.t_s[k])) if traj.start_unix_ns else None for k in idx
    ]
    coords = [_position(lon[k], lat[k]) for k in idx]
    track_geom: Optional[dict[str, Any]]
    if len(coords) >= 2:
        track_geom = {"type": "LineString", "coordinates": coords}
    elif len(coords) == 1:
        track_geom = {"type": "Point", "coordinates": coords[0]}
    else:
        track_geom = None
    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": track_geom,
            "properties": {
                "kind": "track",
                "strategy": traj.strategy,
                "t_s": [_num(traj.t_s[k]) for k in idx],
                "unix_time_s": unix,
                "epoch_kind": [traj.kind[k] if k < len(traj.kind) else "" for k in idx],
                "floor": [int(traj.floor[k]) for k in idx],
                "heading_rad": [_num(traj.heading_rad[k]) for k in idx],
                "cov_ee_m2": [_num(cov[k, 0, 0]) for k in idx],
                "cov_en_m2": [_num(cov[k, 0, 1]) for k in idx],
                "cov_nn_m2": [_num(cov[k, 1, 1]) for k in idx],
                "epochs_without_position": int(len(traj.t_s) - len(idx)),
                "notes": list(traj.notes),
            },
        }
    ]
    flon, flat = georef.to_lonlat(traj.fix_x_m, traj.fix_y_m)
    for k in range(len(traj.fix_t_s)):
        has = bool(np.isfinite(flon[k]) and np.isfinite(flat[k]))

        def at(arr: Any) -> Optional[float]:
            return _num(arr[k]) if k < len(arr) else None

        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": _position(flon[k], flat[k])} if has else None,
                "properties": {
                    "kind": "fix",
                    "t_s": _num(traj.fix_t_s[k]),
                    "unix_time_s": _num(traj.start_unix_ns * 1e-9 + float(traj.fix_t_s[k]))
                    if traj.start_unix_ns
                    else None,
                    "source": traj.fix_source[k],
                    "used": bool(traj.fix_used[k]),
                    "reason": traj.fix_reason[k] if k < len(traj.fix_reason) else "",
                    "sigma_m": at(traj.fix_sigma_m),
                    "innovation_m": at(traj.fix_innovation_m),
                },
            }
        )
    return {
        "type": "FeatureCollection",
        "indoornav": {"strategy": traj.strategy, "georef": georef.describe()},
        "features": feats,
    }


def write_geojson(traj: "Trajectory", path: PathLike, georef: Georef) -> None:
    """Writes :func:`to_geojson` to ``path`` atomically (a failed write leaves no partial file)."""
    text = json.dumps(to_geojson(traj, georef), allow_nan=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def to_dataframe(traj: "Trajectory") -> "pandas.DataFrame":
    """The epochs as a pandas DataFrame with the CSV's columns (:data:`indoornav.trajectory.CSV_COLUMNS`),
    numbers as floats (NaN where the CSV is empty). pandas is optional: without it, an ImportError says how to
    install it."""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            "Trajectory.to_dataframe needs pandas, which indoornav does not install: pip install pandas"
        ) from None
    from .trajectory import CSV_COLUMNS

    n = len(traj)
    unix = (
        traj.start_unix_ns * 1e-9 + np.asarray(traj.t_s, dtype=float)
        if traj.start_unix_ns
        else np.full(n, np.nan)
    )
    cov = np.asarray(traj.cov_xy_m2, dtype=float).reshape(n, 2, 2)
    kind = list(traj.kind) + [""] * (n - len(traj.kind))
    cols = {
        "kind": kind[:n],
        "t_s": np.asarray(traj.t_s, dtype=float),
        "unix_time_s": unix,
        "x_m": np.asarray(traj.x_m, dtype=float),
        "y_m": np.asarray(traj.y_m, dtype=float),
        "floor": np.asarray(traj.floor, dtype=int),
        "heading_rad": np.asarray(traj.heading_rad, dtype=float),
        "cov_ee_m2": cov[:, 0, 0],
        "cov_en_m2": cov[:, 0, 1],
        "cov_nn_m2": cov[:, 1, 1],
    }
    return pd.DataFrame({c: cols[c] for c in CSV_COLUMNS})
