"""``indoornav config [--config FILE] [--defaults]``: print the resolved configuration."""

from __future__ import annotations

import argparse

from .. import _core
from ..config import load_config
from . import _cli


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "config",
        help="print the resolved configuration (defaults overlaid by --config FILE)",
        description="Print the configuration a command would run with: the defaults overlaid by --config FILE.",
        **_cli.examples(
            "indoornav config --defaults > my.toml     # every key, commented, to edit",
            "indoornav config --config my.toml          # what a run with my.toml uses",
        ),
    )
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    p.add_argument(
        "--defaults", action="store_true", help="print the commented default file instead of the resolved values"
    )
    return p


def run(args: argparse.Namespace) -> int:
    if args.defaults:
        print(_core.default_config_toml(), end="")
        return 0
    config = load_config(args.config)
    source = args.config or "defaults"
    print(f"# indoornav {_core.__version__}: resolved configuration ({source})")
    print(config.to_toml(), end="")
    return 0
