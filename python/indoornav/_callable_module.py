"""Makes a module callable as one of its functions, so ``indoornav.pdr(recording)`` runs the strategy while
``indoornav.pdr`` stays the module (``from indoornav.pdr import detect_steps`` keeps working)."""

from __future__ import annotations

import inspect
import sys
import types
from typing import Any, Callable


def make_callable(module_name: str, func: Callable[..., Any]) -> None:
    """Calling the module ``module_name`` calls ``func`` (with its signature, for ``help`` and ``inspect``)."""

    class _CallableModule(types.ModuleType):
        __call__ = staticmethod(func)

    module = sys.modules[module_name]
    module.__class__ = _CallableModule
    module.__signature__ = inspect.signature(func)  # type: ignore[attr-defined]
