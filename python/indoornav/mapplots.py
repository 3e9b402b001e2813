"""Plots of a site map, drawn over the floor plan where the dataset has one.

- :func:`plot_magnetic_intensity`: magnetic RPs coloured by total intensity B (thesis fig. 4-4).
- :func:`plot_weighted_ap_count`: WiFi RPs coloured by the weighted AP count (fig. 5-12, same dBm bands).
- :func:`plot_ap_estimates`: AP position estimates with their standard confidence ellipses (fig. 5-13; the
  1-sigma ellipse holds 39.4 % in 2-D), optionally against true AP positions.
- :func:`plot_survey_quality`: walked hull, thin cells, and magnetic distinctiveness over 10-step windows
  along the paths (the spatial view of fig. 4-5), with the distribution of window ranges.
- :func:`save_map_plots`: all of the above as PNG files in a directory (``indoornav map-plot``).

Coordinates are the site frame in metres (x east / right on the plan, y north / up on the plan). A floor-plan
image covers ``[x_min_m, x_min_m + width_m] x [y_min_m, y_min_m + height_m]`` with its first row at the top.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np

from ._core import SiteMap

PathLike = Union[str, "os.PathLike[str]"]

#: Band edges (dBm) and weights of the weighted AP count, thesis 5.5.1.
WAP_BANDS = ((-60.0, 1.0), (-70.0, 0.75), (-85.0, 0.5))

# The standard (1-sigma) ellipse of a 2-D Gaussian holds 1 - exp(-1/2) = 39.35 % of the probability.
STANDARD_ELLIPSE_PROBABILITY = 1.0 - np.exp(-0.5)


def _plt():
    import matplotlib

    if not os.environ.get("DISPLAY") and matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def find_floor_image(map: SiteMap, search_dirs: Iterable[PathLike] = ()) -> Optional[Path]:
    """The floor-plan image file of ``map``, or None: the stored path as it is, then relative to each of
    ``search_dirs``, then next to each survey log."""
    fp = map.floor_plan
    if not fp or not fp.get("image_path"):
        return None
    p = Path(fp["image_path"])
    candidates = [p] if p.is_absolute() else []
    if not p.is_absolute():
        candidates.append(p)
        candidates += [Path(d) / p for d in search_dirs]
        for w in map.walks:
            src = Path(w["source_path"])
            for parent in list(src.parents)[:4]:
                candidates.append(parent / p)
                candidates.append(parent / p.name)
    for c in candidates:
        if c.is_file():
            return c
    return None


def draw_floor_plan(ax: Any, map: SiteMap, search_dirs: Iterable[PathLike] = (), alpha: float = 0.6) -> bool:
    """Draws the floor-plan image under the data, in its metric extent. Returns False when there is none."""
    fp = map.floor_plan
    img_path = find_floor_image(map, search_dirs)
    if fp is None or img_path is None:
        return False
    plt = _plt()
    try:
        img = plt.imread(str(img_path))
    except (OSError, ValueError, SyntaxError):
        return False
    x0, y0 = fp["x_min_m"], fp["y_min_m"]
    # origin="upper": image row 0 is drawn at the top edge (y0 + height), as the plan's y axis points up.
    ax.imshow(img, extent=(x0, x0 + fp["width_m"], y0, y0 + fp["height_m"]), origin="upper", alpha=alpha, zorder=0)
    return True


def _new_axes(ax: Any, title: str):
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 7), dpi=100)
    else:
        fig = ax.figure
    ax.set_title(title)
    ax.set_xlabel("x (east / plan right), m")
    ax.set_ylabel("y (north / plan up), m")
    ax.set_aspect("equal", adjustable="box")
    return fig, ax


def _zoom_to(ax: Any, x: np.ndarray, y: np.ndarray, margin_ratio: float = 0.08, min_margin_m: float = 5.0) -> None:
    """Limits the view to the data (plus a margin) so the floor plan around it does not shrink it."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return
    x0, x1, y0, y1 = x[ok].min(), x[ok].max(), y[ok].min(), y[ok].max()
    m = max(min_margin_m, margin_ratio * max(x1 - x0, y1 - y0))
    ax.set_xlim(x0 - m, x1 + m)
    ax.set_ylim(y0 - m, y1 + m)


def _all_rp_xy(map: SiteMap, floor: Optional[int]) -> tuple[np.ndarray, np.ndarray]:
    mag, wifi = map.mag, map.wifi
    mk = _floor_mask(mag["path_floor"][mag["path"]] if len(mag["path"]) else np.array([], int), floor)
    wk = _floor_mask(wifi["floor"], floor)
    return np.r_[mag["x_m"][mk], wifi["x_m"][wk]], np.r_[mag["y_m"][mk], wifi["y_m"][wk]]


def _floor_mask(values: np.ndarray, floor: Optional[int]) -> np.ndarray:
    return np.ones(len(values), dtype=bool) if floor is None else values == floor


def _default_floor(map: SiteMap, floor: Optional[int]) -> Optional[int]:
    if floor is not None:
        return floor
    floors = map.floors
    return floors[0] if len(floors) == 1 else None


def plot_magnetic_intensity(
    map: SiteMap, ax: Any = None, floor: Optional[int] = None, search_dirs: Iterable[PathLike] = (), feature: str = "b_ut"
):
    """Magnetic RPs coloured by ``feature`` (``b_ut``, ``b_d_ut`` or ``b_h_ut``), microtesla (fig. 4-4)."""
    floor = _default_floor(map, floor)
    names = {"b_ut": "total intensity B", "b_d_ut": "vertical intensity B_D", "b_h_ut": "horizontal intensity B_H"}
    fig, ax = _new_axes(ax, f"Magnetic RPs: {names.get(feature, feature)}" + ("" if floor is None else f", floor {floor}"))
    draw_floor_plan(ax, map, search_dirs)
    mag = map.mag
    keep = _floor_mask(mag["path_floor"][mag["path"]] if len(mag["path"]) else np.array([], int), floor)
    x, y, v = mag["x_m"][keep], mag["y_m"][keep], mag[feature][keep]
    if len(v):
        lo, hi = np.percentile(v, [1, 99])
        sc = ax.scatter(x, y, c=v, s=2, cmap="jet", vmin=lo, vmax=hi, zorder=2, linewidths=0)
        label = {"b_ut": "B", "b_d_ut": "B_D", "b_h_ut": "B_H"}.get(feature, feature)
        fig.colorbar(sc, ax=ax, label=f"{label}, uT (1 G = 100 uT; colours clipped to p1..p99)", shrink=0.8)
        _zoom_to(ax, x, y)
    else:
        ax.text(0.5, 0.5, "no magnetic RPs", transform=ax.transAxes, ha="center")
    return fig


def wap_band_weights(rss_dbm: np.ndarray) -> np.ndarray:
    """Weight of each RSS in the weighted AP count (thesis 5.5.1): 1 above -60 dBm, 0.75 down to -70, 0.5
    down to -85, 0 below."""
    rss = np.asarray(rss_dbm, dtype=float)
    return np.where(rss > -60.0, 1.0, np.where(rss > -70.0, 0.75, np.where(rss >= -85.0, 0.5, 0.0)))


def plot_weighted_ap_count(map: SiteMap, ax: Any = None, floor: Optional[int] = None, search_dirs: Iterable[PathLike] = ()):
    """WiFi RPs coloured by their weighted AP count (fig. 5-12)."""
    from .survey import weighted_ap_counts

    floor = _default_floor(map, floor)
    fig, ax = _new_axes(ax, "WiFi RPs: weighted AP count" + ("" if floor is None else f", floor {floor}"))
    draw_floor_plan(ax, map, search_dirs)
    wifi = map.wifi
    wap = weighted_ap_counts(map)
    keep = _floor_mask(wifi["floor"], floor)
    if keep.any():
        sc = ax.scatter(wifi["x_m"][keep], wifi["y_m"][keep], c=wap[keep], s=12, cmap="viridis", zorder=2, linewidths=0)
        _zoom_to(ax, wifi["x_m"][keep], wifi["y_m"][keep])
        fig.colorbar(
            sc, ax=ax, shrink=0.8, label="weighted AP count (>-60 dBm: 1, -70..-60: 0.75, -85..-70: 0.5, below: 0)"
        )
    else:
        ax.text(0.5, 0.5, "no WiFi RPs", transform=ax.transAxes, ha="center")
    return fig


def ellipse_points(cov_xy: np.ndarray, scale: float = 1.0, n: int = 64) -> np.ndarray:
    """Points (n, 2) of the ``scale``-sigma ellipse of a 2x2 covariance, centred at the origin."""
    cov = 0.5 * (np.asarray(cov_xy, dtype=float) + np.asarray(cov_xy, dtype=float).T)
    vals, vecs = np.linalg.eigh(cov)
    vals = np.clip(vals, 0.0, None)
    t = np.linspace(0.0, 2.0 * np.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)], axis=1)
    return scale * circle @ (vecs * np.sqrt(vals)).T


def plot_ap_estimates(
    map: SiteMap,
    ax: Any = None,
    floor: Optional[int] = None,
    search_dirs: Iterable[PathLike] = (),
    truth_xy_m: Optional[dict[str, Sequence[float]]] = None,
    max_ellipse_m: float = 60.0,
):
    """AP estimates with standard (1-sigma, 39.4 %) confidence ellipses (fig. 5-13). ``truth_xy_m`` maps
    BSSIDs to true (x, y) to draw next to the estimates. Ellipses wider than ``max_ellipse_m`` are left out
    (their APs are drawn hollow)."""
    floor = _default_floor(map, floor)
    fig, ax = _new_axes(ax, "AP estimates with standard ellipses (39.4 %)" + ("" if floor is None else f", floor {floor}"))
    draw_floor_plan(ax, map, search_dirs)
    wifi = map.wifi
    keep = _floor_mask(wifi["floor"], floor)
    ax.scatter(wifi["x_m"][keep], wifi["y_m"][keep], s=3, c="0.6", zorder=1, label="WiFi RPs", linewidths=0)
    aps = map.aps
    ok = np.isfinite(aps["x_m"])
    n_drawn = 0
    for i in np.flatnonzero(ok):
        cov = aps["cov"][i][:2, :2]
        pts = ellipse_points(cov)
        big = not np.all(np.isfinite(pts)) or np.ptp(pts[:, 0]) > max_ellipse_m or np.ptp(pts[:, 1]) > max_ellipse_m
        x, y = aps["x_m"][i], aps["y_m"][i]
        if big:
            ax.plot([x], [y], "o", mfc="none", mec="tab:red", ms=4, zorder=3)
        else:
            ax.plot(x + pts[:, 0], y + pts[:, 1], "-", color="tab:blue", lw=0.5, alpha=0.6, zorder=3)
            ax.plot([x], [y], "o", color="tab:red", ms=3, zorder=4)
            n_drawn += 1
    if truth_xy_m:
        for bssid, xy in truth_xy_m.items():
            ax.plot([xy[0]], [xy[1]], "k^", ms=7, zorder=5)
            if bssid in aps["bssid"]:
                i = aps["bssid"].index(bssid)
                if np.isfinite(aps["x_m"][i]):
                    ax.plot([xy[0], aps["x_m"][i]], [xy[1], aps["y_m"][i]], "k:", lw=0.8, zorder=5)
    xs, ys = _all_rp_xy(map, floor)
    _zoom_to(ax, np.r_[xs, aps["x_m"][ok]], np.r_[ys, aps["y_m"][ok]])
    flags: dict[str, int] = {}
    for f in aps["flag"]:
        flags[f or "unflagged"] = flags.get(f or "unflagged", 0) + 1
    ax.text(
        0.01,
        0.01,
        f"{int(ok.sum())} localised ({n_drawn} with ellipses under {max_ellipse_m:g} m, the rest hollow)\n"
        + ", ".join(f"{k}: {v}" for k, v in sorted(flags.items())),
        transform=ax.transAxes,
        fontsize=7,
        va="bottom",
        bbox=dict(facecolor="white", alpha=0.7, lw=0),
    )
    return fig


def plot_survey_quality(
    map: SiteMap,
    quality: Optional[dict[str, Any]] = None,
    floor: Optional[int] = None,
    search_dirs: Iterable[PathLike] = (),
    window_steps: int = 10,
):
    """Left: walked hull, thin cells (no RP within the coverage radius), and the B range over each
    ``window_steps``-step window at the window's end. Right: the distribution of window ranges of B, B_D, B_H
    (the statistics of fig. 4-5)."""
    from .survey import magnetic_windows, survey_quality

    plt = _plt()
    floor = _default_floor(map, floor)
    q = quality if quality is not None else survey_quality(map)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 6.5), dpi=100, gridspec_kw={"width_ratios": [1.6, 1]})
    _new_axes(ax, "Survey quality: thin cells and magnetic distinctiveness" + ("" if floor is None else f", floor {floor}"))
    draw_floor_plan(ax, map, search_dirs, alpha=0.4)
    cell = q["cell_m"]
    for f in q["floors"]:
        if floor is not None and f["floor"] != floor:
            continue
        hx, hy = np.asarray(f.get("hull_x_m", [])), np.asarray(f.get("hull_y_m", []))
        if len(hx) >= 3:
            ax.plot(np.r_[hx, hx[:1]], np.r_[hy, hy[:1]], "k--", lw=0.8, zorder=2)
        tx, ty = np.asarray(f.get("thin_cells_x_m", [])), np.asarray(f.get("thin_cells_y_m", []))
        if len(tx):
            from matplotlib.collections import PatchCollection

            cells = [plt.Rectangle((x - cell / 2, y - cell / 2), cell, cell) for x, y in zip(tx, ty)]
            ax.add_collection(PatchCollection(cells, facecolor="tab:red", alpha=0.25, lw=0, zorder=1))
    w = magnetic_windows(map, window_steps)
    mag = map.mag
    if len(w["x_m"]):
        wfloor = mag["path_floor"][w["path"].astype(int)]
        keep = _floor_mask(wfloor, floor)
        rng = w["range_ut"][keep, 0]
        vmax = float(np.percentile(rng, 95)) if len(rng) else 1.0
        sc = ax.scatter(w["x_m"][keep], w["y_m"][keep], c=rng, s=4, cmap="viridis", vmin=0.0, vmax=vmax, zorder=3, linewidths=0)
        fig.colorbar(sc, ax=ax, shrink=0.8, label=f"range of B over {window_steps} steps, uT (red cells: thin)")
        thr = q["magnetic"]["min_range_ut"]
        for k, (name, color) in enumerate((("B", "tab:blue"), ("B_D", "tab:orange"), ("B_H", "tab:green"))):
            r = w["range_ut"][keep, k]
            ax2.hist(r, bins=40, histtype="step", color=color, label=name)
        ax2.axvline(thr, color="k", ls="--", lw=0.8, label=f"threshold {thr:.0f} uT")
        ratio = q["magnetic"]["distinctive_ratio"]
        ax2.set_title(f"{window_steps}-step windows: {ratio * 100:.0f} % with B range >= threshold")
        ax2.legend(fontsize=8)
    else:
        ax2.text(0.5, 0.5, "no magnetic windows", transform=ax2.transAxes, ha="center")
    xs, ys = _all_rp_xy(map, floor)
    _zoom_to(ax, xs, ys)
    ax2.set_xlabel("range over window (uT)")
    ax2.set_ylabel("windows")
    fig.tight_layout()
    return fig


def save_map_plots(
    map: SiteMap,
    out_dir: PathLike,
    search_dirs: Iterable[PathLike] = (),
    dpi: int = 100,
    truth_ap_xy_m: Optional[dict[str, Sequence[float]]] = None,
    quality: Optional[dict[str, Any]] = None,
) -> list[Path]:
    """Writes every map plot as PNG into ``out_dir`` (created if needed), one set per floor for multi-floor
    maps. Returns the written paths."""
    from .survey import survey_quality

    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    search = list(search_dirs)
    floors: list[Optional[int]] = list(map.floors) if len(map.floors) > 1 else [None]
    q = quality if quality is not None else survey_quality(map)
    written = []
    for floor in floors:
        suffix = "" if floor is None else f"_floor{floor}"
        figs = {
            f"magnetic_intensity{suffix}.png": plot_magnetic_intensity(map, floor=floor, search_dirs=search),
            f"weighted_ap_count{suffix}.png": plot_weighted_ap_count(map, floor=floor, search_dirs=search),
            f"ap_estimates{suffix}.png": plot_ap_estimates(map, floor=floor, search_dirs=search, truth_xy_m=truth_ap_xy_m),
            f"survey_quality{suffix}.png": plot_survey_quality(map, quality=q, floor=floor, search_dirs=search),
        }
        for name, fig in figs.items():
            p = out / name
            fig.savefig(p, dpi=dpi)
            plt.close(fig)
            written.append(p)
    return written
