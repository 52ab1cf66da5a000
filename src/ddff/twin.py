"""Digital twin of the galvano scanner: the "true" plant ``P_mot``, ``P_mir`` of Fig. 3.

The design model ``P~`` (eq. (1), Table II) is what identification delivered; the twin
is what the DSP actually drives. It keeps the structure of eq. (1) but

* its gain, modal frequencies, dampings and coefficients deviate from Table II by a
  few per cent (identification error, :data:`TWIN_MODES`);
* the input is held by a zero-order hold over each sample, the dead time is a true
  (fractional) continuous delay, and an unmodelled first-order current-loop lag sits
  between the command and the torque;
* Coulomb friction (with stiction) and viscous friction act on the shaft;
* the encoder quantizes and adds noise; the mirror output has its own mode
  coefficients (and PSD noise); the command can saturate.

Every effect is a field of :class:`TwinParams`; zero (or ``None``) switches it off.
:class:`GalvoTwin` turns the parameters into exact sampled matrices
(:class:`ddff._twin_step.SampledTwin`): the linear part is integrated with matrix
exponentials over the sub-intervals that the fractional delay cuts out of each sample,
so a linear twin is *exactly* a discrete LTI system (:meth:`GalvoTwin.linear_ss`).
Friction is integrated inside each sample on a grid of ``friction_substeps`` sub-steps
by the twin's own per-sample integrator (:meth:`GalvoTwin.stepper`), which the loop
engine of :mod:`ddff.loop` drives through the :class:`ddff.closedloop.SampledPlant`
protocol; see ``docs/twin.md`` for the scheme and for why each default was chosen.

:func:`relative_deviations` compares any two parameter sets (a twin's, a model's, an
identified model's) parameter by parameter.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from ._checks import (
    ROUNDOFF,
    as_frequencies,
    at_most,
    checked_api,
    finite_float,
    integer,
    nonnegative_float,
    optional_positive,
    positive_float,
    side,
)
from ._compat import warn_renamed
from ._lazy import signal
from ._twin_step import (
    MAX_LAG_HZ,
    MAX_SENSOR,
    SampledTwin,
    TwinBatchStepper,
    TwinStepper,
    check_step,
    delay_line_ss,
    quantize,
    sample_twin,
    two_output_control,
)
from .errors import DDFFInputError
from .paper import SAMPLE_TIME_S, TABLE2_MODES, TABLE2_PLANT
from .plant import ModalPlant, Mode, check_dt
from .systems import DiscreteTF

__all__ = [
    "TWIN_MODES",
    "TWIN_MIRROR_COEFFICIENTS",
    "MAX_FRICTION_SUBSTEPS",
    "TwinParams",
    "GalvoTwin",
    "TwinStepper",
    "Output",
    "relative_deviations",
    "twin_deviations",
    "measurement_noise",
    "quantize",
]

#: Twin modes against Table II (freq, damping, motor coefficient): mode 1 +1.0 %,
#: +30 %, -5 %; mode 2 -1.5 %, +20 %, -3 %. Why: docs/twin.md.
TWIN_MODES: tuple[Mode, ...] = (
    Mode(TABLE2_MODES[0][0] * 1.010, TABLE2_MODES[0][1] * 1.30, TABLE2_MODES[0][2] * 0.95),
    Mode(TABLE2_MODES[1][0] * 0.985, TABLE2_MODES[1][1] * 1.20, TABLE2_MODES[1][2] * 0.97),
)
#: Mirror (PSD) mode coefficients: the first torsional mode in anti-phase (-0.5), the
#: second mode in phase (+0.5). Why: docs/twin.md.
TWIN_MIRROR_COEFFICIENTS: tuple[float, ...] = (-0.5, 0.5)

#: Most friction sub-steps per sample a twin may have (the sub-step matrices grow with
#: the square of the number).
MAX_FRICTION_SUBSTEPS = 100

#: Bounds of the twin's physical parameters, none of which a real machine comes near.
#: They keep the twin's continuous matrices within what the matrix exponential samples
#: at any dt of 1 ns to 10 s (checked with every bound at its extreme at once); beyond
#: them the sampling overflows ("e^(A dt) overflows") or a run prints infinities.
#: The rates ``|K_sa| / J`` (rad/s^2 per V), ``coulomb_friction_nm / J`` (rad/s^2) and
#: ``viscous_friction_nms_per_rad / J`` (1/s): at most 1e20. A galvo's ``K_sa / J`` is 2e3,
#: a MEMS mirror's about 1e12; a viscous time constant ``J / b`` of 1e-20 s is none.
MAX_RATE = 1e20
#: ``|k|`` of a mode at either output (motor ``modes[i].coefficient``, mirror
#: ``mirror_coefficients[i]``; relative to the rigid body, the paper's are 0.4 and -1.54):
#: 1e12, a mode 240 dB above the rigid body. The outputs ``theta + sum k_i q_i`` of a larger
#: one lose the rigid body to rounding, and 1e300 overflows them.
MAX_TWIN_COEFFICIENT = 1e12
#: Amplifier (current-loop) bandwidth, Hz: 1 GHz, beyond any amplifier; a wider one is no lag.
MAX_AMP_BANDWIDTH_HZ = MAX_LAG_HZ

#: The twin's two outputs: the motor encoder and the mirror (PSD).
Output = Literal["y_mot", "y_mir"]
_OUTPUT_ROWS = {"y_mot": 0, "y_mir": 1}




def _as_tuple(name: str, value: object) -> tuple[Any, ...]:
    """``tuple(value)`` for a sequence (not a string), else a DDFFInputError naming ``name``."""
    if isinstance(value, (str, bytes)):
        raise DDFFInputError(f"{name} must be a sequence, got {type(value).__name__} {value!r}")
    try:
        return tuple(value)  # type: ignore[arg-type]
    except TypeError as exc:
        raise DDFFInputError(f"{name} must be a sequence, got {type(value).__name__}") from exc


@dataclass(frozen=True)
class TwinParams:
    """Physical parameters of the galvano-scanner twin; each effect has its own field.

    Defaults and the reason for each are tabulated in ``docs/twin.md``. A field set to
    0 (or ``None`` where allowed) switches its effect off; :meth:`linear` switches off
    every nonlinear effect (and the noise) at once.

    Parameters
    ----------
    ksa_nm_per_v : float
        Torque constant of amplifier and motor, N m per V of command. Default 2.97e-3
        (Table II's 3.00e-3, -1 %).
    inertia_kgm2 : float
        Rotor + mirror inertia J in kg m^2. Default 1.6362e-6 (Table II +1 %): the
        overall gain ``K_sa / J`` is 2.0 % below the model.
    modes : tuple of Mode
        Vibration modes of eq. (1) with their *motor* (encoder) coefficients. Any
        number; default :data:`TWIN_MODES`: frequencies +1.0 % / -1.5 % (drift and fit
        error), dampings +30 % / +20 % (the worst-identified parameter), coefficients
        -5 % / -3 % (fitted residues).
    mirror_coefficients : tuple of float
        Mode coefficients of the mirror output, one per mode (the rigid body has
        coefficient 1 at both outputs). Default :data:`TWIN_MIRROR_COEFFICIENTS`,
        ``(-0.5, 0.5)``: first torsional mode in anti-phase at the mirror, sized so its
        residual ringing stays at 1-2 urad.
    dead_time_s : float
        Continuous dead time between the DSP's command and the amplifier (computation
        and DAC latency), seconds. Together with the zero-order hold's half sample and
        the amplifier lag it forms the twin's equivalent delay (see ``docs/twin.md``).
        Default 19e-6: one sample of computation, 1 us shorter than a full period, so
        dead time + ZOH = 29.0 us against the model's L = 29.49 us.
    amp_bandwidth_hz : float or None
        -3 dB bandwidth of the unmodelled first-order current-loop lag
        ``1 / (1 + s / w_a)``, Hz; ``None`` switches it off. Default 14e3 (adds
        ``1 / w_a`` = 11.4 us of low-frequency delay).
    coulomb_friction_nm : float
        Coulomb friction level (also the break-away / stiction level), N m. 0 is off.
        Default 5e-5 (17 mV of command, 0.16 % of the peak torque of a C1 move; it
        moves ``y_mot`` by 2-2.5 urad inside the evaluation window).
    viscous_friction_nms_per_rad : float
        Viscous friction coefficient, N m s/rad (linear; kept by :meth:`linear`).
        Default 2e-6 (20 % of the Coulomb level at the 5.6 rad/s peak of a C3 move).
    encoder_resolution_rad : float
        Quantization step of the encoder, rad; 0 is off. Default ``2 pi / 2**24``
        (0.375 urad, a 24-bit interpolated encoder).
    encoder_noise_rms_rad : float
        RMS of white measurement noise added before quantization (it dithers the
        quantizer), rad. Default 0.1e-6, small against the 13.2 urad band.
    mirror_noise_rms_rad : float
        RMS of white noise on the mirror (PSD) measurement, rad. Default 0.1e-6.
    u_limit_v : float or None
        Symmetric command saturation ``|u| <= u_limit_v`` in V; ``None`` (default) is off
        so that the mismatch stays linear (peak commands are 7.5-11.5 V for C1-C3).
    friction_substeps : int
        Sub-steps per sample on which friction is resolved (1 to
        :data:`MAX_FRICTION_SUBSTEPS`). Default 8 (2.5 us).

    Raises
    ------
    DDFFInputError
        For any invalid field (the message names it), including one beyond the bounds
        no real machine needs (:data:`MAX_RATE`: ``|K_sa| / J``, Coulomb and viscous
        friction over ``J`` at most 1e20; :data:`MAX_AMP_BANDWIDTH_HZ` 1 GHz;
        :data:`MAX_SENSOR` 1e3; mode and mirror coefficients :data:`MAX_TWIN_COEFFICIENT`
        1e12), and for an unknown or repeated argument (``TwinParams(**overrides)`` with a
        misspelt key).

    Examples
    --------
    >>> from ddff.twin import TwinParams
    >>> p = TwinParams()
    >>> round(p.gain / ModalPlant().gain - 1.0, 4)
    -0.0198
    >>> p.linear().coulomb_friction_nm, p.linear().encoder_resolution_rad
    (0.0, 0.0)
    """

    ksa_nm_per_v: float = TABLE2_PLANT["ksa_nm_per_v"] * 0.99
    inertia_kgm2: float = TABLE2_PLANT["inertia_kgm2"] * 1.01
    modes: tuple[Mode, ...] = field(default=TWIN_MODES)
    mirror_coefficients: tuple[float, ...] = field(default=TWIN_MIRROR_COEFFICIENTS)
    dead_time_s: float = 19e-6
    amp_bandwidth_hz: float | None = 14e3
    coulomb_friction_nm: float = 5e-5
    viscous_friction_nms_per_rad: float = 2e-6
    encoder_resolution_rad: float = 2.0 * math.pi / 2**24
    encoder_noise_rms_rad: float = 0.1e-6
    mirror_noise_rms_rad: float = 0.1e-6
    u_limit_v: float | None = None
    friction_substeps: int = 8

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "ksa_nm_per_v", finite_float("ksa_nm_per_v", self.ksa_nm_per_v))
        if self.ksa_nm_per_v == 0.0:
            raise DDFFInputError("ksa_nm_per_v must be nonzero, got 0.0")
        s(self, "inertia_kgm2", positive_float("inertia_kgm2", self.inertia_kgm2))
        modes = _as_tuple("modes", self.modes)
        for i, m in enumerate(modes):
            if not isinstance(m, Mode):
                raise DDFFInputError(f"modes[{i}] must be a ddff.Mode, got {type(m).__name__}")
        s(self, "modes", modes)
        for i, m in enumerate(modes):
            at_most(f"modes[{i}].coefficient", m.coefficient, MAX_TWIN_COEFFICIENT)
        mir = tuple(
            at_most(f"mirror_coefficients[{i}]", finite_float(f"mirror_coefficients[{i}]", c), MAX_TWIN_COEFFICIENT)
            for i, c in enumerate(_as_tuple("mirror_coefficients", self.mirror_coefficients))
        )
        if len(mir) != len(modes):
            raise DDFFInputError(f"mirror_coefficients must have one value per mode ({len(modes)}), got {len(mir)}")
        s(self, "mirror_coefficients", mir)
        s(self, "dead_time_s", nonnegative_float("dead_time_s", self.dead_time_s))
        amp = optional_positive("amp_bandwidth_hz", self.amp_bandwidth_hz)
        s(self, "amp_bandwidth_hz", None if amp is None else at_most("amp_bandwidth_hz", amp, MAX_AMP_BANDWIDTH_HZ))
        for name in ("coulomb_friction_nm", "viscous_friction_nms_per_rad"):
            s(self, name, nonnegative_float(name, getattr(self, name)))
        for name, unit in (
            ("ksa_nm_per_v", "rad/s^2 per V"),
            ("coulomb_friction_nm", "rad/s^2"),
            ("viscous_friction_nms_per_rad", "1/s"),
        ):
            value = getattr(self, name)
            with np.errstate(over="ignore"):
                rate = abs(value) / self.inertia_kgm2
            if not rate <= MAX_RATE:
                raise DDFFInputError(
                    f"{name} = {value!r} over inertia_kgm2 = {self.inertia_kgm2!r} is {rate:.3g} {unit}, "
                    f"beyond {MAX_RATE:g}: no machine comes near (a MEMS mirror's K_sa / J is about 1e12); check "
                    "the units"
                )
        for name in ("encoder_resolution_rad", "encoder_noise_rms_rad", "mirror_noise_rms_rad"):
            s(self, name, at_most(name, nonnegative_float(name, getattr(self, name)), MAX_SENSOR))
        check_step("encoder_resolution_rad", self.encoder_resolution_rad)
        s(self, "u_limit_v", optional_positive("u_limit_v", self.u_limit_v))
        s(self, "friction_substeps", integer("friction_substeps", self.friction_substeps, minimum=1))
        if self.friction_substeps > MAX_FRICTION_SUBSTEPS:
            raise DDFFInputError(
                f"friction_substeps must be at most {MAX_FRICTION_SUBSTEPS}, got {self.friction_substeps}"
            )

    @property
    def gain(self) -> float:
        """``K_sa / J`` in rad/s^2 per V."""
        return self.ksa_nm_per_v / self.inertia_kgm2

    @property
    def is_linear(self) -> bool:
        """True without Coulomb friction, quantization and saturation (noise allowed)."""
        return self.coulomb_friction_nm == 0.0 and self.encoder_resolution_rad == 0.0 and self.u_limit_v is None

    @property
    def has_noise(self) -> bool:
        """True when either measurement has noise."""
        return self.encoder_noise_rms_rad > 0.0 or self.mirror_noise_rms_rad > 0.0

    def linear(self, *, noise: bool = False) -> TwinParams:
        """A copy with Coulomb friction, quantization and saturation off.

        Viscous friction, the amplifier lag and the dead time are linear and stay.

        Parameters
        ----------
        noise : bool
            Keep the measurement noise. ``False`` (default) removes it too, which makes
            the twin a deterministic discrete LTI system (:meth:`GalvoTwin.linear_ss`).

        Returns
        -------
        TwinParams
        """
        out = replace(self, coulomb_friction_nm=0.0, encoder_resolution_rad=0.0, u_limit_v=None)
        if not noise:
            out = replace(out, encoder_noise_rms_rad=0.0, mirror_noise_rms_rad=0.0)
        return out

    @classmethod
    def from_model(
        cls, plant: ModalPlant, dt: float, *, mirror_coefficients: tuple[float, ...] | None = None
    ) -> TwinParams:
        """A twin without mismatch: ``plant``'s parameters, no lag, no nonlinearity, no noise.

        The ZOH contributes half a sample of delay, so the twin's dead time is
        ``plant.dead_time_s - dt / 2`` (which must be >= 0).

        Parameters
        ----------
        plant : ModalPlant
            The model whose parameters the twin takes.
        dt : float
            Sample time in seconds the twin will be sampled at.
        mirror_coefficients : tuple of float, optional
            Mirror mode coefficients, one per mode. Default
            :data:`TWIN_MIRROR_COEFFICIENTS` for two modes, else -1 for every mode.

        Returns
        -------
        TwinParams

        Raises
        ------
        DDFFInputError
            If ``plant`` is not a ModalPlant or its dead time is shorter than ``dt / 2``.
        """
        if not isinstance(plant, ModalPlant):
            raise DDFFInputError(f"plant must be a ddff.ModalPlant, got {type(plant).__name__}")
        dt = positive_float("dt", dt)
        dead = plant.dead_time_s - dt / 2.0
        # a difference of two times: good to ROUNDOFF of them; a dead time of dt/2 to round-off
        # (an identified or computed one) is the ZOH's delay alone, the transport delay 0
        if side(dead, 0.0, ROUNDOFF * max(plant.dead_time_s, dt / 2.0)) < 0:
            raise DDFFInputError(
                f"plant.dead_time_s must be >= dt/2 = {dt / 2!r} s (the ZOH's own delay), got {plant.dead_time_s!r}"
            )
        dead = max(dead, 0.0)
        mir = mirror_coefficients
        if mir is None:
            mir = TWIN_MIRROR_COEFFICIENTS if len(plant.modes) == 2 else tuple(-1.0 for _ in plant.modes)
        return cls(
            ksa_nm_per_v=plant.ksa_nm_per_v,
            inertia_kgm2=plant.inertia_kgm2,
            modes=plant.modes,
            mirror_coefficients=_as_tuple("mirror_coefficients", mir),
            dead_time_s=dead,
            amp_bandwidth_hz=None,
            coulomb_friction_nm=0.0,
            viscous_friction_nms_per_rad=0.0,
            encoder_resolution_rad=0.0,
            encoder_noise_rms_rad=0.0,
            mirror_noise_rms_rad=0.0,
        )

    def equivalent_delay_s(self, dt: float) -> float:
        """Low-frequency equivalent delay: dead time + ``dt/2`` (ZOH) + ``1/w_a`` (lag).

        Parameters
        ----------
        dt : float
            Sample time in seconds (the ZOH's half sample depends on it).

        Returns
        -------
        float
            Seconds.
        """
        lag = 0.0 if self.amp_bandwidth_hz is None else 1.0 / (2.0 * math.pi * self.amp_bandwidth_hz)
        return self.dead_time_s + positive_float("dt", dt) / 2.0 + lag


# --------------------------------------------------------------------------- deviations
def _ratio_minus_one(actual: float, reference: float) -> float:
    """``actual / reference - 1``; for a zero reference 0.0 (both zero) or a signed inf."""
    if reference == 0.0:
        return 0.0 if actual == 0.0 else math.copysign(math.inf, actual)
    return actual / reference - 1.0


def _equivalent_delay(params: ModalPlant | TwinParams, dt: float | None) -> float | None:
    if isinstance(params, ModalPlant):
        return params.dead_time_s
    return None if dt is None else params.equivalent_delay_s(dt)


def relative_deviations(
    actual: ModalPlant | TwinParams, reference: ModalPlant | TwinParams, *, dt: float | None = None
) -> dict[str, float]:
    """Relative deviation ``actual / reference - 1`` of every parameter eq. (1) has.

    The one comparison of parameter sets in ddff: a twin against the design model, an
    identified model against the twin or the model it should recover, two models
    against each other.

    Parameters
    ----------
    actual : ModalPlant or TwinParams
        The parameters to compare.
    reference : ModalPlant or TwinParams
        What they are compared with; it must have as many modes as ``actual``.
    dt : float, optional
        Sample time in seconds. The equivalent delay of a :class:`TwinParams` (dead time
        + half a sample of ZOH + the amplifier lag, :meth:`TwinParams.equivalent_delay_s`)
        depends on it; that of a :class:`ModalPlant` is its ``dead_time_s`` (eq. (1)'s L
        stands for the whole loop latency). Without ``dt``, the ``"equivalent_delay_s"``
        entry is left out whenever either argument is a TwinParams.

    Returns
    -------
    dict of str to float
        ``"ksa_nm_per_v"``, ``"inertia_kgm2"``, ``"gain"`` (``K_sa / J``), per mode ``i``
        (1-based, in the given order) ``"mode{i}.freq_hz"``, ``"mode{i}.damping"``,
        ``"mode{i}.coefficient"`` (the motor coefficient), and
        ``"equivalent_delay_s"``. A zero reference value gives 0.0 if the actual value
        is zero too, else an infinity with the sign of the actual value.

    Raises
    ------
    DDFFInputError
        An argument of another type, different numbers of modes, or a bad ``dt``.

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.twin import TwinParams, relative_deviations
    >>> dev = relative_deviations(TwinParams(), ModalPlant(), dt=20e-6)
    >>> round(dev["gain"], 4), round(dev["mode1.freq_hz"], 4), round(dev["equivalent_delay_s"], 3)
    (-0.0198, 0.01, 0.369)
    """
    for name, value in (("actual", actual), ("reference", reference)):
        if not isinstance(value, (ModalPlant, TwinParams)):
            raise DDFFInputError(
                f"{name} must be a ddff.ModalPlant or a ddff.twin.TwinParams, got {type(value).__name__}"
            )
    if dt is not None:
        dt = positive_float("dt", dt)
    if len(actual.modes) != len(reference.modes):
        raise DDFFInputError(
            f"actual has {len(actual.modes)} modes but reference has {len(reference.modes)}; cannot compare"
        )
    out = {
        "ksa_nm_per_v": _ratio_minus_one(actual.ksa_nm_per_v, reference.ksa_nm_per_v),
        "inertia_kgm2": _ratio_minus_one(actual.inertia_kgm2, reference.inertia_kgm2),
        "gain": _ratio_minus_one(actual.gain, reference.gain),
    }
    for i, (ma, mr) in enumerate(zip(actual.modes, reference.modes, strict=True), start=1):
        out[f"mode{i}.freq_hz"] = _ratio_minus_one(ma.freq_hz, mr.freq_hz)
        out[f"mode{i}.damping"] = _ratio_minus_one(ma.damping, mr.damping)
        out[f"mode{i}.coefficient"] = _ratio_minus_one(ma.coefficient, mr.coefficient)
    la, lr = _equivalent_delay(actual, dt), _equivalent_delay(reference, dt)
    if la is not None and lr is not None:
        out["equivalent_delay_s"] = _ratio_minus_one(la, lr)
    return out


def twin_deviations(
    params: TwinParams, design: ModalPlant | None = None, *, dt: float | None = None
) -> dict[str, float]:
    """Deprecated: :func:`relative_deviations` of the twin against the design model (removed in ddff 0.3).

    ``relative_deviations(params, design, dt=dt)``; ``design`` defaults to
    ``ModalPlant()`` (Table II) and ``dt`` to :data:`ddff.paper.SAMPLE_TIME_S` (ddff 0.1
    always used 20 us, whatever the twin's sample time).

    Parameters
    ----------
    params : TwinParams
        The twin's parameters.
    design : ModalPlant, optional
        The design model (default ``ModalPlant()``).
    dt : float, optional
        Sample time in seconds of the twin's equivalent delay (default 20 us).

    Returns
    -------
    dict of str to float
        ``name -> (twin / design - 1)``, e.g. ``"mode1.freq_hz": 0.01``, including
        ``"equivalent_delay_s"`` (the twin's at ``dt`` against the model's ``L``).
    """
    warn_renamed(
        "ddff.twin.twin_deviations(params, design)",
        "ddff.twin.relative_deviations(params, design, dt=dt)",
        stacklevel=4,  # warn_renamed, this function, its argument check (checked_api), the caller
    )
    if not isinstance(params, TwinParams):
        raise DDFFInputError(f"params must be a ddff.twin.TwinParams, got {type(params).__name__}")
    design = ModalPlant() if design is None else design
    if not isinstance(design, ModalPlant):
        raise DDFFInputError(f"design must be a ddff.ModalPlant or None, got {type(design).__name__}")
    return relative_deviations(params, design, dt=SAMPLE_TIME_S if dt is None else dt)


# --------------------------------------------------------------------------- the twin
def _output_row(output: object) -> int:
    row = _OUTPUT_ROWS.get(output) if isinstance(output, str) else None
    if row is None:
        raise DDFFInputError(f"output must be 'y_mot' or 'y_mir', got {output!r}")
    return row


@functools.lru_cache(maxsize=64)
def _sample_cached(core: TwinParams, dt: float) -> SampledTwin:
    return sample_twin(core, dt)


@dataclass(frozen=True, eq=False)
class GalvoTwin:
    """The sampled twin: exact ZOH + fractional dead time + friction sub-steps.

    A :class:`ddff.closedloop.SampledPlant`: :func:`ddff.loop.simulate_loop`,
    :func:`ddff.margins.loop_margins` and :func:`ddff.closedloop.closed_loop_poles`
    take it as their plant.

    Parameters
    ----------
    params : TwinParams
        Physical parameters (default :class:`TwinParams`).
    dt : float
        Sample time ``T_s`` of the DSP in seconds (default 20e-6).

    Raises
    ------
    DDFFInputError
        ``params`` not a TwinParams, a bad ``dt``, a dead time longer than 1000
        samples, or an unknown argument.

    Notes
    -----
    With the dead time ``L_d = (m + f) T_s`` the command held over sample ``k`` reaches
    the amplifier over ``[k + m + f, k + m + 1 + f) T_s``; inside sample ``k`` the input
    is therefore ``u[k-m-1]`` on ``[0, f T_s)`` and ``u[k-m]`` on ``[f T_s, T_s)``, and

    ``x[k+1] = Phi x[k] + Gamma_a u[k-m-1] + Gamma_b u[k-m] + Gamma_f f``

    with ``Phi = e^{A T_s}``, ``Gamma_b = int_0^{(1-f)T_s} e^{As} ds B`` and
    ``Gamma_a = e^{A(1-f)T_s} int_0^{f T_s} e^{As} ds B``; this is exact, not an
    approximation of the delay. ``y[k] = C x[k]`` is measured at the sample instant,
    before ``u[k]`` acts.

    Examples
    --------
    >>> from ddff.twin import GalvoTwin, TwinParams
    >>> twin = GalvoTwin(TwinParams().linear())
    >>> a, b, c, d = twin.linear_ss()
    >>> a.shape, c.shape            # 7 continuous states + 1 delayed command
    ((8, 8), (2, 8))
    """

    params: TwinParams = field(default_factory=TwinParams)
    dt: float = SAMPLE_TIME_S

    def __post_init__(self) -> None:
        if not isinstance(self.params, TwinParams):
            raise DDFFInputError(f"params must be a TwinParams, got {type(self.params).__name__}")
        dt = check_dt(self.dt)
        object.__setattr__(self, "dt", dt)
        # the saturation and the noise are not in the matrices: twins that differ only in
        # those share them (a sweep's validation twin is its draw's twin with u_limit_v)
        core = replace(self.params, u_limit_v=None, encoder_noise_rms_rad=0.0, mirror_noise_rms_rad=0.0)
        sampled = _sample_cached(core, dt)
        if self.params.u_limit_v is not None:
            sampled = replace(sampled, u_limit_v=self.params.u_limit_v)
        object.__setattr__(self, "_sampled", sampled)

    # ------------------------------------------------------------------ structure
    @property
    def sampled(self) -> SampledTwin:
        """The exact sampled matrices (read-only), computed once at construction."""
        return self._sampled  # type: ignore[attr-defined, no-any-return]

    @property
    def delay(self) -> tuple[int, float]:
        """``(m, f)``: the dead time is ``(m + f) dt``."""
        return self.sampled.delay

    @property
    def is_linear(self) -> bool:
        """True when the twin is a discrete LTI system plus noise (:attr:`TwinParams.is_linear`)."""
        return self.params.is_linear

    # ------------------------------------------------------------------ linear part
    def linear_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact discrete state space ``(A, B, C, D)`` of the linear part, u -> [y_mot, y_mir].

        The state is the twin's continuous state at the sample instant followed by the
        ``m + 1`` past commands ``u[k-1], ..., u[k-m-1]`` (delay line). Coulomb
        friction, quantization, saturation and noise are not part of it.

        Returns
        -------
        (A, B, C, D) : tuple of ndarray
            Shapes (n + m + 1, n + m + 1), (n + m + 1, 1), (2, n + m + 1), (2, 1).
        """
        mm = self.sampled
        return delay_line_ss(mm.phi, mm.gamma_old, mm.gamma_new, mm.delay[0], np.vstack([mm.c_mot, mm.c_mir]))

    def to_control(self) -> Any:
        """:meth:`linear_ss` as a :class:`control.StateSpace` (outputs y_mot, y_mir).

        Returns
        -------
        control.StateSpace
        """
        return two_output_control(self.linear_ss(), self.dt)

    def tf(self, output: Output = "y_mot") -> DiscreteTF:
        """Linear part ``u -> output`` as a :class:`DiscreteTF` (for FRFs and plots).

        Obtained from :meth:`linear_ss` by ``ss2tf``: the rigid-body poles sit at
        ``z = 1`` only to rounding, so simulate with the twin itself, not with this.

        Parameters
        ----------
        output : {"y_mot", "y_mir"}
            The motor (encoder) or the mirror (PSD) output.

        Returns
        -------
        DiscreteTF
        """
        row = _output_row(output)
        a, b, c, d = self.linear_ss()
        num, den = signal.ss2tf(a, b, c[row : row + 1], d[row : row + 1])
        num = np.asarray(num[0], dtype=float)
        # positive powers of z of equal degree -> coefficients of z^-k directly
        return DiscreteTF(num, den, self.dt)

    def freqresp(self, freq_hz: object, *, output: Output = "y_mot", discrete: bool = True) -> np.ndarray:
        """Frequency response ``u -> output`` in rad/V at ``freq_hz``.

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz (finite). At 0 Hz (and, sampled, at multiples of the
            sample rate) the rigid body's response is infinite.
        output : {"y_mot", "y_mir"}
            The motor (encoder) or the mirror (PSD) output.
        discrete : bool
            ``True`` (default): the sampled system the DSP sees (ZOH, exact delay), from
            :meth:`linear_ss`. ``False``: the continuous ``C (sI - A)^-1 B e^{-s L_d}``
            with amplifier lag and viscous friction but without the ZOH.

        Returns
        -------
        ndarray of complex
            Same shape as ``freq_hz``.
        """
        row = _output_row(output)
        f = as_frequencies("freq_hz", freq_hz)
        fl = np.atleast_1d(f).ravel()
        if discrete:
            a, b, c, _ = self.linear_ss()
            lam = np.exp(2j * np.pi * fl * self.dt)
        else:
            mm = self.sampled
            a, b, c = mm.a_cont, mm.bu_cont[:, None], np.vstack([mm.c_mot, mm.c_mir])
            lam = 2j * np.pi * fl
        eye = np.eye(a.shape[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.array([_response(c[row], lk * eye - a, b[:, 0]) if lk != 0 else np.inf for lk in lam], complex)
        if not discrete:
            finite = np.isfinite(h)  # the delay does not change an infinite response
            h[finite] = h[finite] * np.exp(-lam[finite] * self.params.dead_time_s)
        return h.reshape(f.shape)

    # ------------------------------------------------------------------ simulation
    def measurement_noise(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """White encoder and mirror noise for ``n`` samples (:func:`measurement_noise`).

        Parameters
        ----------
        n : int
            Number of samples (>= 0).
        rng : numpy.random.Generator
            Source of the noise.

        Returns
        -------
        (ndarray, ndarray)
            Noise on ``y_mot`` (before quantization) and on ``y_mir``, rad.
        """
        return measurement_noise(self.params, n, rng)

    def stepper(self) -> TwinStepper:
        """A fresh per-sample integrator at rest (friction, saturation, encoder).

        Returns
        -------
        TwinStepper
        """
        return TwinStepper(self.sampled)

    @property
    def batch_key(self) -> tuple[str, int]:
        """Twins with equal keys can share a :meth:`batch_stepper` (same number of states)."""
        return ("galvo", self.sampled.n_states)

    @staticmethod
    def batch_stepper(twins: Sequence[GalvoTwin]) -> TwinBatchStepper:
        """One integrator of several twins at rest, each advanced exactly as by :meth:`stepper`.

        Parameters
        ----------
        twins : sequence of GalvoTwin
            Equal :attr:`batch_key`; any parameters otherwise.

        Returns
        -------
        TwinBatchStepper
            Used by :func:`ddff.loop.simulate_loops`.
        """
        items = _as_tuple("twins", twins)
        for i, t in enumerate(items):
            if not isinstance(t, GalvoTwin):
                raise DDFFInputError(f"twins[{i}] must be a GalvoTwin, got {type(t).__name__}")
        return TwinBatchStepper([t.sampled for t in items])

    # ------------------------------------------------------------------ deprecated
    def linear_motor(self) -> DiscreteTF:
        """Deprecated alias of ``tf(output="y_mot")`` (removed in ddff 0.3)."""
        warn_renamed("GalvoTwin.linear_motor()", "GalvoTwin.tf(output='y_mot')")
        return self.tf("y_mot")

    def linear_mirror(self) -> DiscreteTF:
        """Deprecated alias of ``tf(output="y_mir")`` (removed in ddff 0.3)."""
        warn_renamed("GalvoTwin.linear_mirror()", "GalvoTwin.tf(output='y_mir')")
        return self.tf("y_mir")

    def freqresp_motor(self, freq_hz: object, *, discrete: bool = True) -> np.ndarray:
        """Deprecated alias of ``freqresp(freq_hz, output="y_mot")`` (removed in ddff 0.3).

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz.
        discrete : bool
            Sampled (default) or continuous response; see :meth:`freqresp`.
        """
        warn_renamed("GalvoTwin.freqresp_motor()", "GalvoTwin.freqresp(freq_hz, output='y_mot')")
        return self.freqresp(freq_hz, output="y_mot", discrete=discrete)

    def freqresp_mirror(self, freq_hz: object, *, discrete: bool = True) -> np.ndarray:
        """Deprecated alias of ``freqresp(freq_hz, output="y_mir")`` (removed in ddff 0.3).

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz.
        discrete : bool
            Sampled (default) or continuous response; see :meth:`freqresp`.
        """
        warn_renamed("GalvoTwin.freqresp_mirror()", "GalvoTwin.freqresp(freq_hz, output='y_mir')")
        return self.freqresp(freq_hz, output="y_mir", discrete=discrete)


def _response(c_row: np.ndarray, m: np.ndarray, b: np.ndarray) -> complex:
    """``c_row m^-1 b``; infinite where ``m`` is exactly singular (a pole on the axis)."""
    try:
        return complex(c_row @ np.linalg.solve(m, b))
    except np.linalg.LinAlgError:
        return complex(math.inf, 0.0)


def measurement_noise(params: TwinParams, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """White encoder and mirror noise for ``n`` samples (zeros where switched off).

    Parameters
    ----------
    params : TwinParams
        Its ``encoder_noise_rms_rad`` and ``mirror_noise_rms_rad`` set the RMS.
    n : int
        Number of samples (>= 0).
    rng : numpy.random.Generator
        Source of the noise: the encoder noise is drawn first, then the mirror noise.

    Returns
    -------
    (ndarray, ndarray)
        Noise on ``y_mot`` and on ``y_mir``, rad, shape (n,) each.
    """
    if not isinstance(params, TwinParams):
        raise DDFFInputError(f"params must be a TwinParams, got {type(params).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise DDFFInputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n = integer("n", n, minimum=0)
    nmot = rng.standard_normal(n) * params.encoder_noise_rms_rad if params.encoder_noise_rms_rad else np.zeros(n)
    nmir = rng.standard_normal(n) * params.mirror_noise_rms_rad if params.mirror_noise_rms_rad else np.zeros(n)
    return nmot, nmir


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
