"""The output of a positioning strategy, in numpy arrays.

A :class:`Trajectory` holds one row per epoch (time, position, floor, heading, 2x2 position covariance) and
one row per position fix offered to the filter (source, position, sigma, used or rejected and why, innovation,
match cost). Every strategy of the engine returns one; the evaluation harness scores them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np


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

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Trajectory":
        """Builds a trajectory from the dict the native module returns."""
        names = cls.__dataclass_fields__.keys()
        return cls(**{k: d[k] for k in names if k in d})

    def __len__(self) -> int:
        return int(len(self.t_s))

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
