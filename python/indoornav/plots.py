"""Plots of evaluation results (matplotlib, drawn off-screen with the Agg canvas; pyplot and its global
backend are never touched, so importing this module changes nothing in a notebook).

- :func:`plot_cdf`: the CDF of the position errors of every strategy (as thesis fig. 5-25).
- :func:`plot_errors_over_time`: the error at each truth time of one walk, per strategy (as fig. 5-24).
- :func:`plot_trajectories`: the estimated tracks of one walk with the truth points, on the floor-plan image when
  the dataset has one (as fig. 5-22).
- :func:`plot_walk`: the last two side by side (the per-walk figure of the report).

Each returns a :class:`matplotlib.figure.Figure`; :func:`save` writes it, :func:`png_bytes` encodes it.
"""

from __future__ import annotations

import io
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .datasets import FloorPlanImage

_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
TRUTH_COLOUR = "#000000"


def colour(index: int) -> str:
    return _COLOURS[index % len(_COLOURS)]


def _figure(width_in: float, height_in: float) -> Figure:
    # Fixed margins rather than constrained layout: a report draws dozens of these, and layout solving doubled
    # the drawing time.
    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Union[str, Path], dpi: int = 100) -> None:
    fig.savefig(path, dpi=dpi)


def png_bytes(fig: Figure, dpi: int = 80) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _cdf_axes(ax: Axes, errors_by_label: Mapping[str, np.ndarray]) -> None:
    for k, (label, e) in enumerate(errors_by_label.items()):
        e = np.sort(np.asarray(e, dtype=float))
        if e.size == 0:
            continue
        p = np.arange(1, e.size + 1) / e.size
        ax.step(np.r_[0.0, e], np.r_[0.0, p], where="post", color=colour(k), label=f"{label} (n={e.size})")
    ax.axhline(0.8, color="#999999", lw=0.8, ls=":")
    ax.set_xlabel("position error (m)")
    ax.set_ylabel("CDF")
    ax.set_ylim(0, 1.0)
    ax.set_xlim(left=0)
    ax.grid(True, alpha=0.3)
    if errors_by_label:
        ax.legend(loc="lower right", fontsize="small")


def plot_cdf(errors_by_label: Mapping[str, np.ndarray], title: str = "CDF of position errors") -> Figure:
    """One CDF curve per label over the pooled errors (m); the dotted line marks the thesis's 80 %."""
    fig = _figure(6.0, 4.0)
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.13, top=0.92)
    ax = fig.add_subplot()
    _cdf_axes(ax, errors_by_label)
    ax.set_title(title, fontsize="medium")
    return fig


def _errors_axes(ax: Axes, series: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    for k, (label, (t, e)) in enumerate(series.items()):
        t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
        ok = np.isfinite(e)
        if np.any(ok):
            ax.plot(t[ok], e[ok], "o-", ms=3, lw=1, color=colour(k), label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error (m)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if series:
        ax.legend(loc="upper left", fontsize="small")


def plot_errors_over_time(
    series: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = "position error at the truth points"
) -> Figure:
    """Error (m) at each truth time (s) per label; truth points without an estimate are left out."""
    fig = _figure(6.0, 3.2)
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.16, top=0.9)
    ax = fig.add_subplot()
    _errors_axes(ax, series)
    ax.set_title(title, fontsize="medium")
    return fig


@lru_cache(maxsize=4)
def _plan_image(path: str) -> np.ndarray:
    from matplotlib.image import imread

    return imread(path)


def _bounds(
    truth_xy_m: np.ndarray, tracks: Sequence[tuple[np.ndarray, np.ndarray]], margin_m: float
) -> Optional[tuple[float, float, float, float]]:
    xs = [np.asarray(truth_xy_m, dtype=float).reshape(-1, 2)[:, 0]] + [np.asarray(x, dtype=float) for x, _ in tracks]
    ys = [np.asarray(truth_xy_m, dtype=float).reshape(-1, 2)[:, 1]] + [np.asarray(y, dtype=float) for _, y in tracks]
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    ok = np.isfinite(x) & np.isfinite(y)
    if not np.any(ok):
        return None
    x0, x1, y0, y1 = x[ok].min(), x[ok].max(), y[ok].min(), y[ok].max()
    half = max(x1 - x0, y1 - y0) / 2 + margin_m
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return cx - half, cx + half, cy - half, cy + half


def _tracks_axes(
    ax: Axes,
    truth_xy_m: np.ndarray,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    floor_plan: Optional[FloorPlanImage],
    margin_m: float = 8.0,
) -> None:
    if floor_plan is not None:
        try:
            ax.imshow(_plan_image(str(floor_plan.image_path)), extent=floor_plan.extent_m, alpha=0.45, zorder=0)
        except (OSError, ValueError, SyntaxError):
            pass  # an unreadable plan image only loses the background
    for k, (label, (x, y)) in enumerate(tracks.items()):
        ax.plot(x, y, "-", lw=1.2, color=colour(k), label=label, zorder=2)
        if len(x):
            ax.plot([x[0]], [y[0]], "o", ms=4, color=colour(k), zorder=3)
    txy = np.asarray(truth_xy_m, dtype=float).reshape(-1, 2)
    if len(txy):
        ax.plot(txy[:, 0], txy[:, 1], "--", lw=0.8, color=TRUTH_COLOUR, alpha=0.6, zorder=3)
        ax.plot(txy[:, 0], txy[:, 1], "^", ms=5, color=TRUTH_COLOUR, label="truth points", zorder=4)
        ax.plot(txy[:1, 0], txy[:1, 1], "s", ms=7, mfc="none", color=TRUTH_COLOUR, label="start", zorder=4)
    b = _bounds(txy, list(tracks.values()), margin_m)
    if b is not None:
        ax.set_xlim(b[0], b[1])
        ax.set_ylim(b[2], b[3])
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, alpha=0.2)
    ax.legend(loc="upper right", fontsize="x-small")  # "best" searches every point: slow on long tracks


def plot_trajectories(
    truth_xy_m: np.ndarray,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    floor_plan: Optional[FloorPlanImage] = None,
    title: str = "trajectories",
) -> Figure:
    """Estimated tracks (east, north in m) per label with the truth points, cropped to the walk, on the
    floor-plan image when given."""
    fig = _figure(5.5, 5.0)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.1, top=0.93)
    ax = fig.add_subplot()
    _tracks_axes(ax, truth_xy_m, tracks, floor_plan)
    ax.set_title(title, fontsize="medium")
    return fig


def plot_walk(
    truth_xy_m: np.ndarray,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    errors: Mapping[str, tuple[np.ndarray, np.ndarray]],
    floor_plan: Optional[FloorPlanImage] = None,
    title: str = "",
) -> Figure:
    """Trajectories on the plan (left) and errors over time (right) for one walk."""
    fig = _figure(10.0, 4.2)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.9, wspace=0.22)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
    _tracks_axes(left, truth_xy_m, tracks, floor_plan)
    _errors_axes(right, errors)
    if title:
        fig.suptitle(title, fontsize="medium")
    return fig
