"""``indoornav calibrate LOG... [--inject-gyro-bias-dps X,Y,Z] [--json OUT] [--plot OUT.png]``: gyro bias
estimation (thesis chapter 3) on each walk.

Per walk it prints the final bias estimate with its standard deviation, the estimate 60 s after the start,
and when the estimate settled (the convergence time: the earliest time after which the estimate stays within
``--tolerance-dps`` of its final value on every axis, for at least 5 s before the end of the walk; null when it
did not). ``--inject-gyro-bias-dps`` adds a constant bias to the raw gyro first (the test of 3.4.1: the
estimate should then move by the injection; the stream is then a raw gyro, so the bias starts from the raw
prior ``attitude.gyro_bias_initial_dps`` even on a recording whose calibrated stream the OS calibrated,
unless ``--bias-prior`` says otherwise). ``--json`` writes::

    {"walks": [{"walk", "device", "injected_dps": [x, y, z], "gyro_bias_dps": [x, y, z] (final),
                "gyro_bias_std_dps": [x, y, z], "gyro_bias_at_60s_dps": [x, y, z] or null (walk shorter than
                60 s), "converged_after_s": seconds from the start or null}]}

``--plot`` draws the bias over time per axis with the update availability marked (magnetometer updates in
magenta, quasi-static updates in green), one panel per walk, as in figs. 3-6 and 3-8.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Optional

import numpy as np

from .._core import IndoornavError, ReadError
from ..attitude import BIAS_PRIORS, GYRO_SOURCES, attitude, bias_at, convergence_time_s, flag_mask
from ..config import load_config
from ..io import FORMATS, list_logs, read
from . import _outputs

#: Walks drawn in one plot at most (the rest are listed, not drawn).
MAX_PANELS = 12


def _triple(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, got {text!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected three finite numbers X,Y,Z, got {text!r}")
    return (vals[0], vals[1], vals[2])


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("calibrate", help="estimate gyro biases on walks (thesis ch. 3): table, JSON, bias plot")
    p.add_argument("paths", nargs="+", metavar="LOG", help="log files or directories (searched recursively)")
    p.add_argument(
        "--inject-gyro-bias-dps",
        type=_triple,
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,Z",
        help="add this constant bias (deg/s, device axes) to the raw gyro first, e.g. 3,-3,3",
    )
    p.add_argument("--json", metavar="OUT", help="write the per-walk results as JSON ('-' for stdout)")
    p.add_argument("--plot", metavar="OUT.png", help="draw the bias estimates over time with update availability")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument("--format", choices=FORMATS, help="read every file as this format (default: detect)")
    p.add_argument("--gyro", choices=GYRO_SOURCES, default="calibrated", help="gyro stream to calibrate")
    p.add_argument(
        "--bias-prior",
        choices=("auto",) + BIAS_PRIORS,
        default="auto",
        help="gyro bias prior: raw, os_calibrated, or auto (attitude.gyro_bias_prior_mode; raw with an injection)",
    )
    p.add_argument(
        "--tolerance-dps", type=float, default=0.1, help="convergence tolerance around the final estimate (deg/s)"
    )
    return p


def _dps(v: Optional[np.ndarray]) -> Optional[list[float]]:
    return None if v is None else [round(float(x), 6) for x in np.degrees(v)]


def walk_result(path: str, rec: Any, res: dict[str, Any], injected_dps: tuple, tolerance_dps: float) -> dict:
    """The JSON object of one walk (the keys of the issue, in order)."""
    b = res["gyro_bias_rps"]
    s = res["gyro_bias_std_rps"]
    t = res["t_s"]
    at60 = bias_at(res, 60.0) if len(t) and t[-1] >= 60.0 else None
    return {
        "walk": path,
        "device": rec.device,
        "injected_dps": [float(x) for x in injected_dps],
        "gyro_bias_dps": _dps(b[-1]),
        "gyro_bias_std_dps": _dps(s[-1]),
        "gyro_bias_at_60s_dps": _dps(at60),
        "converged_after_s": convergence_time_s(res, math.radians(tolerance_dps)),
    }


def _fmt(v: Optional[list[float]], width: int = 6) -> str:
    return "-" if v is None else " ".join(f"{x:{width}.3f}" for x in v)


def plot(walks: list[tuple[str, dict[str, Any], dict[str, Any]]], out: str, tolerance_dps: float) -> None:
    """One panel per walk: bias per axis (deg/s) with +-1 std bands, the final estimate dashed, the
    convergence time marked, and dots where magnetometer (magenta) and quasi-static (green) updates ran."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = walks[:MAX_PANELS]
    n = len(shown)
    cols = 1 if n == 1 else 2
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(7.5 * cols, 3.2 * rows), squeeze=False)
    colours = ("tab:red", "tab:blue", "tab:orange")
    for ax, (name, res, row) in zip(axes.flat, shown):
        t = res["t_s"]
        b = np.degrees(res["gyro_bias_rps"])
        s = np.degrees(res["gyro_bias_std_rps"])
        for k, (axis, c) in enumerate(zip("xyz", colours)):
            ax.plot(t, b[:, k], color=c, lw=1.2, label=f"gyro {axis}")
            ax.fill_between(t, b[:, k] - s[:, k], b[:, k] + s[:, k], color=c, alpha=0.15, lw=0)
            ax.axhline(b[-1, k], color=c, lw=0.8, ls="--")
        lo, hi = ax.get_ylim()
        mag = flag_mask(res, "mag")
        qs = flag_mask(res, "quasi_static")
        ax.plot(t[mag], np.full(mag.sum(), lo + 0.04 * (hi - lo)), ".", color="magenta", ms=2, label="magnetometer")
        ax.plot(t[qs], np.full(qs.sum(), lo + 0.09 * (hi - lo)), ".", color="green", ms=2, label="quasi-static")
        if row["converged_after_s"] is not None:
            ax.axvline(row["converged_after_s"], color="k", lw=0.8, ls=":")
        inj = row["injected_dps"]
        title = name if len(name) < 60 else "..." + name[-57:]
        ax.set_title(f"{title}\n{row['device']}, injected {inj[0]:g},{inj[1]:g},{inj[2]:g} deg/s", fontsize=8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("gyro bias (deg/s)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="upper right", ncol=2)
    note = f"dotted: convergence (within {tolerance_dps:g} deg/s of the final value)"
    if len(walks) > MAX_PANELS:
        note += f"; {len(walks) - MAX_PANELS} more walk(s) not drawn"
    fig.suptitle(note, fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    inj_rps = tuple(math.radians(v) for v in args.inject_gyro_bias_dps)
    rows: list[dict[str, Any]] = []
    drawn: list[tuple[str, dict[str, Any], dict[str, Any]]] = []
    failed = 0
    logs: list[str] = []
    for p in args.paths:
        logs.extend(list_logs(p))
    inputs = logs + [args.config] if args.config else logs
    json_out = args.json if args.json and args.json != "-" else None
    _outputs.check(
        ("--json", json_out, _outputs.file_problem(json_out, inputs)),
        ("--plot", args.plot, _outputs.file_problem(args.plot, inputs)),
    )
    quiet = args.json == "-"
    # An injected bias turns the stream into a raw gyro, whatever the OS did to it.
    prior = None if args.bias_prior == "auto" and not any(inj_rps) else args.bias_prior
    if prior == "auto":
        prior = "raw"
    for log in logs:
        try:
            rec = read(log, format=args.format, config=config)
            if any(inj_rps):
                rec = rec.with_gyro_bias(inj_rps)
            res = attitude(rec, config, gyro=args.gyro, bias_prior=prior)
        except (ReadError, IndoornavError) as e:
            failed += 1
            print(f"{log}: {e}", file=sys.stderr)
            continue
        row = walk_result(log, rec, res, args.inject_gyro_bias_dps, args.tolerance_dps)
        rows.append(row)
        drawn.append((log, res, row))
        if not quiet:
            conv = row["converged_after_s"]
            notes = "; ".join(res["notes"])
            print(
                f"{log}\n  {rec.device or '?'}  {float(res['t_s'][-1]):.1f} s  bias {_fmt(row['gyro_bias_dps'])} "
                f"+- {_fmt(row['gyro_bias_std_dps'], 5)} deg/s  at 60 s {_fmt(row['gyro_bias_at_60s_dps'])}  "
                f"converged {'-' if conv is None else f'{conv:.1f} s'}" + (f"\n  note: {notes}" if notes else ""),
                flush=True,
            )
    _outputs.require(bool(rows), f"no walk could be calibrated ({failed} failed); nothing written")
    if args.json:
        text = json.dumps({"walks": rows}, indent=2)
        if args.json == "-":
            print(text)
        else:
            _outputs.write_text(args.json, text + "\n")
    if args.plot and drawn:
        with _outputs.atomic_path(args.plot) as tmp:
            plot(drawn, str(tmp), args.tolerance_dps)
    return 1 if failed else 0
