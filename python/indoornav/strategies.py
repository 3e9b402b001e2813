"""Positioning strategies by name, and the two operations the evaluation harness plugs together.

- ``build_map(train_walks, config) -> SiteMap``: a site map from survey walks (:func:`indoornav.survey.build_site_map`;
  ``train_walks`` is a sequence of :class:`TrainWalk`, walk identity plus its recording, loaded on first use).
- ``run_strategy(name, model, recording, config, init) -> Trajectory``: runs one strategy on one recording.

The registry is the engine's own table (``_core.fusion_strategies()``: every strategy of DESIGN.md with its
thesis label), each run by the streaming engine (:mod:`indoornav.locate`). Strategies of one's own join with
:func:`register` (a runner is ``runner(model, recording, config, init) -> Trajectory``); a runner declares
whether it needs a site map, so the harness builds maps only when some selected strategy uses one.
"""

from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional, Protocol, Sequence

from . import _core
# The modules, not the package's functions of the same names (indoornav.locate and indoornav.pdr).
locate_module = importlib.import_module(".locate", __package__)
pdr_module = importlib.import_module(".pdr", __package__)
from . import survey
from ._core import InsufficientDataError, StrategyError
from .trajectory import Trajectory


@dataclass(frozen=True)
class Init:
    """How a strategy is initialised: ``truth`` (the first truth point's time, position and floor, as the
    competitions give it) or ``none`` (nothing of the truth: the strategy finds its own start from WiFi, the
    compass and the map; ``wifi`` is its old name and means the same)."""

    kind: str

    KINDS = ("truth", "none", "wifi")

    @classmethod
    def for_recording(cls, kind: str, recording: Any) -> "Init":
        if kind not in cls.KINDS:
            raise StrategyError(f"unknown initialisation {kind!r}; known: {', '.join(cls.KINDS)}")
        kind = "none" if kind == "wifi" else kind
        if kind == "truth" and len(recording.truth_t_s) == 0:
            raise InsufficientDataError(f"{recording.path}: --init truth needs a truth point, the log has none")
        return cls(kind)


def scored_from(recording: Any, init: str, config: Any) -> int:
    """Index of the first truth point a run with ``init`` may be scored at: with ``--init truth`` the known start
    is made of the leading truth points (the first, and the chord to the first one ``pdr.init_baseline_m`` away;
    docs/algorithms/pdr.md), which scoring leaves out; from WiFi nothing of the truth is used."""
    return int(_core.known_start_truth_points(recording, config)) if init == "truth" else 0


class TrainWalk(Protocol):
    id: str
    device: str

    @property
    def recording(self) -> Any: ...


Runner = Callable[[Any, Any, Any, Init], Trajectory]
MapBuilder = Callable[[Sequence[TrainWalk], Any], Any]
Trainer = Callable[[Sequence[TrainWalk], Any], Any]


@dataclass(frozen=True)
class StrategyInfo:
    """A strategy: ``runner`` runs it; ``needs_map`` says it takes the fold's site map; ``trainer``, when set,
    learns the strategy's own model from the fold's training walks (the engine's: step-length fits and the site
    map) and the runner gets that model in place of the site map."""

    name: str
    label: str
    description: str
    needs_map: bool
    runner: Runner
    trainer: Optional[Trainer] = None
    #: An offline strategy uses the whole walk for every position (a smoother): never in ``all``, only by
    #: name or ``evaluate --smooth``, and scored in its own column.
    offline: bool = False

    @property
    def column(self) -> str:
        """Table column header: the name with its thesis label."""
        return f"{self.name} ({self.label})" if self.label else self.name


def build_map(train_walks: Sequence[TrainWalk], config: Any) -> Any:
    """A site map built from ``train_walks`` only (the survey builder)."""
    return survey.build_site_map((w.recording for w in train_walks), config=config)


def open_site_map(path: str) -> Any:
    """The site map stored at ``path`` (``indoornav survey --out``)."""
    return survey.load_site_map(path)


# --- the engine's strategies ------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepModels:
    """What the engine learns from a fold's training walks for PDR: a linear step-length model (2-7) per device."""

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
    recs = [w.recording for w in train_walks]
    counts: dict = {}
    for r in recs:
        counts[r.device] = counts.get(r.device, 0) + 1
    models = pdr_module.fit_step_models(recs, law="linear", config=config) if recs else {}
    return StepModels(dict(models), counts)


@dataclass
class FusionModel:
    """What the engine's strategies learn from a fold's training walks: the step-length models per device
    (:func:`train_dr`), and the fold's site map, built from the same walks only when a strategy first needs it
    (``dr`` with the known start needs none) and prepared for positioning once per configuration. A given map
    (``indoornav locate SITE.db``) is passed as ``site_map`` with no training walks."""

    train_walks: Sequence[TrainWalk]
    config: Any
    step_models: StepModels
    site_map: Any = None
    _prepared: dict = field(default_factory=dict)

    def prepared(self, config: Any) -> Any:
        if self.site_map is None:
            self.site_map = build_map(self.train_walks, self.config)
        key = config.to_toml()
        if key not in self._prepared:
            self._prepared[key] = locate_module.prepare(self.site_map, config)
        return self._prepared[key]


def train_fusion(train_walks: Sequence[TrainWalk], config: Any) -> FusionModel:
    """The trainer of every engine strategy: step models now, the site map on first use (one per fold)."""
    return FusionModel(list(train_walks), config, train_dr(train_walks, config))


def run_engine(name: str, model: Any, recording: Any, config: Any, init: Init, smooth: bool = False) -> Trajectory:
    """Runs the engine's strategy ``name`` (:func:`indoornav.locate.locate`). ``model`` is the fold's
    :class:`FusionModel` (step model of the test walk's device when the training walks had it), a site map
    (``indoornav locate SITE.db``), or ``None`` for ``dr`` from the known start. ``smooth`` (``pf`` only) also
    sets ``traj.smoothed``."""
    needs_map = name != "dr" or init.kind != "truth"
    if model is not None and not isinstance(model, FusionModel):
        model = FusionModel([], config, StepModels({}, {}), site_map=model)
    if model is None:
        if needs_map:
            raise StrategyError(f"strategy {name!r} with --init {init.kind} needs a site map and none was given")
        step_model, note, prepared = None, "step model: default (no training walks)", None
    else:
        step_model, note = model.step_models.for_device(recording.device)
        prepared = model.prepared(config) if needs_map else None
    traj = locate_module.locate(prepared, recording, name, config, init.kind, step_model, smooth=smooth)
    for t in (traj, getattr(traj, "smoothed", None)):
        if t is not None:
            t.notes = [note] + list(t.notes)
    return traj


#: The offline smoother of ``pf`` (``evaluate --smooth``).
SMOOTHED_PF = "pf-smooth"


def run_pf_smoothed(model: Any, recording: Any, config: Any, init: Init) -> Trajectory:
    """``pf`` with the particles' past kept, then the backward pass over it: every position given the whole
    walk (docs/algorithms/cold-start.md, "Offline smoothing"). The same run as ``pf`` (same seed), so the
    causal trajectory it also gives is ``pf``'s."""
    if model is None:
        raise StrategyError(f"strategy {SMOOTHED_PF!r} needs a site map and none was given")
    smoothed = getattr(run_engine("pf", model, recording, config, init, smooth=True), "smoothed", None)
    if smoothed is None:  # pragma: no cover - the engine always smooths pf when asked
        raise StrategyError("the particle filter kept no past to smooth")
    return smoothed


def _engine_info(name: str, label: str, description: str) -> StrategyInfo:
    # Every engine strategy but dr positions against a site map; dr needs one only to start from WiFi, and the
    # fusion model builds the map lazily for that case.
    return StrategyInfo(name, label, description, name != "dr", functools.partial(run_engine, name), train_fusion)


_REGISTRY: dict[str, StrategyInfo] = {n: _engine_info(n, lab, d) for n, lab, d in _core.fusion_strategies()}
_REGISTRY[SMOOTHED_PF] = StrategyInfo(
    SMOOTHED_PF,
    "S3 smoothed",
    "offline: pf, then a backward pass over the particles' ancestry (every position given the whole walk)",
    True,
    run_pf_smoothed,
    train_fusion,
    offline=True,
)
_BUILTIN_NAMES = frozenset(_REGISTRY)


def register(
    name: str,
    runner: Runner,
    *,
    description: str,
    label: str = "",
    needs_map: bool = True,
    trainer: Optional[Trainer] = None,
) -> StrategyInfo:
    """Adds a strategy of one's own under ``name`` (the engine's names are taken)."""
    if name in _BUILTIN_NAMES:
        raise StrategyError(f"{name!r} is one of the engine's strategies; register yours under another name")
    if not description:
        raise StrategyError(f"registering strategy {name!r} needs a description")
    info = StrategyInfo(name, label, description, needs_map, runner, trainer)
    _REGISTRY[name] = info
    return info


def unregister(name: str) -> None:
    """Removes a strategy added with :func:`register`."""
    if name in _BUILTIN_NAMES:
        raise StrategyError(f"{name!r} is one of the engine's strategies and cannot be removed")
    _REGISTRY.pop(name, None)


def known() -> list[str]:
    return list(_REGISTRY)


def info(name: str) -> StrategyInfo:
    """The registry entry; :class:`StrategyError` listing the known names when ``name`` is unknown."""
    s = _REGISTRY.get(name)
    if s is None:
        raise StrategyError(f"unknown strategy {name!r}; known strategies: {', '.join(known())}")
    return s


def resolve(spec: str) -> list[str]:
    """``all`` (every causal strategy; offline ones only by name) or a comma-separated list of names, checked."""
    spec = spec.strip()
    if spec == "all":
        return [n for n in known() if not _REGISTRY[n].offline]
    names = [n.strip() for n in spec.split(",") if n.strip()]
    if not names:
        raise StrategyError(f"no strategy named; known strategies: {', '.join(known())}")
    seen: list[str] = []
    for n in names:
        info(n)
        if n not in seen:
            seen.append(n)
    return seen


def check_trajectory(name: str, traj: Any) -> Trajectory:
    """The runner's result as a validated :class:`Trajectory`; :class:`StrategyError` when it is not one."""
    if not isinstance(traj, Trajectory):
        raise StrategyError(f"strategy {name!r} returned {type(traj).__name__}, not a Trajectory")
    try:
        traj.validate()
    except ValueError as e:
        raise StrategyError(f"strategy {name!r} returned an invalid trajectory: {e}") from None
    return traj


def run_strategy(name: str, model: Any, recording: Any, config: Any, init: Init) -> Trajectory:
    """Runs strategy ``name`` on ``recording`` and returns its validated trajectory."""
    s = info(name)
    if s.needs_map and model is None:
        raise StrategyError(f"strategy {name!r} needs a site map and none was given")
    return check_trajectory(name, s.runner(model, recording, config, init))
