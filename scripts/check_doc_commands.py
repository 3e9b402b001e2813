"""Runs every shell block of a Markdown guide in order, in one bash session, and compares what each printed
with the plain code block that follows it in the guide (the measured output). Times and sizes that change
from run to run are masked before comparing.

    python scripts/check_doc_commands.py docs/deploy.md            # exit code 1 when an output differs
    python scripts/check_doc_commands.py docs/deploy.md --update   # write the outputs of this run into the guide

A block is a fenced ```sh block; its output block is the next fence with no language, when it comes before
the next sh block. Blocks run from the repository root with ``set -e``: a failing command stops the check.
The first block (installation) is skipped with ``--skip-install``, for a checkout that is already installed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```([a-z]*)\n(.*?)^```\n", re.S | re.M)
MARK = "@@indoornav-doc-block-{}@@"
# What differs between two runs of the same commands: durations, file sizes and eta counters.
VOLATILE = [
    (re.compile(r"built in [0-9.]+ s"), "built in ? s"),
    (re.compile(r"[0-9.]+ MB"), "? MB"),
]


def blocks(text: str) -> list[tuple[re.Match[str], re.Match[str] | None]]:
    """(sh block, its output block or None) in document order."""
    fences = list(FENCE.finditer(text))
    out = []
    for i, m in enumerate(fences):
        if m.group(1) != "sh":
            continue
        nxt = fences[i + 1] if i + 1 < len(fences) else None
        out.append((m, nxt if nxt is not None and nxt.group(1) == "" else None))
    return out


def mask(text: str) -> str:
    for pattern, repl in VOLATILE:
        text = pattern.sub(repl, text)
    return text


def run(guide: Path, skip_install: bool) -> tuple[str, list[tuple[re.Match[str], re.Match[str] | None, str]]]:
    text = guide.read_text(encoding="utf-8")
    found = blocks(text)
    script = ["set -e"]
    for k, (sh, _) in enumerate(found):
        script.append(f"echo {MARK.format(k)}")
        if k == 0 and skip_install:
            script.append("indoornav --version")
            continue
        script.append(sh.group(2))
    res = subprocess.run(
        ["bash", "-c", "\n".join(script)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    parts = re.split(r"@@indoornav-doc-block-(\d+)@@\n", res.stdout)
    outputs = {int(parts[i]): parts[i + 1] for i in range(1, len(parts) - 1, 2)}
    if res.returncode != 0:
        last = max(outputs) if outputs else 0
        sys.stderr.write(f"block {last} failed (exit code {res.returncode}):\n{outputs.get(last, res.stdout)}\n")
        sys.exit(2)
    return text, [(sh, want, outputs.get(k, "")) for k, (sh, want) in enumerate(found)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("guide", type=Path)
    ap.add_argument("--update", action="store_true", help="write this run's outputs into the guide")
    ap.add_argument("--skip-install", action="store_true", help="do not run the first block (installation)")
    args = ap.parse_args(argv)
    text, results = run(args.guide, args.skip_install)
    differ = 0
    new = text
    for sh, want, got in reversed(results):
        if want is None:
            continue
        if mask(want.group(2)) != mask(got):
            differ += 1
            print(f"--- {args.guide}: the output after line {text[: sh.start()].count(chr(10)) + 1} differs")
            print("want:\n" + want.group(2) + "got:\n" + got)
        if args.update:
            new = new[: want.start(2)] + got + new[want.end(2) :]
    if args.update and new != text:
        args.guide.write_text(new, encoding="utf-8")
        print(f"{args.guide}: outputs updated")
    print(f"{len(results)} blocks run, {differ} outputs differ")
    return 1 if differ and not args.update else 0


if __name__ == "__main__":
    sys.exit(main())
