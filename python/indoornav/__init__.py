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
from .pdr import StepModel
from . import survey  # site maps: build, save, load, describe (indoornav.survey)
from ._core import SiteMap
from . import geo, export  # WGS84 from the site frame; CSV, GeoJSON and pandas writers

# Plain functions (typed, as mypy sees them): indoornav.pdr(recording, ...) runs the strategy dr and
# indoornav.locate(site_map, recording, strategy, ...) any strategy. Their modules stay importable by name
# (``from indoornav.locate import Engine, prepare``; ``from indoornav.pdr import detect_steps``).
from .pdr import pdr
from .locate import locate


def _keep_module_attributes(func: object, module_name: str) -> None:
    # Code written when these names were callable modules used ``indoornav.locate.prepare(...)`` and
    # ``indoornav.pdr.fit_step_models(...)``; the public names of each module stay reachable from the
    # function at run time (typed code imports them from the module).
    import sys

    module = sys.modules[module_name]
    for name in module.__all__:
        if name != func.__name__:  # type: ignore[attr-defined]
            setattr(func, name, getattr(module, name))


_keep_module_attributes(pdr, __name__ + ".pdr")
_keep_module_attributes(locate, __name__ + ".locate")
del _keep_module_attributes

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
    "geo",
    "export",
    "__version__",
]
