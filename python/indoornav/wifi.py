"""WiFi fingerprinting, trilateration and access-point localization (thesis 2.2, 5.2, 5.2.1).

The engine does the work (``indoornav._core``); this module gives it typed Python shapes:

- :class:`RadioMap` (re-exported): the WiFi RPs indexed for matching. Build it from dense arrays
  (:meth:`RadioMap.from_dense`) or a UJIIndoorLoc-layout table (:meth:`RadioMap.from_uji`);
  :meth:`RadioMap.localize_aps` fits the AP path-loss models that trilateration and predicted fingerprints use.
- :class:`WifiLocator` (re-exported): streaming, one scan at a time, with the preprocessing and level-1 quality
  control of fig. 5-1; every fix has a reason code.
- :func:`locate_dense`: many scans at once (independent rows, or one walk in time order).
- :func:`localize`: one AP from (x, y, RSS) observations, as an :class:`ApFit`.
- :func:`read_uji_table`, :func:`fingerprint_eval`: UJIIndoorLoc-layout tables and their evaluation
  (``indoornav fingerprint-eval``); :func:`write_uji_tables`: a training and a test table from the survey RPs of
  site maps (one building each), so that recorded walks can be scored as single scans.

Methods: ``wifi`` (KNN, 2-2/2-3), ``wifi-diff`` (differential fingerprints, 5-13), ``wifi-profile`` (profile
matching with MD-DTW, 5.2.3; needs dead-reckoned displacements, so only through :class:`WifiLocator`),
``wifi-trilat`` (trilateration from the AP models).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np
import numpy.typing as npt

from . import _core
from ._files import atomic_path
from ._core import Config, RadioMap, StrategyError, WifiLocator, locate_dense

F64 = npt.NDArray[np.float64]

#: Every WiFi method name.
METHODS = ("wifi", "wifi-diff", "wifi-profile", "wifi-trilat")

#: Methods that locate one scan on its own (usable on fingerprint tables).
SINGLE_SCAN_METHODS = ("wifi", "wifi-diff", "wifi-trilat")

#: Probability inside the standard (1-sigma) error ellipse in 2-D, 1 - exp(-1/2) (thesis fig. 5-13: 39.4 %).
STANDARD_ELLIPSE_PROBABILITY = 1.0 - math.exp(-0.5)

__all__ = [
    "ApFit",
    "METHODS",
    "RadioMap",
    "SINGLE_SCAN_METHODS",
    "STANDARD_ELLIPSE_PROBABILITY",
    "UjiTable",
    "WifiLocator",
    "ellipse_scale",
    "error_summary",
    "fingerprint_eval",
    "localize",
    "locate_dense",
    "predict_rss_dbm",
    "read_uji_table",
    "write_uji_tables",
]


@dataclass(frozen=True)
class ApFit:
    """One AP's position and path-loss model (5-1: RSS = -10 n log10(d) - A) with its accuracy.

    ``flag`` is ``ok`` when the estimate is usable, else ``too_few_observations``, ``degenerate_geometry`` or
    ``not_converged``; the numbers are then diagnostics (NaN when nothing was computed).
    """

    flag: str
    x_m: float
    y_m: float
    n: float
    a_db: float
    cov: F64  # (4, 4) of (x, y, n, A)
    hdop: float
    rss_residual_std_db: float
    semi_major_m: float  # standard (1-sigma) ellipse
    semi_minor_m: float
    orientation_rad: float  # major axis, clockwise from north
    observations: int  # places (cells) used
    readings: int
    bounded: bool  # n or A held at a bound of its accepted range
    explained_ratio: float

    @property
    def ok(self) -> bool:
        return self.flag == "ok"

    def error_to(self, x_m: float, y_m: float) -> float:
        """Distance from the estimate to a (true) position, metres."""
        return float(math.hypot(self.x_m - x_m, self.y_m - y_m))

    def mahalanobis_to(self, x_m: float, y_m: float) -> float:
        """How many standard ellipses away a position is (1.0 = on the standard ellipse)."""
        c = self.cov[:2, :2]
        d = np.array([x_m - self.x_m, y_m - self.y_m])
        try:
            return float(math.sqrt(max(0.0, float(d @ np.linalg.solve(c, d)))))
        except np.linalg.LinAlgError:
            return math.inf


def localize(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, rss_dbm: npt.ArrayLike, config: Optional[Config] = None
) -> ApFit:
    """Localises one AP from its survey observations (5.2.1)."""
    d = _core.localize_ap(
        np.ascontiguousarray(x_m, dtype=np.float64),
        np.ascontiguousarray(y_m, dtype=np.float64),
        np.ascontiguousarray(rss_dbm, dtype=np.float64),
        config,
    )
    return ApFit(
        flag=str(d["flag"]),
        x_m=float(d["x_m"]),
        y_m=float(d["y_m"]),
        n=float(d["n"]),
        a_db=float(d["a_db"]),
        cov=np.asarray(d["cov"], dtype=np.float64),
        hdop=float(d["hdop"]),
        rss_residual_std_db=float(d["rss_residual_std_db"]),
        semi_major_m=float(d["semi_major_m"]),
        semi_minor_m=float(d["semi_minor_m"]),
        orientation_rad=float(d["orientation_rad"]),
        observations=int(d["observations"]),
        readings=int(d["readings"]),
        bounded=bool(d["bounded"]),
        explained_ratio=float(d["explained_ratio"]),
    )


def ellipse_scale(probability: float) -> float:
    """Scale of the standard ellipse that holds ``probability`` in 2-D: sqrt(-2 ln(1 - p))."""
    if not 0.0 <= probability < 1.0:
        raise ValueError("probability must be in [0, 1)")
    return math.sqrt(-2.0 * math.log(1.0 - probability))


def predict_rss_dbm(fit: ApFit, x_m: npt.ArrayLike, y_m: npt.ArrayLike, min_range_m: float = 1.0) -> F64:
    """Predicted RSS of a localised AP at points (5-1), dBm."""
    return np.asarray(
        _core.predict_rss_dbm(
            (fit.x_m, fit.y_m, fit.n, fit.a_db),
            np.ascontiguousarray(x_m, dtype=np.float64),
            np.ascontiguousarray(y_m, dtype=np.float64),
            min_range_m,
        )
    )


@dataclass(frozen=True)
class UjiTable:
    """A UJIIndoorLoc-layout table: ``rss_dbm`` (n, w) with NaN where a WAP was not detected."""

    path: Path
    wap_names: List[str]
    rss_dbm: F64
    x_m: F64
    y_m: F64
    floor: npt.NDArray[np.int32]
    building: npt.NDArray[np.int32]
    space_id: npt.NDArray[np.int64]
    relative_position: npt.NDArray[np.int64]
    user_id: npt.NDArray[np.int64]
    phone_id: npt.NDArray[np.int64]
    timestamp: npt.NDArray[np.int64]
    line: npt.NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.x_m.shape[0])


def read_uji_table(path: Union[str, Path]) -> UjiTable:
    """Reads a UJIIndoorLoc-layout CSV (errors are :class:`indoornav.ReadError` with path, line, field)."""
    d = _core.read_uji(str(path))
    return UjiTable(path=Path(path), **d)


def error_summary(errors_m: npt.ArrayLike) -> Dict[str, float]:
    """``n``, ``mean_m``, ``p50_m``, ``p75_m`` of horizontal errors (percentiles: numpy's linear
    interpolation); NaN statistics when there are none."""
    e = np.asarray(errors_m, dtype=np.float64)
    if e.size == 0:
        return {"n": 0, "mean_m": math.nan, "p50_m": math.nan, "p75_m": math.nan}
    return {
        "n": int(e.size),
        "mean_m": float(np.mean(e)),
        "p50_m": float(np.percentile(e, 50)),
        "p75_m": float(np.percentile(e, 75)),
    }


@dataclass(frozen=True)
class FingerprintEval:
    """Result of :func:`fingerprint_eval`: ``summary`` has exactly the keys of the command's JSON."""

    summary: Dict[str, Any]
    rows: int  # test rows
    located: int  # rows with an accepted fix
    reasons: Dict[str, int]  # reason code -> count
    errors_m: F64
    fixes: Dict[str, Any]


def fingerprint_eval(
    train: Union[str, Path],
    test: Union[str, Path],
    method: str = "wifi",
    config: Optional[Config] = None,
) -> FingerprintEval:
    """Locates every row of ``test`` against the radio map of ``train`` (UJIIndoorLoc layout), each row on
    its own, and scores position, building and floor.

    Only accepted fixes are scored: ``n`` counts them, ``building_hit``/``floor_hit`` are the shares of them
    with the right building/floor. ``wifi-trilat`` first localises the training table's APs.
    """
    if method not in METHODS:
        raise StrategyError(f"unknown WiFi method `{method}`; known: {', '.join(METHODS)}")
    if method not in SINGLE_SCAN_METHODS:
        raise StrategyError(
            f"`{method}` needs dead-reckoned displacements between scans; fingerprint tables hold independent "
            f"scans (use one of {', '.join(SINGLE_SCAN_METHODS)})"
        )
    rmap = RadioMap.from_uji(str(train), config)
    if method == "wifi-trilat":
        rmap.localize_aps(config)
    fx = _core.locate_uji(rmap, str(test), method, config)
    ok = np.asarray(fx["accepted"], dtype=bool)
    err = np.hypot(fx["x_m"][ok] - fx["true_x_m"][ok], fx["y_m"][ok] - fx["true_y_m"][ok])
    s: Dict[str, Any] = error_summary(err)
    n_ok = int(ok.sum())
    s["building_hit"] = float(np.mean(fx["building"][ok] == fx["true_building"][ok])) if n_ok else math.nan
    s["floor_hit"] = float(np.mean(fx["floor"][ok] == fx["true_floor"][ok])) if n_ok else math.nan
    reasons: Dict[str, int] = {}
    for r in fx["reason"]:
        reasons[r] = reasons.get(r, 0) + 1
    return FingerprintEval(
        summary=s, rows=len(ok), located=n_ok, reasons=reasons, errors_m=err, fixes=dict(fx)
    )



#: The value a UJIIndoorLoc table writes for a WAP that was not detected.
UJI_NOT_DETECTED = 100


def write_uji_tables(
    site_maps: List[Any],
    train_path: Union[str, Path],
    test_path: Union[str, Path],
    test_every: int = 4,
) -> Dict[str, int]:
    """Writes the WiFi RPs of ``site_maps`` (site maps, one building each: ``BUILDINGID`` is the position in
    the list) as two UJIIndoorLoc-layout tables: every ``test_every``-th survey walk of each map (walks 3, 7,
    ... for 4) goes to ``test_path``, the others to ``train_path``.

    One row per RP (one scan of a survey walk, placed on the walk's truth path at the scan's time). WAP
    columns are the union of the maps' BSSIDs, in order of first appearance; ``LONGITUDE``/``LATITUDE`` are the
    site-local east/north metres (each building in its own frame, as UJIIndoorLoc's buildings are only
    compared with themselves), ``FLOOR`` the RP's floor, ``USERID`` the walk's index in its map, ``PHONEID`` an
    index over the walks' device names, ``TIMESTAMP`` the scan's whole seconds into its walk. Both files are
    written atomically. Returns the number of rows in each (``train_rows``, ``test_rows``) and ``waps``.
    """
    if test_every < 2:
        raise ValueError(f"test_every must be at least 2 (got {test_every}): one walk in N is held out")
    bssid_col: Dict[str, int] = {}
    devices: Dict[str, int] = {}
    rows: List[tuple] = []  # (is_test, {col: rss}, x, y, floor, building, user, phone, t)
    for building, site in enumerate(site_maps):
        cols = [bssid_col.setdefault(b, len(bssid_col)) for b in site.aps["bssid"]]
        walks = site.walks
        phone = [devices.setdefault(w.get("device") or "", len(devices)) for w in walks]
        w = site.wifi
        rp_rss: List[Dict[int, float]] = [{} for _ in range(len(w["walk"]))]
        for rp, ap, rss in zip(w["row_rp"].tolist(), w["row_ap"].tolist(), w["row_rss_dbm"].tolist()):
            rp_rss[rp][cols[ap]] = rss
        for rp in range(len(w["walk"])):
            walk = int(w["walk"][rp])
            rows.append(
                (
                    walk % test_every == test_every - 1,
                    rp_rss[rp],
                    float(w["x_m"][rp]),
                    float(w["y_m"][rp]),
                    int(w["floor"][rp]),
                    building,
                    walk,
                    phone[walk],
                    int(w["t_s"][rp]),
                )
            )
    n_waps = len(bssid_col)
    header = [f"WAP{i + 1:03d}" for i in range(n_waps)]
    header += ["LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID", "SPACEID", "RELATIVEPOSITION", "USERID", "PHONEID"]
    header += ["TIMESTAMP"]
    counts = {"train_rows": 0, "test_rows": 0, "waps": n_waps}
    for is_test, path in ((False, train_path), (True, test_path)):
        with atomic_path(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as f:
            f.write(",".join(header) + "\n")
            for t, rss, x, y, floor, building, user, phone, ts in rows:
                if t != is_test:
                    continue
                values = [UJI_NOT_DETECTED] * n_waps
                for c, v in rss.items():
                    values[c] = round(v)  # UJIIndoorLoc holds whole dBm
                f.write(",".join(map(str, values)))
                f.write(f",{x:.3f},{y:.3f},{floor},{building},0,0,{user},{phone},{ts}\n")
                counts["test_rows" if is_test else "train_rows"] += 1
    return counts
