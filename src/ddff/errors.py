"""Exception types of ddff.

Every error a user can provoke with bad input is a subclass of :class:`ValueError`,
so ``except ValueError`` catches them all, and each message names the argument, what
was expected and what came.
"""

from __future__ import annotations

__all__ = [
    "DDFFInputError",
    "SampleTimeError",
    "UnstableLoopError",
    "RankDeficientError",
    "ConfigError",
]


class DDFFInputError(ValueError):
    """Bad input: wrong shape, non-finite data, inconsistent arguments."""


class SampleTimeError(DDFFInputError):
    """A system's sample time is continuous, unspecified or differs from the others."""


class UnstableLoopError(DDFFInputError):
    """A closed loop (or a filter the design has to invert) is not stable."""


class RankDeficientError(DDFFInputError):
    """The least-squares problem has no unique solution (data or basis degenerate)."""


class ConfigError(DDFFInputError):
    """A configuration file has an unknown key, a wrong type or a missing value."""
