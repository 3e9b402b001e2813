"""Output paths of the commands: every one is checked before any work starts, and results are written
atomically (a temporary file in the same folder, then a rename), so a command never fails half-way through
writing and never replaces what it must not (one of its own inputs, a file that is not a site map).

A command lists its outputs with :func:`check`; every bad one gives one line, and together they are one
:class:`OutputPathError` (exit code 2 from the command line, no traceback).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterable, Iterator, Optional, Sequence, Union

from .._core import InputError, InsufficientDataError
from .._files import atomic_path

__all__ = ["atomic_path"]  # re-exported: the commands write through it

PathLike = Union[str, "os.PathLike[str]"]

# SQLite's file header and where it keeps `PRAGMA application_id` (big-endian, bytes 68..72); indoornav site
# maps set it to the ASCII bytes `INSM` (docs/formats/sitemap.md).
SQLITE_MAGIC = b"SQLite format 3\x00"
APPLICATION_ID_OFFSET = 68
SITE_MAP_APPLICATION_ID = b"INSM"


class OutputPathError(InputError):
    """One or more output paths cannot be written; ``problems`` holds one line per bad path."""

    def __init__(self, problems: Sequence[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = list(problems)


def is_site_map_file(path: PathLike) -> bool:
    """True when ``path`` is an SQLite file with indoornav's site-map application id."""
    try:
        with open(path, "rb") as f:
            head = f.read(APPLICATION_ID_OFFSET + 4)
    except OSError:
        return False
    return head.startswith(SQLITE_MAGIC) and head[APPLICATION_ID_OFFSET:] == SITE_MAP_APPLICATION_ID


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists():
        if q.parent == q:
            break
        q = q.parent
    return q


def _folder_problem(folder: Path) -> Optional[str]:
    """Why files cannot be created in ``folder`` (which need not exist yet), or None."""
    base = _nearest_existing(folder)
    if not base.is_dir():
        return f"{base} is not a folder"
    if not os.access(base, os.W_OK | os.X_OK):
        what = "write in" if base == folder else "create a folder in"
        return f"cannot {what} {base} (permission denied)"
    return None


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def file_problem(
    path: Optional[PathLike], inputs: Iterable[PathLike] = (), site_map: bool = False
) -> Optional[str]:
    """Why ``path`` cannot take an output file, or None (also for no path). ``inputs`` are files the command
    reads (never to be replaced); with ``site_map`` an existing file must be an indoornav site map to be
    replaced."""
    if path is None:
        return None
    p = Path(path)
    if str(path) == "":
        return "empty path"
    if p.is_dir():
        return "is a folder, not a file"
    for i in inputs:
        if _same_file(p, Path(i)):
            return "is one of the inputs; refusing to replace it"
    if p.exists():
        if site_map and not is_site_map_file(p):
            return "exists and is not an indoornav site map; refusing to replace it (remove it or choose another path)"
        if not os.access(p, os.W_OK):
            return "is read-only"
    parent = p.parent if str(p.parent) else Path(".")
    return _folder_problem(parent)


def folder_problem(path: Optional[PathLike], inputs: Iterable[PathLike] = ()) -> Optional[str]:
    """Why ``path`` cannot be (or become) a folder for output files, or None (also for no path)."""
    if path is None:
        return None
    p = Path(path)
    if str(path) == "":
        return "empty path"
    if p.exists() and not p.is_dir():
        return "is a file, not a folder"
    for i in inputs:
        if _same_file(p, Path(i)):
            return "is one of the inputs; refusing to write into it"
    return _folder_problem(p)


def check(*outputs: tuple[str, Optional[PathLike], Optional[str]]) -> None:
    """Checks ``(flag, path, problem)`` triples (a None path is an output not asked for; ``problem`` from
    :func:`file_problem` / :func:`folder_problem`), and two outputs naming one file; raises
    :class:`OutputPathError` with one line per bad path."""
    problems = [f"cannot write {flag} {path}: {why}" for flag, path, why in outputs if path is not None and why]
    seen: dict[str, str] = {}
    for flag, path, _ in outputs:
        if path is None or str(path) == "-":
            continue
        key = os.path.abspath(os.fspath(path))
        if key in seen:
            problems.append(f"cannot write {flag} {path}: it is also the {seen[key]} output")
        seen[key] = flag
    if problems:
        raise OutputPathError(problems)


def write_text(path: PathLike, text: str) -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically; an OS error becomes an InputError naming the path."""
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot write {path}: {e.strerror or e}") from None


def require(ok: bool, message: str) -> None:
    """An empty result is an error, never an empty file: raises InsufficientDataError with ``message``."""
    if not ok:
        raise InsufficientDataError(message)
