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
from typing import Literal

import numpy as np
from scipy import signal

from . import paper
from ._checks import as_frequencies, finite_float, integer, nonnegative_float, positive_float
from ._compat import renamed_function
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, tustin_constant

__all__ = [
    "Mode",
    "ModalPlant",
    "thiran",
    "dead_time_tf",
    "dead_time_filter",
    "DeadTimeMethod",
    "TABLE2_MODES",
    "modal_columns",
]

DeadTimeMethod = Literal["thiran", "integer+thiran", "pade", "integer"]


@dataclass(frozen=True)
class Mode:
    """One vibration mode ``k / (s^2 + 2 zeta w s + w^2)`` of eq. (1).

    Parameters
    ----------
    freq_hz : float
        Natural frequency ``w / 2 pi`` in Hz.
    damping : float
        Modal damping ratio ``zeta`` (dimensionless, >= 0).
    coefficient : float
        Mode influence coefficient ``k`` (dimensionless, may be negative).
    """

    freq_hz: float
    damping: float
    coefficient: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "freq_hz", positive_float("freq_hz", self.freq_hz))
        object.__setattr__(self, "damping", nonnegative_float("damping", self.damping))
        object.__setattr__(self, "coefficient", finite_float("coefficient", self.coefficient))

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
        Equivalent dead time L in seconds (>= 0).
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
        if isinstance(self.modes, (str, bytes)) or not hasattr(self.modes, "__iter__"):
            raise DDFFInputError(f"modes must be a sequence of Mode, got {type(self.modes).__name__}")
        modes = tuple(self.modes)
        for i, m in enumerate(modes):
            if not isinstance(m, Mode):
                raise DDFFInputError(f"modes[{i}] must be a Mode, got {type(m).__name__}")
        object.__setattr__(self, "modes", modes)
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
        return replace(self, modes=tuple(modes))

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
    ) -> DelayedSystem:
        """Discretize eq. (1) with Tustin and a dead-time approximant.

        Parameters
        ----------
        dt : float
            Sample time in seconds.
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

        Returns
        -------
        DelayedSystem
            ``.delay_free`` is ``P~'(z)``, ``.full`` is ``P~(z)``; shared between calls
            with equal arguments (it is immutable).
        """
        key = (self, positive_float("dt", dt), prewarp, dead_time, thiran_order, pade_order)
        try:
            hash(key)
        except TypeError:  # an argument of a wrong type: the uncached path names it
            return _discretize(*key)
        return _discretize_cached(*key)


def _discretize(
    plant: ModalPlant,
    dt: float,
    prewarp: Literal["modes"] | float | None,
    dead_time: DeadTimeMethod,
    thiran_order: int,
    pade_order: int,
) -> DelayedSystem:
    """The work of :meth:`ModalPlant.discretize` (``dt`` already checked)."""
    c_plain = 2.0 / dt
    if prewarp is not None and prewarp != "modes":
        c_plain = tustin_constant(positive_float("prewarp", prewarp), dt)
    # rigid body 1/s^2 with s = c (1 - z^-1)/(1 + z^-1)
    total = DiscreteTF(np.array([1.0, 2.0, 1.0]) / c_plain**2, [1.0, -2.0, 1.0], dt)
    for m in plant.modes:
        c = tustin_constant(m.freq_hz, dt, name=f"mode at {m.freq_hz:.6g} Hz") if prewarp == "modes" else c_plain
        total = total + _tustin_mode(m, c, dt)
    delay_free = total * plant.gain
    dead = dead_time_tf(plant.dead_time_s, dt, method=dead_time, thiran_order=thiran_order, pade_order=pade_order)
    return DelayedSystem(delay_free, dead, plant.dead_time_s)


_discretize_cached = functools.lru_cache(maxsize=64)(_discretize)


def _tustin_mode(m: Mode, c: float, dt: float) -> DiscreteTF:
    w, z = m.omega_rad_s, m.damping
    a = np.array([1.0, -2.0, 1.0]) * c**2  # c^2 (1 - z^-1)^2
    b = np.array([1.0, 0.0, -1.0]) * (2.0 * z * w * c)  # 2 zeta w c (1 - z^-2)
    d = np.array([1.0, 2.0, 1.0]) * w**2  # w^2 (1 + z^-1)^2
    return DiscreteTF(m.coefficient * np.array([1.0, 2.0, 1.0]), a + b + d, dt)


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
    if d <= n - 1:
        raise DDFFInputError(
            f"delay_samples must exceed order - 1 = {n - 1} for a stable Thiran filter, got {d}"
        )
    a = np.ones(n + 1)
    for k in range(1, n + 1):
        prod = 1.0
        for i in range(n + 1):
            prod *= (d - n + i) / (d - n + k + i)
        a[k] = (-1) ** k * math.comb(n, k) * prod
    return DiscreteTF(a[::-1], a, dt)


#: Longest dead time :func:`dead_time_tf` accepts, in samples.
_MAX_DEAD_TIME_SAMPLES = 1e5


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
        k = int(math.floor(d))
        frac = d - k
        if frac < 1e-12:
            return DiscreteTF(np.r_[np.zeros(k), 1.0], [1.0], dt)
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
