"""indoornav: indoor pedestrian navigation for ordinary smartphones.

The engine (attitude and gyro calibration, pedestrian dead reckoning, WiFi fingerprinting, magnetic matching
and their fusion) is written in Rust and exposed through the private module ``indoornav._core``; this
package wraps it with typed functions, datasets, evaluation, plots, reports and the ``indoornav`` command.

Conventions: positions in a site-local east-north-up frame in metres, heading clockwise from north in
radians, Hamilton quaternions with w first rotating device to navigation frame, SI units everywhere with the
unit in the name (``_m``, ``_s``, ``_rad``, ``_rps``, ``_ut``, ``_dbm``).
"""

from __future__ import annotations

from . import _core
from ._core import (
    Config,
    ConfigError,
    ForeignMapError,
    IndoornavError,
    InputError,
    InsufficientDataError,
    RadioMap,
    ReadError,
    Recording,
    StrategyError,
    WifiLocator,
)
from .config import load_config
from .attitude import attitude  # the function; the module is still `from indoornav.attitude import ...`
from . import pdr  # a callable module: indoornav.pdr(recording, ...) runs the strategy dr
from .pdr import StepModel
from . import survey  # site maps: build, save, load, describe (indoornav.survey)
from . import locate  # a callable module: indoornav.locate(site_map, recording, strategy, ...) runs the engine
from ._core import SiteMap

__version__: str = _core.__version__

__all__ = [
    "Config",
    "ConfigError",
    "ForeignMapError",
    "IndoornavError",
    "InputError",
    "InsufficientDataError",
    "RadioMap",
    "SiteMap",
    "ReadError",
    "Recording",
    "StepModel",
    "StrategyError",
    "WifiLocator",
    "load_config",
    "attitude",
    "pdr",
    "survey",
    "locate",
    "__version__",
]
