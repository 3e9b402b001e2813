"""Positioning strategies by name, and the two operations the evaluation harness plugs together.

- ``build_map(train_walks, config) -> SiteMapHandle``: builds a site map from survey walks (the survey builder;
  the handle is opaque to the harness). ``train_walks`` is a sequence of :class:`TrainWalk` (walk identity plus
  its recording, loaded on first use).
- ``run_strategy(name, site_map, recording, config, init) -> Trajectory``: runs one strategy on one recording.

The registry holds every strategy of DESIGN.md's table with its thesis label; a strategy whose engine part is
not built in yet is *known* but not *available*. Other modules plug their runner in with :func:`register`
(a runner is ``runner(site_map, recording, config, init) -> Trajectory``) and the survey builder with
:func:`set_map_builder`; a runner declares whether it needs a site map, so the harness builds maps only when
some selected strategy uses one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional, Protocol, Sequence

import numpy as np

from ._core import InsufficientDataError, StrategyError
from .trajectory import Trajectory


@dataclass(frozen=True)
class Init:
    """How a strategy is initialised: ``truth`` (the first truth point's time, position and floor, as the
    competitions give it) or ``wifi`` (the strategy finds its own start from WiFi alone)."""

    kind: str
    t_s: Optional[float] = None
    x_m: Optional[float] = None
    y_m: Optional[float] = None
    floor: Optional[int] = None

    KINDS = ("truth", "wifi")

    @classmethod
    def from_truth(cls, recording: Any) -> "Init":
        t = np.asarray(recording.truth_t_s, dtype=float)
        if len(t) == 0:
            raise InsufficientDataError(f"{recording.path}: --init truth needs a truth point, the log has none")
        xy = np.asarray(recording.truth_xy_m, dtype=float)
        floor = np.asarray(recording.truth_floor)
        return cls("truth", float(t[0]), float(xy[0, 0]), float(xy[0, 1]), int(floor[0]) if len(floor) else None)

    @classmethod
    def for_recording(cls, kind: str, recording: Any) -> "Init":
        if kind == "truth":
            return cls.from_truth(recording)
        if kind == "wifi":
            return cls("wifi")
        raise StrategyError(f"unknown initialisation {kind!r}; known: {', '.join(cls.KINDS)}")


def start_pose_truth_count(truth_xy_m: Any, config: Any) -> int:
    """How many truth points the known start pose of ``--init truth`` is made of, so that scoring leaves them
    out: the first point (the position) and, up to and including it, the first point at least
    ``pdr.init_baseline_m`` from it, whose chord gives the start heading (docs/algorithms/pdr.md). Without
    such a point the heading comes from the attitude alone and only the first point is used."""
    xy = np.asarray(truth_xy_m, dtype=float).reshape(-1, 2)
    if len(xy) == 0:
        return 0
    baseline_m = float(_config_value(config, "pdr", "init_baseline_m"))
    far = np.flatnonzero(np.hypot(*(xy[1:] - xy[0]).T) >= baseline_m)
    return int(far[0]) + 2 if len(far) else 1


def _config_value(config: Any, section: str, key: str) -> Any:
    from ._core import Config

    cfg = config if config is not None else Config.default()
    return _toml_loads(cfg.to_toml())[section][key]


def _toml_loads(text: str) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib
    return tomllib.loads(text)


class SiteMapHandle(Protocol):
    """Whatever the map builder returns; the harness only passes it on to the runners."""


class TrainWalk(Protocol):
    id: str
    device: str

    @property
    def recording(self) -> Any: ...


Runner = Callable[[Optional[SiteMapHandle], Any, Any, Init], Trajectory]
MapBuilder = Callable[[Sequence[TrainWalk], Any], SiteMapHandle]
MapOpener = Callable[[str], SiteMapHandle]
Trainer = Callable[[Sequence[TrainWalk], Any], Any]


@dataclass(frozen=True)
class StrategyInfo:
    """A strategy: ``runner`` runs it; ``needs_map`` says it takes the fold's site map; ``trainer``, when set,
    learns the strategy's own model from the fold's training walks (e.g. ``dr``'s step-length fits) and the
    runner gets that model in place of the site map."""

    name: str
    label: str
    description: str
    needs_map: bool
    runner: Optional[Runner] = None
    trainer: Optional[Trainer] = None

    @property
    def available(self) -> bool:
        return self.runner is not None

    @property
    def column(self) -> str:
        """Table column header: the name with its thesis label."""
        return f"{self.name} ({self.label})" if self.label else self.name


# DESIGN.md's table, in the thesis's order. Runners are filled in as the engine parts land.
_REGISTRY: dict[str, StrategyInfo] = {
    s.name: s
    for s in [
        StrategyInfo("dr", "A", "PDR only", False),
        StrategyInfo("wifi", "B", "WiFi fingerprinting, single scan", True),
        StrategyInfo("wifi-diff", "B", "WiFi fingerprinting, differential (5-13)", True),
        StrategyInfo("wifi-profile", "B", "WiFi fingerprinting, profile-based (5.2.3)", True),
        StrategyInfo("wifi-trilat", "B", "WiFi trilateration from the AP models", True),
        StrategyInfo("dr+wifi", "C", "PDR filter with WiFi fixes", True),
        StrategyInfo("mm", "D", "magnetic matching over the whole map", True),
        StrategyInfo("mm@wifi", "E", "magnetic matching inside the WiFi circle", True),
        StrategyInfo("mm@dr+wifi", "F", "magnetic matching inside the DR/WiFi circle", True),
        StrategyInfo("dr+wifi+mm@wifi", "G", "structure 1: PDR filter with WiFi and E fixes", True),
        StrategyInfo("dr+wifi+mm@dr+wifi", "H", "structure 2: PDR filter with WiFi and F fixes, three QC levels", True),
        StrategyInfo("dr+mm1", "ch. 4", "PDR + MM, plain KF", True),
        StrategyInfo("dr+mm2", "ch. 4", "PDR + MM, threshold rule", True),
        StrategyInfo("dr+mm3", "ch. 4", "PDR + MM, adaptive KF (4-12..4-18)", True),
    ]
}
_MAP_BUILDER: Optional[MapBuilder] = None
_MAP_OPENER: Optional[MapOpener] = None


def register(
    name: str,
    runner: Optional[Runner],
    *,
    label: Optional[str] = None,
    description: Optional[str] = None,
    needs_map: Optional[bool] = None,
    trainer: Optional[Trainer] = None,
) -> StrategyInfo:
    """Plugs ``runner`` in under ``name`` (``None`` unplugs it), with an optional ``trainer``. A name outside
    DESIGN.md's table needs a ``description``; ``needs_map`` defaults to the table's value (True for new
    names)."""
    old = _REGISTRY.get(name)
    if old is None:
        if not description:
            raise StrategyError(f"registering new strategy {name!r} needs a description")
        info = StrategyInfo(name, label or "", description, True if needs_map is None else needs_map, runner, trainer)
    else:
        info = replace(
            old,
            runner=runner,
            label=old.label if label is None else label,
            description=old.description if description is None else description,
            needs_map=old.needs_map if needs_map is None else needs_map,
            trainer=trainer,
        )
    _REGISTRY[name] = info
    return info


def unregister(name: str) -> None:
    """Removes a strategy that is not in DESIGN.md's table, or unplugs the runner of one that is."""
    if name in _BUILTIN_NAMES:
        _REGISTRY[name] = replace(_REGISTRY[name], runner=None, trainer=None)
    else:
        _REGISTRY.pop(name, None)


_BUILTIN_NAMES = frozenset(_REGISTRY)


def known() -> list[str]:
    return list(_REGISTRY)


def available() -> list[str]:
    return [n for n, s in _REGISTRY.items() if s.available]


def info(name: str) -> StrategyInfo:
    """The registry entry; :class:`StrategyError` listing the known names when ``name`` is unknown."""
    s = _REGISTRY.get(name)
    if s is None:
        raise StrategyError(f"unknown strategy {name!r}; known strategies: {', '.join(known())}")
    return s


def resolve(spec: str) -> list[str]:
    """``all`` (every available strategy that can run: one needing a site map only with a map builder) or a
    comma-separated list of names, checked."""
    spec = spec.strip()
    if spec == "all":
        # Strategies that need a site map count only when a map builder is plugged in.
        names = [n for n in available() if _MAP_BUILDER is not None or not _REGISTRY[n].needs_map]
        if not names:
            raise StrategyError(f"no strategy is available in this build; known strategies: {', '.join(known())}")
        return names
    names = [n.strip() for n in spec.split(",") if n.strip()]
    if not names:
        raise StrategyError(f"no strategy named; known strategies: {', '.join(known())}")
    seen: list[str] = []
    for n in names:
        s = info(n)
        if not s.available:
            raise StrategyError(
                f"strategy {n!r} ({s.description}) is not available in this build yet; "
                f"available: {', '.join(available()) or 'none'}"
            )
        if n not in seen:
            seen.append(n)
    return seen


def set_map_builder(builder: Optional[MapBuilder]) -> None:
    """Plugs in the site-map builder used by :func:`build_map` (the survey builder)."""
    global _MAP_BUILDER
    _MAP_BUILDER = builder


def map_builder() -> MapBuilder:
    if _MAP_BUILDER is None:
        raise StrategyError("building a site map needs the survey builder, which is not available in this build")
    return _MAP_BUILDER


def build_map(train_walks: Sequence[TrainWalk], config: Any) -> SiteMapHandle:
    """A site map built from ``train_walks`` only."""
    return map_builder()(train_walks, config)


def set_site_map_opener(opener: Optional[MapOpener]) -> None:
    """Plugs in the reader of site-map files (``SITE.db``) used by ``indoornav locate``."""
    global _MAP_OPENER
    _MAP_OPENER = opener


def open_site_map(path: str) -> SiteMapHandle:
    if _MAP_OPENER is None:
        raise StrategyError(f"reading the site map {path} needs site-map file support, not available in this build")
    return _MAP_OPENER(path)


def check_trajectory(name: str, traj: Any) -> Trajectory:
    """The runner's result as a validated :class:`Trajectory`; :class:`StrategyError` when it is not one."""
    if not isinstance(traj, Trajectory):
        raise StrategyError(f"strategy {name!r} returned {type(traj).__name__}, not a Trajectory")
    try:
        traj.validate()
    except ValueError as e:
        raise StrategyError(f"strategy {name!r} returned an invalid trajectory: {e}") from None
    return traj


def run_strategy(name: str, site_map: Optional[SiteMapHandle], recording: Any, config: Any, init: Init) -> Trajectory:
    """Runs strategy ``name`` on ``recording`` and returns its validated trajectory."""
    s = info(name)
    if s.runner is None:
        raise StrategyError(f"strategy {name!r} ({s.description}) is not available in this build yet")
    if s.needs_map and site_map is None:
        raise StrategyError(f"strategy {name!r} needs a site map and none was given")
    return check_trajectory(name, s.runner(site_map, recording, config, init))


# --- runners of the engine's strategies, plugged in when their module is part of the build ----------------


@dataclass(frozen=True)
class StepModels:
    """What ``dr`` learns from a fold's training walks: a linear step-length model (2-7) per device."""

    models: dict
    walks_per_device: dict
    #: Set by :meth:`given`: one stored model used for every walk, and where it came from.
    given_source: str = ""

    @classmethod
    def given(cls, model: Any, source: str) -> "StepModels":
        """One stored model (``indoornav fit-steps``, ``locate --step-model``) for every walk."""
        return cls({"": model}, {}, given_source=source)

    def for_device(self, device: str) -> tuple[Any, str]:
        """The device's model and a note saying which model it is."""
        if self.given_source:
            m = self.models[""]
            return m, f"step model: {m.law} fit of {m.device or 'an unnamed device'} from {self.given_source}"
        m = self.models.get(device)
        if m is not None:
            return m, f"step model: linear fit (2-7) on {self.walks_per_device[device]} training walk(s) of {device}"
        return None, f"step model: default (no fit on the training walks for {device or 'this device'})"


def train_dr(train_walks: Sequence[TrainWalk], config: Any) -> StepModels:
    """Fits one step-length model per device from the fold's training walks only (``indoornav.pdr``)."""
    from . import pdr as pdr_module

    recs = [w.recording for w in train_walks]
    counts: dict = {}
    for r in recs:
        counts[r.device] = counts.get(r.device, 0) + 1
    models = pdr_module.fit_step_models(recs, law="linear", config=config) if recs else {}
    return StepModels(dict(models), counts)


def run_dr(site_map: Optional[SiteMapHandle], recording: Any, config: Any, init: Init) -> Trajectory:
    """Strategy ``dr`` (A): PDR alone from the known start pose (``indoornav.pdr``: the first truth point,
    heading from the chord to the first truth point 8 m away). It needs the truth start, so ``--init wifi``
    fails with that reason.
    ``site_map`` is the fold's :class:`StepModels` (from :func:`train_dr`); the test walk's device model is used
    when the training walks had that device, else the default step-length model."""
    from . import pdr as pdr_module

    if init.kind != "truth":
        raise StrategyError("dr starts from a known pose (the first truth point); it cannot start from WiFi alone")
    step_model, note = (
        site_map.for_device(recording.device)
        if isinstance(site_map, StepModels)
        else (None, "step model: default (no training walks)")
    )
    out = pdr_module.pdr(recording, config, step_model)
    traj = Trajectory.from_dict(out["trajectory"])
    traj.notes = [note] + list(traj.notes)
    return traj


# --- the fusion engine's strategies (indoornav.locate), plugged in when the engine is part of the build -------


@dataclass
class FusionModel:
    """What the engine's strategies learn from a fold's training walks: ``dr``'s step-length models per device
    (:func:`train_dr`), and the fold's site map, built from the same walks only when a strategy first needs it
    (``dr`` with the known start needs none) and prepared for positioning once per configuration."""

    train_walks: Sequence[TrainWalk]
    config: Any
    step_models: StepModels
    _site_map: Any = None
    _prepared: dict = field(default_factory=dict)

    def site_map(self) -> Any:
        if self._site_map is None:
            self._site_map = build_map(self.train_walks, self.config)
        return self._site_map

    def prepared(self, config: Any) -> Any:
        from . import locate as locate_module

        key = config.to_toml()
        if key not in self._prepared:
            self._prepared[key] = locate_module.prepare(self.site_map(), config)
        return self._prepared[key]


def train_fusion(train_walks: Sequence[TrainWalk], config: Any) -> FusionModel:
    """The trainer of every engine strategy: step models now, the site map on first use (one per fold)."""
    return FusionModel(list(train_walks), config, train_dr(train_walks, config))


def run_engine(name: str, site_map: Any, recording: Any, config: Any, init: Init) -> Trajectory:
    """Runs the engine's strategy ``name`` (``indoornav.locate``). ``site_map`` is the fold's
    :class:`FusionModel` (step model of the test walk's device when the training walks had it), or a site map
    (``indoornav locate SITE.db``), or ``None`` for ``dr`` from the known start."""
    from . import locate as locate_module

    needs_map = name != "dr" or init.kind != "truth"
    step_model, note = None, "step model: default (no training walks)"
    if isinstance(site_map, FusionModel):
        step_model, note = site_map.step_models.for_device(recording.device)
        prepared = site_map.prepared(config) if needs_map else None
    elif site_map is None:
        if needs_map:
            raise StrategyError(f"strategy {name!r} with --init {init.kind} needs a site map and none was given")
        prepared = None
    else:
        prepared = locate_module.prepare(site_map, config)
    if name == "dr" and init.kind == "truth":
        # The known start: the PDR module's own replay (docs/algorithms/pdr.md), same result as the engine's dr.
        models = site_map.step_models if isinstance(site_map, FusionModel) else None
        return run_dr(models, recording, config, init)
    traj = locate_module.locate(prepared, recording, name, config, init.kind, step_model)
    traj.notes = [note] + list(traj.notes)
    return traj


def _engine_runner(name: str) -> Runner:
    return functools.partial(run_engine, name)


def _plug_builtin_runners() -> None:
    try:
        from . import pdr as pdr_module  # noqa: F401
    except ImportError:  # the PDR module is not in this build
        return
    register("dr", run_dr, trainer=train_dr)
    try:
        from . import locate as _locate  # noqa: F401
        from . import survey as survey_module
    except ImportError:  # the fusion engine or the survey builder is not in this build
        return
    survey_module.plug_into_strategies()
    for name, _label, _description in _locate.strategies():
        register(name, _engine_runner(name), trainer=train_fusion)


_plug_builtin_runners()
