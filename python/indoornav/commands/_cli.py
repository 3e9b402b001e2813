"""The conventions every command shares, in one place.

- ``--json [FILE|-]``: JSON to FILE, or to stdout with ``-`` (or with a bare ``--json`` where a command
  printed JSON before). When JSON goes to stdout, nothing else does: the command's tables and notes go to
  stderr (:func:`text_stream`), so ``indoornav CMD --json - | jq`` always parses.
- ``--no-progress`` (alias ``--quiet``): no progress bar on stderr.
- ``--lenient``: skip and count malformed log lines instead of stopping at the first one.
- every ``--help`` ends with examples (:func:`examples`).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Optional, TextIO

from . import _outputs

STDOUT = "-"


def examples(*lines: str) -> dict[str, Any]:
    """``add_parser`` keyword arguments that end the command's ``--help`` with these example lines."""
    return {
        "epilog": "examples:\n" + "\n".join(f"  {line}" for line in lines),
        "formatter_class": argparse.RawDescriptionHelpFormatter,
    }


def add_json(p: argparse.ArgumentParser, what: str, bare_means_stdout: bool = False) -> None:
    """``--json [FILE|-]``. With ``bare_means_stdout`` a bare ``--json`` (no value) means stdout too, as it
    did in ``info`` and ``map-info``."""
    kw: dict[str, Any] = {"nargs": "?", "const": STDOUT} if bare_means_stdout else {}
    p.add_argument("--json", metavar="FILE|-", help=f"write {what} as JSON to FILE ('-': stdout, nothing else there)", **kw)


def take_bare_json_input(args: argparse.Namespace, positional: str) -> None:
    """For the commands where ``--json`` was a bare flag (``info``, ``map-info``): ``--json walk.txt`` meant
    JSON to stdout for the input ``walk.txt``. A value that is neither ``-`` nor a ``.json`` file name is
    therefore taken as the first input, and the JSON goes to stdout."""
    dest = getattr(args, "json", None)
    if dest is None or dest == STDOUT or str(dest).lower().endswith(".json"):
        return
    current = getattr(args, positional)
    if isinstance(current, list):
        setattr(args, positional, [dest] + current)
    elif current is None:
        setattr(args, positional, dest)
    else:
        raise argparse.ArgumentTypeError(f"--json {dest}: the JSON file name must end in .json (or be '-' for stdout)")
    args.json = STDOUT


def add_progress(p: argparse.ArgumentParser) -> None:
    """``--no-progress`` and its alias ``--quiet``."""
    p.add_argument("--no-progress", "--quiet", dest="no_progress", action="store_true", help="no progress bar on stderr")


def add_lenient(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--lenient", action="store_true", help="skip and count malformed log lines instead of stopping at the first"
    )


def json_file(args: argparse.Namespace) -> Optional[str]:
    """The JSON output file to check and write, or None (no JSON, or JSON to stdout)."""
    dest = getattr(args, "json", None)
    return None if dest in (None, STDOUT) else str(dest)


def json_to_stdout(args: argparse.Namespace) -> bool:
    return getattr(args, "json", None) == STDOUT


def text_stream(args: argparse.Namespace) -> TextIO:
    """Where the command's human-readable output goes: stderr when its JSON goes to stdout."""
    return sys.stderr if json_to_stdout(args) else sys.stdout


def emit_json(args: argparse.Namespace, obj: Any, indent: int = 2) -> None:
    """Writes ``obj`` where ``--json`` says (nothing when it was not given): stdout, or the file atomically."""
    dest = getattr(args, "json", None)
    if dest is None:
        return
    text = json.dumps(obj, indent=indent, ensure_ascii=False) + "\n"
    if dest == STDOUT:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        _outputs.write_text(dest, text)
