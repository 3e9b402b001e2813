"""``indoornav evaluate DATASET_DIR --protocol loo|folds|cross-device|map [--map SITE.db] --strategies NAME,...|all [--init truth|none]
[--json FILE|-] [--report DIR] [--jobs N] [--no-progress] [--lenient]``: every strategy over every fold of a protocol, scored at the truth
points; prints the table (thesis 5-2/5-3 layout), writes the JSON and the HTML report.

Exit code: 0 when every strategy ran on every walk, 1 when some runs failed (listed with their reasons), 2 on an
error that stops the evaluation (no logs, unknown strategy, protocol that does not apply).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Optional

from .. import datasets
from ..datasets import FloorPlanImage
from .. import io as nav_io
from .._core import InputError
from .. import strategies as strat
from ..config import load_config
from ..evaluate import PROTOCOLS, evaluate, table_markdown, to_json
from . import _cli, _outputs

EXIT_OK, EXIT_PARTIAL = 0, 1


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate",
        help="run strategies over a dataset by protocol and score them at the truth points",
        description="Run strategies over the folds of a protocol on a dataset folder (format detected) and score "
        "them at the truth points. Each fold's site map is built from its training walks only.",
        **_cli.examples(
            "indoornav evaluate data/ipin2023-floor0 --protocol folds --strategies all --report out/ipin",
            "indoornav evaluate data/ilc2020-site2-F2 --protocol loo --strategies dr,dr+wifi --json - --no-progress",
            "indoornav evaluate mysite/ --protocol loo --strategies all --report out/ --floor-plan plan.png "
            "--plan-extent-m 0,0,60,40",
        ),
    )
    p.add_argument("dataset", metavar="DATASET_DIR", help="folder of logs (ILC 2.0, IPIN, canonical)")
    p.add_argument("--protocol", required=True, choices=list(PROTOCOLS), help="how walks are split into folds")
    p.add_argument(
        "--strategies",
        required=True,
        metavar="NAME,...|all",
        help=f"comma-separated strategy names, or all available; known: {', '.join(strat.known())}",
    )
    p.add_argument(
        "--map",
        metavar="SITE.db",
        help="protocol map: the site map (indoornav survey --out) every walk is positioned against",
    )
    p.add_argument(
        "--test-every",
        type=int,
        default=1,
        metavar="N",
        help="run only every N-th test walk of the protocol, each with its fold's map (a quick look at a large "
        "dataset; default 1: all)",
    )
    p.add_argument("--init", choices=list(strat.Init.KINDS), default="truth", help="initialisation (default truth)")
    p.add_argument(
        "--smooth",
        action="store_true",
        help=f"also run the offline smoother of pf ({strat.SMOOTHED_PF}: every position given the whole walk), "
        "scored in its own column beside the causal pf; needs pf among the strategies",
    )
    _cli.add_json(p, "the result (docs/schemas/evaluate.schema.json)")
    p.add_argument("--report", metavar="DIR", help="write the HTML report (index.html) and the tables into DIR")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes (0: one per CPU; default 1)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument(
        "--floor-plan",
        metavar="IMAGE",
        help="floor-plan image (PNG/JPEG) to draw the report's tracks on, for logs that ship none; needs --plan-extent-m",
    )
    p.add_argument(
        "--plan-extent-m",
        metavar="X0,Y0,WIDTH,HEIGHT",
        help="where the --floor-plan image lies in the site frame: its lower-left corner and size, metres",
    )
    _cli.add_progress(p)
    _cli.add_lenient(p)
    return p


def floor_plan_arg(image: Optional[str], extent: Optional[str]) -> Optional[FloorPlanImage]:
    """The ``--floor-plan`` / ``--plan-extent-m`` pair as a plan, None when neither is given; an InputError
    names the flag for a missing partner, an unreadable image or a bad extent."""
    if image is None and extent is None:
        return None
    if image is None or extent is None:
        raise InputError("--floor-plan IMAGE and --plan-extent-m X0,Y0,WIDTH,HEIGHT go together; give both")
    path = Path(image)
    if not path.is_file():
        raise InputError(f"--floor-plan {image}: no such file")
    try:
        from PIL import Image

        with Image.open(path) as im:
            im.verify()
    except Exception as e:  # PIL raises many kinds for a file that is not an image
        raise InputError(f"--floor-plan {image}: not an image PIL can read ({type(e).__name__}: {e})") from None
    parts = extent.split(",")
    try:
        x0, y0, width, height = (float(v) for v in parts)
    except ValueError:
        raise InputError(f"--plan-extent-m {extent}: want four numbers X0,Y0,WIDTH,HEIGHT (metres)") from None
    if not all(math.isfinite(v) for v in (x0, y0, width, height)) or width <= 0 or height <= 0:
        raise InputError(f"--plan-extent-m {extent}: the corner must be finite and WIDTH, HEIGHT positive")
    return FloorPlanImage(path.resolve(), x0, y0, width, height)


def run(args: argparse.Namespace) -> int:
    if args.jobs < 0:
        raise strat.StrategyError(f"--jobs must be 0 (one per CPU) or more, not {args.jobs}")
    names = strat.resolve(args.strategies)
    if args.smooth:
        if "pf" not in names:
            raise strat.StrategyError("--smooth smooths the particle filter: name pf among --strategies")
        if strat.SMOOTHED_PF not in names:
            names.insert(names.index("pf") + 1, strat.SMOOTHED_PF)
    inputs = [args.dataset] + [p for p in (args.config, args.floor_plan, args.map) if p]
    json_out = _cli.json_file(args)
    _outputs.check(
        ("--json", json_out, _outputs.file_problem(json_out, inputs)),
        ("--report", args.report, _outputs.folder_problem(args.report, inputs)),
    )
    plan = floor_plan_arg(args.floor_plan, args.plan_extent_m)
    config = load_config(args.config)
    ds = datasets.discover(args.dataset)
    if plan is not None:  # the given plan replaces any the logs ship
        ds = dataclasses.replace(ds, walks=tuple(dataclasses.replace(w, floor_plan=plan) for w in ds.walks))
    reader = nav_io.read_lenient if args.lenient else None
    ev = evaluate(
        ds,
        args.protocol,
        names,
        init=args.init,
        config=config,
        jobs=args.jobs,
        progress=not args.no_progress,
        reader=reader,
        site_map_path=args.map,
        test_every=args.test_every,
    )
    result = to_json(ev)
    print(table_markdown(result), end="", file=_cli.text_stream(args))
    try:
        _cli.emit_json(args, result, indent=1)
        if args.report:
            from ..report import write_report

            page = write_report(ev, result, args.report, jobs=ev.jobs)
            print(f"report: {page}", file=sys.stderr)
    except OSError as e:
        raise InputError(f"cannot write {e.filename or json_out or args.report}: {e.strerror or e}") from None
    if result["walks_without_truth"]:
        print(f"not scored (no truth points): {', '.join(result['walks_without_truth'])}", file=sys.stderr)
    failures = result["failures"]
    for f in failures:
        print(f"failed: {f['strategy']} on {f['walk']} ({f['fold']}): {f['reason']}", file=sys.stderr)
    return EXIT_PARTIAL if failures else EXIT_OK
