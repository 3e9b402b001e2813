"""The shared floors of the WiFi measurement scripts (``wifi_floors.py``, ``wifi_error_sources.py``).

One entry per floor: where its walks are under the shared data folder, which walks to leave out (the IPIN
multi-floor walk, trial 52, is not a walk of level -2) and which protocols apply. Every Microsoft floor is its
own dataset (its own folder, so ``datasets.discover`` finds only that floor's walks); IPIN floors get
leave-one-walk-out and cross-device (two phones: map from repetitions 01-02 on one phone, test on 03-04 on the
other, and the reverse).

Not part of the package: a helper of the measurement scripts, imported from ``scripts/``.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from indoornav import datasets


@dataclass(frozen=True)
class Floor:
    name: str
    rel_path: str  # under the shared data root
    kind: str  # "ilc" or "ipin"
    exclude_trials: tuple[str, ...] = ()

    @property
    def protocols(self) -> tuple[str, ...]:
        return ("loo",) if self.kind == "ilc" else ("loo", "cross-device")


FLOORS: tuple[Floor, ...] = (
    Floor("site1-F1", "ilc2020-sites/data/site1/F1", "ilc"),
    Floor("site1-F2", "ilc2020-sites/data/site1/F2", "ilc"),
    Floor("site2-F1", "ilc2020-sites/data/site2/F1", "ilc"),
    Floor("site2-F2", "ilc2020-site2-F2", "ilc"),
    Floor("site2-F3", "ilc2020-sites/data/site2/F3", "ilc"),
    Floor("site2-F4", "ilc2020-sites/data/site2/F4", "ilc"),
    Floor("ipin-L0", "ipin2023-floor0", "ipin"),
    # Trial 52 changes floor: it belongs to no per-floor figure.
    Floor("ipin-L-2", "ipin2023-floor-2-and-multifloor", "ipin", exclude_trials=("52",)),
)

#: A quick subset: the two smallest Microsoft floors and both IPIN floors.
QUICK_FLOORS_FAST = ("site2-F3", "site2-F4", "ipin-L0", "ipin-L-2")


def default_data_root() -> Path:
    """``$INDOORNAV_SHARED_DATA``, else ``shared/data`` beside the repository or beside its parent folder."""
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parent.parent
    for base in (repo.parent, repo.parent.parent):
        if (base / "shared" / "data").is_dir():
            return base / "shared" / "data"
    return repo.parent / "shared" / "data"


def select_floors(spec: Optional[str]) -> list[Floor]:
    """Floors named in a comma-separated ``spec`` (all when None or empty), in the table's order."""
    by_name = {f.name: f for f in FLOORS}
    if not spec:
        return list(FLOORS)
    names = [s.strip() for s in spec.split(",") if s.strip()]
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise SystemExit(f"unknown floor(s) {', '.join(unknown)}; known: {', '.join(by_name)}")
    return [f for f in FLOORS if f.name in names]


def load_dataset(floor: Floor, root: Path) -> Optional[datasets.Dataset]:
    """The floor's walks, or None (with a message on stderr) when its data is not there."""
    path = root / floor.rel_path
    if not path.is_dir():
        print(f"skipping {floor.name}: {path} not found", file=sys.stderr)
        return None
    try:
        ds = datasets.discover(path)
    except datasets.DatasetError as e:
        print(f"skipping {floor.name}: {e}", file=sys.stderr)
        return None
    walks = tuple(w for w in ds.walks if w.trial.lstrip("0") not in {t.lstrip("0") for t in floor.exclude_trials})
    if len(walks) < 2:
        print(f"skipping {floor.name}: {len(walks)} walk(s), a fold needs at least 2", file=sys.stderr)
        return None
    return dataclasses.replace(ds, name=floor.name, walks=walks)


_RECORDINGS: dict = {}


def cached_reader(path: Path):
    """The harness's strict reader, remembering every walk: leave-one-out on a 106-walk floor reads each walk
    for every fold, more than the harness's own cache of 64 holds. Module-level so worker processes can use it."""
    key = str(path)
    rec = _RECORDINGS.get(key)
    if rec is None:
        from indoornav import io as nio

        rec = nio.read(path, strict=True)
        _RECORDINGS[key] = rec
    return rec


def fmt(v: Optional[float], width: int = 5, digits: int = 2) -> str:
    """A number for a markdown cell; a dash for a missing one."""
    if v is None or v != v:
        return "-".rjust(width)
    return f"{v:{width}.{digits}f}"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    # First column left-aligned (names), the others right-aligned (numbers).
    align = "|".join("---" if i == 0 else "---:" for i in range(len(header)))
    lines = ["| " + " | ".join(header) + " |", "|" + align + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


