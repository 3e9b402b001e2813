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

# One colour per strategy of the engine (15 today; room for 16), chosen to stay apart from one another and
# from the black truth marks; the second eight also draw dashed, so two tracks never look alike even to a
# reader who cannot tell some hues apart.
_COLOURS = [
    "#1f77b4",  # blue
    "#d62728",  # red
    "#2ca02c",  # green
    "#ff7f0e",  # orange
    "#9467bd",  # purple
    "#8c564b",  # brown
    "#e377c2",  # pink
    "#17becf",  # cyan
    "#bcbd22",  # olive
    "#393b79",  # indigo
    "#e7ba52",  # gold
    "#637939",  # moss
    "#843c39",  # maroon
    "#7f7f7f",  # grey
    "#00a087",  # teal
    "#a6cee3",  # light blue
]
_LINESTYLES = ["-", "--"]
TRUTH_COLOUR = "#000000"


def colour(index: int) -> str:
    """The colour of the ``index``-th strategy of a plot (16 distinct, then repeating)."""
    return _COLOURS[index % len(_COLOURS)]


def linestyle(index: int) -> str:
    """Solid for the first eight, dashed for the next eight: colour and dash together tell 16 apart."""
    return _LINESTYLES[(index % len(_COLOURS)) // 8]


def _style_index(labels: Sequence[str]) -> dict[str, int]:
    """A fixed index per label: a strategy of the engine keeps its place in the strategy table (the same
    colour in every figure of every report); other labels take the free places in order."""
    from .locate import strategies

    known = {name: k for k, (name, _, _) in enumerate(strategies())}
    out: dict[str, int] = {}
    used = set()
    for label in labels:
        name = label.split(" (", 1)[0]
        if name in known and known[name] not in used:
            out[label] = known[name]
            used.add(known[name])
    free = (k for k in range(10_000) if k not in used)
    for label in labels:
        if label not in out:
            out[label] = next(free)
    return out


def _legend_outside(ax: Axes, fontsize: str = "small") -> None:
    """The legend to the right of the axes, outside the data, so it never covers a track."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=fontsize, frameon=False)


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
    index = _style_index(list(errors_by_label))
    for label, e in errors_by_label.items():
        k = index[label]
        e = np.sort(np.asarray(e, dtype=float))
        if e.size == 0:
            continue
        p = np.arange(1, e.size + 1) / e.size
        ax.step(
            np.r_[0.0, e], np.r_[0.0, p], where="post", color=colour(k), ls=linestyle(k), label=f"{label} (n={e.size})"
        )
    ax.axhline(0.8, color="#999999", lw=0.8, ls=":")
    ax.set_xlabel("position error (m)")
    ax.set_ylabel("CDF")
    ax.set_ylim(0, 1.0)
    ax.set_xlim(left=0)
    ax.grid(True, alpha=0.3)
    if errors_by_label:
        _legend_outside(ax)


def plot_cdf(errors_by_label: Mapping[str, np.ndarray], title: str = "CDF of position errors") -> Figure:
    """One CDF curve per label over the pooled errors (m); the dotted line marks the thesis's 80 %."""
    fig = _figure(9.0, 4.8)
    fig.subplots_adjust(left=0.08, right=0.68, bottom=0.11, top=0.92)
    ax = fig.add_subplot()
    _cdf_axes(ax, errors_by_label)
    ax.set_title(title, fontsize="medium")
    return fig


def _errors_axes(ax: Axes, series: Mapping[str, tuple[np.ndarray, np.ndarray]], legend: bool = True) -> None:
    index = _style_index(list(series))
    for label, (t, e) in series.items():
        k = index[label]
        t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
        ok = np.isfinite(e)
        if np.any(ok):
            ax.plot(t[ok], e[ok], marker="o", ms=3, lw=1, color=colour(k), ls=linestyle(k), label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error (m)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if series and legend:
        _legend_outside(ax)


def plot_errors_over_time(
    series: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = "position error at the truth points"
) -> Figure:
    """Error (m) at each truth time (s) per label; truth points without an estimate are left out."""
    fig = _figure(9.0, 4.0)
    fig.subplots_adjust(left=0.08, right=0.72, bottom=0.14, top=0.9)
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
    legend: bool = True,
) -> None:
    if floor_plan is not None:
        try:
            ax.imshow(_plan_image(str(floor_plan.image_path)), extent=floor_plan.extent_m, alpha=0.45, zorder=0)
        except (OSError, ValueError, SyntaxError):
            pass  # an unreadable plan image only loses the background
    index = _style_index(list(tracks))
    for label, (x, y) in tracks.items():
        k = index[label]
        ax.plot(x, y, lw=1.3, color=colour(k), ls=linestyle(k), label=label, zorder=2)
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
    if legend:
        _legend_outside(ax, "x-small")


def plot_trajectories(
    truth_xy_m: np.ndarray,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    floor_plan: Optional[FloorPlanImage] = None,
    title: str = "trajectories",
) -> Figure:
    """Estimated tracks (east, north in m) per label with the truth points, cropped to the walk, on the
    floor-plan image when given."""
    fig = _figure(8.0, 5.5)
    fig.subplots_adjust(left=0.1, right=0.68, bottom=0.1, top=0.93)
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
    """Trajectories on the plan (left) and errors over time (right) for one walk, with one legend for both
    to the right of the figure (outside the tracks)."""
    fig = _figure(14.0, 6.0)
    fig.subplots_adjust(left=0.05, right=0.80, bottom=0.1, top=0.91, wspace=0.18)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.2]})
    _tracks_axes(left, truth_xy_m, tracks, floor_plan, legend=False)
    _errors_axes(right, errors, legend=False)
    handles, labels = left.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.81, 0.91), fontsize="small", frameon=False)
    if title:
        fig.suptitle(title, fontsize="medium")
    return fig
