"""Positioning a recording with any strategy of the fusion engine (thesis 5.3-5.5).

>>> import indoornav
>>> traj = indoornav.locate(site_map, rec, "dr+wifi+mm@dr+wifi")             # doctest: +SKIP
>>> traj = indoornav.locate(site_map, rec, "dr+wifi", init="wifi")           # doctest: +SKIP

``indoornav.locate(site_map, recording, strategy, config=None, init="truth", step_model=None)`` replays the
recording through the streaming engine (the same calls a phone makes: sensor events in time order) and returns
a :class:`~indoornav.trajectory.Trajectory` with every fix offered and its outcome, the run's notes, the
engine's diagnostics as ``traj.diagnostics`` and every step as ``traj.steps`` (arrays).

- ``site_map``: a :class:`~indoornav.SiteMap`, a :class:`PreparedMap` (prepare once, position many walks), or
  ``None`` for ``dr`` from a known start.
- ``init``: ``"truth"`` (the known start pose: the first truth point, heading by the PDR rule), ``"wifi"`` (no
  truth used: position from WiFi, heading by fitting the dead-reckoned track onto the first WiFi fixes), an
  :class:`indoornav.strategies.Init`, or a start-pose dict (``t_s``, ``x_m``, ``y_m``, ``heading_rad``, ``floor``).
- ``step_model``: the device's step-length model (:func:`indoornav.pdr.fit_step_models`); the default
  Weinberg model when ``None``.

:class:`Engine` is the streaming engine itself: ``push_accel``, ``push_gyro``, ``push_mag``, ``push_wifi`` in
time order, ``estimate()`` (position, covariance, mode and the conditions that explain it) and
``diagnostics()`` at any time, ``finish()`` at the end. :func:`strategies` lists the strategies with their
thesis labels.
"""

from __future__ import annotations

from typing import Any, Optional, Union

from . import _core
from ._core import Config, Engine, PreparedMap, Recording, SiteMap, StepModel
from .trajectory import Trajectory

__all__ = ["Engine", "PreparedMap", "locate", "prepare", "strategies", "condition_names"]

MapLike = Union[SiteMap, PreparedMap, None]


def strategies() -> list[tuple[str, str, str]]:
    """Every strategy of the engine as (name, thesis label, description), in the thesis's order."""
    return [tuple(s) for s in _core.fusion_strategies()]  # type: ignore[misc]


def condition_names() -> list[str]:
    """Every condition an estimate's ``conditions`` can name (why it runs on dead reckoning)."""
    return list(_core.fusion_condition_names())


def prepare(site_map: MapLike, config: Optional[Config] = None) -> PreparedMap:
    """The site map prepared for positioning (radio map and magnetic index) with ``config``'s ``[wifi]`` and
    ``[magnetic]`` sections; a :class:`PreparedMap` made with the same configuration is returned as it is."""
    if isinstance(site_map, PreparedMap):
        want = (config if config is not None else Config.default()).to_toml()
        if site_map.config_toml == want:
            return site_map
        raise _core.InputError(
            "the PreparedMap was made with another configuration than this run's; prepare it with the same config"
        )
    return PreparedMap(site_map, config)


def _init_arg(init: Any) -> Any:
    kind = getattr(init, "kind", None)  # indoornav.strategies.Init
    if kind is not None:
        return kind
    return init


def locate(
    site_map: MapLike,
    recording: Recording,
    strategy: str,
    config: Optional[Config] = None,
    init: Any = "truth",
    step_model: Optional[StepModel] = None,
    smooth: bool = False,
) -> Trajectory:
    """Runs ``strategy`` on ``recording`` (see the module documentation). Raises
    :class:`indoornav.StrategyError` for an unknown strategy (listing the known ones),
    :class:`indoornav.InsufficientDataError` when the recording lacks what the strategy needs (no
    accelerometer or gyroscope for steps, no truth point with ``init="truth"``, no WiFi RPs in the map for a
    WiFi strategy or the WiFi start). ``smooth=True`` (strategy ``pf`` only) also runs the offline smoother
    and sets ``traj.smoothed``: the same epochs, each at the position given the whole walk; else it is
    ``None``."""
    if not isinstance(strategy, str):
        raise _core.StrategyError(
            f"strategy must be a strategy name (str) such as 'dr+wifi', not {type(strategy).__name__} {strategy!r}; "
            f"known: {', '.join(s[0] for s in strategies())}"
        )
    prepared = prepare(site_map, config)
    d = _core.locate(prepared, recording, strategy, config, _init_arg(init), step_model, smooth)
    traj = Trajectory.from_dict(d)
    # smooth=True (pf only): the offline smoother's trajectory beside the causal one, never mixed with it.
    smoothed = Trajectory.from_dict(d["smoothed"]) if d.get("smoothed") is not None else None
    if smoothed is not None:
        smoothed.start_unix_ns = int(recording.start_unix_ns)
    traj.smoothed = smoothed  # type: ignore[attr-defined]
    traj.start_unix_ns = int(recording.start_unix_ns)
    traj.diagnostics = d["diagnostics"]  # type: ignore[attr-defined]
    traj.steps = d["steps"]  # type: ignore[attr-defined]
    return traj

