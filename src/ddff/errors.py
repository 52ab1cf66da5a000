"""Every exception and warning class of ddff, in one place.

Every error a user can provoke with bad input is a subclass of
:class:`DDFFInputError`, itself a :class:`ValueError`, so ``except ValueError`` catches
them all; each message names the argument (or the file, key or command-line flag),
what was expected and what came. Every warning is a :class:`DDFFWarning`.

Hierarchy::

    ValueError
     └─ DDFFInputError          bad input: shape, non-finite data, inconsistent arguments
         ├─ SampleTimeError     continuous, unspecified or mismatched sample times
         ├─ UnstableLoopError   a closed loop (or an operator to invert) is unstable
         ├─ RankDeficientError  the least-squares problem has no unique solution
         ├─ ConfigError         an axis configuration file (TOML) is invalid
         ├─ DataFileError       a run file (CSV, NPZ, MAT) is invalid
         ├─ FAFileError         an FA.json file is invalid
         ├─ FRFFileError        an FRF file is invalid
         └─ CLIError            a command-line flag is invalid (one line, exit code 2)
    UserWarning
     └─ DDFFWarning
         ├─ PredictionAccuracyWarning  the record is too short for an exact prediction
         ├─ DataWarning                a learning run looks unusual (swapped columns?)
         └─ IdentificationWarning      a fit found fewer modes than asked for
"""

from __future__ import annotations

__all__ = [
    "DDFFInputError",
    "SampleTimeError",
    "UnstableLoopError",
    "RankDeficientError",
    "ConfigError",
    "DataFileError",
    "FAFileError",
    "FRFFileError",
    "CLIError",
    "OutputPathError",
    "RunDataError",
    "DDFFWarning",
    "PredictionAccuracyWarning",
    "DataWarning",
    "IdentificationWarning",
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


class DataFileError(DDFFInputError):
    """A data file is missing, unreadable or does not hold a valid run."""


class FAFileError(DDFFInputError):
    """An FA.json file is missing or malformed."""


class FRFFileError(DDFFInputError):
    """An FRF file that cannot be read (names the file, line and what was expected)."""


class CLIError(DDFFInputError):
    """A command-line error, reported as one line naming the flag (exit code 2)."""


class OutputPathError(DDFFInputError):
    """A path ddff refuses to write.

    Parameters
    ----------
    path : path-like
        The path given.
    reason : str
        Completes "cannot write PATH: ...", e.g. "is a directory, expected a file name".
    """

    def __init__(self, path: object, reason: str) -> None:
        super().__init__(f"cannot write {path}: {reason}")
        self.path = path
        self.reason = reason


class RunDataError(DDFFInputError):
    """A learning run the design cannot use: not at rest at t = 0, ``r`` that does not move,
    ``y_mot`` that does not follow ``r`` (:func:`ddff.sanity.check_learning_runs`)."""


class DDFFWarning(UserWarning):
    """Base class of ddff's warnings."""


class PredictionAccuracyWarning(DDFFWarning):
    """The record after M_ed is too short for the anti-causal part of eq. (10)."""


class DataWarning(DDFFWarning):
    """A learning run looks unusual: ``r`` rougher than ``y_mot``, ``r`` moving at the end."""


class IdentificationWarning(DDFFWarning):
    """The fit found fewer modes than asked for, or a mode at a band edge."""
