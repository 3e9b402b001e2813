"""Running strategies over the folds of a protocol.

One task per (fold, test walk): read the walk, build (or reuse) the fold's site map from the fold's training
walks only, run every selected strategy, score each trajectory at the walk's truth points. Tasks go to ``jobs``
worker processes (stdlib :mod:`concurrent.futures`); results come back in a fixed order, so the outcome does not
depend on ``jobs``. A progress bar goes to stderr.

Failures are part of the result, never the end of the run: a walk that cannot be read, a map that cannot be
built or a strategy that raises is recorded with its reason and the run goes on. A walk without truth points is
not run (there is nothing to score) and is listed.
"""

from __future__ import annotations

import os
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, TextIO

import numpy as np

from .. import io as nav_io
from .. import strategies as strat
from .._core import Config, IndoornavError, InputError, express_in_map_frame
from .._progress import Progress  # the commands' one progress bar
from ..datasets import Dataset, Walk
from ..trajectory import Trajectory
from .protocols import Fold, ProtocolError, make_folds
from .scoring import FixCheck, WalkScore, check_fixes, score

Reader = Callable[[Path], Any]

# Recordings of training walks kept per worker process (a fold's map needs them; neighbouring folds share most).
_RECORDING_CACHE_SIZE = 64
_MAP_CACHE_SIZE = 4  # site maps and trained models of recent folds


def default_reader(path: Path) -> Any:
    """Reads a log with the readers, strict mode."""
    return nav_io.read(path, strict=True)


def _failure_reason(e: BaseException) -> str:
    """One line saying why; the exception class only for errors that are not indoornav's own."""
    msg = str(e).strip().splitlines()[0] if str(e).strip() else ""
    if isinstance(e, IndoornavError):
        return msg or type(e).__name__
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


class _Cache:
    """A small insertion-ordered cache (oldest out first)."""

    def __init__(self, size: int):
        self.size = size
        self.items: dict[Any, Any] = {}

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        if key in self.items:
            return self.items[key]
        value = make()
        self.items[key] = value
        while len(self.items) > self.size:
            self.items.pop(next(iter(self.items)))
        return value


_RECORDINGS = _Cache(_RECORDING_CACHE_SIZE)
_MAPS = _Cache(_MAP_CACHE_SIZE)
_CONFIGS = _Cache(4)


@dataclass
class LoadedWalk:
    """A training walk handed to the map builder: identity, device, and its recording read on first use."""

    walk: Walk
    reader: Reader

    @property
    def id(self) -> str:
        return self.walk.id

    @property
    def device(self) -> str:
        return self.walk.device

    @property
    def recording(self) -> Any:
        return _RECORDINGS.get((self.reader, str(self.walk.path)), lambda: self.reader(self.walk.path))


@dataclass(frozen=True)
class StrategySpec:
    name: str
    runner: strat.Runner
    needs_map: bool
    trainer: Optional[strat.Trainer] = None


@dataclass
class StrategyRun:
    strategy: str
    trajectory: Optional[Trajectory] = None
    score: Optional[WalkScore] = None
    fixes: Optional[FixCheck] = None
    error: Optional[str] = None
    elapsed_s: float = 0.0


@dataclass
class WalkRun:
    fold: str
    walk: Walk
    truth_t_s: np.ndarray
    truth_xy_m: np.ndarray
    truth_floor: np.ndarray
    runs: dict[str, StrategyRun] = field(default_factory=dict)
    error: Optional[str] = None
    map_error: Optional[str] = None
    # With --init truth the truth points the known start pose is made of (position and heading chord) are
    # given to the strategy, so they are not scored.
    scored_from: int = 0

    @property
    def n_truth(self) -> int:
        """Truth points to score (all of them, less those of the given start pose with ``--init truth``)."""
        return max(0, int(len(self.truth_t_s)) - self.scored_from)

    @property
    def scored_truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.scored_from
        return self.truth_t_s[k:], self.truth_xy_m[k:], self.truth_floor[k:]

    @property
    def no_truth(self) -> bool:
        """No truth point to score (none at all, or only the given start)."""
        return self.error is None and self.n_truth == 0


@dataclass(frozen=True)
class _Task:
    index: int
    fold: Fold
    walk: Walk
    strategies: tuple[StrategySpec, ...]
    init: str
    config_toml: str
    reader: Reader
    map_builder: Optional[strat.MapBuilder]
    # Protocol map: the site map file every walk is positioned against.
    site_map_path: Optional[str] = None


def _given_model(path: str, config: Any, config_toml: str) -> strat.FusionModel:
    """The given site map (protocol map) as the engine strategies' model: no training walks, default step models."""
    key = ("given", path, config_toml)
    return _MAPS.get(key, lambda: strat.FusionModel([], config, strat.StepModels({}, {}), strat.open_site_map(path)))


def _check_not_in_map(model: strat.FusionModel, walk: Walk) -> None:
    """Protocol map: a walk the map was surveyed from would be scored against itself."""
    names = {w["name"] for w in model.site_map.walks}
    if walk.path.stem in names or walk.id in names:
        raise ProtocolError(f"walk {walk.id} is one of the survey walks of the given site map; it cannot be a test walk")


def _empty_truth(walk: Walk, fold: str) -> WalkRun:
    return WalkRun(fold, walk, np.zeros(0), np.zeros((0, 2)), np.zeros(0, dtype=np.int32))


def _run_task(task: _Task) -> tuple[int, WalkRun]:
    """Runs every strategy of the task on its walk (in a worker process, or inline with one job)."""
    fold, walk = task.fold, task.walk
    try:
        rec = task.reader(walk.path)
    except Exception as e:  # a walk that cannot be read fails alone; the run goes on
        run = _empty_truth(walk, fold.name)
        run.error = f"reading {walk.path.name}: {_failure_reason(e)}"
        run.runs = {s.name: StrategyRun(s.name, error=run.error) for s in task.strategies}
        return task.index, run
    config = _CONFIGS.get(task.config_toml, lambda: Config.from_toml(task.config_toml, "<evaluate>"))
    # The given map (protocol map) first: a walk read away from its site's georeference is scored and
    # started in the map's frame, not in its own (``_core.express_in_map_frame``).
    given = None
    map_error: Optional[str] = None
    if task.site_map_path is not None:
        try:
            given = _given_model(task.site_map_path, config, task.config_toml)
        except Exception as e:
            map_error = f"opening the site map {task.site_map_path}: {_failure_reason(e)}"
        if given is not None:
            rec, _ = express_in_map_frame(given.site_map, rec)
    truth_xy_m = np.asarray(rec.truth_xy_m, dtype=float).reshape(-1, 2)
    run = WalkRun(
        fold.name,
        walk,
        np.asarray(rec.truth_t_s, dtype=float),
        truth_xy_m,
        np.asarray(rec.truth_floor).reshape(-1),
        scored_from=strat.scored_from(rec, task.init, config),
    )
    if run.n_truth == 0:
        return task.index, run
    try:
        init = strat.Init.for_recording(task.init, rec)
    except IndoornavError as e:
        run.error = _failure_reason(e)
        run.runs = {s.name: StrategyRun(s.name, error=run.error) for s in task.strategies}
        return task.index, run

    if walk.id in fold.train_ids:  # protocols never produce this; refuse rather than score a leak
        raise ProtocolError(f"fold {fold.name}: test walk {walk.id} is in its own training set")
    site_map = None
    if task.site_map_path is not None:
        run.map_error = map_error
        if given is not None:
            _check_not_in_map(given, walk)
            site_map = given.site_map
    elif any(s.needs_map and s.trainer is None for s in task.strategies):
        try:
            builder = task.map_builder or strat.build_map
            train = [LoadedWalk(w, task.reader) for w in fold.train]
            key = (builder, fold.name, tuple(sorted(fold.train_ids)), task.config_toml)
            site_map = _MAPS.get(key, lambda: builder(train, config))
        except Exception as e:
            run.map_error = f"building the site map of fold {fold.name}: {_failure_reason(e)}"

    for s in task.strategies:
        r = StrategyRun(s.name)
        t0 = time.perf_counter()
        try:
            if task.site_map_path is not None and (s.trainer is not None or s.needs_map):
                if given is None:
                    raise strat.StrategyError(run.map_error or "no site map")
                model = given if s.trainer is not None else given.site_map
            elif s.trainer is not None:
                # The strategy's own model, learnt from this fold's training walks only.
                trainer = s.trainer
                train = [LoadedWalk(w, task.reader) for w in fold.train]
                key = (trainer, fold.name, tuple(sorted(fold.train_ids)), task.config_toml)
                try:
                    model = _MAPS.get(key, lambda: trainer(train, config))
                except Exception as e:
                    raise strat.StrategyError(f"training on fold {fold.name}: {_failure_reason(e)}") from None
            elif s.needs_map:
                if site_map is None:
                    raise strat.StrategyError(run.map_error or "no site map")
                model = site_map
            else:
                model = None
            traj = strat.check_trajectory(s.name, s.runner(model, rec, config, init))
            r.trajectory = traj
            st, sxy, sfl = run.scored_truth
            r.score = score(traj, st, sxy, sfl)
            r.fixes = check_fixes(traj, run.truth_t_s, run.truth_xy_m)  # every truth point brackets fix times
        except Exception as e:  # a failing strategy is reported with its reason, the run continues
            r.error = _failure_reason(e)
            r.trajectory = r.score = r.fixes = None
        r.elapsed_s = time.perf_counter() - t0
        run.runs[s.name] = r
    return task.index, run


def _died(task: _Task) -> tuple[int, WalkRun]:
    run = _empty_truth(task.walk, task.fold.name)
    run.error = "the worker process running this walk died"
    run.runs = {s.name: StrategyRun(s.name, error=run.error) for s in task.strategies}
    return task.index, run


@dataclass
class Evaluation:
    dataset: Dataset
    protocol: str
    init: str
    strategies: list[str]
    folds: list[Fold]
    walks: list[WalkRun]
    config_toml: str
    jobs: int
    elapsed_s: float
    # Every test_every-th test walk of the protocol was run (1: all of them).
    test_every: int = 1

    @property
    def failures(self) -> list[dict[str, str]]:
        out = []
        for w in self.walks:
            for name, r in w.runs.items():
                if r.error:
                    out.append({"strategy": name, "walk": w.walk.id, "fold": w.fold, "reason": r.error})
        return out

    @property
    def walks_without_truth(self) -> list[str]:
        return sorted({w.walk.id for w in self.walks if w.no_truth})


def evaluate(
    dataset: Dataset,
    protocol: str,
    strategy_names: Sequence[str],
    *,
    init: str = "truth",
    config: Optional[Config] = None,
    jobs: int = 1,
    reader: Optional[Reader] = None,
    map_builder: Optional[strat.MapBuilder] = None,
    progress: bool = True,
    progress_stream: Optional[TextIO] = None,
    site_map_path: Optional[str] = None,
    test_every: int = 1,
) -> Evaluation:
    """Runs ``strategy_names`` over every fold of ``protocol`` on ``dataset``.

    ``reader`` (default: the log readers, strict) and ``map_builder`` (default: the survey builder,
    :func:`indoornav.strategies.build_map`, used only when a selected strategy without a trainer of its own
    takes a site map) are the two plug points besides the strategies. ``site_map_path`` is the map of protocol
    ``map`` (required by it, refused by the others). ``test_every`` > 1 runs only every that many-th test walk
    (in fold order) of the protocol, with its fold's map unchanged: a quick look at a large dataset.
    """
    if int(test_every) < 1:
        raise ProtocolError(f"--test-every must be 1 or more, not {test_every}")
    if (protocol == "map") != (site_map_path is not None):
        raise ProtocolError(
            "protocol map positions every walk against a given site map: give it with --map SITE.db"
            if protocol == "map"
            else f"--map SITE.db goes with --protocol map, not {protocol} (which builds its maps per fold)"
        )
    if site_map_path is not None and not Path(site_map_path).is_file():
        raise ProtocolError(f"--map {site_map_path}: no such file")
    if init not in strat.Init.KINDS:
        raise strat.StrategyError(f"unknown initialisation {init!r}; known: {', '.join(strat.Init.KINDS)}")
    init = "none" if init == "wifi" else init  # the old name of the start from nothing
    specs = []
    for name in strategy_names:
        s = strat.info(name)
        specs.append(StrategySpec(name, s.runner, s.needs_map, s.trainer))
    if any(s.needs_map and s.trainer is None for s in specs) and map_builder is None:
        map_builder = strat.build_map
    folds = make_folds(protocol, dataset.walks)
    config = config if config is not None else Config.default()
    config_toml = config.to_toml()
    reader = reader or default_reader
    pairs = [(f, w) for f in folds for w in f.test][:: int(test_every)]
    tasks = [
        _Task(i, f, w, tuple(specs), init, config_toml, reader, map_builder, site_map_path)
        for i, (f, w) in enumerate(pairs)
    ]
    tested = {f.name for f, _ in pairs}
    folds = [f for f in folds if f.name in tested]
    jobs = max(1, int(jobs) if jobs else (os.cpu_count() or 1))
    bar = Progress(len(tasks), f"evaluate {dataset.name} {protocol}", progress_stream, progress)
    results: dict[int, WalkRun] = {}
    t0 = time.monotonic()
    failed = 0

    def collect(i: int, run: WalkRun) -> None:
        nonlocal failed
        results[i] = run
        failed += int(any(r.error for r in run.runs.values()))
        bar.update(len(results), failed)

    if jobs == 1 or len(tasks) <= 1:
        for t in tasks:
            collect(*_run_task(t))
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as pool:
            futures = {pool.submit(_run_task, t): t for t in tasks}
            try:
                for fut in as_completed(futures):
                    try:
                        collect(*fut.result())
                    except BrokenProcessPool:
                        # A worker died (e.g. killed for memory): its walks fail, with the reason, like any other.
                        collect(*_died(futures[fut]))
                    except (pickle.PicklingError, AttributeError, TypeError) as e:
                        if "pickle" not in str(e).lower():
                            raise
                        raise strat.StrategyError(
                            f"--jobs {jobs}: every runner, map builder and reader must be a module-level "
                            f"function to run in worker processes ({e})"
                        ) from None
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    walks = [results[i] for i in range(len(tasks))]
    return Evaluation(
        dataset,
        protocol,
        init,
        list(strategy_names),
        folds,
        walks,
        config_toml,
        jobs,
        time.monotonic() - t0,
        int(test_every),
    )
