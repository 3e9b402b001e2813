"""``indoornav locate SITE.db LOG [--strategy NAME] [--init none|truth] [--step-model FILE] --out
TRAJ.csv|.geojson [--json FILE|-] [--lenient]``: runs one strategy (default ``pf`` from nothing) on one log and
writes its trajectory; when the log has truth points, prints the errors at them (leaving out those of the given
start pose, as ``indoornav evaluate`` does). ``.geojson`` is RFC 7946 (WGS84 from the site's georeference,
:mod:`indoornav.geo`); a site without one is refused with a pointer to CSV. ``--json`` writes the run's summary.

``SITE.db`` is the site map; strategies that need none (``dr``) accept ``-`` in its place. ``--step-model``
uses a step-length model stored by ``indoornav fit-steps`` instead of the default Weinberg model.

Before the run the map is checked against the log (``_core.check_site_map``): a map of another site, of other
floors, or one that knows none of the APs the log heard is refused (``ForeignMapError``, exit 2) unless
``--allow-foreign-map`` is given; a map that knows few of them gets a warning.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Optional

from .. import export
from .. import io as nav_io
from .. import strategies as strat
from .._core import IndoornavError, InputError
from ..config import load_config
from ..evaluate.scoring import score
from ..geo import Georef, NoGeoreferenceError, georef_for
from ..trajectory import Trajectory
from . import _cli, _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "locate",
        help="run one strategy on one log and write the trajectory (CSV or GeoJSON)",
        description="Run one strategy on one log and write its trajectory: CSV in site-local metres, or RFC 7946 "
        "GeoJSON in WGS84 (needs the site's georeference). With truth points in the log, the errors at them are "
        "printed (the start pose's own point is not scored).",
        **_cli.examples(
            "indoornav locate site.db walk.txt --out walk.csv   # pf from nothing, the default",
            "indoornav locate site.db walk.txt --strategy dr+wifi+mm@dr+wifi --init truth --out walk.csv",
            "indoornav locate site.db walk.txt --strategy dr+wifi --init none --out walk.geojson --json -",
            "indoornav locate - walk.txt --strategy dr --out walk.csv   # dr needs no site map",
            "indoornav locate site.db walk.txt --strategy pf-smooth --out walk.csv   # offline: pf smoothed",
        ),
    )
    p.add_argument("site_map", metavar="SITE.db", help="site map file ('-' for strategies that need none)")
    p.add_argument("log", metavar="LOG", help="the log to position")
    p.add_argument(
        "--strategy",
        default="pf",
        metavar="NAME",
        help=f"one of: {', '.join(strat.known())} (default pf: the map-aware particle filter, which needs no start)",
    )
    p.add_argument(
        "--init",
        choices=list(strat.Init.KINDS),
        default="none",
        help="start: none (from the log alone, the default; 'wifi' is its old name) or truth (the log's first "
        "truth point and heading, for comparisons)",
    )
    p.add_argument("--out", required=True, metavar="TRAJ.csv|.geojson", help="output file; format from the suffix")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument(
        "--step-model",
        metavar="FILE",
        help="step-length model to use (a <device>.toml written by 'indoornav fit-steps'); default: Weinberg",
    )
    _cli.add_json(p, "the run's summary (epochs, fixes, errors at the truth points)")
    _cli.add_lenient(p)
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


def in_map_frame(site_map: Any, rec: Any, log: str, map_path: str) -> Any:
    """``rec`` with its truth in the map's frame (``_core.express_in_map_frame``): a log read away from its
    site's georeference (an IPIN log without its ``.cal``) has its origin elsewhere, and its start and
    errors would be off by that shift. Says so on stderr when it moved."""
    from .._core import express_in_map_frame

    moved, shift = express_in_map_frame(site_map, rec)
    if shift is not None:
        print(
            f"indoornav locate: note: {log} is in another frame than {map_path} "
            f"({rec.frame['description']}); its truth is re-expressed in the map's frame "
            f"(origin shift {shift[0]:.2f} m east, {shift[1]:.2f} m north)",
            file=sys.stderr,
        )
    return moved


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


def to_geojson(traj: Trajectory, georef: Optional[Georef] = None) -> dict[str, Any]:
    """RFC 7946 GeoJSON of ``traj`` (:func:`indoornav.export.to_geojson`); ``georef`` is required (kept
    optional in the signature only to name the problem when it is missing)."""
    if georef is None:
        raise NoGeoreferenceError("GeoJSON needs the site's georeference: pass indoornav.geo.georef_for(site_map, rec)")
    return export.to_geojson(traj, georef)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".csv", ".geojson", ".json"):
        raise strat.StrategyError(f"--out {out}: the suffix must be .csv or .geojson")
    inputs = [p for p in (args.log, args.site_map, args.config, args.step_model) if p and p != "-"]
    json_out = _cli.json_file(args)
    _outputs.check(
        ("--out", args.out, _outputs.file_problem(out, inputs)),
        ("--json", json_out, _outputs.file_problem(json_out, inputs)),
    )
    info = strat.info(args.strategy)
    config = load_config(args.config)
    site_map = None
    if info.needs_map:
        if args.site_map == "-":
            raise strat.StrategyError(f"strategy {args.strategy!r} needs a site map; '-' gives none")
        site_map = strat.open_site_map(args.site_map)
    rec = nav_io.read(args.log, strict=not args.lenient, config=config)
    if site_map is not None:
        check_map_belongs(site_map, rec, config, args.log, args.site_map, args.allow_foreign_map)
        rec = in_map_frame(site_map, rec, args.log, args.site_map)
    # GeoJSON is WGS84: a site without a georeference is refused before any work, pointing to CSV. A given
    # site map places the site on the globe even for a strategy that does not position with it (dr).
    georef = None
    if suffix != ".csv":
        given = site_map if site_map is not None or args.site_map == "-" else strat.open_site_map(args.site_map)
        georef = georef_for(given, rec)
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
        if georef is None:
            traj.to_csv(out)
        else:
            export.write_geojson(traj, out, georef)
    except OSError as e:
        raise InputError(f"cannot write {out}: {e.strerror or e}") from None
    # The truth points of the given start pose are not scored, as in indoornav evaluate.
    k = strat.scored_from(rec, args.init, config)
    n_truth = max(0, len(rec.truth_t_s) - k)
    summary: dict[str, Any] = {
        "strategy": args.strategy,
        "log": args.log,
        "init": args.init,
        "out": str(out),
        "epochs": len(traj),
        "fixes": int(len(traj.fix_t_s)),
        "fixes_used": int(sum(bool(u) for u in traj.fix_used)),
        "truth_points": n_truth,
        "georef": georef.describe() if georef is not None else None,
        "errors": None,
    }
    msg = f"{args.strategy}: {len(traj)} epochs, {len(traj.fix_t_s)} fixes -> {out}"
    if n_truth:
        s = score(traj, rec.truth_t_s[k:], rec.truth_xy_m[k:], rec.truth_floor[k:]).stats()
        summary["errors"] = {
            key: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for key, v in s.items()
            if isinstance(v, (int, float))
        }
        if s["n"]:
            msg += (
                f"; at {s['n']} of {n_truth} truth points: mean {s['mean_m']:.2f} m, p75 {s['p75_m']:.2f} m, "
                f"max {s['max_m']:.2f} m"
            )
        else:
            msg += f"; no estimate at any of the {n_truth} truth points"
    print(msg, file=sys.stderr)
    _cli.emit_json(args, summary)
    return 0
