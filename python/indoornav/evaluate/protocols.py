"""Evaluation protocols: how a dataset's walks are split into folds of (training walks -> site map, test walks).

- ``loo``: leave one walk out. One fold per walk; the map comes from every other walk (ILC site2/F2: 42 walks).
- ``folds``: by repetition (IPIN). One fold per repetition number r; test on every walk of repetition r, the map
  from all walks of the other repetitions (IPIN 2023 level 0: map from three repetitions of all five paths, test
  on the fourth).
- ``cross-device``: one fold per ordered pair of devices (A, B): the map from A's walks, test on B's walks. With
  two phones that is both directions and every walk is tested once (IPIN 2023: map from repetitions 01-02 on the
  SM-A520F, test on 03-04 on the SM-G930F, and the reverse).

- ``map``: every walk positioned against one given site map (``--map SITE.db``, built beforehand with
  ``indoornav survey``): one fold with no training walks. The map must not hold the test walks; the walk names
  are checked against the map's survey walks.

Every fold is checked by walk identity: a test walk is never among its fold's training walks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from .._core import InputError
from ..datasets import Walk


class ProtocolError(InputError):
    """A protocol that does not apply to the dataset (e.g. ``folds`` without repetitions)."""


@dataclass(frozen=True)
class Fold:
    name: str
    train: tuple[Walk, ...]
    test: tuple[Walk, ...]
    train_device: Optional[str] = None
    test_device: Optional[str] = None

    @property
    def train_ids(self) -> frozenset[str]:
        return frozenset(w.id for w in self.train)


def _check_unique(walks: Sequence[Walk]) -> None:
    ids = [w.id for w in walks]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ProtocolError(f"walk ids are not unique: {', '.join(dup)}")


def loo(walks: Sequence[Walk]) -> list[Fold]:
    if len(walks) < 2:
        raise ProtocolError(f"protocol loo needs at least 2 walks, the dataset has {len(walks)}")
    return [Fold(f"loo:{w.id}", tuple(o for o in walks if o.id != w.id), (w,)) for w in walks]


def by_repetition(walks: Sequence[Walk]) -> list[Fold]:
    missing = [w.id for w in walks if w.repetition is None]
    if missing:
        raise ProtocolError(
            f"protocol folds needs a repetition number for every walk (IPIN file names ..._repetitionNN); "
            f"{len(missing)} walk(s) have none, e.g. {missing[0]}; use --protocol loo"
        )
    reps = sorted({w.repetition for w in walks if w.repetition is not None})
    if len(reps) < 2:
        raise ProtocolError(f"protocol folds needs at least 2 repetitions, the dataset has {len(reps)}")
    return [
        Fold(
            f"rep{r:02d}",
            tuple(w for w in walks if w.repetition != r),
            tuple(w for w in walks if w.repetition == r),
        )
        for r in reps
    ]


def cross_device(walks: Sequence[Walk]) -> list[Fold]:
    devices = sorted({w.device for w in walks})
    if len(devices) < 2:
        raise ProtocolError(
            f"protocol cross-device needs walks from at least 2 devices, the dataset has {len(devices)} "
            f"({', '.join(devices)})"
        )
    folds = []
    for a in devices:
        for b in devices:
            if a != b:
                folds.append(
                    Fold(
                        f"{a} -> {b}",
                        tuple(w for w in walks if w.device == a),
                        tuple(w for w in walks if w.device == b),
                        train_device=a,
                        test_device=b,
                    )
                )
    return folds


def given_map(walks: Sequence[Walk]) -> list[Fold]:
    if not walks:
        raise ProtocolError("protocol map needs at least 1 walk")
    return [Fold("map", (), tuple(walks))]


PROTOCOLS: dict[str, Callable[[Sequence[Walk]], list[Fold]]] = {
    "loo": loo,
    "folds": by_repetition,
    "cross-device": cross_device,
    "map": given_map,
}


def check_no_leak(folds: Sequence[Fold]) -> None:
    """Raises :class:`ProtocolError` if any test walk is among its own fold's training walks."""
    for f in folds:
        leaked = sorted(w.id for w in f.test if w.id in f.train_ids)
        if leaked:
            raise ProtocolError(f"fold {f.name}: test walk(s) {', '.join(leaked)} are in the fold's training set")


def make_folds(protocol: str, walks: Sequence[Walk]) -> list[Fold]:
    if protocol not in PROTOCOLS:
        raise ProtocolError(f"unknown protocol {protocol!r}; known: {', '.join(PROTOCOLS)}")
    walks = list(walks)
    _check_unique(walks)
    folds = PROTOCOLS[protocol](walks)
    check_no_leak(folds)
    return folds
