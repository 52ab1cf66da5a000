"""Input validation shared by the public API (private)."""

from __future__ import annotations

import math

import numpy as np

from .errors import DDFFInputError


def as_signal(name: str, x: object, *, min_length: int = 1) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array or raise naming ``name``."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a 1-D array of numbers, got {type(x).__name__}") from exc
    if arr.ndim != 1:
        raise DDFFInputError(f"{name} must be 1-D (one value per sample), got shape {arr.shape}")
    if arr.size < min_length:
        raise DDFFInputError(f"{name} must have at least {min_length} samples, got {arr.size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = int(np.flatnonzero(bad)[0])
        raise DDFFInputError(
            f"{name} must be finite, got {arr[idx]!r} at sample {idx} ({int(bad.sum())} non-finite values)"
        )
    return arr


def as_coefficients(name: str, x: object) -> np.ndarray:
    """Return polynomial coefficients as a finite, non-empty 1-D float array."""
    return as_signal(name, np.atleast_1d(np.asarray(x, dtype=float)) if np.isscalar(x) else x)


def positive_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0 or raise naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a positive number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0.0:
        raise DDFFInputError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def nonnegative_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float >= 0 or raise naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a number >= 0, got {value!r}") from exc
    if not math.isfinite(v) or v < 0.0:
        raise DDFFInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def finite_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise DDFFInputError(f"{name} must be finite, got {value!r}")
    return v


def integer(name: str, value: object, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int (no silent rounding) or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise DDFFInputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise DDFFInputError(f"{name} must be an integer >= {minimum}, got {v}")
    return v
