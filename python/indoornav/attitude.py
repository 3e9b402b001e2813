"""Attitude determination with autonomous gyro calibration (thesis chapter 3), from Python.

:func:`attitude` replays a recording through the streaming filter of the engine and returns numpy arrays:

- ``t_s`` (n,): epoch times, seconds from the recording start (``attitude.output_rate_hz`` per second),
- ``q_nav_device`` (n, 4): Hamilton quaternion, w first, device (Android) to navigation (ENU) frame,
- ``heading_rad`` (n,): heading of the device's forward direction, clockwise from north (see
  ``docs/algorithms/attitude.md`` for "forward": the horizontal direction of up x device-x, which is the top of a
  flat phone and the back of an upright one),
- ``gyro_heading_rad`` (n,): the forward direction's heading as the bias-corrected gyro alone turned it
  (clockwise, unwrapped): ``heading_rad`` without the updates' corrections about the up axis; PDR's walking
  heading comes from it,
- ``gyro_bias_rps`` (n, 3) and ``gyro_bias_std_rps`` (n, 3): the gyro bias estimate and its standard deviation,
- ``flags`` (n,) uint32: the updates active since the previous epoch (:data:`FLAG_BITS`),

plus ``diagnostics`` (a dict of counts: stream gaps, repeated/backwards timestamps, saturated samples, whether
the magnetometer was present and used, the alignment time, updates applied and gated, why QSMF periods ended),
``notes`` (readable remarks), ``gyro_source`` and ``gyro_bias_prior`` (``raw`` or ``os_calibrated``).
"""

from __future__ import annotations

import os
from typing import Any, Optional, Union

import numpy as np

from . import _core
from ._core import Config, Recording
from .config import load_config

#: Bit of each update flag by name (``pseudo_position``, ``pseudo_velocity``, ``accel``, ``mag``,
#: ``normal_vector``, ``quasi_static``, ``qsmf``, ``accel_high``, ``gap``).
FLAG_BITS: dict[str, int] = dict(_core.attitude_flag_bits())

GYRO_SOURCES = ("calibrated", "uncalibrated")

#: Gyro bias priors (``attitude.gyro_bias_initial_dps`` or ``attitude.gyro_bias_initial_os_calibrated_dps``).
BIAS_PRIORS = ("raw", "os_calibrated")


def _config(config: Union[Config, str, "os.PathLike[str]", None]) -> Optional[Config]:
    if config is None or isinstance(config, Config):
        return config
    return load_config(config)


def attitude(
    recording: Recording,
    config: Union[Config, str, "os.PathLike[str]", None] = None,
    *,
    gyro: str = "calibrated",
    bias_prior: Optional[str] = None,
) -> dict[str, Any]:
    """Runs the attitude filter over ``recording``; see the module docs for the returned arrays.

    ``config`` is a :class:`indoornav.Config`, the path of a TOML file, or None (defaults). ``gyro`` picks the
    gyroscope stream: ``"calibrated"`` (the OS may have removed its own bias estimate) or ``"uncalibrated"``
    (Android ``TYPE_GYROSCOPE_UNCALIBRATED``, to compare with the OS estimate). ``bias_prior`` (``"raw"`` or
    ``"os_calibrated"``) overrides ``attitude.gyro_bias_prior_mode``, whose ``auto`` default treats the
    calibrated stream of a recording that also carries the uncalibrated one as calibrated by the OS; pass
    ``"raw"`` for a recording with an injected bias (:meth:`Recording.with_gyro_bias`). Raises
    :class:`indoornav.InsufficientDataError` when the recording is shorter than the alignment window or has no
    gyroscope or accelerometer samples.
    """
    if gyro not in GYRO_SOURCES:
        raise ValueError(f"unknown gyro source {gyro!r}; known: {', '.join(GYRO_SOURCES)}")
    if bias_prior is not None and bias_prior not in BIAS_PRIORS:
        raise ValueError(f"unknown gyro bias prior {bias_prior!r}; known: {', '.join(BIAS_PRIORS)}")
    return _core.run_attitude(recording, _config(config), gyro=gyro, bias_prior=bias_prior)


def flag_mask(result: dict[str, Any], name: str) -> np.ndarray:
    """Boolean array: epochs whose flags include the update ``name`` (a key of :data:`FLAG_BITS`)."""
    if name not in FLAG_BITS:
        raise ValueError(f"unknown flag {name!r}; known: {', '.join(FLAG_BITS)}")
    return (np.asarray(result["flags"]) & FLAG_BITS[name]) != 0


def bias_at(result: dict[str, Any], t_s: float) -> Optional[np.ndarray]:
    """The gyro bias estimate (rad/s) at the first epoch at or after ``t_s``; None when the track ends
    before ``t_s``."""
    t = np.asarray(result["t_s"])
    i = int(np.searchsorted(t, t_s))
    if i >= len(t):
        return None
    return np.asarray(result["gyro_bias_rps"][i])


#: A walk counts as converged only if it stayed within the tolerance for at least this long before its end.
MIN_SETTLED_S = 5.0


def convergence_time_s(result: dict[str, Any], tolerance_rps: float) -> Optional[float]:
    """When the bias estimate settled: the earliest epoch time after which every later estimate stays within
    ``tolerance_rps`` of the final estimate on every axis (the settling time of figs. 3-6 and 3-8). None when
    the track is empty or settled less than :data:`MIN_SETTLED_S` before its end (not shown to be converged).
    """
    t = np.asarray(result["t_s"])
    b = np.asarray(result["gyro_bias_rps"])
    if len(t) == 0:
        return None
    outside = np.any(np.abs(b - b[-1]) > tolerance_rps, axis=1)
    idx = np.nonzero(outside)[0]
    i = 0 if len(idx) == 0 else int(idx[-1]) + 1
    if i >= len(t) or t[-1] - t[i] < MIN_SETTLED_S:
        return None
    return float(t[i])
