"""``indoornav evaluate DATASET_DIR --protocol loo|folds|cross-device --strategies NAME,...|all [--init truth|wifi]
[--json OUT.json] [--report DIR] [--jobs N]``: every strategy over every fold of a protocol, scored at the truth
points; prints the table (thesis 5-2/5-3 layout), writes the JSON and the HTML report.

Exit code: 0 when every strategy ran on every walk, 1 when some runs failed (listed with their reasons), 2 on an
error that stops the evaluation (no logs, unknown strategy, protocol that does not apply).
"""

from __future__ import annotations

import argparse
import json
import sys

from .. import datasets
from .._core import InputError
from .. import strategies as strat
from ..config import load_config
from ..evaluate import PROTOCOLS, evaluate, table_markdown, to_json
from . import _outputs

EXIT_OK, EXIT_PARTIAL = 0, 1


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate",
        help="run strategies over a dataset by protocol and score them at the truth points",
        description="Run strategies over the folds of a protocol on a dataset folder (format detected) and score "
        "them at the truth points. Each fold's site map is built from its training walks only.",
    )
    p.add_argument("dataset", metavar="DATASET_DIR", help="folder of logs (ILC 2.0, IPIN, canonical)")
    p.add_argument("--protocol", required=True, choices=list(PROTOCOLS), help="how walks are split into folds")
    p.add_argument(
        "--strategies",
        required=True,
        metavar="NAME,...|all",
        help=f"comma-separated strategy names, or all available; known: {', '.join(strat.known())}",
    )
    p.add_argument("--init", choices=list(strat.Init.KINDS), default="truth", help="initialisation (default truth)")
    p.add_argument("--json", metavar="OUT.json", help="write the result as JSON (docs/schemas/evaluate.schema.json)")
    p.add_argument("--report", metavar="DIR", help="write the HTML report (index.html) and the tables into DIR")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes (0: one per CPU; default 1)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return p


def run(args: argparse.Namespace) -> int:
    if args.jobs < 0:
        raise strat.StrategyError(f"--jobs must be 0 (one per CPU) or more, not {args.jobs}")
    names = strat.resolve(args.strategies)
    inputs = [args.dataset] + ([args.config] if args.config else [])
    _outputs.check(
        ("--json", args.json, _outputs.file_problem(args.json, inputs)),
        ("--report", args.report, _outputs.folder_problem(args.report, inputs)),
    )
    config = load_config(args.config)
    ds = datasets.discover(args.dataset)
    ev = evaluate(
        ds, args.protocol, names, init=args.init, config=config, jobs=args.jobs, progress=not args.no_progress
    )
    result = to_json(ev)
    print(table_markdown(result), end="")
    try:
        if args.json:
            _outputs.write_text(args.json, json.dumps(result, indent=1) + "\n")
        if args.report:
            from ..report import write_report

            page = write_report(ev, result, args.report, jobs=ev.jobs)
            print(f"report: {page}", file=sys.stderr)
    except OSError as e:
        raise InputError(f"cannot write {e.filename or args.json or args.report}: {e.strerror or e}") from None
    if result["walks_without_truth"]:
        print(f"not scored (no truth points): {', '.join(result['walks_without_truth'])}", file=sys.stderr)
    failures = result["failures"]
    for f in failures:
        print(f"failed: {f['strategy']} on {f['walk']} ({f['fold']}): {f['reason']}", file=sys.stderr)
    return EXIT_PARTIAL if failures else EXIT_OK
