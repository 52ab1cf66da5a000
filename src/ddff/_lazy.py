"""Modules imported on first use (private): ``import ddff`` stays light.

``scipy.signal`` is slow to import (it pulls scipy.stats, interpolate and optimize;
``benchmarks/startup.py``);
``ddff --help``, ``ddff init`` and ``ddff export`` never filter a signal. A module that
needs it writes ``from ._lazy import signal`` and uses ``signal.sosfilt(...)`` as usual:
the first attribute looked up imports the real module (``tests/test_imports.py`` checks
that ``import ddff`` does not).
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

__all__ = ["signal", "optimize"]


class _Lazy(ModuleType):
    """A stand-in that imports ``name`` when one of its attributes is first needed."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._ddff_target = name

    def __getattr__(self, attr: str) -> Any:
        module = importlib.import_module(self._ddff_target)
        return getattr(module, attr)


signal: Any = _Lazy("scipy.signal")
optimize: Any = _Lazy("scipy.optimize")
