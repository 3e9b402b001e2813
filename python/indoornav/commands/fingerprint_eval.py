"""``indoornav fingerprint-eval TRAIN.csv TEST.csv [--method NAME] [--json OUT] [--config FILE]``.

Builds the radio map from a UJIIndoorLoc-layout training table, locates every row of the test table on
its own and prints (and with ``--json`` writes) ``{"n", "mean_m", "p50_m", "p75_m", "building_hit",
"floor_hit"}`` over the accepted fixes.
"""

from __future__ import annotations

import argparse
import json
import math

from ..config import load_config
from ..wifi import SINGLE_SCAN_METHODS, fingerprint_eval
from . import _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "fingerprint-eval",
        help="evaluate WiFi fingerprinting on UJIIndoorLoc-layout tables (train radio map, test rows)",
    )
    p.add_argument("train", metavar="TRAIN.csv", help="fingerprint table the radio map is built from")
    p.add_argument("test", metavar="TEST.csv", help="fingerprint table whose rows are located and scored")
    p.add_argument(
        "--method", default="wifi", choices=SINGLE_SCAN_METHODS, help="WiFi method (default: wifi, KNN of 2-3)"
    )
    p.add_argument("--json", metavar="OUT", help="write the summary as JSON to OUT")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    return p


def _fmt(v: float) -> str:
    return "nan" if isinstance(v, float) and math.isnan(v) else f"{v:.3f}"


def run(args: argparse.Namespace) -> int:
    inputs = [args.train, args.test] + ([args.config] if args.config else [])
    _outputs.check(("--json", args.json, _outputs.file_problem(args.json, inputs)))
    config = load_config(args.config)
    res = fingerprint_eval(args.train, args.test, args.method, config)
    s = res.summary
    print(f"fingerprint-eval {args.method}: {res.located} of {res.rows} test rows located")
    print(f"  n {s['n']}  mean_m {_fmt(s['mean_m'])}  p50_m {_fmt(s['p50_m'])}  p75_m {_fmt(s['p75_m'])}")
    print(f"  building_hit {_fmt(s['building_hit'])}  floor_hit {_fmt(s['floor_hit'])}")
    others = {k: v for k, v in sorted(res.reasons.items()) if k != "accepted"}
    if others:
        print("  not located: " + ", ".join(f"{k} {v}" for k, v in others.items()))
    _outputs.require(res.located > 0, f"no test row could be located; {args.json or 'nothing'} not written")
    if args.json:
        # NaN is not JSON: write null for statistics that have no value.
        clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in s.items()}
        _outputs.write_text(args.json, json.dumps(clean, indent=2) + "\n")
    return 0
