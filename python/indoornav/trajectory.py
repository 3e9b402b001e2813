"""The output of a positioning strategy, in numpy arrays.

A :class:`Trajectory` holds one row per epoch (time, what made it, position, floor, heading, 2x2 position
covariance) and one row per position fix offered to the filter (source, position, sigma, used or rejected and
why, innovation, match cost). Every strategy of the engine returns one; the evaluation harness scores them.
:meth:`Trajectory.to_csv` writes the epochs in the CSV layout of ``indoornav locate --out FILE.csv``.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from typing import Any, Mapping, Union

import numpy as np

from ._files import atomic_path

#: Columns of a trajectory CSV, in order (docs/formats/trajectory.md).
CSV_COLUMNS = (
    "kind",
    "t_s",
    "unix_time_s",
    "x_m",
    "y_m",
    "floor",
    "heading_rad",
    "cov_ee_m2",
    "cov_en_m2",
    "cov_nn_m2",
)


@dataclass
class Trajectory:
    strategy: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    floor: np.ndarray
    heading_rad: np.ndarray
    cov_xy_m2: np.ndarray  # (n, 2, 2)
    fix_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fix_source: list[str] = field(default_factory=list)
    fix_x_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fix_y_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fix_sigma_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fix_used: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    fix_reason: list[str] = field(default_factory=list)
    fix_innovation_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fix_cost: np.ndarray = field(default_factory=lambda: np.zeros(0))
    notes: list[str] = field(default_factory=list)
    #: What made each epoch: ``start``, ``step``, ``wifi`` or ``mm`` (empty for a trajectory built by hand).
    kind: list[str] = field(default_factory=list)
    #: The recording's absolute start, Unix nanoseconds (0: unknown), for the CSV's ``unix_time_s``.
    start_unix_ns: int = 0

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Trajectory":
        """Builds a trajectory from the dict the native module returns."""
        names = cls.__dataclass_fields__.keys()
        return cls(**{k: d[k] for k in names if k in d})

    def __len__(self) -> int:
        return int(len(self.t_s))

    def csv_rows(self) -> list[list[str]]:
        """The epochs as CSV cells (:data:`CSV_COLUMNS`): numbers in Python's shortest round-trip form, empty
        for a value that is not finite (no heading of a WiFi fix) or not known (no absolute time)."""
        rows = []
        for k in range(len(self)):
            c = self.cov_xy_m2[k]
            unix = self.start_unix_ns * 1e-9 + float(self.t_s[k]) if self.start_unix_ns else float("nan")
            rows.append(
                [
                    self.kind[k] if k < len(self.kind) else "",
                    _fmt(self.t_s[k]),
                    _fmt(unix),
                    _fmt(self.x_m[k]),
                    _fmt(self.y_m[k]),
                    str(int(self.floor[k])),
                    _fmt(self.heading_rad[k]),
                    _fmt(c[0, 0]),
                    _fmt(c[0, 1]),
                    _fmt(c[1, 1]),
                ]
            )
        return rows

    def to_csv(self, path: Union[str, os.PathLike]) -> None:
        """Writes the epochs as CSV (:data:`CSV_COLUMNS`, one row per epoch), atomically: a failed write
        leaves no partial file."""
        with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(CSV_COLUMNS)
            w.writerows(self.csv_rows())

    def validate(self) -> None:
        """Raises ``ValueError`` when the arrays disagree in length, times go backwards or values are not finite."""
        n = len(self.t_s)
        for name in ("x_m", "y_m", "floor", "heading_rad"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"trajectory {self.strategy}: {name} has {len(getattr(self, name))} rows, t_s has {n}")
        if self.cov_xy_m2.shape != (n, 2, 2):
            raise ValueError(f"trajectory {self.strategy}: cov_xy_m2 has shape {self.cov_xy_m2.shape}, want ({n}, 2, 2)")
        if n and np.any(np.diff(self.t_s) < 0):
            raise ValueError(f"trajectory {self.strategy}: times go backwards")
        if not (np.all(np.isfinite(self.x_m)) and np.all(np.isfinite(self.y_m))):
            raise ValueError(f"trajectory {self.strategy}: non-finite positions")


def _fmt(v: Any) -> str:
    v = float(v)
    return repr(v) if np.isfinite(v) else ""
