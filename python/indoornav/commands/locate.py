"""``indoornav locate SITE.db LOG --strategy NAME [--init truth|wifi] [--step-model FILE] --out TRAJ.csv|.geojson``:
runs one strategy on one log and writes its trajectory; when the log has truth points, prints the errors at
them (leaving out those of the given start pose, as ``indoornav evaluate`` does).

``SITE.db`` is the site map; strategies that need none (``dr``) accept ``-`` in its place. ``--step-model``
uses a step-length model stored by ``indoornav fit-steps`` instead of the default Weinberg model.

Before the run the map is checked against the log (``_core.check_site_map``): a map of another site, of other
floors, or one that knows none of the APs the log heard is refused (``ForeignMapError``, exit 2) unless
``--allow-foreign-map`` is given; a map that knows few of them gets a warning.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .. import strategies as strat
from .._core import IndoornavError, InputError
from ..config import load_config
from ..evaluate.runner import default_reader
from ..evaluate.scoring import score
from ..trajectory import Trajectory
from . import _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("locate", help="run one strategy on one log and write the trajectory (CSV or GeoJSON)")
    p.add_argument("site_map", metavar="SITE.db", help="site map file ('-' for strategies that need none)")
    p.add_argument("log", metavar="LOG", help="the log to position")
    p.add_argument("--strategy", required=True, metavar="NAME", help=f"one of: {', '.join(strat.known())}")
    p.add_argument("--init", choices=list(strat.Init.KINDS), default="truth", help="initialisation (default truth)")
    p.add_argument("--out", required=True, metavar="TRAJ.csv|.geojson", help="output file; format from the suffix")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument(
        "--step-model",
        metavar="FILE",
        help="step-length model to use (a <device>.toml written by 'indoornav fit-steps'); default: Weinberg",
    )
    p.add_argument(
        "--allow-foreign-map",
        action="store_true",
        help="position against the map even when it is of another site or floor than the log (a warning instead "
        "of an error)",
    )
    return p


def check_map_belongs(site_map: Any, rec: Any, config: Any, log: str, map_path: str, allow: bool) -> None:
    """Refuses a map of another site (ForeignMapError naming the map and the log) unless ``allow``; prints a
    warning for a map that knows few of the log's APs, or for a foreign map let through."""
    from .._core import ForeignMapError, check_site_map

    try:
        fit = check_site_map(site_map, rec, config)
    except ForeignMapError as e:
        if not allow:
            raise ForeignMapError(f"{map_path} for {log}: {e} (--allow-foreign-map to use it anyway)") from None
        print(f"indoornav locate: warning: {map_path} for {log}: {e}; used as --allow-foreign-map asks", file=sys.stderr)
        return
    for w in fit["warnings"]:
        print(f"indoornav locate: warning: {map_path} for {log}: {w}", file=sys.stderr)


def load_step_model(path: str) -> Any:
    """A stored step-length model; a missing or invalid file is an InputError naming it."""
    from ..pdr import StepModel

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"--step-model {path}: {e.strerror or e}") from None
    try:
        return StepModel.from_toml(text)
    except IndoornavError as e:
        raise InputError(f"--step-model {path}: {e}") from None


def _num(v: Any) -> Any:
    v = float(v)
    return v if np.isfinite(v) else None


def to_geojson(traj: Trajectory) -> dict[str, Any]:
    """A FeatureCollection: the track as a LineString and every fix as a Point with its outcome. Coordinates
    are site-frame metres (east, north), not WGS84: see the ``indoornav_frame`` member."""
    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {
                "type": "LineString",
                "coordinates": [[_num(x), _num(y)] for x, y in zip(traj.x_m, traj.y_m)],
            },
            "properties": {
                "kind": "track",
                "strategy": traj.strategy,
                "t_s": [_num(t) for t in traj.t_s],
                "floor": [int(f) for f in traj.floor],
                "heading_rad": [_num(h) for h in traj.heading_rad],
                "notes": list(traj.notes),
            },
        }
    ]
    for k in range(len(traj.fix_t_s)):
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [_num(traj.fix_x_m[k]), _num(traj.fix_y_m[k])]},
                "properties": {
                    "kind": "fix",
                    "t_s": _num(traj.fix_t_s[k]),
                    "source": traj.fix_source[k],
                    "used": bool(traj.fix_used[k]),
                    "reason": traj.fix_reason[k] if k < len(traj.fix_reason) else "",
                    "sigma_m": _num(traj.fix_sigma_m[k]) if k < len(traj.fix_sigma_m) else None,
                    "innovation_m": _num(traj.fix_innovation_m[k]) if k < len(traj.fix_innovation_m) else None,
                },
            }
        )
    return {
        "type": "FeatureCollection",
        "indoornav_frame": "site-local east-north metres (not WGS84)",
        "features": feats,
    }


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".csv", ".geojson", ".json"):
        raise strat.StrategyError(f"--out {out}: the suffix must be .csv or .geojson")
    inputs = [p for p in (args.log, args.site_map, args.config, args.step_model) if p and p != "-"]
    _outputs.check(("--out", args.out, _outputs.file_problem(out, inputs)))
    info = strat.info(args.strategy)
    config = load_config(args.config)
    site_map = None
    if info.needs_map:
        if args.site_map == "-":
            raise strat.StrategyError(f"strategy {args.strategy!r} needs a site map; '-' gives none")
        site_map = strat.open_site_map(args.site_map)
    rec = default_reader(Path(args.log))
    if site_map is not None:
        check_map_belongs(site_map, rec, config, args.log, args.site_map, args.allow_foreign_map)
    init = strat.Init.for_recording(args.init, rec)
    if args.step_model:
        models = strat.StepModels.given(load_step_model(args.step_model), args.step_model)
        site_map = strat.FusionModel([], config, models, site_map=site_map)
    try:
        traj = strat.run_strategy(args.strategy, site_map, rec, config, init)
    except IndoornavError as e:
        # The engine's refusals name what is missing; the user needs the file too.
        if args.log in str(e):
            raise
        raise type(e)(f"{args.log}: {e}") from None
    except Exception as e:  # a strategy's own bug: one line with its class, as evaluate reports it
        raise strat.StrategyError(f"strategy {args.strategy!r} failed: {type(e).__name__}: {e}") from None
    _outputs.require(len(traj) > 0, f"strategy {args.strategy!r} gave no position for {args.log}; {out} not written")
    # Absolute times from the log's start, whoever made the trajectory.
    traj.start_unix_ns = traj.start_unix_ns or int(rec.start_unix_ns)
    try:
        if suffix == ".csv":
            traj.to_csv(out)
        else:
            _outputs.write_text(out, json.dumps(to_geojson(traj)) + "\n")
    except OSError as e:
        raise InputError(f"cannot write {out}: {e.strerror or e}") from None
    # The truth points of the given start pose are not scored, as in indoornav evaluate.
    k = strat.scored_from(rec, args.init, config)
    n_truth = max(0, len(rec.truth_t_s) - k)
    msg = f"{args.strategy}: {len(traj)} epochs, {len(traj.fix_t_s)} fixes -> {out}"
    if n_truth:
        s = score(traj, rec.truth_t_s[k:], rec.truth_xy_m[k:], rec.truth_floor[k:]).stats()
        if s["n"]:
            msg += (
                f"; at {s['n']} of {n_truth} truth points: mean {s['mean_m']:.2f} m, p75 {s['p75_m']:.2f} m, "
                f"max {s['max_m']:.2f} m"
            )
        else:
            msg += f"; no estimate at any of the {n_truth} truth points"
    print(msg, file=sys.stderr)
    return 0
