"""Loader of the ``rtt-canteen`` dataset (WiFi RTT + RSS in a canteen, 6 APs at known positions).

Source: https://github.com/haiyaoyu/RTT-Indoor-localization-data-set (MIT, "Copyright (c) 2022 haiyaoyu"),
Canteen scenario; see ``PROVENANCE.md`` in the dataset folder. Per loop ("circle") ``<c>13.csv`` and
``<c>24.csv`` are the cleaned files of phones M1 and M2: a relative time stamp in ms, then per AP1..AP6 the
true distance, RTT distance, RTT std and RSS (``0`` = no reading), a low-rate IMU, and the ground truth
``"[x, y]"`` in metres in the frame of ``AP_idx_Canteen.csv``.

It is a CSV dataset, so it is read here in Python (the engine never sees the files).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

#: AP index -> MAC, matched from the raw files (PROVENANCE.md).
AP_MACS: Dict[str, str] = {
    "AP1": "b0:e4:d5:39:26:89",
    "AP2": "cc:f4:11:8b:29:4d",
    "AP3": "b0:e4:d5:96:3b:95",
    "AP4": "f8:1a:2b:06:3c:0b",
    "AP5": "14:22:3b:2a:86:f5",
    "AP6": "14:22:3b:16:5a:bd",
}

AP_NAMES: Tuple[str, ...] = tuple(AP_MACS)

_CLEANED = re.compile(r"^(\d+)(13|24)\.csv$")


@dataclass(frozen=True)
class CanteenLog:
    """One cleaned per-phone file of one loop."""

    circle: int
    phone: str  # "M1" (files <c>13.csv) or "M2" (<c>24.csv)
    path: Path
    t_s: F64  # seconds from the file's first row
    xy_m: F64  # (n, 2) ground truth
    rss_dbm: F64  # (n, 6), NaN where the file has no reading (0)
    true_distance_m: F64  # (n, 6)
    rtt_distance_m: F64  # (n, 6)
    rtt_std_m: F64  # (n, 6)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def canteen_dir(root: Union[str, Path]) -> Path:
    """The ``raw_data/Canteen`` folder under ``root`` (the dataset folder, or the shared data folder)."""
    root = Path(root)
    for cand in (root, root / "raw_data" / "Canteen", root / "rtt-canteen" / "raw_data" / "Canteen"):
        if (cand / "AP_idx_Canteen.csv").is_file():
            return cand
    raise FileNotFoundError(f"no rtt-canteen Canteen folder (AP_idx_Canteen.csv) under {root}")


def load_true_aps(root: Union[str, Path]) -> Dict[str, Tuple[float, float]]:
    """True AP positions from ``AP_idx_Canteen.csv``: name -> (x_m, y_m)."""
    out: Dict[str, Tuple[float, float]] = {}
    with open(canteen_dir(root) / "AP_idx_Canteen.csv", encoding="utf-8-sig", newline="") as f:
        for i, row in enumerate(csv.reader(f)):
            if i == 0 or not row:
                continue
            try:
                out[row[0].strip()] = (float(row[1]), float(row[2]))
            except (IndexError, ValueError) as e:
                raise ValueError(f"AP_idx_Canteen.csv:{i + 1}: cannot read `{row}`: {e}") from e
    return out


def _parse_xy(text: str, where: str) -> Tuple[float, float]:
    parts = text.strip().strip("[]").split(",")
    if len(parts) != 2:
        raise ValueError(f"{where}: ground truth `{text}` is not `[x, y]`")
    return float(parts[0]), float(parts[1])


def read_log(path: Union[str, Path]) -> CanteenLog:
    """Reads one cleaned file (``<c>13.csv`` or ``<c>24.csv``)."""
    path = Path(path)
    m = _CLEANED.match(path.name)
    if not m:
        raise ValueError(f"{path}: not a cleaned rtt-canteen file name (<circle>13.csv or <circle>24.csv)")
    with open(path, encoding="utf-8-sig", newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        raise ValueError(f"{path}: no data rows")
    header = [h.strip() for h in rows[0]]

    def col(name: str) -> int:
        for i, h in enumerate(header):
            if h.endswith(name):
                return i
        raise ValueError(f"{path}:1: no column ending in `{name}`")

    c_t = col("Time Stamp (ms)")
    c_gt = col("Ground Truth")
    cols = {
        key: [col(f"{ap} {label}") for ap in AP_NAMES]
        for key, label in (
            ("true", "True Distance (m)"),
            ("rtt", "RTT Distance (m)"),
            ("std", "RTT std (m)"),
            ("rss", "RSS (dBm)"),
        )
    }
    n = len(rows) - 1
    t = np.empty(n)
    xy = np.empty((n, 2))
    arrays = {k: np.empty((n, len(AP_NAMES))) for k in cols}
    for i, row in enumerate(rows[1:]):
        where = f"{path}:{i + 2}"
        if len(row) != len(header):
            raise ValueError(f"{where}: {len(row)} fields, the header has {len(header)}")
        try:
            t[i] = float(row[c_t]) / 1000.0
            xy[i] = _parse_xy(row[c_gt], where)
            for k, cs in cols.items():
                arrays[k][i] = [float(row[c]) for c in cs]
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from e
    rss = arrays["rss"]
    rss[rss == 0.0] = np.nan  # the cleaned files write 0 where there was no reading
    return CanteenLog(
        circle=int(m.group(1)),
        phone="M1" if m.group(2) == "13" else "M2",
        path=path,
        t_s=t,
        xy_m=xy,
        rss_dbm=rss,
        true_distance_m=arrays["true"],
        rtt_distance_m=arrays["rtt"],
        rtt_std_m=arrays["std"],
    )


def load_logs(root: Union[str, Path]) -> List[CanteenLog]:
    """Every cleaned file of every loop, sorted by circle then phone."""
    d = canteen_dir(root)
    paths = sorted(
        (p for p in d.glob("*/*.csv") if _CLEANED.match(p.name)),
        key=lambda p: (int(_CLEANED.match(p.name).group(1)), p.name),  # type: ignore[union-attr]
    )
    if not paths:
        raise FileNotFoundError(f"no cleaned files (<c>13.csv, <c>24.csv) under {d}")
    return [read_log(p) for p in paths]


def ap_observations(logs: List[CanteenLog], ap: str, every: int = 1) -> Tuple[F64, F64, F64]:
    """(x_m, y_m, rss_dbm) of every row with a reading of ``ap``, taking every ``every``-th row of each
    file (``every=10`` thins the survey to a tenth)."""
    if ap not in AP_NAMES:
        raise KeyError(f"unknown AP `{ap}`; known: {', '.join(AP_NAMES)}")
    if every < 1:
        raise ValueError("every must be >= 1")
    j = AP_NAMES.index(ap)
    xs, ys, rs = [], [], []
    for log in logs:
        sel = slice(None, None, every)
        xy, r = log.xy_m[sel], log.rss_dbm[sel, j]
        ok = ~np.isnan(r)
        xs.append(xy[ok, 0])
        ys.append(xy[ok, 1])
        rs.append(r[ok])
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(rs)


def evaluate_ap_localization(
    root: Union[str, Path],
    every: int = 1,
    phones: Tuple[str, ...] = ("M1", "M2"),
    config: "Optional[object]" = None,
    logs: Optional[List[CanteenLog]] = None,
) -> List[Dict[str, object]]:
    """Localises the six APs from the RSS of the given phones (every ``every``-th row) with
    :func:`indoornav.wifi.localize` and compares with ``AP_idx_Canteen.csv``. One dict per AP: ``ap``,
    ``flag``, ``error_m``, ``x_m``, ``y_m``, ``n``, ``a_db``, ``semi_major_m``, ``semi_minor_m``,
    ``mahalanobis`` (truth in standard ellipses), ``observations`` (places), ``readings``,
    ``rss_residual_std_db``, ``bounded``. ``logs`` saves reading the files again."""
    from .wifi import localize  # late import: keeps this loader usable without the native module

    logs = [log for log in (load_logs(root) if logs is None else logs) if log.phone in phones]
    truth = load_true_aps(root)
    out: List[Dict[str, object]] = []
    for ap in AP_NAMES:
        x, y, r = ap_observations(logs, ap, every)
        fit = localize(x, y, r, config)  # type: ignore[arg-type]
        tx, ty = truth[ap]
        out.append(
            {
                "ap": ap,
                "flag": fit.flag,
                "error_m": fit.error_to(tx, ty),
                "x_m": fit.x_m,
                "y_m": fit.y_m,
                "n": fit.n,
                "a_db": fit.a_db,
                "semi_major_m": fit.semi_major_m,
                "semi_minor_m": fit.semi_minor_m,
                "mahalanobis": fit.mahalanobis_to(tx, ty),
                "observations": fit.observations,
                "readings": fit.readings,
                "rss_residual_std_db": fit.rss_residual_std_db,
                "bounded": fit.bounded,
            }
        )
    return out


def markdown_table(rows: List[Dict[str, object]]) -> str:
    """The rows of :func:`evaluate_ap_localization` as a Markdown table."""
    lines = [
        "| AP | flag | error m | n | A dB | ellipse m (1 sigma) | truth in ellipses | places / readings | resid dB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        bound = " (at bound)" if r["bounded"] else ""
        lines.append(
            f"| {r['ap']} | {r['flag']} | {r['error_m']:.2f} | {r['n']:.2f}{bound} | {r['a_db']:.1f} "
            f"| {r['semi_major_m']:.2f} x {r['semi_minor_m']:.2f} | {r['mahalanobis']:.1f} "
            f"| {r['observations']} / {r['readings']} | {r['rss_residual_std_db']:.2f} |"
        )
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m indoornav.rtt_canteen [DATASET_DIR]``: prints the AP-localization tables."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    root = Path(args[0]) if args else Path("data/rtt-canteen")
    logs = load_logs(root)
    for title, every, phones in (
        ("all rows, both phones", 1, ("M1", "M2")),
        ("every 10th row, both phones", 10, ("M1", "M2")),
        ("all rows, phone M1 only", 1, ("M1",)),
        ("all rows, phone M2 only", 1, ("M2",)),
    ):
        print(f"\n### {title}\n")
        print(markdown_table(evaluate_ap_localization(root, every, phones, logs=logs)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
