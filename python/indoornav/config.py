"""Loading the run configuration: compiled-in defaults overlaid by an optional TOML file."""

from __future__ import annotations

import os
import sys
from typing import Any, Optional, Union

from ._core import Config

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib


def load_config(path: Optional[Union[str, os.PathLike]] = None) -> Config:
    """The resolved configuration: defaults, overlaid by the TOML file at ``path`` when given.

    Unknown keys, wrong types and out-of-range values raise :class:`indoornav.ConfigError` naming the key.
    """
    if path is None:
        return Config.default()
    return Config.from_file(os.fspath(path))


def config_as_dict(config: Config) -> dict[str, Any]:
    """The configuration as nested dictionaries (for JSON output and reports)."""
    return tomllib.loads(config.to_toml())
