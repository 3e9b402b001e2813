"""Site frame to WGS84: where the site-local east/north metres of a trajectory are on the globe.

indoornav positions in a site-local frame (east, north, metres). A site is *georeferenced* when that frame is
tied to the globe; :class:`Georef` holds the tie and turns site metres into WGS84 longitude and latitude,
which is what RFC 7946 GeoJSON requires. Where the tie comes from:

- an origin (``frame.origin_lat_deg`` / ``origin_lon_deg`` of a recording or site map: IPIN logs get it from the
  map's ``.cal`` file, a canonical log from its ``meta.toml``): the frame is the local tangent plane at that
  origin on the WGS84 ellipsoid (docs/formats/ipin.md), inverted here exactly (ENU to ECEF to geodetic);
- a Microsoft ILC floor's ``geojson_map.json``: the competition's plan frame is the bounding box of the floor
  outline in metres (docs/formats/ilc.md), ``x = (lon - lon_min) * k_lon`` and ``y = (lat - lat_min) * k_lat``;
  the box is checked against ``floor_info.json`` before it is used.

>>> g = Georef.from_origin(49.4478, 11.0767)                     # doctest: +SKIP
>>> lon_deg, lat_deg = g.to_lonlat(x_m, y_m)                      # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

from ._core import InputError

__all__ = ["Georef", "georef_for", "NoGeoreferenceError"]

PathLike = Union[str, "os.PathLike[str]"]
F64 = npt.NDArray[np.float64]

#: WGS84 semi-major axis (m) and flattening.
WGS84_A_M = 6_378_137.0
WGS84_F = 1.0 / 298.257_223_563
#: How far the ILC outline box may differ from ``floor_info.json``'s width and height (m) to be trusted.
ILC_BOX_TOLERANCE_M = 0.05


class NoGeoreferenceError(InputError):
    """The site frame is not tied to the globe, so no WGS84 output can be made."""


def _ecef_m(lat_rad: F64, lon_rad: F64, h_m: Union[F64, float] = 0.0) -> tuple[F64, F64, F64]:
    e2 = WGS84_F * (2.0 - WGS84_F)
    n = WGS84_A_M / np.sqrt(1.0 - e2 * np.sin(lat_rad) ** 2)
    x = (n + h_m) * np.cos(lat_rad) * np.cos(lon_rad)
    y = (n + h_m) * np.cos(lat_rad) * np.sin(lon_rad)
    z = (n * (1.0 - e2) + h_m) * np.sin(lat_rad)
    return x, y, z


def _geodetic_rad(x: F64, y: F64, z: F64) -> tuple[F64, F64]:
    """ECEF metres to geodetic latitude and longitude (radians), by fixed-point iteration on the latitude
    (converges to below 1e-12 rad in a few rounds near the surface)."""
    e2 = WGS84_F * (2.0 - WGS84_F)
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - e2))
    for _ in range(8):
        n = WGS84_A_M / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1.0 - e2 * n / (n + h)))
    return lat, lon


@dataclass(frozen=True)
class Georef:
    """A tie between the site frame and WGS84. ``kind`` is ``"tangent-plane"`` (origin ``lat0_deg``,
    ``lon0_deg``) or ``"ilc-plan"`` (the plan box's south-west corner ``lat0_deg``, ``lon0_deg`` and the
    degrees-to-metres factors ``m_per_deg_lon``, ``m_per_deg_lat``); ``source`` says where it came from."""

    kind: str
    lat0_deg: float
    lon0_deg: float
    source: str
    m_per_deg_lon: float = 0.0
    m_per_deg_lat: float = 0.0

    @classmethod
    def from_origin(cls, lat_deg: float, lon_deg: float, source: str = "origin") -> "Georef":
        """The local tangent plane at (``lat_deg``, ``lon_deg``), the frame of IPIN and canonical logs."""
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)) or abs(lat_deg) > 90 or abs(lon_deg) > 180:
            raise InputError(f"{source}: origin {lat_deg}, {lon_deg} is not a WGS84 latitude, longitude")
        return cls("tangent-plane", float(lat_deg), float(lon_deg), source)

    @classmethod
    def from_ilc_geojson(cls, geojson_path: PathLike, floor_info_path: Optional[PathLike] = None) -> "Georef":
        """The plan frame of a Microsoft ILC floor from its ``geojson_map.json``: the floor outline's bounding
        box (the feature with a ``floor`` property, else the first). With ``floor_info_path`` (found next to
        the GeoJSON when not given), the box must match the plan's width and height to
        :data:`ILC_BOX_TOLERANCE_M`, or an :class:`InputError` names both files."""
        path = Path(geojson_path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise InputError(f"{path}: cannot read the floor GeoJSON: {e}") from None
        features = doc.get("features") if isinstance(doc, dict) else None
        if not isinstance(features, list) or not features:
            raise InputError(f"{path}: features: no features")
        outline = next((f for f in features if isinstance(f, dict) and "floor" in (f.get("properties") or {})), None)
        outline = outline if outline is not None else features[0]
        pts = np.array(list(_positions((outline.get("geometry") or {}).get("coordinates"))), dtype=float)
        if pts.ndim != 2 or len(pts) < 3 or not np.all(np.isfinite(pts)):
            raise InputError(f"{path}: features[outline].geometry: the floor outline has no coordinates")
        lon0, lat0 = float(pts[:, 0].min()), float(pts[:, 1].min())
        lon1, lat1 = float(pts[:, 0].max()), float(pts[:, 1].max())
        m_per_deg_lat = WGS84_A_M * math.pi / 180.0
        m_per_deg_lon = m_per_deg_lat * math.cos(math.radians(0.5 * (lat0 + lat1)))
        g = cls("ilc-plan", lat0, lon0, str(path), m_per_deg_lon, m_per_deg_lat)
        info = Path(floor_info_path) if floor_info_path is not None else path.with_name("floor_info.json")
        if info.is_file():
            try:
                mi = json.loads(info.read_text(encoding="utf-8"))["map_info"]
                width_m, height_m = float(mi["width"]), float(mi["height"])
            except (OSError, ValueError, KeyError, TypeError) as e:
                raise InputError(f"{info}: map_info.width/height: cannot read: {e}") from None
            box_w, box_h = (lon1 - lon0) * m_per_deg_lon, (lat1 - lat0) * m_per_deg_lat
            if abs(box_w - width_m) > ILC_BOX_TOLERANCE_M or abs(box_h - height_m) > ILC_BOX_TOLERANCE_M:
                raise InputError(
                    f"{path}: the floor outline spans {box_w:.2f} x {box_h:.2f} m but {info} says "
                    f"{width_m:.2f} x {height_m:.2f} m; the plan cannot be placed on the globe"
                )
        elif floor_info_path is not None:
            raise InputError(f"{info}: no such file")
        return g

    def to_lonlat(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[F64, F64]:
        """WGS84 (longitude, latitude) in degrees of site-frame points (east ``x_m``, north ``y_m``); NaN in,
        NaN out."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if self.kind == "ilc-plan":
            return self.lon0_deg + x / self.m_per_deg_lon, self.lat0_deg + y / self.m_per_deg_lat
        lat0, lon0 = math.radians(self.lat0_deg), math.radians(self.lon0_deg)
        ox, oy, oz = _ecef_m(np.array(lat0), np.array(lon0))
        sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
        # East and north unit vectors of the origin in ECEF; the up component is zero (as in the readers).
        ex = ox - so * x - sl * co * y
        ey = oy + co * x - sl * so * y
        ez = oz + cl * y
        lat, lon = _geodetic_rad(ex, ey, ez)
        return np.degrees(lon), np.degrees(lat)

    def describe(self) -> dict[str, Any]:
        """What the GeoJSON's ``indoornav`` member says about the tie."""
        d: dict[str, Any] = {"kind": self.kind, "source": self.source, "lat0_deg": self.lat0_deg, "lon0_deg": self.lon0_deg}
        if self.kind == "ilc-plan":
            d.update(m_per_deg_lon=self.m_per_deg_lon, m_per_deg_lat=self.m_per_deg_lat)
        return d


def _positions(coords: Any) -> Any:
    """Every [lon, lat] position nested anywhere in GeoJSON ``coordinates``."""
    if isinstance(coords, list) and coords and all(isinstance(c, (int, float)) for c in coords[:2]) and len(coords) >= 2:
        yield coords[:2]
    elif isinstance(coords, list):
        for c in coords:
            yield from _positions(c)


def _frame_origin(obj: Any) -> Optional[tuple[float, float]]:
    frame = getattr(obj, "frame", None)
    if not isinstance(frame, dict):
        return None
    lat, lon = frame.get("origin_lat_deg"), frame.get("origin_lon_deg")
    if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
        return None
    return float(lat), float(lon)


def _ilc_geojson_near(log_path: PathLike) -> Optional[Path]:
    log = Path(log_path)
    for d in (log.parent.parent, log.parent):
        f = d / "geojson_map.json"
        if f.is_file():
            return f
    return None


def georef_for(site_map: Any = None, recording: Any = None) -> Georef:
    """The georeference of a positioned walk: the site map's frame origin, else the recording's, else (a
    Microsoft log) the floor's ``geojson_map.json`` next to the log or next to the site map's survey walks.
    Raises :class:`NoGeoreferenceError` saying what was looked for when there is none."""
    for obj, what in ((site_map, "site map"), (recording, "log")):
        o = _frame_origin(obj) if obj is not None else None
        if o is not None:
            return Georef.from_origin(o[0], o[1], source=f"{what} frame origin")
    paths: list[str] = []
    if recording is not None and getattr(recording, "path", None):
        paths.append(str(recording.path))
    if site_map is not None:
        paths += [str(w.get("source_path", "")) for w in getattr(site_map, "walks", []) if w.get("source_path")]
    for p in paths:
        g = _ilc_geojson_near(p)
        if g is not None:
            return Georef.from_ilc_geojson(g)
    where = f" ({recording.path})" if recording is not None and getattr(recording, "path", None) else ""
    raise NoGeoreferenceError(
        f"the site has no georeference{where}: neither the site map nor the log has a frame origin, and no "
        "geojson_map.json lies next to the log; GeoJSON needs WGS84 coordinates, so write CSV instead "
        "(--out FILE.csv keeps the site-local metres), or give the log a frame origin (docs/formats/canonical.md)"
    )
