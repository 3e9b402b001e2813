"""The ``indoornav`` command line.

Each subcommand lives in ``indoornav/commands/<name>.py`` with two functions: ``add_parser(subparsers)``
and ``run(args) -> int``. Errors of the engine and the readers are printed as one line naming the file,
line and field, never as a traceback; the exit code says what happened (0 ok, 1 partial failure, 2 error).
Every command checks its output paths before it starts work (``commands/_outputs.py``: one line per bad
path) and writes its results atomically; an empty result is an error, never an empty file.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

from . import __version__
from ._core import IndoornavError

# Subcommand modules, in the order `indoornav --help` lists them.
COMMANDS = [
    "info",
    "config",
    "calibrate",
    "fit-steps",
    "fingerprint-eval",
    "survey",
    "map-info",
    "map-plot",
    "locate",
    "evaluate",
]

EXIT_OK = 0
EXIT_PARTIAL = 1
EXIT_ERROR = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="indoornav",
        description="Indoor pedestrian navigation for smartphones: read logs, build site maps, locate, evaluate.",
    )
    parser.add_argument("--version", action="version", version=f"indoornav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"indoornav.commands.{name.replace('-', '_')}")
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    from .commands._outputs import OutputPathError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except OutputPathError as e:
        for line in e.problems:
            print(f"indoornav {args.command}: error: {line}", file=sys.stderr)
        return EXIT_ERROR
    except IndoornavError as e:
        print(f"indoornav {args.command}: error: {e}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"indoornav {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `indoornav config | head`
        return EXIT_OK
    except OSError as e:
        # The last line of defence: an output that failed after its checks (a full disk, a folder removed
        # meanwhile) is one line, never a traceback.
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"indoornav {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
