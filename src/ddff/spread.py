"""The plant spread around a twin: random machines for robustness studies.

A :class:`PlantSpread` says how far each physical parameter of a
:class:`ddff.twin.TwinParams` may move from a base twin (the modal frequencies,
dampings and gains, the overall gain, the amplifier bandwidth, the dead time and
the friction level), and :meth:`PlantSpread.draw` draws one machine from it. Draw
``i`` of seed ``s`` is a pure function of ``(s, i)`` -- its own
:class:`numpy.random.SeedSequence` ``[s, i]``, never a shared stream -- so a study
can be split over processes, resumed, or one failing draw re-run alone.

:meth:`PlantSpread.describe` flattens a drawn machine into a JSON-able dict for
reports, and :meth:`PlantSpread.rebuild` turns such a dict back into the machine.
This module is the one home of the spread: ``benchmarks/robustness.py`` draws from
it, and a ``[sweep]`` section of an axis configuration will fill its fields.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ._checks import checked_api, integer
from .errors import DDFFInputError
from .plant import Mode
from .twin import TwinParams

__all__ = ["PlantSpread"]

_REL_FIELDS = ("freq_rel", "damping_rel", "coefficient_rel", "gain_rel")
#: Range fields and whether their lower end must be > 0 (log-uniform) or >= 0 (uniform).
_RANGE_FIELDS = {"amp_bandwidth_hz": True, "dead_time_s": False, "friction_scale": True}


def _rel(name: str, value: object, *, below_one: bool) -> float:
    """A relative spread: a finite float >= 0 (and < 1 or <= 1), or an error naming ``name``."""
    if isinstance(value, bool):
        raise DDFFInputError(f"{name} must be a number >= 0, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError) as exc:
        raise DDFFInputError(f"{name} must be a number >= 0, got {value!r}") from exc
    if not math.isfinite(v) or v < 0.0:
        raise DDFFInputError(f"{name} must be a finite number >= 0, got {value!r}")
    if below_one and v >= 1.0:
        raise DDFFInputError(f"{name} must be < 1 (a factor 1 +- {name} must stay > 0), got {value!r}")
    if not below_one and v > 1.0:
        raise DDFFInputError(f"{name} must be <= 1 (a damping must stay >= 0), got {value!r}")
    return v


def _range(name: str, value: object, *, positive: bool) -> tuple[float, float]:
    """A ``(lo, hi)`` pair of finite floats with ``lo <= hi`` (``lo > 0`` if ``positive``)."""
    if isinstance(value, (str, bytes, Mapping)):
        raise DDFFInputError(f"{name} must be a pair (lo, hi) of numbers, got {value!r}")
    try:
        lo, hi = value  # type: ignore[misc]
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DDFFInputError(f"{name} must be a pair (lo, hi) of numbers, got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise DDFFInputError(f"{name} must be a pair of finite numbers, got {value!r}")
    if lo > hi:
        raise DDFFInputError(f"{name} must have lo <= hi, got ({lo!r}, {hi!r})")
    if name == "friction_scale" and hi > 1e3:  # the twin's friction rates overflow long before
        raise DDFFInputError(f"friction_scale must be at most 1e3 (a factor on the twin's friction), got {hi!r}")
    if positive and lo <= 0.0:
        raise DDFFInputError(f"{name} is drawn log-uniformly: its lower end must be > 0, got {lo!r}")
    if not positive and lo < 0.0:
        raise DDFFInputError(f"{name} must be >= 0, got lower end {lo!r}")
    return lo, hi


def _uniform(u: float, lo: float, hi: float) -> float:
    return lo + (hi - lo) * u


def _log_uniform(u: float, lo: float, hi: float) -> float:
    return lo if lo == hi else math.exp(_uniform(u, math.log(lo), math.log(hi)))


def _check_base(base: object) -> TwinParams:
    if not isinstance(base, TwinParams):
        raise DDFFInputError(f"base must be a ddff.TwinParams, got {type(base).__name__}")
    return base


@dataclass(frozen=True)
class PlantSpread:
    """How far each parameter of a twin may move from a base twin.

    Every relative field ``x_rel`` scales its parameter by a factor drawn
    **uniformly** in ``[1 - x_rel, 1 + x_rel]``; each mode draws its own factors.
    ``dead_time_s`` is drawn **uniformly** in its range, ``amp_bandwidth_hz`` and
    ``friction_scale`` **log-uniformly** (uniform in the logarithm, so the median is
    the geometric mean ``sqrt(lo hi)``). A range with ``lo == hi`` fixes the value.

    Parameters
    ----------
    freq_rel : float, default 0.05
        Relative spread of each modal frequency (uniform factor ``1 +- freq_rel``);
        ``0 <= freq_rel < 1``.
    damping_rel : float, default 0.30
        Relative spread of each modal damping ratio (uniform factor
        ``1 +- damping_rel``); ``0 <= damping_rel <= 1``.
    coefficient_rel : float, default 0.05
        Relative spread of each modal gain (uniform factor ``1 +- coefficient_rel``).
        The factor scales the mode's motor coefficient and its mirror coefficient
        alike (the mode's shape is kept); ``0 <= coefficient_rel < 1``.
    gain_rel : float, default 0.05
        Relative spread of the overall gain: ``ksa_nm_per_v`` is scaled by a uniform
        factor ``1 +- gain_rel`` (the inertia is kept); ``0 <= gain_rel < 1``.
    amp_bandwidth_hz : (float, float), default (8e3, 20e3)
        Range of the amplifier's -3 dB bandwidth in Hz, drawn log-uniformly; ``0 < lo
        <= hi``. Replaces the base's value (also a base without amplifier lag).
    dead_time_s : (float, float), default (17e-6, 21e-6)
        Range of the continuous dead time in s, drawn uniformly (19 +- 2 us); ``0 <=
        lo <= hi``.
    friction_scale : (float, float), default (0.5, 2.0)
        Range of one factor applied to both the Coulomb and the viscous friction of
        the base, drawn log-uniformly; ``0 < lo <= hi``.

    Raises
    ------
    DDFFInputError
        A field of the wrong type or out of range; the message names the field.

    Examples
    --------
    >>> from ddff.spread import PlantSpread
    >>> from ddff.twin import TwinParams
    >>> spread, base = PlantSpread(), TwinParams()
    >>> p = spread.draw(base, seed=0, i=3)
    >>> p == spread.draw(base, seed=0, i=3), p == spread.draw(base, seed=0, i=4)
    (True, False)
    >>> 17e-6 <= p.dead_time_s <= 21e-6, 8e3 <= p.amp_bandwidth_hz <= 20e3
    (True, True)
    >>> d = PlantSpread.describe(p, base)
    >>> list(d)[:4], round(d["gain_rel"] / spread.gain_rel, 3)
    (['f1_hz', 'zeta1', 'k1', 'k1_mir'], -0.359)
    >>> PlantSpread.rebuild(d, base) == p
    True
    """

    freq_rel: float = 0.05
    damping_rel: float = 0.30
    coefficient_rel: float = 0.05
    gain_rel: float = 0.05
    amp_bandwidth_hz: tuple[float, float] = (8e3, 20e3)
    dead_time_s: tuple[float, float] = (17e-6, 21e-6)
    friction_scale: tuple[float, float] = (0.5, 2.0)

    def __post_init__(self) -> None:
        for name in _REL_FIELDS:
            object.__setattr__(self, name, _rel(name, getattr(self, name), below_one=name != "damping_rel"))
        for name, positive in _RANGE_FIELDS.items():
            object.__setattr__(self, name, _range(name, getattr(self, name), positive=positive))

    # ------------------------------------------------------------------ drawing
    def draw(self, base: TwinParams, seed: int, i: int) -> TwinParams:
        """Draw machine ``i`` of seed ``seed`` around ``base``.

        The draw uses its own generator, ``default_rng(SeedSequence([seed, i]))``: it
        depends on ``(seed, i)`` only, not on which other draws were made or in which
        order. Fields the spread does not cover (inertia, mirror shape, encoder,
        noise, saturation, friction sub-steps) are the base's.

        Parameters
        ----------
        base : TwinParams
            The twin the spread is centred on.
        seed : int
            Seed of the study (integer >= 0).
        i : int
            Index of the draw (integer >= 0).

        Returns
        -------
        TwinParams
            The drawn machine.

        Raises
        ------
        DDFFInputError
            ``base`` is not a TwinParams, or ``seed`` or ``i`` is not an integer >= 0.
        """
        base = _check_base(base)
        seed = integer("seed", seed, minimum=0)
        i = integer("i", i, minimum=0)
        rng = np.random.default_rng(np.random.SeedSequence([seed, i]))
        n = len(base.modes)
        # one fixed-size block of uniforms per draw, consumed in a fixed order
        u = rng.random(3 * n + 4)
        modes, mirror = [], []
        for k, (m, c_mir) in enumerate(zip(base.modes, base.mirror_coefficients, strict=True)):
            f_f, f_z, f_k = (_uniform(x, -1.0, 1.0) for x in u[3 * k : 3 * k + 3])
            gain_k = 1.0 + self.coefficient_rel * f_k
            modes.append(
                Mode(
                    m.freq_hz * (1.0 + self.freq_rel * f_f),
                    m.damping * (1.0 + self.damping_rel * f_z),
                    m.coefficient * gain_k,
                )
            )
            mirror.append(c_mir * gain_k)
        g, a, d, f = u[3 * n :]
        scale = _log_uniform(f, *self.friction_scale)
        return replace(
            base,
            ksa_nm_per_v=base.ksa_nm_per_v * (1.0 + self.gain_rel * _uniform(g, -1.0, 1.0)),
            modes=tuple(modes),
            mirror_coefficients=tuple(mirror),
            amp_bandwidth_hz=_log_uniform(a, *self.amp_bandwidth_hz),
            dead_time_s=_uniform(d, *self.dead_time_s),
            coulomb_friction_nm=base.coulomb_friction_nm * scale,
            viscous_friction_nms_per_rad=base.viscous_friction_nms_per_rad * scale,
        )

    def draws(self, base: TwinParams, seed: int, n: int) -> Iterator[TwinParams]:
        """Draws ``0 .. n-1`` of seed ``seed``, lazily: ``draw(base, seed, i)`` for each ``i``.

        Parameters
        ----------
        base : TwinParams
            The twin the spread is centred on.
        seed : int
            Seed of the study (integer >= 0).
        n : int
            Number of draws (integer >= 0).

        Returns
        -------
        iterator of TwinParams

        Raises
        ------
        DDFFInputError
            A bad ``base``, ``seed`` or ``n`` (raised at the call, not at the first draw).
        """
        base = _check_base(base)
        seed = integer("seed", seed, minimum=0)
        n = integer("n", n, minimum=0)
        return (self.draw(base, seed, i) for i in range(n))

    # ------------------------------------------------------------------ reporting
    @staticmethod
    def describe(params: TwinParams, base: TwinParams) -> dict[str, float]:
        """The drawn parameters of ``params`` as a flat JSON-able dict, for reports.

        Keys, for modes ``k = 1 .. n``: ``f{k}_hz``, ``zeta{k}``, ``k{k}`` (the motor
        coefficient), ``k{k}_mir`` (the mirror coefficient); then ``gain_rel``
        (``ksa / ksa_base - 1``), ``amp_bandwidth_hz`` (NaN without amplifier lag),
        ``dead_time_s`` and ``friction_scale`` (``params``' Coulomb friction over the
        base's; the viscous ratio if the base has no Coulomb friction; 1.0 if it has
        neither). The absolute ``ksa_nm_per_v``, ``coulomb_friction_nm`` and
        ``viscous_friction_nms_per_rad`` follow, so that :meth:`rebuild` is exact (the
        ratios are for reading). Every value is a Python float.

        Parameters
        ----------
        params : TwinParams
            A drawn machine.
        base : TwinParams
            The twin it was drawn around (same number of modes).

        Returns
        -------
        dict of str to float

        Raises
        ------
        DDFFInputError
            Either argument is not a TwinParams, or their numbers of modes differ.
        """
        base = _check_base(base)
        if not isinstance(params, TwinParams):
            raise DDFFInputError(f"params must be a ddff.TwinParams, got {type(params).__name__}")
        if len(params.modes) != len(base.modes):
            raise DDFFInputError(f"params has {len(params.modes)} modes, base has {len(base.modes)}")
        out: dict[str, float] = {}
        for k, (m, c_mir) in enumerate(zip(params.modes, params.mirror_coefficients, strict=True), 1):
            out[f"f{k}_hz"] = float(m.freq_hz)
            out[f"zeta{k}"] = float(m.damping)
            out[f"k{k}"] = float(m.coefficient)
            out[f"k{k}_mir"] = float(c_mir)
        out["gain_rel"] = float(params.ksa_nm_per_v / base.ksa_nm_per_v - 1.0)
        out["amp_bandwidth_hz"] = math.nan if params.amp_bandwidth_hz is None else float(params.amp_bandwidth_hz)
        out["dead_time_s"] = float(params.dead_time_s)
        if base.coulomb_friction_nm > 0.0:
            scale = params.coulomb_friction_nm / base.coulomb_friction_nm
        elif base.viscous_friction_nms_per_rad > 0.0:
            scale = params.viscous_friction_nms_per_rad / base.viscous_friction_nms_per_rad
        else:
            scale = 1.0
        out["friction_scale"] = float(scale)
        out["ksa_nm_per_v"] = float(params.ksa_nm_per_v)
        out["coulomb_friction_nm"] = float(params.coulomb_friction_nm)
        out["viscous_friction_nms_per_rad"] = float(params.viscous_friction_nms_per_rad)
        return out

    @staticmethod
    def rebuild(values: Mapping[str, float], base: TwinParams) -> TwinParams:
        """The machine a :meth:`describe` dict stands for: its exact inverse.

        Parameters
        ----------
        values : mapping of str to float
            A dict from :meth:`describe` (e.g. read back from a JSON report).
        base : TwinParams
            The twin the machine was drawn around.

        Returns
        -------
        TwinParams
            ``base`` with the described fields replaced.

        Raises
        ------
        DDFFInputError
            A key missing, or a value TwinParams rejects (the message names it).
        """
        base = _check_base(base)
        if not isinstance(values, Mapping):
            raise DDFFInputError(f"values must be a mapping (a describe() dict), got {type(values).__name__}")

        def get(key: str) -> float:
            if key not in values:
                raise DDFFInputError(f"values has no key {key!r} (expected the keys of PlantSpread.describe)")
            try:
                return float(values[key])
            except (TypeError, ValueError) as exc:
                raise DDFFInputError(f"values[{key!r}] must be a number, got {values[key]!r}") from exc

        n = len(base.modes)
        modes = tuple(Mode(get(f"f{k}_hz"), get(f"zeta{k}"), get(f"k{k}")) for k in range(1, n + 1))
        mirror = tuple(get(f"k{k}_mir") for k in range(1, n + 1))
        bw = get("amp_bandwidth_hz")
        return replace(
            base,
            ksa_nm_per_v=get("ksa_nm_per_v"),
            modes=modes,
            mirror_coefficients=mirror,
            amp_bandwidth_hz=None if math.isnan(bw) else bw,
            dead_time_s=get("dead_time_s"),
            coulomb_friction_nm=get("coulomb_friction_nm"),
            viscous_friction_nms_per_rad=get("viscous_friction_nms_per_rad"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The spread as a plain JSON-able dict (ranges as lists), ``PlantSpread(**d)`` reads it back.

        Returns
        -------
        dict of str to float or list of float
        """
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
