"""Datasets: a folder of phone logs -> walks with device, trial (path) id and repetition.

:func:`discover` looks at a folder, detects the layout from the files themselves (not from folder names) and
lists every walk without reading the whole logs: only each file's header is peeked at, so discovery of a
100-walk dataset takes milliseconds. Layouts understood:

- ``ilc2020``: Microsoft Indoor Location Competition 2.0 path files (``#\\tstartTime:`` header, device from the
  ``Brand:``/``Model:`` header line). Each file is its own walk (trial = file stem, no repetition). The floor plan is
  ``floor_image.png`` with ``floor_info.json`` (size in metres) next to ``path_data_files/``.
- ``ipin``: IPIN / GetSensorData logfiles (``%`` header, ``ACCE;`` records); device from the ``% Manufacturer:`` and
  ``% Model:`` lines; trial and repetition from the competition's file names
  (``..._TrainingTrial03_repetition02.txt``).
- ``canonical``: indoornav's own format, a directory per recording with a ``meta.toml`` (device, floor plan);
  trial and repetition from the directory name when it follows the IPIN pattern, else trial = directory name.
- anything else the readers understand: the folder as listed by ``indoornav.io.list_logs``, the device from
  reading each recording (only when none of the above is found).

Compressed logs (``.gz``) are peeked at through :mod:`gzip`, as the readers read them transparently.
"""

from __future__ import annotations

import gzip
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

from ._core import InputError, ReadError
from . import io as nav_io

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

PathLike = Union[str, "os.PathLike[str]"]

_HEADER_BYTES = 8192
_IPIN_NAME = re.compile(r"Trial(?P<trial>\d+)_repetition(?P<rep>\d+)", re.IGNORECASE)


class DatasetError(InputError):
    """A dataset folder that cannot be used: missing, empty, or with walks that cannot be told apart."""


@dataclass(frozen=True)
class FloorPlanImage:
    """A floor-plan image and the site-frame rectangle it covers (metres; image rows go down, y goes up)."""

    image_path: Path
    x_min_m: float
    y_min_m: float
    width_m: float
    height_m: float

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) for matplotlib's ``imshow(extent=...)``."""
        return (self.x_min_m, self.x_min_m + self.width_m, self.y_min_m, self.y_min_m + self.height_m)


@dataclass(frozen=True)
class Walk:
    """One log of a dataset. ``id`` is unique within the dataset and is the walk's identity everywhere
    (protocol splits, per-walk results, leak checks)."""

    id: str
    path: Path
    format: str
    device: str
    trial: str
    repetition: Optional[int] = None
    floor_plan: Optional[FloorPlanImage] = field(default=None, compare=False)


@dataclass(frozen=True)
class Dataset:
    name: str
    root: Path
    layout: str
    walks: tuple[Walk, ...]
    provenance: str = ""

    @property
    def devices(self) -> list[str]:
        return sorted({w.device for w in self.walks})

    def walk(self, walk_id: str) -> Walk:
        for w in self.walks:
            if w.id == walk_id:
                return w
        raise DatasetError(f"dataset {self.name}: no walk {walk_id!r}")


def _peek(path: Path) -> str:
    """The first few kilobytes of a (possibly gzip-compressed) text file, decoded leniently."""
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rb") as f:
                raw = f.read(_HEADER_BYTES)
        else:
            with open(path, "rb") as f:
                raw = f.read(_HEADER_BYTES)
    except (OSError, EOFError):
        return ""
    return raw.decode("utf-8", errors="replace")


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".gz", ".txt", ".csv"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return name


def sniff_format(path: Path) -> Optional[str]:
    """``ilc2020``, ``ipin`` or None, from the file's first lines."""
    head = _peek(path)
    if not head:
        return None
    lines = head.splitlines()[:60]
    if lines and lines[0].startswith("#") and any("startTime:" in ln or "SiteID:" in ln for ln in lines[:5]):
        return "ilc2020"
    if any(ln.startswith("%") for ln in lines[:5]) and (
        "GetSensorData" in head or any(re.match(r"^(ACCE|GYRO|MAGN|POSI|WIFI);", ln) for ln in lines)
    ):
        return "ipin"
    return None


def _ilc_device(head: str) -> str:
    brand = re.search(r"Brand:([^\t\r\n]*)", head)
    model = re.search(r"Model:([^\t\r\n]*)", head)
    parts = [m.group(1).strip() for m in (brand, model) if m and m.group(1).strip()]
    return " ".join(parts)


def _ipin_device(head: str) -> str:
    manufacturer = re.search(r"^%\s*Manufacturer:\s*(.*?)\s*$", head, re.MULTILINE)
    model = re.search(r"^%\s*Model:\s*(.*?)\s*$", head, re.MULTILINE)
    parts = [m.group(1).strip() for m in (manufacturer, model) if m and m.group(1).strip()]
    return " ".join(parts)


def _ilc_floor_plan(log: Path) -> Optional[FloorPlanImage]:
    """``<floor>/floor_info.json`` and ``<floor>/floor_image.png`` two levels up from the log."""
    floor_dir = log.parent.parent
    info, image = floor_dir / "floor_info.json", floor_dir / "floor_image.png"
    if not (info.is_file() and image.is_file()):
        return None
    try:
        meta = json.loads(info.read_text(encoding="utf-8"))["map_info"]
        width_m, height_m = float(meta["width"]), float(meta["height"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not (width_m > 0 and height_m > 0):
        return None
    return FloorPlanImage(image, 0.0, 0.0, width_m, height_m)


CANONICAL_META = "meta.toml"


def _candidates(root: Path) -> tuple[list[Path], list[Path]]:
    """Text files that may be ILC/IPIN logs, and canonical recording directories (with a ``meta.toml``; not
    searched further). Hidden entries are skipped."""
    files, dirs = [], []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if CANONICAL_META in filenames:
            dirs.append(here)
            dirnames[:] = []
            continue
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for name in sorted(filenames):
            if name.endswith((".txt", ".txt.gz")) and not name.startswith("."):
                files.append(here / name)
    return files, dirs


def _canonical_walk(d: Path) -> Optional[Walk]:
    """A canonical recording directory as a walk: device and floor plan from its ``meta.toml``."""
    try:
        meta = tomllib.loads((d / CANONICAL_META).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    plan = None
    fp = meta.get("floor_plan")
    if isinstance(fp, dict) and fp.get("image_path"):
        try:
            image = Path(fp["image_path"])
            image = image if image.is_absolute() else d / image
            if image.is_file() and float(fp["width_m"]) > 0 and float(fp["height_m"]) > 0:
                plan = FloorPlanImage(
                    image, float(fp["x_min_m"]), float(fp["y_min_m"]), float(fp["width_m"]), float(fp["height_m"])
                )
        except (KeyError, TypeError, ValueError):
            plan = None
    m = _IPIN_NAME.search(d.name)
    return Walk(
        d.name,
        d,
        "canonical",
        str(meta.get("device") or "unknown"),
        m.group("trial") if m else d.name,
        int(m.group("rep")) if m else None,
        plan,
    )


def _unique_ids(root: Path, walks: list[Walk]) -> list[Walk]:
    """Keeps file stems as ids when they are unique, else falls back to paths relative to the root."""
    stems = [w.id for w in walks]
    if len(set(stems)) == len(stems):
        return walks
    out = []
    for w in walks:
        rel = w.path.relative_to(root).as_posix()
        out.append(Walk(rel, w.path, w.format, w.device, w.trial, w.repetition, w.floor_plan))
    return out


ListLogs = Callable[[Path], list]
ReadHeader = Callable[[Path], object]


def _generic_walks(root: Path, list_logs: Optional[ListLogs], read: Optional[ReadHeader]) -> list[Walk]:
    """Walks of any layout the readers understand (e.g. the canonical format), through ``indoornav.io``."""
    if list_logs is None or read is None:
        list_logs = list_logs or nav_io.list_logs
        read = read or (lambda p: nav_io.read(p, strict=True))
    try:
        logs = list_logs(root)
    except ReadError:  # "no logs": the caller says so with the layouts it looked for
        return []
    walks = []
    for p in logs:
        p = Path(p)
        rec = read(p)
        fmt = str(getattr(rec, "format", "canonical"))
        walks.append(Walk(_stem(p), p, fmt, str(getattr(rec, "device", "")) or "unknown", _stem(p)))
    return walks


def discover(
    root: PathLike,
    *,
    list_logs: Optional[ListLogs] = None,
    read: Optional[ReadHeader] = None,
) -> Dataset:
    """Every walk in the folder ``root``, sorted by id.

    Raises :class:`DatasetError` when the folder is missing or holds no log of a known layout.
    ``list_logs`` and ``read`` replace ``indoornav.io``'s for layouts found only through the readers.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"dataset folder {root} does not exist or is not a folder")
    walks: list[Walk] = []
    files, canonical_dirs = _candidates(root)
    for d in canonical_dirs:
        w = _canonical_walk(d)
        if w is not None:
            walks.append(w)
    for p in files:
        fmt = sniff_format(p)
        if fmt is None:
            continue
        head = _peek(p)
        stem = _stem(p)
        if fmt == "ilc2020":
            walks.append(Walk(stem, p, fmt, _ilc_device(head) or "unknown", stem, None, _ilc_floor_plan(p)))
        else:
            m = _IPIN_NAME.search(stem)
            trial = m.group("trial") if m else stem
            rep = int(m.group("rep")) if m else None
            walks.append(Walk(stem, p, fmt, _ipin_device(head) or "unknown", trial, rep))
    layouts = sorted({w.format for w in walks})
    if not walks:
        walks = _generic_walks(root, list_logs, read)
        layouts = sorted({w.format for w in walks})
    if not walks:
        raise DatasetError(
            f"no logs found in {root}: expected Microsoft ILC 2.0 path files (*.txt with a '#\\tstartTime:' header), "
            "IPIN/GetSensorData logfiles (*.txt with '%' header lines) or recordings the readers list"
        )
    walks = _unique_ids(root, walks)
    walks.sort(key=lambda w: w.id)
    provenance = ""
    prov = root / "PROVENANCE.md"
    if prov.is_file():
        provenance = prov.read_text(encoding="utf-8", errors="replace")
    return Dataset(root.name, root, "+".join(layouts), tuple(walks), provenance)
