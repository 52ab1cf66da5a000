"""Input validation shared by the public API (private)."""

from __future__ import annotations

import functools
import inspect
import math
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DDFFInputError


def as_signal(name: str, x: object, *, min_length: int = 1, finite: bool = True) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array or raise naming ``name``.

    ``finite=False`` leaves the finiteness to the caller, who reads every sample anyway
    (:func:`ddff.sanity.check_learning_runs` takes ``r``'s max and min, which a NaN or an
    infinity makes non-finite).
    """
    if np.iscomplexobj(x):
        raise DDFFInputError(f"{name} must be real numbers, got complex values")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DDFFInputError(f"{name} must be a 1-D array of numbers, got {type(x).__name__}") from exc
    if arr.ndim != 1:
        raise DDFFInputError(f"{name} must be 1-D (one value per sample), got shape {arr.shape}")
    if arr.size < min_length:
        raise DDFFInputError(f"{name} must have at least {min_length} samples, got {arr.size}")
    if not finite or all_finite(arr):
        return arr
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = int(np.flatnonzero(bad)[0])
        raise DDFFInputError(
            f"{name} must be finite, got {float(arr[idx])!r} at sample {idx} ({int(bad.sum())} non-finite values)"
        )
    return arr


def all_finite(arr: np.ndarray) -> bool:
    """True if every value is finite: one sum, no temporary (a NaN or an infinity makes it
    NaN or infinite); only a sum that overflows needs the elementwise check."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.add.reduce(arr, axis=None))
    return math.isfinite(total) or bool(np.isfinite(arr).all())


def as_signals(name: str, x: object, *, min_length: int = 1) -> np.ndarray:
    """Return ``x`` as a finite float array of one or more signals (last axis: samples)."""
    if np.iscomplexobj(x):
        raise DDFFInputError(f"{name} must be real numbers, got complex values")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be an array of numbers, got {type(x).__name__}") from exc
    if arr.ndim == 1:
        return as_signal(name, arr, min_length=min_length)
    if arr.ndim == 0 or arr.shape[-1] < min_length:
        raise DDFFInputError(
            f"{name} must have at least {min_length} samples along its last axis, got shape {arr.shape}"
        )
    if not all_finite(arr):
        rows = arr.reshape(-1, arr.shape[-1])
        i = int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])
        as_signal(f"{name}[{i}]", rows[i])  # raises, naming the row and the sample
    return arr


def as_coefficients(name: str, x: object) -> np.ndarray:
    """Return polynomial coefficients as a finite, non-empty 1-D float array."""
    return as_signal(name, np.atleast_1d(as_array(name, x)) if np.isscalar(x) else x)


def as_array(name: str, x: object, dtype: type = float) -> np.ndarray:
    """``np.asarray(x, dtype)`` or a DDFFInputError naming ``name`` (no finiteness check).

    Complex values where real ones are wanted are refused, not cast (numpy would drop the
    imaginary parts with only a warning).
    """
    try:
        if dtype is float and np.iscomplexobj(x):
            raise DDFFInputError(f"{name} must be real numbers, got complex values {_short(x)}")
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, DDFFInputError):
            raise
        kind = "complex numbers" if dtype is complex else "numbers"
        raise DDFFInputError(f"{name} must be an array of {kind}, got {type(x).__name__} {_short(x)}") from exc


def as_frequencies(name: str, freq_hz: object) -> np.ndarray:
    """Frequencies in Hz as a finite float array (any shape) or a DDFFInputError naming ``name``."""
    f = as_array(name, freq_hz)
    if not np.all(np.isfinite(f)):
        raise DDFFInputError(f"{name} must be finite frequencies in Hz, got {_short(freq_hz)}")
    return f


def as_path(name: str, path: object) -> Path:
    """A file-system path from a str or os.PathLike, or a DDFFInputError naming ``name``."""
    if isinstance(path, (str, os.PathLike)) and not isinstance(path, bytes):
        if "\x00" in str(path):
            raise DDFFInputError(f"{name} {str(path)!r}: a path cannot contain a NUL character")
        return Path(path)
    raise DDFFInputError(f"{name} must be a file path (str or pathlib.Path), got {type(path).__name__} {_short(path)}")


def _short(x: object) -> str:
    text = repr(x)
    return text if len(text) <= 40 else text[:37] + "..."


def _real(name: str, value: object, what: str, ok: object) -> float:
    """``value`` as a float passing ``ok`` (a predicate), or a DDFFInputError naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError) as exc:
        raise DDFFInputError(f"{name} must be {what}, got {value!r}") from exc
    if not (math.isfinite(v) and ok(v)):  # type: ignore[operator]
        raise DDFFInputError(f"{name} must be a finite {what.removeprefix('a ')}, got {value!r}")
    return v


def positive_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0 or raise naming ``name``."""
    return _real(name, value, "a number > 0", lambda v: v > 0.0)


def nonnegative_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float >= 0 or raise naming ``name``."""
    return _real(name, value, "a number >= 0", lambda v: v >= 0.0)


def finite_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    return _real(name, value, "a number", lambda v: True)


#: Largest integer argument accepted (sample counts, orders, seeds): 2**53.
_INT_MAX = 2**53


def optional_positive(name: str, value: object) -> float | None:
    """None, or a finite float > 0 (:func:`positive_float`): an optional effect's parameter."""
    return None if value is None else positive_float(name, value)


def at_most(name: str, value: float, bound: float, why: str = "beyond any real machine; check the units") -> float:
    """``value`` if ``|value| <= bound``, else a DDFFInputError naming ``name`` and saying ``why``."""
    if abs(value) > bound:
        what = name if value > 0 else f"|{name}|"
        raise DDFFInputError(f"{what} must be at most {bound:g} ({why}), got {value!r}")
    return value


def integer(name: str, value: object, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int (no silent rounding) or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise DDFFInputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if abs(v) > _INT_MAX:
        raise DDFFInputError(f"{name} must be an integer of reasonable size (|n| <= 2**53), got {value!r}")
    if minimum is not None and v < minimum:
        raise DDFFInputError(f"{name} must be an integer >= {minimum}, got {v}")
    return v


def sequence_of(name: str, value: object, kind: type | tuple[type, ...]) -> tuple[Any, ...]:
    """``value`` as a tuple of ``kind`` instances, or a DDFFInputError naming ``name`` (and the index).

    A string is not a sequence here (it is a common mistake for one name or one path).
    """
    label = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
    what = f"{name} must be a sequence of {label}, got {type(value).__name__}"
    if isinstance(value, (str, bytes)):
        raise DDFFInputError(what)
    try:
        out = tuple(value)  # type: ignore[arg-type]
    except TypeError as exc:
        raise DDFFInputError(what) from exc
    for i, item in enumerate(out):
        if not isinstance(item, kind):
            raise DDFFInputError(f"{name}[{i}] must be a {label}, got {type(item).__name__}")
    return out


def check_window(
    window: object,
    n_samples: int,
    *,
    name: str = "window",
    min_samples: int = 1,
    why: str = "",
    data: str = "the signal",
) -> tuple[int, int]:
    """Return ``(M_st, M_ed)`` as ints: ``0 <= M_st <= M_ed < n_samples``, at least ``min_samples`` long.

    The one window check of ddff: windows are inclusive at both ends, so
    ``(M_st, M_ed)`` holds ``M_ed - M_st + 1`` samples. ``why`` explains ``min_samples``
    in the message; ``data`` names what the window indexes.
    """
    try:
        start, end = window  # type: ignore[misc]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a pair (M_st, M_ed) of sample indices, got {window!r}") from exc
    start = integer(f"{name}[0] (M_st)", start, minimum=0)
    end = integer(f"{name}[1] (M_ed)", end, minimum=0)
    if end < start:
        raise DDFFInputError(f"{name}=({start}, {end}) must have M_st <= M_ed")
    if end >= n_samples:
        raise DDFFInputError(
            f"{name}=({start}, {end}) is outside the data: M_ed={end} but {data} "
            f"{'have' if ' and ' in data else 'has'} {n_samples} "
            f"samples (t = 0..{n_samples - 1})"
        )
    if end - start + 1 < min_samples:
        raise DDFFInputError(
            f"{name}=({start}, {end}) has {end - start + 1} samples, fewer than {min_samples}"
            + (f": {why}" if why else "")
        )
    return start, end


# -- Decisions on computed numbers --------------------------------------------------------
#
# A computed number carries round-off: one that equals its threshold in exact arithmetic
# comes out a few ulps to either side, and a plain ``x > 0`` then gives a verdict chosen by
# the rounding (a BLAS kernel's order of summation), not by the data. Every such decision
# in ddff compares with :func:`side` and a tolerance derived where the number is computed;
# a value within it of the threshold gets the boundary case's verdict and message.

#: Machine epsilon of a double, the spacing of the doubles at 1: 2.2e-16 (a rounding errs
#: by at most half of it, relative).
EPS = float(np.finfo(float).eps)
#: Relative round-off of a value computed in a few operations from inputs each good to
#: half an ulp, where nothing sharper is known (a difference, a ratio, a modulus, a sum of
#: a few terms): 8 eps = 1.8e-15 of the magnitudes it is computed from. Each operation
#: rounds by eps/2 and each input carries eps/2, so it covers 16 of them; it also covers
#: inputs perturbed by 1e-15 relative (what the tests put on both sides of a threshold).
ROUNDOFF = 8.0 * EPS


def side(value: Any, threshold: Any = 0.0, tol: Any = 0.0) -> Any:
    """Where a computed ``value`` lies against ``threshold``, known to within ``tol`` (>= 0).

    ``-1.0`` below, ``0.0`` at it (``|value - threshold| <= tol``: the boundary case),
    ``+1.0`` above; NaN for a NaN (no comparison with it holds, so ``not side(x) > 0``
    refuses a NaN as ``not x > 0`` does). Elementwise on arrays (an array of float).

    Examples
    --------
    >>> side(-1.1e-16, 0.0, 1e-15), side(0.3, 0.3 * (1 + 1e-15), 0.3 * ROUNDOFF), side(2.0, 1.0, 0.5)
    (0.0, 0.0, 1.0)
    """
    with np.errstate(invalid="ignore"):
        d = np.subtract(value, threshold, dtype=float)
        out = np.where(np.abs(d) <= tol, 0.0, np.sign(d))
    return float(out) if out.ndim == 0 else out


def sum_roundoff(x: Any, axis: int | None = None) -> Any:
    """Bound of the round-off of ``np.sum(x, axis)``: ``(ROUNDOFF + (n - 1) eps / 2) sum |x|``.

    Each term is taken as good to :data:`ROUNDOFF` (a computed coefficient, a value made
    in a few operations); recursive summation of ``n`` terms adds at most ``(n - 1) u sum
    |x|`` (``u = eps / 2``; Higham, *Accuracy and Stability of Numerical Algorithms*, eq.
    (4.4)), numpy's pairwise summation less. A sum within this of 0 is zero to round-off
    (``[0.3, -0.1, -0.2]`` sums to 5.6e-17).
    """
    a = np.abs(np.asarray(x, dtype=float))
    n = a.size if axis is None else a.shape[axis]
    return (ROUNDOFF + 0.5 * max(n - 1, 0) * EPS) * np.sum(a, axis=axis)


def text_number(text: str) -> tuple[float | None, str]:
    """A number written in a text file: ``(value, "")`` or ``(None, why not)``.

    ``why`` is ``"not a number"`` (also for ``1_000``, which :func:`float` reads but no
    CSV writer produces), ``"not finite"`` (``nan``, ``inf``) or ``"beyond the double
    range"`` (``1e400``). The one reader of numbers in ddff's text formats.
    """
    if "_" in text:
        return None, "not a number"
    try:
        v = float(text)
    except ValueError:
        return None, "not a number"
    if math.isfinite(v):
        return v, ""
    literal = text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity")
    return None, "not finite" if literal else "beyond the double range"


# -- Arguments that do not bind: DDFFInputError, not Python's TypeError -------------------
#
# A call with an unknown keyword, too many positional arguments or a missing required one
# is bad input like any other. The wrappers below turn exactly that TypeError, the one
# Python raises while binding the arguments (its traceback ends in the wrapper: the
# wrapped function never ran), into a DDFFInputError naming the function or class and the
# parameter. A TypeError raised *inside* the function is a bug and propagates unchanged.


def check_arguments(cls: type, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
    """Raise a DDFFInputError naming ``cls`` and the parameter if ``cls(*args, **kwargs)``
    does not bind to its ``__init__``: an unknown keyword, too many positional arguments,
    an argument given twice, a required one missing. Returns if the arguments bind."""
    params = list(inspect.signature(cls).parameters.values())
    kinds = inspect.Parameter
    names = [p.name for p in params if p.kind not in (kinds.VAR_POSITIONAL, kinds.VAR_KEYWORD)]
    listing = f"the parameters are {', '.join(names)}" if names else f"{cls.__name__} takes no arguments"
    positional = [p.name for p in params if p.kind in (kinds.POSITIONAL_ONLY, kinds.POSITIONAL_OR_KEYWORD)]
    if len(args) > len(positional) and not any(p.kind is kinds.VAR_POSITIONAL for p in params):
        raise DDFFInputError(
            f"{cls.__name__} takes at most {len(positional)} positional arguments, got {len(args)}; {listing}"
        )
    given = set(positional[: len(args)])
    for key in kwargs:
        if key not in names and not any(p.kind is kinds.VAR_KEYWORD for p in params):
            raise DDFFInputError(f"{cls.__name__} has no parameter {key!r}; {listing}")
        if key in given:
            raise DDFFInputError(f"{cls.__name__} got {key!r} twice (by position and by keyword)")
    missing = [
        p.name
        for p in params
        if p.default is kinds.empty
        and p.kind not in (kinds.VAR_POSITIONAL, kinds.VAR_KEYWORD)
        and p.name not in given
        and p.name not in kwargs
    ]
    if missing:
        raise DDFFInputError(
            f"{cls.__name__} is missing the required argument{'s' if len(missing) > 1 else ''} "
            f"{', '.join(repr(m) for m in missing)}; {listing}"
        )


def _binding_failed(exc: TypeError) -> bool:
    """True if ``exc`` was raised binding the arguments of the call in the frame that
    caught it (no frame of the called function in its traceback)."""
    tb = exc.__traceback__
    return tb is not None and tb.tb_next is None


def checked_call(func: Callable[..., Any]) -> Callable[..., Any]:
    """``func`` with arguments that do not bind reported as a DDFFInputError.

    The message is Python's own (it names the function and the parameter); nothing else
    changes: the signature (``inspect.signature`` follows ``__wrapped__``), the docstring,
    the result and every other exception are those of ``func``.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except TypeError as exc:
            if not _binding_failed(exc):
                raise
            raise DDFFInputError(str(exc).splitlines()[0]) from exc

    wrapper._ddff_checked = True  # type: ignore[attr-defined]
    return wrapper


def checked_init(cls: type) -> type:
    """Make arguments that do not bind to ``cls.__init__`` a DDFFInputError (in place).

    For the generated ``__init__`` of a dataclass as for a written one: the message
    names the class and the parameter (:func:`check_arguments`); ``__init__`` runs
    unchanged otherwise. Pickling and copying do not call ``__init__`` and are not
    affected; ``inspect.signature(cls)`` is that of the original ``__init__``.
    """
    init = cls.__dict__["__init__"]

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:  # noqa: N807 - it is the __init__
        try:
            init(self, *args, **kwargs)
        except TypeError as exc:
            if not _binding_failed(exc):
                raise
            check_arguments(cls, args, kwargs)  # raises, naming the parameter
            raise DDFFInputError(str(exc).splitlines()[0].replace(".__init__()", "()")) from exc

    __init__._ddff_checked = True  # type: ignore[attr-defined]
    cls.__init__ = __init__  # type: ignore[misc]
    return cls


def checked_api(namespace: dict[str, Any]) -> None:
    """Apply :func:`checked_call` / :func:`checked_init` to the public names of a module.

    Called at the end of a module with ``globals()``: every function and class in
    ``__all__`` that the module defines itself (not one it re-exports) gets the check, a
    class on its ``__init__`` and its public methods (unless it sets
    ``_ddff_unchecked_methods``: the per-sample steppers, where a call costs);
    ``tests/test_bad_input.py`` verifies that every public callable has it.
    """
    module = namespace["__name__"]
    for name in namespace.get("__all__", ()):
        obj = namespace[name]
        if getattr(obj, "__module__", None) != module:
            continue  # re-exported: checked where it is defined
        if inspect.isfunction(obj) and not getattr(obj, "_ddff_checked", False):
            namespace[name] = checked_call(obj)
        elif (
            inspect.isclass(obj)
            and not issubclass(obj, BaseException)
            and not getattr(obj, "_is_protocol", False)  # typing.Protocol: not instantiated
        ):
            if "__init__" in obj.__dict__ and not getattr(obj.__dict__["__init__"], "_ddff_checked", False):
                checked_init(obj)
            if not getattr(obj, "_ddff_unchecked_methods", False):  # (per-sample steppers opt out)
                _check_methods(obj)


def _check_methods(cls: type) -> None:
    """:func:`checked_call` on the public methods ``cls`` defines (static and class methods too)."""
    for name, member in list(vars(cls).items()):
        if name.startswith("_"):
            continue
        if isinstance(member, (staticmethod, classmethod)):
            func = member.__func__
            if inspect.isfunction(func) and not getattr(func, "_ddff_checked", False):
                setattr(cls, name, type(member)(checked_call(func)))
        elif inspect.isfunction(member) and not getattr(member, "_ddff_checked", False):
            setattr(cls, name, checked_call(member))


def warn(message: str, category: type[Warning]) -> None:
    """``warnings.warn`` pointing at the first caller outside ddff (the user's line).

    A fixed ``stacklevel`` is right for one call depth only; ddff's warnings are raised
    at different depths (a public function, a helper of it, a design calling another),
    so the level is counted here. ``category`` is a :class:`ddff.DDFFWarning` subclass.
    """
    level, frame = 2, sys._getframe(1)
    while frame is not None and str(frame.f_globals.get("__name__", "")).partition(".")[0] == "ddff":
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)
