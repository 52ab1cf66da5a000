"""Numbers for people: a value in SI units shown with an SI prefix and 3 significant digits.

``format_si(13.2e-6, "rad")`` is ``"13.2 µrad"``, ``format_si(3.8e-9, "m")`` is
``"3.80 nm"``: nm-level results of a stage print as nanometres, not as ``0.000 mm``.
"""

from __future__ import annotations

import math

from ._checks import checked_api, integer
from .errors import DDFFInputError

__all__ = ["format_si", "si_prefix"]

_PREFIXES = ((1e-15, "f"), (1e-12, "p"), (1e-9, "n"), (1e-6, "µ"), (1e-3, "m"), (1.0, ""), (1e3, "k"), (1e6, "M"))


def format_si(value: float, unit: str, *, digits: int = 3) -> str:
    """``value`` (in ``unit``, SI) with the SI prefix that leaves 1..999 and ``digits`` significant digits.

    Beyond the prefixes (below 1 f or from 1000 M on) the value is written in exponent
    form, ``"4.48e+300 rad"``, not as a number of 300 digits.

    Parameters
    ----------
    value : float
        The value in the base unit (rad, m, s, V ...).
    unit : str
        The base unit, appended after the prefix.
    digits : int
        Significant digits (default 3; 1 to 17).

    Returns
    -------
    str

    Examples
    --------
    >>> from ddff.units import format_si
    >>> format_si(13.2e-6, "rad"), format_si(3.8e-9, "m"), format_si(0.0, "m"), format_si(2e-3, "s")
    ('13.2 µrad', '3.80 nm', '0 m', '2.00 ms')
    >>> format_si(4.48e300, "rad"), format_si(2e-20, "m")
    ('4.48e+300 rad', '2.00e-20 m')
    """
    v = _number(value)
    digits = _digits(digits)
    if not isinstance(unit, str):
        raise DDFFInputError(f"unit must be a str, got {type(unit).__name__} {unit!r}")
    if v == 0.0 or not math.isfinite(v):
        return f"{v:g} {unit}"
    scale, prefix = si_prefix(v, digits=digits)
    x = float(f"{v / scale:.{digits}g}")  # rounded first: 0.9996 -> 1.00, not 1.000
    if not 1.0 <= abs(x) < 1000.0:  # beyond the prefixes (f .. M): exponent form, not 300 digits
        return f"{v:.{digits - 1}e} {unit}"
    decimals = max(0, digits - 1 - int(math.floor(math.log10(abs(x)))))
    return f"{x:.{decimals}f} {prefix}{unit}"


#: Most significant digits :func:`format_si` shows: 17 (a double holds no more).
_MAX_DIGITS = 17


def _digits(digits: object) -> int:
    d = integer("digits", digits, minimum=1)
    if d > _MAX_DIGITS:
        raise DDFFInputError(f"digits must be at most {_MAX_DIGITS} (a double has no more significant digits), got {d}")
    return d


def si_prefix(value: float, *, digits: int = 3) -> tuple[float, str]:
    """The SI prefix :func:`format_si` uses for ``value``: ``(scale, prefix)``, ``value / scale`` in 1..999.

    Parameters
    ----------
    value : float
        A nonzero finite value in the base unit.
    digits : int
        Significant digits it will be shown with (default 3: 999.5e-9 gets "µ").

    Returns
    -------
    (float, str)

    Examples
    --------
    >>> from ddff.units import si_prefix
    >>> si_prefix(13.2e-6), si_prefix(2.5e-9)
    ((1e-06, 'µ'), (1e-09, 'n'))
    """
    mag = abs(_number(value))
    digits = _digits(digits)
    scale, prefix = _PREFIXES[0]
    for s, p in _PREFIXES:
        if mag >= s * (1 - 0.5 * 10.0**-digits):  # 999.5 n rounds to 1.00 µ
            scale, prefix = s, p
    return scale, prefix


def _number(value: object) -> float:
    """``value`` as a float (not a str: ``"1e-6"`` is text, not a value), or a DDFFInputError."""
    if not isinstance(value, (str, bytes)):
        try:
            return float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError, OverflowError):
            pass
    raise DDFFInputError(f"value must be a number, got {type(value).__name__} {value!r}"[:120])


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
