"""Modal plant model, eq. (1) of the paper, and its discretization.

``P(s) = (K_sa / J) e^{-L s} (1/s^2 + sum_i k_i / (s^2 + 2 zeta_i w_i s + w_i^2))``

Defaults are Table II of the paper (:data:`ddff.paper.TABLE2_PLANT`,
:data:`ddff.paper.TABLE2_MODES`) with ``k_1 = 0.40``: the 6.40 the extracted text also
shows puts an anti-resonance inside the feedback bandwidth (``docs/paper-notes.md``,
"Table II and k1").
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from scipy import linalg

from . import paper
from ._checks import (
    ROUNDOFF,
    as_coefficients,
    as_frequencies,
    at_most,
    checked_api,
    checked_call,
    finite_float,
    integer,
    nonnegative_float,
    positive_float,
    sequence_of,
)
from ._compat import renamed_function
from ._lazy import signal
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, tustin_constant

__all__ = [
    "Mode",
    "ModalPlant",
    "TFPlant",
    "thiran",
    "dead_time_tf",
    "dead_time_filter",
    "DeadTimeMethod",
    "DiscretizationMethod",
    "TABLE2_MODES",
    "modal_columns",
]

DeadTimeMethod = Literal["thiran", "integer+thiran", "pade", "integer"]
DiscretizationMethod = Literal["tustin", "zoh"]

#: Sample times a plant is discretized at, s: 1 ns (1 GHz) to 10 s, the range a config's
#: ``[axis] dt_s`` may have. A shorter one is a unit mistake (``2e-5`` typed as ``2e-50``)
#: and overflows the Tustin constant ``(2 / dt)^2``.
DT_RANGE_S = (1e-9, 10.0)
#: Highest modal frequency, Hz: 1 GHz, above any mechanical resonance (MEMS resonators
#: reach tens of MHz); ``w^2`` of a frequency beyond 1e153 Hz overflows.
MAX_MODE_FREQ_HZ = 1e9
#: Largest modal damping ratio: a mode damped a thousand times past critical is a pair of
#: real poles six decades apart, no resonance left to model.
MAX_MODE_DAMPING = 1e3
#: Largest coefficient of a discretized plant (``num``, ``den`` of ``P~'``): 1e150, so that
#: their squares and products in the designs stay in the double range. A plant's are of order
#: 1 (``K_sa / J dt^2`` and the modal ``k_i`` times that); a gain or a mode coefficient of
#: 1e300 gives 1e293, which the deadbeat design turns into NaN.
MAX_DISCRETE_COEFFICIENT = 1e150


def check_dt(dt: object, name: str = "dt") -> float:
    """A sample time in :data:`DT_RANGE_S` (1 ns to 10 s), or a DDFFInputError naming ``name``."""
    v = positive_float(name, dt)
    if not DT_RANGE_S[0] <= v <= DT_RANGE_S[1]:
        raise DDFFInputError(
            f"{name} must be a sample time in {DT_RANGE_S[0]:g}..{DT_RANGE_S[1]:g} s (check the units: seconds), "
            f"got {dt!r}"
        )
    return v



@dataclass(frozen=True)
class Mode:
    """One vibration mode ``k / (s^2 + 2 zeta w s + w^2)`` of eq. (1).

    Parameters
    ----------
    freq_hz : float
        Natural frequency ``w / 2 pi`` in Hz (> 0, at most :data:`MAX_MODE_FREQ_HZ`, 1 GHz).
    damping : float
        Modal damping ratio ``zeta`` (dimensionless, 0 to :data:`MAX_MODE_DAMPING`, 1000).
    coefficient : float
        Mode influence coefficient ``k`` (dimensionless, may be negative).
    mirror_coefficient : float or None
        The same mode's coefficient at the mirror (beam) output, when it was identified
        (``ddff identify`` with the mirror's FRF): ``P_mir = K_mir (1/s^2 + sum
        k_mir,i / (s^2 + 2 zeta_i w_i s + w_i^2))``, shared poles. Not part of the design
        model eq. (1); the axis twin uses it for its mirror output. None: not known.
    """

    freq_hz: float
    damping: float
    coefficient: float
    mirror_coefficient: float | None = None

    def __post_init__(self) -> None:
        f = at_most("freq_hz", positive_float("freq_hz", self.freq_hz), MAX_MODE_FREQ_HZ, "Hz: 1 GHz")
        object.__setattr__(self, "freq_hz", f)
        zeta = nonnegative_float("damping", self.damping)
        object.__setattr__(self, "damping", at_most("damping", zeta, MAX_MODE_DAMPING, "a damping ratio"))
        object.__setattr__(self, "coefficient", finite_float("coefficient", self.coefficient))
        if self.mirror_coefficient is not None:
            object.__setattr__(self, "mirror_coefficient", finite_float("mirror_coefficient", self.mirror_coefficient))

    @property
    def omega_rad_s(self) -> float:
        """Natural frequency in rad/s."""
        return 2.0 * math.pi * self.freq_hz


TABLE2_MODES = tuple(Mode(*values) for values in paper.TABLE2_MODES)


@dataclass(frozen=True)
class ModalPlant:
    """Rigid body plus vibration modes plus dead time, eq. (1).

    Parameters
    ----------
    ksa_nm_per_v : float
        Servo amplifier gain K_sa in N m / V.
    inertia_kgm2 : float
        Moment of inertia J in kg m^2.
    dead_time_s : float
        Dead time L in seconds (>= 0): for the Tustin model (the default of
        :meth:`discretize`, and the paper's) the *equivalent* dead time, transport delay
        plus the ZOH's half sample; for ``discretize(method="zoh")``, which has the
        hold inside, the transport delay only (the Tustin L minus ``dt/2``).
    modes : tuple of Mode
        Vibration modes, any number (zero allowed).

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> p = ModalPlant()                       # Table II, k1 = 0.40
    >>> round(p.gain, 1)                       # K_sa / J in rad/s^2 per V
    1851.9
    >>> pd = p.discretize(20e-6)
    >>> pd.delay_free.order, pd.dead_time.order
    (6, 2)
    """

    ksa_nm_per_v: float = paper.TABLE2_PLANT["ksa_nm_per_v"]
    inertia_kgm2: float = paper.TABLE2_PLANT["inertia_kgm2"]
    dead_time_s: float = paper.TABLE2_PLANT["dead_time_s"]
    modes: tuple[Mode, ...] = field(default=TABLE2_MODES)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ksa_nm_per_v", finite_float("ksa_nm_per_v", self.ksa_nm_per_v))
        object.__setattr__(self, "inertia_kgm2", positive_float("inertia_kgm2", self.inertia_kgm2))
        object.__setattr__(self, "dead_time_s", nonnegative_float("dead_time_s", self.dead_time_s))
        object.__setattr__(self, "modes", sequence_of("modes", self.modes, Mode))
        if self.ksa_nm_per_v == 0.0:
            raise DDFFInputError("ksa_nm_per_v must be nonzero, got 0.0")

    @property
    def gain(self) -> float:
        """``K_sa / J`` in rad/s^2 per V."""
        return self.ksa_nm_per_v / self.inertia_kgm2

    def with_modes(self, modes: tuple[Mode, ...]) -> ModalPlant:
        """Return a copy with other modes.

        Parameters
        ----------
        modes : sequence of Mode
            The vibration modes of the copy, replacing all of this plant's (an empty
            sequence leaves only the rigid body). Gain, inertia and dead time are kept.

        Returns
        -------
        ModalPlant
        """
        return replace(self, modes=modes)  # __post_init__ checks them

    # ------------------------------------------------------------ continuous time
    def freqresp(self, freq_hz: object, *, with_dead_time: bool = True) -> np.ndarray:
        """Exact continuous frequency response ``P(j w)`` of eq. (1), in rad/V.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz (> 0; the rigid body is infinite at 0 Hz).
        with_dead_time : bool
            Include ``e^{-j w L}``.
        """
        f = as_frequencies("freq_hz", freq_hz)
        s = 2j * np.pi * f
        modes = np.array([[m.omega_rad_s, m.damping] for m in self.modes]).reshape(-1, 2)
        coefs = np.array([1.0] + [m.coefficient for m in self.modes])
        with np.errstate(divide="ignore", invalid="ignore"):
            h = self.gain * (modal_columns(s.ravel(), modes) @ coefs).reshape(s.shape)
        if with_dead_time:
            h = h * np.exp(-s * self.dead_time_s)
        return h

    def to_control(self) -> object:
        """Delay-free continuous model as a :class:`control.TransferFunction` (in s)."""
        import control

        s = control.tf("s")
        g = 1 / s**2
        for m in self.modes:
            w = m.omega_rad_s
            g = g + m.coefficient / (s**2 + 2 * m.damping * w * s + w**2)
        return control.minreal(self.gain * g, verbose=False)

    # ------------------------------------------------------------ discretization
    def discretize(
        self,
        dt: float,
        *,
        prewarp: Literal["modes"] | float | None = "modes",
        dead_time: DeadTimeMethod = "integer+thiran",
        thiran_order: int = 1,
        pade_order: int = 2,
        method: DiscretizationMethod = "tustin",
    ) -> DelayedSystem:
        """Discretize eq. (1) with Tustin (or the exact ZOH) and a dead-time approximant.

        Parameters
        ----------
        dt : float
            Sample time in seconds, 1e-9 to 10 (:data:`DT_RANGE_S`).
        prewarp : "modes", float or None
            ``"modes"`` (default): each modal term is transformed with Tustin
            prewarped at its own natural frequency, so every resonance lands exactly
            where the continuous model has it (plain Tustin moves the 6.05 kHz mode by
            about -4.5 % at 50 kHz). A float prewarps all terms at that frequency in
            Hz; ``None`` is plain Tustin, as in the paper.
        dead_time : {"integer+thiran", "thiran", "pade", "integer"}
            ``"integer+thiran"`` (default): whole samples of delay times a Thiran
            all-pass of ``thiran_order`` for the rest (order 1: ``z^-floor(L/dt)`` times
            a first-order Thiran for the fraction); strictly proper like the sampled
            loop it models, and the smallest phase error of the four at the resonances
            (-0.9 deg at 6053 Hz vs +3.1 deg for one first-order Thiran for all 1.47
            samples). ``"thiran"``: one Thiran all-pass of ``thiran_order`` for the
            whole ``L / dt`` samples. ``"pade"``: Padé of ``pade_order`` in s, then
            Tustin. ``"integer"``: ``z^-round(L/dt)``. See :func:`dead_time_tf`.
        thiran_order, pade_order : int
            Orders of the approximants (``thiran_order`` applies to both Thiran
            methods).
        method : {"tustin", "zoh"}
            ``"tustin"`` (default, the paper's): each term of eq. (1) by Tustin. The
            hold is then not in the rational part, so ``dead_time_s`` is the
            *equivalent* dead time, the transport delay plus the ZOH's half sample.
            ``"zoh"``: the exact step-invariant (zero-order-hold) discretization of
            each term (rigid body ``K/s^2 -> K dt^2/2 (z^-1 + z^-2) / (1 - z^-1)^2``,
            each mode from the matrix exponential of its second-order state space),
            summed. The hold is inside the rational part (strictly proper: one whole
            sample of delay), so **with method='zoh' set dead_time_s to the
            computation/transport delay, i.e. the Tustin L minus dt/2** (Table II's
            29.49 us at 20 us: 19.49 us). ``prewarp`` applies to Tustin only: under
            ``"zoh"`` it must be ``"modes"`` (the default) or ``None``.

        Returns
        -------
        DelayedSystem
            ``.delay_free`` is ``P~'(z)``, ``.full`` is ``P~(z)``; shared between calls
            with equal arguments (it is immutable).

        Raises
        ------
        DDFFInputError
            For an unknown ``method``, a numeric ``prewarp`` with ``method="zoh"``, or
            an invalid ``dt``, ``prewarp`` or dead-time option.

        Examples
        --------
        >>> from ddff import ModalPlant
        >>> dt = 20e-6
        >>> zoh = ModalPlant(dead_time_s=29.49e-6 - dt / 2).discretize(dt, method="zoh")
        >>> zoh.delay_free.delay_samples, zoh.delay_free.order
        (1, 6)
        """
        dt = check_dt(dt)
        return _cached(_discretize_cached, self, dt, prewarp, dead_time, thiran_order, pade_order, method)


def _discretize(
    plant: ModalPlant,
    dt: float,
    prewarp: Literal["modes"] | float | None,
    dead_time: DeadTimeMethod,
    thiran_order: int,
    pade_order: int,
    method: DiscretizationMethod = "tustin",
) -> DelayedSystem:
    """The work of :meth:`ModalPlant.discretize` (``dt`` already checked)."""
    if method == "zoh":
        if not (prewarp is None or (isinstance(prewarp, str) and prewarp == "modes")):
            raise DDFFInputError(
                f"prewarp applies to method='tustin' only; with method='zoh' leave it 'modes' or None, got {prewarp!r}"
            )
        total = DiscreteTF([0.0, 0.5 * dt**2, 0.5 * dt**2], [1.0, -2.0, 1.0], dt)  # exact ZOH of 1/s^2
        for i, m in enumerate(plant.modes):
            total = total + _finite_mode(i, m, dt, lambda m=m: _zoh_mode(m, dt))
        delay_free = _finite_gain(plant, total, dt)
        dead = dead_time_tf(plant.dead_time_s, dt, method=dead_time, thiran_order=thiran_order, pade_order=pade_order)
        return DelayedSystem(delay_free, dead, plant.dead_time_s)
    if not (isinstance(method, str) and method == "tustin"):
        raise DDFFInputError(f"method must be 'tustin' or 'zoh', got {method!r}")
    c_plain = 2.0 / dt
    if prewarp is not None and prewarp != "modes":
        c_plain = tustin_constant(positive_float("prewarp", prewarp), dt)
    # rigid body 1/s^2 with s = c (1 - z^-1)/(1 + z^-1)
    total = DiscreteTF(np.array([1.0, 2.0, 1.0]) / c_plain**2, [1.0, -2.0, 1.0], dt)
    for i, m in enumerate(plant.modes):
        c = tustin_constant(m.freq_hz, dt, name=f"mode at {m.freq_hz:.6g} Hz") if prewarp == "modes" else c_plain
        total = total + _finite_mode(i, m, dt, lambda m=m, c=c: _tustin_mode(m, c, dt))
    delay_free = _finite_gain(plant, total, dt)
    dead = dead_time_tf(plant.dead_time_s, dt, method=dead_time, thiran_order=thiran_order, pade_order=pade_order)
    return DelayedSystem(delay_free, dead, plant.dead_time_s)


_discretize_cached = functools.lru_cache(maxsize=64)(_discretize)


def _cached(cached: Any, *args: Any) -> DelayedSystem:
    """``cached(*args)`` of an :func:`functools.lru_cache` function; uncached for unhashable arguments.

    An argument of a wrong type (a list, say) cannot be a cache key: the uncached
    function (``cached.__wrapped__``) runs, and its checks name the argument.
    """
    try:
        hash(args)
    except TypeError:
        return cached.__wrapped__(*args)
    return cached(*args)


def _finite_mode(i: int, m: Mode, dt: float, make: Any) -> DiscreteTF:
    """``make()``, the discrete mode ``i``, or a DDFFInputError naming the mode's parameters.

    The numpy warnings of an overflow are suppressed: the result is checked here.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        try:
            g = make()
        except (DDFFInputError, OverflowError, ZeroDivisionError, ValueError) as exc:
            if isinstance(exc, DDFFInputError) and "must be finite" not in str(exc):
                raise
            g = None
    if g is None or not (_usable(g.num) and _usable(g.den)):
        raise DDFFInputError(
            f"plant mode {i + 1} (freq_hz = {m.freq_hz!r}, damping = {m.damping!r}, coefficient = "
            f"{m.coefficient!r}) gives discrete coefficients that are not finite or beyond "
            f"{MAX_DISCRETE_COEFFICIENT:g} at dt = {dt!r} s"
        )
    return g


def _usable(c: np.ndarray) -> bool:
    """Finite coefficients, none beyond :data:`MAX_DISCRETE_COEFFICIENT` in size."""
    c = np.asarray(c)
    return bool(np.all(np.isfinite(c)) and (c.size == 0 or float(np.max(np.abs(c))) <= MAX_DISCRETE_COEFFICIENT))


def _finite_gain(plant: ModalPlant, total: DiscreteTF, dt: float) -> DiscreteTF:
    """``total * plant.gain``, or a DDFFInputError naming ``ksa_nm_per_v`` and ``inertia_kgm2``."""
    with np.errstate(over="ignore", invalid="ignore"):
        num = np.asarray(total.num) * plant.gain
    if not _usable(num):
        raise DDFFInputError(
            f"plant gain K_sa / J (ksa_nm_per_v = {plant.ksa_nm_per_v!r}, inertia_kgm2 = {plant.inertia_kgm2!r}) "
            f"times its modes gives discrete coefficients that are not finite or beyond "
            f"{MAX_DISCRETE_COEFFICIENT:g} at dt = {dt!r} s (check the units)"
        )
    return total * plant.gain


def _zoh_mode(m: Mode, dt: float) -> DiscreteTF:
    """Exact ZOH of ``k / (s^2 + 2 zeta w s + w^2)`` from its state space.

    States ``(y, y'/w)``: ``A = w [[0, 1], [-1, -2 zeta]]``, ``B = (0, 1/w)``, well
    scaled for the matrix exponential at any ``w dt``; ``expm([[A dt, e_2], [0, 0]])``
    gives ``Phi = e^{A dt}`` and ``Gamma = (dt / w) x`` its last column, without the
    cancellation of the closed form ``1 - e^{-zeta w dt} cos(...)`` at small ``w dt``.
    ``H(z) = C (z I - Phi)^{-1} Gamma`` with ``C = (k, 0)``.
    """
    w, zeta = m.omega_rad_s, m.damping
    tau = w * dt
    aug = np.array([[0.0, tau, 0.0], [-tau, -2.0 * zeta * tau, 1.0], [0.0, 0.0, 0.0]])
    e = linalg.expm(aug)
    phi = e[:2, :2]
    g = e[:2, 2] * (dt / w)
    b1 = g[0]
    b2 = phi[0, 1] * g[1] - phi[1, 1] * g[0]
    den = [1.0, -(phi[0, 0] + phi[1, 1]), math.exp(-2.0 * zeta * tau)]  # det Phi = e^{tr(A) dt}
    return DiscreteTF(m.coefficient * np.array([0.0, b1, b2]), den, dt)


def _tustin_mode(m: Mode, c: float, dt: float) -> DiscreteTF:
    w, z = m.omega_rad_s, m.damping
    a = np.array([1.0, -2.0, 1.0]) * c**2  # c^2 (1 - z^-1)^2
    b = np.array([1.0, 0.0, -1.0]) * (2.0 * z * w * c)  # 2 zeta w c (1 - z^-2)
    d = np.array([1.0, 2.0, 1.0]) * w**2  # w^2 (1 + z^-1)^2
    return DiscreteTF(m.coefficient * np.array([1.0, 2.0, 1.0]), a + b + d, dt)


@dataclass(frozen=True)
class TFPlant:
    """A plant given as a transfer function, in s or in z, plus a dead time.

    The general counterpart of :class:`ModalPlant` for a plant that is not eq. (1):
    an identified or vendor-supplied rational model. ``P(s) = num(s)/den(s) e^{-Ls}``
    (``domain="s"``), or the delay-free sampled model ``P~'(z) = num(z^-1)/den(z^-1)``
    at the sample time ``dt`` with the dead time kept apart (``domain="z"``).

    Parameters
    ----------
    num, den : tuple of float
        ``domain="s"``: coefficients in descending powers of s
        (``(2.0,), (1.0, 0.0, 0.0)`` is ``2/s^2``); the model must be proper (degree of
        ``num`` <= degree of ``den``) with ``den[0] != 0``; leading zeros of ``num`` are
        dropped. ``domain="z"``: coefficients of ``z^-k``, k = 0, 1, ... (as
        :class:`~ddff.systems.DiscreteTF`), ``den[0] != 0``; leading zeros of ``num``
        are whole samples of delay. All finite, stored as tuples of float.
    domain : {"s", "z"}
        Whether ``num``/``den`` are continuous (s) or discrete (z^-1).
    dead_time_s : float
        Dead time L in seconds (>= 0), approximated at discretization like
        :class:`ModalPlant`'s. What it means depends on the rational part: with a
        Tustin model (``domain="s"``, ``method="tustin"``) the *equivalent* dead time
        including the ZOH's half sample; with ``method="zoh"``, or a ``domain="z"``
        model that already contains the hold, the computation/transport delay only.
    dt : float or None
        ``domain="z"``: the sample time in seconds ``num``/``den`` are for (required).
        ``domain="s"``: must be None.

    Raises
    ------
    DDFFInputError
        Naming the field: an improper or non-finite ``num``/``den``, ``den[0] == 0``,
        an all-zero ``num``, a ``domain`` other than "s"/"z", ``dt`` missing for "z" or
        given for "s", a negative ``dead_time_s``.

    Examples
    --------
    >>> from ddff import TFPlant
    >>> k, dt = 1851.85, 20e-6
    >>> rigid = TFPlant((k,), (1.0, 0.0, 0.0), dead_time_s=29.49e-6)          # K / s^2
    >>> (rigid.discretize(dt).delay_free.num / (k * dt**2)).round(9).tolist()   # Tustin
    [0.25, 0.5, 0.25]
    >>> zoh = TFPlant((k,), (1.0, 0.0, 0.0), dead_time_s=29.49e-6 - dt / 2).discretize(dt, method="zoh")
    >>> (zoh.delay_free.num / (k * dt**2)).round(9).tolist(), zoh.delay_free.den.tolist()
    ([0.0, 0.5, 0.5], [1.0, -2.0, 1.0])
    >>> sampled = TFPlant(tuple(zoh.delay_free.num), (1.0, -2.0, 1.0), "z", 19.49e-6, dt=dt)
    >>> sampled.discretize(dt).delay_free.delay_samples
    1
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    domain: Literal["s", "z"] = "s"
    dead_time_s: float = 0.0
    dt: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.domain, str) and self.domain in ("s", "z")):
            raise DDFFInputError(f"domain must be 's' (continuous) or 'z' (discrete, z^-1), got {self.domain!r}")
        num = as_coefficients("num", self.num)
        den = as_coefficients("den", self.den)
        if den[0] == 0.0:
            what = "the leading (highest-power) coefficient" if self.domain == "s" else "the z^0 coefficient"
            raise DDFFInputError(f"den[0] ({what}) must be nonzero, got den={den.tolist()}")
        if not np.any(num):
            raise DDFFInputError(f"num must not be all zero (a plant without gain), got num={num.tolist()}")
        if self.domain == "s":
            if self.dt is not None:
                raise DDFFInputError(
                    f"dt must be None for domain 's' (a continuous model; the sample time is given to "
                    f"discretize), got dt={self.dt!r}"
                )
            num = num[np.flatnonzero(num)[0] :]
            if num.size > den.size:
                raise DDFFInputError(
                    f"num/den must be proper in s: num has degree {num.size - 1} > den degree {den.size - 1} "
                    "(an improper plant cannot be realised)"
                )
        else:
            if self.dt is None:
                raise DDFFInputError("dt is required for domain 'z': the sample time in seconds num/den are for")
            object.__setattr__(self, "dt", positive_float("dt", self.dt))
        object.__setattr__(self, "num", tuple(float(v) for v in num))
        object.__setattr__(self, "den", tuple(float(v) for v in den))
        object.__setattr__(self, "dead_time_s", nonnegative_float("dead_time_s", self.dead_time_s))

    @property
    def order(self) -> int:
        """Degree of the denominator (number of states of the delay-free part)."""
        return len(self.den) - 1

    # ------------------------------------------------------------ continuous time
    def freqresp(self, freq_hz: object, *, with_dead_time: bool = True) -> np.ndarray:
        """Frequency response of the plant, in its own units.

        ``domain="s"``: the exact continuous ``P(j w) e^{-j w L}``. ``domain="z"``: the
        discrete response ``P~'(e^{j w dt})`` at ``self.dt`` times the exact
        ``e^{-j w L}`` (not a dead-time approximant), so it repeats above Nyquist
        except for the delay factor.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz, any shape, finite (a pole at s = 0 is infinite at 0 Hz).
        with_dead_time : bool
            Include ``e^{-j w L}``.

        Returns
        -------
        ndarray of complex, same shape as ``freq_hz``
        """
        f = as_frequencies("freq_hz", freq_hz)
        s = 2j * np.pi * f
        if self.domain == "s":
            with np.errstate(divide="ignore", invalid="ignore"):
                h = np.polyval(np.array(self.num), s) / np.polyval(np.array(self.den), s)
        else:
            h = DiscreteTF(self.num, self.den, self.dt).freqresp(f)  # type: ignore[arg-type]
        if with_dead_time:
            h = h * np.exp(-s * self.dead_time_s)
        return h

    def to_control(self) -> object:
        """Delay-free model as a :class:`control.TransferFunction`.

        Continuous (in s) for ``domain="s"``; discrete with ``dt`` for ``domain="z"``
        (in positive powers of z, as python-control writes it).

        Returns
        -------
        control.TransferFunction
        """
        if self.domain == "z":
            return DiscreteTF(self.num, self.den, self.dt).to_control()  # type: ignore[arg-type]
        import control

        return control.tf(list(self.num), list(self.den))

    # ------------------------------------------------------------ discretization
    def discretize(
        self,
        dt: float,
        *,
        method: DiscretizationMethod | None = None,
        prewarp: float | None = None,
        dead_time: DeadTimeMethod = "integer+thiran",
        thiran_order: int = 1,
        pade_order: int = 2,
    ) -> DelayedSystem:
        """The sampled model ``P~(z) = P~'(z) * dead_time(z)`` at ``dt``.

        Parameters
        ----------
        dt : float
            Sample time in seconds, 1e-9 to 10 (:data:`DT_RANGE_S`). For ``domain="z"`` it must equal ``self.dt``
            (to 1e-9 relative).
        method : {"tustin", "zoh"} or None
            ``domain="s"`` only. ``None`` or ``"tustin"``: the bilinear map
            ``s = c (1 - z^-1)/(1 + z^-1)`` substituted into ``num``/``den``;
            ``dead_time_s`` is then the equivalent dead time (transport plus the
            hold's half sample). ``"zoh"``: the exact step-invariant (zero-order-hold)
            discretization, from the matrix exponential of a balanced state space;
            the hold is inside the model (a strictly proper plant gets one whole
            sample of delay, an exactly zero ``num[0]``), so ``dead_time_s`` should be
            the transport delay only (the Tustin L minus ``dt/2``). ``domain="z"``:
            must be None.
        prewarp : float or None
            Tustin only: ``None`` (default) is plain Tustin ``c = 2/dt``; a frequency
            in Hz (below Nyquist) is matched exactly
            (:func:`~ddff.systems.tustin_constant`). Must be None for ``"zoh"`` and for
            ``domain="z"``.
        dead_time : {"integer+thiran", "thiran", "pade", "integer"}
            Approximant of ``e^{-L s}``, as :meth:`ModalPlant.discretize`
            (:func:`dead_time_tf`).
        thiran_order, pade_order : int
            Orders of the approximants.

        Returns
        -------
        DelayedSystem
            ``.delay_free`` is ``P~'(z)``, ``.full`` is ``P~(z)``, ``.dead_time_s`` is
            ``self.dead_time_s``; shared between calls with equal arguments (it is
            immutable).

        Raises
        ------
        DDFFInputError
            An unknown ``method``, a ``prewarp`` with ``"zoh"``, ``method``/``prewarp``
            for ``domain="z"``, ``dt`` different from ``self.dt`` for ``domain="z"``,
            or a bad dead-time option.

        Examples
        --------
        >>> from ddff import TFPlant
        >>> p = TFPlant((1000.0,), (1.0, 1000.0))                   # 1000 / (s + 1000)
        >>> g = p.discretize(1e-4, method="zoh").delay_free
        >>> g.num.round(6).tolist(), g.den.round(6).tolist()
        ([0.0, 0.095163], [1.0, -0.904837])
        """
        dt = check_dt(dt)
        return _cached(_tf_discretize_cached, self, dt, method, prewarp, dead_time, thiran_order, pade_order)


def _tf_discretize(
    plant: TFPlant,
    dt: float,
    method: DiscretizationMethod | None,
    prewarp: float | None,
    dead_time: DeadTimeMethod,
    thiran_order: int,
    pade_order: int,
) -> DelayedSystem:
    """The work of :meth:`TFPlant.discretize` (``dt`` already checked)."""
    if plant.domain == "z":
        for name, value in (("method", method), ("prewarp", prewarp)):
            if value is not None:
                raise DDFFInputError(
                    f"{name}={value!r} is not applicable to domain 'z' (num/den are already discrete); leave it None"
                )
        assert plant.dt is not None
        if not math.isclose(dt, plant.dt, rel_tol=1e-9, abs_tol=0.0):
            raise DDFFInputError(
                f"dt = {dt!r} s differs from the TFPlant's dt = {plant.dt!r} s: a domain 'z' model is "
                "only valid at the sample time its coefficients are for"
            )
        delay_free = DiscreteTF(plant.num, plant.den, dt)
    elif method is None or (isinstance(method, str) and method == "tustin"):
        c = tustin_constant(prewarp, dt)
        delay_free = _tustin_tf(np.array(plant.num), np.array(plant.den), c, dt)
    elif isinstance(method, str) and method == "zoh":
        if prewarp is not None:
            raise DDFFInputError(f"prewarp applies to method='tustin' only; leave it None with 'zoh', got {prewarp!r}")
        delay_free = _zoh_tf(np.array(plant.num), np.array(plant.den), dt)
    else:
        raise DDFFInputError(f"method must be None, 'tustin' or 'zoh', got {method!r}")
    dead = dead_time_tf(plant.dead_time_s, dt, method=dead_time, thiran_order=thiran_order, pade_order=pade_order)
    return DelayedSystem(delay_free, dead, plant.dead_time_s)


_tf_discretize_cached = functools.lru_cache(maxsize=64)(_tf_discretize)


def _tustin_tf(num: np.ndarray, den: np.ndarray, c: float, dt: float) -> DiscreteTF:
    """Substitute ``s = c (1 - z^-1)/(1 + z^-1)`` into ``num(s)/den(s)`` (descending powers).

    ``s^(n-i)`` times ``(1 + z^-1)^n`` is ``c^(n-i) (1 - z^-1)^(n-i) (1 + z^-1)^i``;
    both polynomials are divided by ``c^n`` (their ratio is unchanged) so that no
    power of ``c`` overflows.
    """
    n = den.size - 1
    if c < 1.0 and n * -math.log10(c) > 300.0:
        raise DDFFInputError(
            f"dt = {dt!r} s is too long for the Tustin transform of a degree-{n} denominator: "
            f"(2/dt)^-{n} leaves the double range (check the units: seconds)"
        )
    b = np.concatenate([np.zeros(n + 1 - num.size), num])
    bz, az = np.zeros(n + 1), np.zeros(n + 1)
    for i in range(n + 1):
        term = np.polynomial.polynomial.polymul(
            np.polynomial.polynomial.polypow([1.0, -1.0], n - i), np.polynomial.polynomial.polypow([1.0, 1.0], i)
        ) * c ** (-i)
        bz += b[i] * term
        az += den[i] * term
    return DiscreteTF(bz, az, dt)


def _zoh_tf(num: np.ndarray, den: np.ndarray, dt: float) -> DiscreteTF:
    """Exact ZOH of ``num(s)/den(s)`` (descending powers, proper).

    Poles: ``den(z^-1) = prod (1 - e^{p_i dt} z^-1)`` over the roots ``p_i`` of ``den``
    (a pole at s = 0 maps exactly to z = 1). Numerator: ``num(z^-1)`` is the first
    ``n + 1`` terms of ``den(z^-1) h(z^-1)``, with the Markov parameters ``h_0 = D``,
    ``h_k = C Phi^(k-1) Gamma`` from the matrix exponential of a balanced state space
    (``scipy.signal.cont2discrete``'s ``ss2tf`` step loses ~1e-7 on a rigid body with
    lightly damped modes; this keeps the continuous model's own accuracy). A strictly
    proper plant has ``D = 0``: ``num[0]`` is exactly 0, the hold's sample of delay.
    """
    n = den.size - 1
    if n == 0:
        return DiscreteTF([num[-1] / den[0]], [1.0], dt)
    a, b, c, d = signal.tf2ss(num, den)
    a_bal, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a_bal * dt
    aug[:n, n:] = b / scale[:, None] * dt
    e = linalg.expm(aug)
    phi, x = e[:n, :n], e[:n, n:]
    c_bal = c * scale[None, :]
    h = np.zeros(n + 1)
    h[0] = d[0, 0] if num.size == den.size else 0.0
    for k in range(1, n + 1):
        h[k] = (c_bal @ x)[0, 0]
        x = phi @ x
    az = np.real(np.poly(np.exp(np.roots(den) * dt)))
    return DiscreteTF(np.convolve(az, h)[: n + 1], az, dt)


def modal_columns(s: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """The terms of eq. (1): columns ``1/s^2`` and ``1/(s^2 + 2 zeta w s + w^2)`` per mode.

    The one evaluation of eq. (1) in ddff: :meth:`ModalPlant.freqresp` is
    ``K_sa/J (columns @ [1, k_1, ..., k_n]) e^{-sL}``, and the identification fits the
    weights of the same columns (:func:`ddff.identify.fit_modal`).

    Parameters
    ----------
    s : ndarray, shape (K,)
        Complex frequencies ``j w`` in rad/s.
    modes : ndarray, shape (n, 2)
        Rows ``(w_i in rad/s, zeta_i)``.

    Returns
    -------
    ndarray, shape (K, n + 1)
    """
    s = np.asarray(s, dtype=complex)
    cols = [1.0 / s**2] + [1.0 / (s**2 + 2.0 * z * w * s + w**2) for w, z in np.asarray(modes).reshape(-1, 2)]
    return np.column_stack(cols)


def thiran(delay_samples: float, order: int, dt: float) -> DiscreteTF:
    """Thiran all-pass approximation of a fractional delay of ``delay_samples``.

    Maximally flat group delay at DC; stable for ``delay_samples > order - 1``.

    Parameters
    ----------
    delay_samples : float
        Delay in samples (> order - 1).
    order : int
        Filter order (>= 1).
    dt : float
        Sample time in seconds.
    """
    n = integer("order", order, minimum=1)
    d = finite_float("delay_samples", delay_samples)
    if d <= n - 1 or (d - n) + 1 <= 0.0:  # the second: d - n + 1 (a denominator below) rounds to 0
        raise DDFFInputError(f"delay_samples must exceed order - 1 = {n - 1} for a stable Thiran filter, got {d}")
    a = np.ones(n + 1)
    for k in range(1, n + 1):
        prod = 1.0
        for i in range(n + 1):
            prod *= (d - n + i) / (d - n + k + i)
        a[k] = (-1) ** k * math.comb(n, k) * prod
    return DiscreteTF(a[::-1], a, dt)


#: Longest dead time :func:`dead_time_tf` accepts, in samples.
_MAX_DEAD_TIME_SAMPLES = 1e5


@checked_call  # before dead_time_filter (below) wraps it
def dead_time_tf(
    dead_time_s: float,
    dt: float,
    *,
    method: DeadTimeMethod = "thiran",
    thiran_order: int = 1,
    pade_order: int = 2,
) -> DiscreteTF:
    """Discrete approximant of ``e^{-L s}`` with unit DC gain (see ModalPlant.discretize).

    Parameters
    ----------
    dead_time_s : float
        The dead time L in seconds (>= 0).
    dt : float
        Sample time in seconds.
    method : {"thiran", "integer+thiran", "pade", "integer"}
        ``"thiran"``: one Thiran all-pass of ``thiran_order`` for all ``L / dt``
        samples. ``"integer+thiran"``: whole samples of delay times a Thiran all-pass of
        ``thiran_order`` for the rest; a Thiran filter of order n is stable for a delay
        above n - 1 samples, so n - 1 of the whole samples go into it (order 1: the
        fraction alone). ``"pade"``: Padé of ``pade_order`` in s, then Tustin.
        ``"integer"``: ``z^-round(L/dt)``.
    thiran_order, pade_order : int
        Orders of the approximants (>= 1).

    Returns
    -------
    DiscreteTF

    Examples
    --------
    >>> from ddff.plant import dead_time_tf
    >>> g1 = dead_time_tf(29.49e-6, 20e-6, method="integer+thiran")
    >>> g2 = dead_time_tf(29.49e-6, 20e-6, method="integer+thiran", thiran_order=2)
    >>> g1.delay_samples, g1.order, g2.delay_samples, g2.order
    (1, 2, 0, 2)
    """
    L = nonnegative_float("dead_time_s", dead_time_s)
    dt = positive_float("dt", dt)
    d = L / dt
    if not d <= _MAX_DEAD_TIME_SAMPLES:
        raise DDFFInputError(
            f"dead_time_s = {L!r} s is {d:.3g} samples of dt = {dt!r} s; at most {_MAX_DEAD_TIME_SAMPLES:g} "
            "samples are supported (check the units: seconds)"
        )
    if d == 0.0:
        return DiscreteTF([1.0], [1.0], dt)
    if method == "integer":
        k = int(round(d))
        return DiscreteTF(np.r_[np.zeros(k), 1.0], [1.0], dt)
    if method == "thiran":
        return thiran(d, thiran_order, dt)
    if method == "integer+thiran":
        n = integer("thiran_order", thiran_order, minimum=1)
        # a whole number of samples, to 1e-12 of one or to the round-off of L / dt (ROUNDOFF of
        # d: 0.3e-3 / 20e-6 is 14.999999999999998), from either side: a pure delay
        whole = round(d)
        if abs(d - whole) < max(1e-12, ROUNDOFF * d):
            return DiscreteTF(np.r_[np.zeros(whole), 1.0], [1.0], dt)
        k = int(math.floor(d))
        frac = d - k
        if k < n - 1:
            raise DDFFInputError(
                f"thiran_order={n} needs a dead time above {n - 1} samples for a stable Thiran filter, "
                f"got {d:.6g} samples; lower thiran_order"
            )
        pure = DiscreteTF(np.r_[np.zeros(k - (n - 1)), 1.0], [1.0], dt)
        return pure * thiran(frac + n - 1, n, dt)
    if method == "pade":
        import control

        n = integer("pade_order", pade_order, minimum=1)
        num, den = control.pade(L, n)
        bz, az = signal.bilinear(num, den, fs=1.0 / dt)
        g = DiscreteTF(bz, az, dt)
        return g * (1.0 / g.dcgain())
    raise DDFFInputError(
        f"dead_time method must be one of 'thiran', 'integer+thiran', 'pade', 'integer', got {method!r}"
    )


dead_time_filter = renamed_function("ddff.plant.dead_time_filter", dead_time_tf, "ddff.dead_time_tf")


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
