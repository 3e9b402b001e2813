"""``indoornav fit-steps LOG... --out DIR [--law linear|weinberg] [--json OUT]``: fits one step-length model
per device from walks with truth points (thesis 2-7 with the turn term, or Weinberg; docs/algorithms/pdr.md)
and stores each as ``DIR/<device>.toml``, so later runs reuse it: ``indoornav locate ... --step-model FILE``,
or ``indoornav.StepModel.from_toml`` from Python.

Each file is written atomically (a temporary file in DIR renamed over the target), so an interrupted run
never leaves a half-written model. A device whose walks give too few usable truth segments is listed with the
reason and gets no file; the exit code is then 1, or 2 (an error, no JSON written) when no device gets a
model. The output folder and the JSON path are checked before any walk is read. ``--json`` writes::

    {"models": [{"device", "file", "law", "params": {...}, "fit": {"walks_count", "segments_count",
                 "residual_percent", ...}}], "not_fitted": [{"device", "reason"}]}
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

from .._core import InputError, InsufficientDataError
from ..config import load_config
from ..io import list_logs, read
from ..pdr import StepModel, fit_step_model, step_segments
from . import _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("fit-steps", help="fit and store a step-length model per device from walks with truth points")
    p.add_argument("paths", nargs="+", metavar="LOG", help="log files or directories (searched recursively)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the <device>.toml model files")
    p.add_argument("--law", choices=["linear", "weinberg"], default="linear", help="step-length law (default linear)")
    p.add_argument("--json", metavar="OUT", help="write the fitted models as JSON ('-' for stdout)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding some defaults")
    return p


def model_file_name(device: str) -> str:
    """A file name for a device's model: letters, digits, '-', '_' and '.', the rest as '_'."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", device.strip()).strip("._") or "unknown-device"
    return f"{stem}.toml"


def write_model(model: StepModel, path: Path) -> None:
    """Writes ``model`` as TOML to ``path`` atomically (temporary file in the same folder, then rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(model.to_toml())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    logs = [log for p in args.paths for log in list_logs(p)]
    inputs = logs + [args.config] if args.config else logs
    json_out = args.json if args.json and args.json != "-" else None
    _outputs.check(
        ("--out", args.out, _outputs.folder_problem(args.out, inputs)),
        ("--json", json_out, _outputs.file_problem(json_out, inputs)),
    )
    recs = [read(p, config=config) for p in logs]
    out_dir = Path(args.out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create {out_dir}: {e.strerror or e}") from None
    segments = step_segments(recs, config)
    walk = segments["walk"]
    models: list[dict[str, Any]] = []
    not_fitted: list[dict[str, str]] = []
    for device in sorted({r.device for r in recs}):
        idx = [i for i, r in enumerate(recs) if r.device == device]
        mask = [int(w) in idx for w in walk]
        sub = {k: v[mask] for k, v in segments.items()}
        try:
            model = fit_step_model(sub, law=args.law, device=device, config=config)
        except InsufficientDataError as e:
            not_fitted.append({"device": device, "reason": str(e)})
            continue
        path = out_dir / model_file_name(device)
        try:
            write_model(model, path)
        except OSError as e:
            raise InputError(f"cannot write {path}: {e.strerror or e}") from None
        models.append({"device": device, "file": str(path), "law": args.law, "params": model.params, "fit": model.fit})

    print(f"{'device':<24} {'walks':>5} {'segments':>8} {'residual':>9}  file")
    for m in models:
        fit = m["fit"] or {}
        print(
            f"{m['device']:<24} {fit.get('walks_count', 0):>5} {fit.get('segments_count', 0):>8} "
            f"{fit.get('residual_percent', float('nan')):>8.1f}%  {m['file']}"
        )
    for nf in not_fitted:
        print(f"not fitted: {nf['device']}: {nf['reason']}", file=sys.stderr)
    _outputs.require(bool(models), "no device has enough truth segments for a model; nothing written")
    if args.json:
        text = json.dumps({"models": models, "not_fitted": not_fitted}, indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            _outputs.write_text(args.json, text)
    return 1 if not_fitted else 0
