"""Reading phone logs into :class:`indoornav.Recording` objects, and writing the canonical format.

Formats (see ``docs/formats/``): Microsoft Indoor Location Competition 2.0 path files (``ilc2020``), IPIN /
GetSensorData logfiles (``ipin``), and indoornav's own canonical CSV directory (``canonical``). Text logs may
be gzip-compressed. The format is detected from the content unless ``format`` names it.

Strict mode (the default) raises :class:`indoornav.ReadError` at the first malformed line, with ``path``,
``line``, ``field`` and ``reason`` attributes; lenient mode skips bad lines and counts them by reason in
``Recording.stats["skipped"]``.
"""

from __future__ import annotations

import os
from typing import Iterable, Optional, Union

from . import _core
from ._core import Config, Recording
from .config import load_config

PathLike = Union[str, "os.PathLike[str]"]

FORMATS = ("ilc2020", "ipin", "canonical")


def _config(config: Union[Config, PathLike, None]) -> Optional[Config]:
    if config is None or isinstance(config, Config):
        return config
    return load_config(config)


def read(
    path: PathLike,
    format: Optional[str] = None,
    strict: bool = True,
    config: Union[Config, PathLike, None] = None,
) -> Recording:
    """Reads one recording: a log file (plain or ``.gz``) or a canonical directory.

    ``format`` is one of :data:`FORMATS` or None (detect from the content); ``config`` is a
    :class:`indoornav.Config` or the path of a TOML file overriding the defaults.
    """
    if format is not None and format not in FORMATS:
        raise ValueError(f"unknown format {format!r}; known: {', '.join(FORMATS)}")
    return _core.read_recording(os.fspath(path), format=format, strict=strict, config=_config(config))


def read_lenient(path: PathLike) -> Recording:
    """:func:`read` with ``strict=False`` (a module-level function, so worker processes can be given it)."""
    return read(path, strict=False)


def list_logs(path: PathLike) -> list[str]:
    """The logs at ``path``: the file itself, or every log found under a directory (recursively, by content,
    sorted). A directory without logs raises :class:`indoornav.ReadError`."""
    return _core.list_logs(os.fspath(path))


def read_many(
    paths: Union[PathLike, Iterable[PathLike]],
    format: Optional[str] = None,
    strict: bool = True,
    config: Union[Config, PathLike, None] = None,
) -> list[Recording]:
    """Reads every log at each path (a directory means every log in it, sorted), stopping at the first error."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    cfg = _config(config)
    out = []
    for p in paths:
        for log in list_logs(p):
            out.append(read(log, format=format, strict=strict, config=cfg))
    return out


def write_canonical(rec: Recording, directory: PathLike) -> None:
    """Writes ``rec`` as a canonical directory (created if needed). Reading it back gives an identical
    recording."""
    _core.write_canonical(rec, os.fspath(directory))
