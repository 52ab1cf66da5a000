"""A twin of any axis: the config's own plant as the "true" machine, with chosen deviations.

``ddff simulate`` needs a plant to run a condition on. For the paper's galvano scanner
that is :class:`ddff.twin.GalvoTwin` (its own physics, ``docs/twin.md``). For any other
axis it is built here from the axis' plant model (``[plant]`` of the config) by
:func:`axis_twin`:

* a modal plant (eq. (1)) becomes a :class:`~ddff.twin.GalvoTwin` with the model's
  parameters (so friction, saturation and the encoder come from the same exact engine),
  the mirror output equal to the motor output, or, where the modes carry an identified
  ``mirror_coefficient``, the mirror with those coefficients (shared poles and gain);
* a transfer function (:class:`~ddff.plant.TFPlant`) becomes an :class:`AxisTwin`:
  in ``s``, sampled exactly with a zero-order hold and a fractional dead time; in
  ``z``, the given ``P'(z)`` in series with a discrete dead time and lag.

By default the twin *is* the model (linear, no noise): the prediction of a design is then
exact to rounding. Each deviation is opt-in: overall gain, mode frequencies and damping
(modal), a first-order lag, the dead time, measurement noise, quantization, command
saturation, Coulomb friction (modal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg

from ._checks import (
    as_frequencies,
    at_most,
    checked_api,
    finite_float,
    integer,
    nonnegative_float,
    optional_positive,
)
from ._lazy import signal
from ._twin_step import (
    MAX_LAG_HZ,
    MAX_SENSOR,
    check_step,
    delay_line_ss,
    quantize,
    sample_delayed,
    two_output_control,
)
from .errors import DDFFInputError
from .plant import ModalPlant, TFPlant, check_dt, dead_time_tf
from .systems import DiscreteTF

__all__ = ["AxisTwin", "axis_twin"]

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

#: Largest relative error of the twin's gain, mode frequencies and dampings: 10 (the
#: twin's value 11 times the model's, +21 dB of gain: beyond any loop's gain margin and
#: any identification error). The smallest is just above -1: a -100 % error leaves no
#: gain, no frequency, no damping. A value beyond is a unit mistake (per cent as a fraction).
MAX_RELATIVE_ERROR = 10.0
#: Largest Coulomb friction, as the command that balances it (V, A or N): 1e3, more than
#: any servo amplifier delivers.
MAX_COULOMB_COMMAND = 1e3



def _relative_error(name: str, value: object) -> float:
    """A relative error in (-1, :data:`MAX_RELATIVE_ERROR`], or a DDFFInputError naming ``name``."""
    v = finite_float(name, value)
    if not -1.0 < v <= MAX_RELATIVE_ERROR:
        raise DDFFInputError(
            f"{name} must be a relative error in (-1, {MAX_RELATIVE_ERROR:g}] (the twin's value is (1 + {name}) "
            f"times the model's; {MAX_RELATIVE_ERROR:g} is already 11 times), got {value!r}"
        )
    return v



def _lag(value: object) -> float | None:
    lag = optional_positive("lag_hz", value)
    return None if lag is None else at_most("lag_hz", lag, MAX_LAG_HZ, "Hz: a wider lag is none; leave it unset")


def _sensor(name: str, value: object) -> float:
    return at_most(name, nonnegative_float(name, value), MAX_SENSOR, "in the axis' unit, beyond any stroke")


@dataclass(frozen=True)
class AxisTwin:
    """A linear twin of a transfer-function plant, with noise, quantization and saturation.

    A :class:`ddff.closedloop.SampledPlant`: :func:`ddff.loop.simulate_loop`,
    :func:`ddff.margins.loop_margins` and :func:`ddff.frf.measure_frf` take it as their
    plant. Its two outputs ``y_mot`` (measured) and ``y_mir`` (the true position, no
    noise) are the same signal before the sensor.

    Parameters
    ----------
    plant : TFPlant
        The true plant. ``domain="s"``: sampled exactly (ZOH, the dead time split into
        whole samples and a fraction, as :class:`~ddff.twin.GalvoTwin`); it must be
        strictly proper. ``domain="z"``: ``P'(z)`` as given, at its own ``dt``.
    dt : float
        Sample time in seconds (for ``domain="z"`` equal to ``plant.dt``).
    gain_error : float
        Relative error of the overall gain: the twin is ``(1 + gain_error) P``
        (> -1, at most :data:`MAX_RELATIVE_ERROR`, 10).
    lag_hz : float or None
        Bandwidth of an unmodelled first-order lag ``1 / (1 + s / w)`` before the plant,
        Hz (None: off; at most :data:`MAX_LAG_HZ`, 1 GHz). In ``z`` the lag is
        ``(1 - a) / (1 - a z^-1)``, ``a = e^{-w dt}``.
    dead_time_s : float or None
        The twin's dead time in seconds (None: ``plant.dead_time_s``). In ``s`` it is a
        transport delay before the hold's output, exact for any fraction of a sample; in
        ``z`` it is ``z^-m`` times a first-order Thiran all-pass for the fraction.
    noise_rms : float
        RMS of white noise on the measured output, in the axis' unit (0: off; at most
        :data:`MAX_SENSOR`, 1e3).
    quantization : float
        Quantization step of the measured output, in the axis' unit (0: off; at most
        :data:`MAX_SENSOR`).
    u_limit : float or None
        Symmetric command saturation ``|u| <= u_limit`` (None: off).

    Raises
    ------
    DDFFInputError
        Any invalid field (named), a non-strictly-proper plant, a ``dt`` that differs
        from a ``z`` plant's own.

    Examples
    --------
    A voice-coil stage ``1 / (m s^2)`` of 0.5 kg at 50 us, sampled exactly:

    >>> from ddff.axis_twin import AxisTwin
    >>> from ddff.plant import TFPlant
    >>> twin = AxisTwin(TFPlant((2.0,), (1.0, 0.0, 0.0), dead_time_s=30e-6), 50e-6)
    >>> a, b, c, d = twin.linear_ss()
    >>> a.shape, twin.is_linear
    ((3, 3), True)
    """

    plant: TFPlant
    dt: float
    gain_error: float = 0.0
    lag_hz: float | None = None
    dead_time_s: float | None = None
    noise_rms: float = 0.0
    quantization: float = 0.0
    u_limit: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.plant, TFPlant):
            raise DDFFInputError(f"plant must be a ddff.TFPlant, got {type(self.plant).__name__}")
        set_ = object.__setattr__
        set_(self, "dt", check_dt(self.dt))
        set_(self, "gain_error", _relative_error("gain_error", self.gain_error))
        set_(self, "lag_hz", _lag(self.lag_hz))
        if self.dead_time_s is not None:
            set_(self, "dead_time_s", nonnegative_float("dead_time_s", self.dead_time_s))
        set_(self, "noise_rms", _sensor("noise_rms", self.noise_rms))
        set_(self, "quantization", check_step("quantization", _sensor("quantization", self.quantization)))
        set_(self, "u_limit", optional_positive("u_limit", self.u_limit))
        if self.lag_hz is not None and self.lag_hz >= 0.5 / self.dt and self.plant.domain == "z":
            raise DDFFInputError(
                f"lag_hz must be below the Nyquist frequency {0.5 / self.dt:g} Hz, got {self.lag_hz!r}"
            )
        ss = _sampled_s(self) if self.plant.domain == "s" else _sampled_z(self)
        for m in ss:
            m.flags.writeable = False
        set_(self, "_ss", ss)

    @property
    def true_dead_time_s(self) -> float:
        """The dead time the twin runs with, seconds."""
        return self.plant.dead_time_s if self.dead_time_s is None else float(self.dead_time_s)

    @property
    def is_linear(self) -> bool:
        """True without quantization and saturation (noise is additive, still linear)."""
        return self.quantization == 0.0 and self.u_limit is None

    def linear_ss(self) -> StateSpace:
        """Exact discrete ``(A, B, C, D)``, ``u -> [y_mot, y_mir]`` (the two rows are equal).

        Returns
        -------
        (A, B, C, D) : tuple of ndarray
        """
        return self._ss  # type: ignore[attr-defined, no-any-return]

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """Sampled frequency response ``u -> y_mot`` at ``freq_hz``.

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz.

        Returns
        -------
        ndarray of complex
            Same shape as ``freq_hz``; infinite at a pole on the unit circle.
        """
        f = as_frequencies("freq_hz", freq_hz)
        a, b, c, _ = self.linear_ss()
        eye = np.eye(a.shape[0])
        out = []
        for zk in np.exp(2j * np.pi * np.atleast_1d(f).ravel() * self.dt):
            try:
                out.append(complex(c[0] @ np.linalg.solve(zk * eye - a, b[:, 0])))
            except np.linalg.LinAlgError:
                out.append(complex(math.inf, 0.0))
        return np.array(out, dtype=complex).reshape(f.shape)

    def measurement_noise(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """White noise of ``noise_rms`` on ``y_mot``; none on ``y_mir`` (the true position).

        Parameters
        ----------
        n : int
            Number of samples.
        rng : numpy.random.Generator
            Source of the noise.

        Returns
        -------
        (ndarray, ndarray)
        """
        if not isinstance(rng, np.random.Generator):
            raise DDFFInputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        n = integer("n", n, minimum=0)
        noise = rng.standard_normal(n) * self.noise_rms if self.noise_rms else np.zeros(n)
        return noise, np.zeros(n)

    def stepper(self) -> _AxisStepper:
        """A fresh per-sample integrator at rest (saturation and quantization).

        Returns
        -------
        PlantStepper
        """
        a, b, c, _ = self.linear_ss()
        return _AxisStepper(a, b[:, 0], c[0], self.quantization, self.u_limit)

    def to_control(self) -> Any:
        """:meth:`linear_ss` as a discrete :class:`control.StateSpace` (outputs y_mot, y_mir).

        Returns
        -------
        control.StateSpace
        """
        return two_output_control(self.linear_ss(), self.dt)


class _AxisStepper:
    """Per-sample integrator of an :class:`AxisTwin` (saturation, quantization)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, step: float, u_limit: float | None) -> None:
        self._a, self._b, self._c = a, b, c
        self._x = np.zeros(a.shape[0])
        self._step, self._limit = float(step), u_limit
        self.y_mot = 0.0
        self.y_mir = 0.0
        self.events = 0

    def advance(self, u: float) -> float:
        lim = self._limit
        if lim is not None and abs(u) > lim:
            u = math.copysign(lim, u)
            self.events += 1
        self._x = self._a @ self._x + self._b * u
        self.y_mot = self.y_mir = float(self._c @ self._x)
        return u

    def measure(self, y: float) -> float:
        return quantize(float(y), self._step)


def _sampled_s(twin: AxisTwin) -> StateSpace:
    """``u -> [y, y]`` of a TF in s, exact ZOH with the fractional dead time and the lag."""
    p = twin.plant
    num = np.trim_zeros(np.asarray(p.num, dtype=float) * (1.0 + twin.gain_error), "f")
    den = np.asarray(p.den, dtype=float)
    if num.size >= den.size:
        raise DDFFInputError(
            "the twin's plant must be strictly proper (degree of num below that of den): a sampled plant "
            "is measured before the command of the same sample acts"
        )
    a, b, c, _ = signal.tf2ss(num, den)
    # balance the companion form (coefficients span many decades: w^4 ~ 1e17 at 3 kHz)
    _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    a, b, c = a * scale[None, :] / scale[:, None], b[:, 0] / scale, c[0] * scale
    if twin.lag_hz is not None:
        w = 2.0 * math.pi * twin.lag_hz
        n = a.shape[0]
        aa = np.zeros((n + 1, n + 1))
        aa[:n, :n], aa[:n, n], aa[n, n] = a, b, -w
        bb = np.zeros(n + 1)
        bb[n] = w
        a, b, c = aa, bb, np.concatenate([c, [0.0]])
    with np.errstate(over="ignore", invalid="ignore"):
        phi, ga, gb, m = sample_delayed(a, b, twin.true_dead_time_s, twin.dt)
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(ga)) and np.all(np.isfinite(gb))):
        raise DDFFInputError(f"the plant cannot be sampled at dt = {twin.dt!r} s: e^(A dt) overflows")
    return delay_line_ss(phi, ga, gb, m, np.vstack([c, c]))


def _sampled_z(twin: AxisTwin) -> StateSpace:
    """``u -> [y, y]`` of a TF in z: ``(1 + e) P'(z)``, the lag and the dead time in series."""
    p = twin.plant
    if not math.isclose(p.dt, twin.dt, rel_tol=1e-9):  # type: ignore[arg-type]
        raise DDFFInputError(f"dt = {twin.dt!r} s differs from the z-domain plant's own dt = {p.dt!r} s")
    g = DiscreteTF(np.asarray(p.num) * (1.0 + twin.gain_error), p.den, twin.dt)
    if twin.lag_hz is not None:
        a = math.exp(-2.0 * math.pi * twin.lag_hz * twin.dt)
        g = g * DiscreteTF([1.0 - a], [1.0, -a], twin.dt)
    dead = twin.true_dead_time_s
    if dead > 0.0:
        g = g * dead_time_tf(dead, twin.dt, method="integer+thiran")
    a_, b_, c_, d_ = g.ss()
    if np.any(np.asarray(d_) != 0.0):
        raise DDFFInputError(
            "the twin's plant must be strictly proper (no direct feedthrough u[k] -> y[k]: the output is measured "
            "before the command of the same sample acts); add a dead time of at least one sample"
        )
    c_ = np.atleast_2d(c_)
    return a_, np.atleast_2d(b_).reshape(-1, 1), np.vstack([c_[0], c_[0]]), np.zeros((2, 1))


def axis_twin(
    plant: ModalPlant | TFPlant,
    dt: float,
    *,
    hold_in_model: bool = False,
    gain_error: float = 0.0,
    mode_freq_error: float = 0.0,
    mode_damping_error: float = 0.0,
    lag_hz: float | None = None,
    dead_time_s: float | None = None,
    noise_rms: float = 0.0,
    quantization: float = 0.0,
    u_limit: float | None = None,
    coulomb_friction: float = 0.0,
) -> Any:
    """The twin of an axis from its plant model and the deviations wanted.

    Parameters
    ----------
    plant : ModalPlant or TFPlant
        The axis' plant model (the config's ``[plant]``).
    dt : float
        Sample time in seconds.
    hold_in_model : bool
        True when the model's ``dead_time_s`` includes the hold's half sample (a Tustin
        model, the paper's ``L``): the twin's default dead time is then
        ``dead_time_s - dt / 2`` (not below 0), the hold being the twin's own. False
        (a ZOH or z-domain model): the twin's default dead time is ``dead_time_s``.
    gain_error : float
        Relative error of the overall gain (``K_sa`` of a modal plant); > -1, at most
        :data:`MAX_RELATIVE_ERROR` (10), as the two below.
    mode_freq_error, mode_damping_error : float
        Relative error of every mode's frequency / damping (modal plants only).
    lag_hz : float or None
        Unmodelled first-order lag before the plant, Hz (None: off; at most
        :data:`MAX_LAG_HZ`, 1 GHz).
    dead_time_s : float or None
        The twin's dead time, seconds (None: from the model, see ``hold_in_model``).
    noise_rms : float
        White measurement noise on ``y_mot``, RMS in the axis' unit (at most
        :data:`MAX_SENSOR`, 1e3).
    quantization : float
        Quantization step of ``y_mot`` in the axis' unit (at most :data:`MAX_SENSOR`).
    u_limit : float or None
        Command saturation (None: off).
    coulomb_friction : float
        Coulomb friction as the command that balances it (modal plants only; 0: off; at
        most :data:`MAX_COULOMB_COMMAND`, 1e3).

    Returns
    -------
    GalvoTwin or AxisTwin
        A :class:`~ddff.twin.GalvoTwin` for a modal plant (mirror output = motor output,
        or the modes' ``mirror_coefficient`` where given; no mirror noise), an
        :class:`AxisTwin` for a transfer function.

    Raises
    ------
    DDFFInputError
        A bad value (named), or a modal-only deviation for a transfer-function plant.

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.axis_twin import axis_twin
    >>> twin = axis_twin(ModalPlant(), 20e-6, hold_in_model=True, gain_error=0.03, lag_hz=8e3)
    >>> round(twin.params.ksa_nm_per_v / ModalPlant().ksa_nm_per_v, 6), twin.params.amp_bandwidth_hz
    (1.03, 8000.0)
    """
    if not isinstance(plant, (ModalPlant, TFPlant)):
        raise DDFFInputError(f"plant must be a ddff.ModalPlant or ddff.TFPlant, got {type(plant).__name__}")
    dt = check_dt(dt)
    if dead_time_s is None:
        base = plant.dead_time_s
        dead = max(base - dt / 2.0, 0.0) if hold_in_model else base
    else:
        dead = nonnegative_float("dead_time_s", dead_time_s)
    if isinstance(plant, TFPlant):
        for name, value in (
            ("mode_freq_error", mode_freq_error),
            ("mode_damping_error", mode_damping_error),
            ("coulomb_friction", coulomb_friction),
        ):
            if finite_float(name, value) != 0.0:
                raise DDFFInputError(f"{name} needs a modal plant (eq. (1) modes and a rigid body), got a TFPlant")
        return AxisTwin(plant, dt, gain_error, lag_hz, dead, noise_rms, quantization, u_limit)
    from .twin import GalvoTwin, TwinParams

    g = _relative_error("gain_error", gain_error)
    fe, de = (
        _relative_error("mode_freq_error", mode_freq_error),
        _relative_error("mode_damping_error", mode_damping_error),
    )
    lag = _lag(lag_hz)
    noise, step = _sensor("noise_rms", noise_rms), _sensor("quantization", quantization)
    friction = at_most(
        "coulomb_friction",
        nonnegative_float("coulomb_friction", coulomb_friction),
        MAX_COULOMB_COMMAND,
        "as the command that balances it: more than any amplifier delivers",
    )
    modes = tuple(replace(m, freq_hz=m.freq_hz * (1.0 + fe), damping=m.damping * (1.0 + de)) for m in plant.modes)
    ksa = plant.ksa_nm_per_v * (1.0 + g)
    params = TwinParams(
        ksa_nm_per_v=ksa,
        inertia_kgm2=plant.inertia_kgm2,
        modes=modes,
        mirror_coefficients=tuple(
            m.coefficient if m.mirror_coefficient is None else m.mirror_coefficient for m in modes
        ),
        dead_time_s=dead,
        amp_bandwidth_hz=lag,
        coulomb_friction_nm=friction * abs(ksa),
        viscous_friction_nms_per_rad=0.0,
        encoder_resolution_rad=step,
        encoder_noise_rms_rad=noise,
        mirror_noise_rms_rad=0.0,
        u_limit_v=u_limit,
    )
    return GalvoTwin(params, dt=dt)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
