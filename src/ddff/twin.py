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
:class:`GalvoTwin` turns the parameters into exact sampled matrices: the linear part is
integrated with matrix exponentials over the sub-intervals that the fractional delay
cuts out of each sample, so a linear twin is *exactly* a discrete LTI system
(:meth:`GalvoTwin.linear_ss`). Friction is integrated inside each sample on a grid of
``friction_substeps`` sub-steps by the per-sample engine of :mod:`ddff.loop`, from the
matrices built here; see ``docs/twin.md`` for the scheme and for why each default was
chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg

from ._checks import finite_float, integer, nonnegative_float, positive_float
from .errors import DDFFInputError
from .plant import ModalPlant, Mode
from .systems import DiscreteTF

__all__ = [
    "TWIN_MODES",
    "TWIN_MIRROR_COEFFICIENTS",
    "TwinParams",
    "GalvoTwin",
    "twin_deviations",
]

#: Twin modes against Table II (freq, damping, motor coefficient): mode 1 +1.0 %,
#: +30 %, -5 %; mode 2 -1.5 %, +20 %, -3 %. Why: docs/twin.md.
TWIN_MODES: tuple[Mode, ...] = (
    Mode(2925.0 * 1.010, 6.77e-3 * 1.30, 0.40 * 0.95),
    Mode(6053.0 * 0.985, 8.23e-3 * 1.20, -1.54 * 0.97),
)
#: Mirror (PSD) mode coefficients: the first torsional mode in anti-phase (-0.5), the
#: second mode in phase (+0.5). Why: docs/twin.md.
TWIN_MIRROR_COEFFICIENTS: tuple[float, ...] = (-0.5, 0.5)


def _optional_positive(name: str, value: object) -> float | None:
    if value is None:
        return None
    return positive_float(name, value)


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
        Sub-steps per sample on which friction is resolved (>= 1). Default 8 (2.5 us).

    Examples
    --------
    >>> from ddff.twin import TwinParams
    >>> p = TwinParams()
    >>> round(p.gain / ModalPlant().gain - 1.0, 4)
    -0.0198
    >>> p.linear().coulomb_friction_nm, p.linear().encoder_resolution_rad
    (0.0, 0.0)
    """

    ksa_nm_per_v: float = 3.00e-3 * 0.99
    inertia_kgm2: float = 1.62e-6 * 1.01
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
        modes = tuple(self.modes)
        for i, m in enumerate(modes):
            if not isinstance(m, Mode):
                raise DDFFInputError(f"modes[{i}] must be a ddff.Mode, got {type(m).__name__}")
        s(self, "modes", modes)
        mir = tuple(finite_float(f"mirror_coefficients[{i}]", c) for i, c in enumerate(self.mirror_coefficients))
        if len(mir) != len(modes):
            raise DDFFInputError(f"mirror_coefficients must have one value per mode ({len(modes)}), got {len(mir)}")
        s(self, "mirror_coefficients", mir)
        s(self, "dead_time_s", nonnegative_float("dead_time_s", self.dead_time_s))
        s(self, "amp_bandwidth_hz", _optional_positive("amp_bandwidth_hz", self.amp_bandwidth_hz))
        s(self, "coulomb_friction_nm", nonnegative_float("coulomb_friction_nm", self.coulomb_friction_nm))
        s(
            self,
            "viscous_friction_nms_per_rad",
            nonnegative_float("viscous_friction_nms_per_rad", self.viscous_friction_nms_per_rad),
        )
        for name in ("encoder_resolution_rad", "encoder_noise_rms_rad", "mirror_noise_rms_rad"):
            s(self, name, nonnegative_float(name, getattr(self, name)))
        s(self, "u_limit_v", _optional_positive("u_limit_v", self.u_limit_v))
        s(self, "friction_substeps", integer("friction_substeps", self.friction_substeps, minimum=1))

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
        ``noise=False`` (default) also removes the measurement noise, which makes the
        twin a deterministic discrete LTI system (:meth:`GalvoTwin.linear_ss`).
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
        """
        if not isinstance(plant, ModalPlant):
            raise DDFFInputError(f"plant must be a ddff.ModalPlant, got {type(plant).__name__}")
        dt = positive_float("dt", dt)
        dead = plant.dead_time_s - dt / 2.0
        if dead < 0.0:
            raise DDFFInputError(
                f"plant.dead_time_s must be >= dt/2 = {dt / 2!r} s (the ZOH's own delay), got {plant.dead_time_s!r}"
            )
        mir = mirror_coefficients
        if mir is None:
            mir = TWIN_MIRROR_COEFFICIENTS if len(plant.modes) == 2 else tuple(-1.0 for _ in plant.modes)
        return cls(
            ksa_nm_per_v=plant.ksa_nm_per_v,
            inertia_kgm2=plant.inertia_kgm2,
            modes=plant.modes,
            mirror_coefficients=tuple(mir),
            dead_time_s=dead,
            amp_bandwidth_hz=None,
            coulomb_friction_nm=0.0,
            viscous_friction_nms_per_rad=0.0,
            encoder_resolution_rad=0.0,
            encoder_noise_rms_rad=0.0,
            mirror_noise_rms_rad=0.0,
        )

    def equivalent_delay_s(self, dt: float) -> float:
        """Low-frequency equivalent delay: dead time + ``dt/2`` (ZOH) + ``1/w_a`` (lag)."""
        lag = 0.0 if self.amp_bandwidth_hz is None else 1.0 / (2.0 * math.pi * self.amp_bandwidth_hz)
        return self.dead_time_s + positive_float("dt", dt) / 2.0 + lag


def twin_deviations(params: TwinParams, design: ModalPlant | None = None) -> dict[str, float]:
    """Relative deviation of each twin parameter from the design model (Table II).

    Returns a dict ``name -> (twin / design - 1)``, e.g. ``"mode1.freq_hz": 0.01``,
    plus ``"equivalent_delay_s"`` against the model's ``L`` at 20 us sampling.
    """
    design = ModalPlant() if design is None else design
    if len(design.modes) != len(params.modes):
        raise DDFFInputError(f"design has {len(design.modes)} modes but params has {len(params.modes)}; cannot compare")
    out = {
        "ksa_nm_per_v": params.ksa_nm_per_v / design.ksa_nm_per_v - 1.0,
        "inertia_kgm2": params.inertia_kgm2 / design.inertia_kgm2 - 1.0,
        "gain": params.gain / design.gain - 1.0,
    }
    for i, (mt, md) in enumerate(zip(params.modes, design.modes, strict=True), start=1):
        out[f"mode{i}.freq_hz"] = mt.freq_hz / md.freq_hz - 1.0
        out[f"mode{i}.damping"] = mt.damping / md.damping - 1.0 if md.damping else math.inf
        out[f"mode{i}.coefficient"] = mt.coefficient / md.coefficient - 1.0 if md.coefficient else math.inf
    if design.dead_time_s > 0:
        out["equivalent_delay_s"] = params.equivalent_delay_s(20e-6) / design.dead_time_s - 1.0
    return out


# --------------------------------------------------------------------------- matrices
def _continuous(p: TwinParams) -> dict[str, Any]:
    """Continuous state space of the twin.

    States ``[theta_0, omega_0, q_1, q_1', ..., q_n, q_n', (i_amp)]``: rigid body, modal
    coordinates driven by ``torque / J``, amplifier current (in V of command). Inputs:
    the (delayed) command ``u`` in V and a friction torque ``f`` in N m.
    """
    nm = len(p.modes)
    amp = p.amp_bandwidth_hz is not None
    n = 2 + 2 * nm + (1 if amp else 0)
    a = np.zeros((n, n))
    bu = np.zeros(n)
    bf = np.zeros(n)
    torque_rows = [1] + [3 + 2 * i for i in range(nm)]  # rows that receive torque / J
    a[0, 1] = 1.0
    for i, m in enumerate(p.modes):
        w = m.omega_rad_s
        a[2 + 2 * i, 3 + 2 * i] = 1.0
        a[3 + 2 * i, 2 + 2 * i] = -(w**2)
        a[3 + 2 * i, 3 + 2 * i] = -2.0 * m.damping * w
    inv_j = 1.0 / p.inertia_kgm2
    for row in torque_rows:
        a[row, 1] -= p.viscous_friction_nms_per_rad * inv_j  # viscous torque -b omega_0
        bf[row] = inv_j
        if amp:
            a[row, n - 1] = p.ksa_nm_per_v * inv_j
        else:
            bu[row] = p.ksa_nm_per_v * inv_j
    if amp:
        wa = 2.0 * math.pi * p.amp_bandwidth_hz
        a[n - 1, n - 1] = -wa
        bu[n - 1] = wa
    # stuck shaft: omega_0 == 0 and zero net torque (friction balances the drive)
    a_stk = a.copy()
    bu_stk = bu.copy()
    a_stk[torque_rows, 1] = 0.0  # no viscous torque at rest
    if amp:
        a_stk[torque_rows, n - 1] = 0.0  # drive torque cancelled by static friction
    a_stk[1, :] = 0.0
    bu_stk[torque_rows] = 0.0
    c_mot = np.zeros(n)
    c_mir = np.zeros(n)
    c_mot[0] = c_mir[0] = 1.0
    for i, m in enumerate(p.modes):
        c_mot[2 + 2 * i] = m.coefficient
        c_mir[2 + 2 * i] = p.mirror_coefficients[i]
    return dict(n=n, a=a, bu=bu, bf=bf, a_stk=a_stk, bu_stk=bu_stk, c_mot=c_mot, c_mir=c_mir, amp=amp)


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``Phi = e^{A h}`` and ``Gamma = int_0^h e^{A s} ds B`` (columns of ``b``)."""
    n = a.shape[0]
    b2 = b.reshape(n, -1)
    m = np.zeros((n + b2.shape[1], n + b2.shape[1]))
    m[:n, :n] = a * h
    m[:n, n:] = b2 * h
    e = scipy.linalg.expm(m)
    return e[:n, :n], e[:n, n:]


def _delay_split(dead_time_s: float, dt: float) -> tuple[int, float]:
    """``dead_time = (m + frac) dt`` with integer ``m`` and ``0 <= frac < 1``."""
    d = dead_time_s / dt
    m = math.floor(d + 1e-12)
    frac = d - m
    if frac < 1e-12:
        frac = 0.0
    return int(m), float(frac)


def _input_columns(a, b, t0: float, t1: float, tb: float) -> tuple[np.ndarray, np.ndarray]:
    """Input columns over ``[t0, t1]`` for the old input before ``tb`` and the new one after."""
    n = a.shape[0]
    if t1 <= tb:
        return _zoh(a, b, t1 - t0)[1][:, 0], np.zeros(n)
    if t0 >= tb:
        return np.zeros(n), _zoh(a, b, t1 - t0)[1][:, 0]
    phi_after, g_after = _zoh(a, b, t1 - tb)
    g_before = _zoh(a, b, tb - t0)[1][:, 0]
    return phi_after @ g_before, g_after[:, 0]


@dataclass(frozen=True, eq=False)
class GalvoTwin:
    """The sampled twin: exact ZOH + fractional dead time + friction sub-steps.

    Parameters
    ----------
    params : TwinParams
        Physical parameters (default :class:`TwinParams`).
    dt : float
        Sample time ``T_s`` of the DSP in seconds (default 20e-6).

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
    dt: float = 20e-6

    def __post_init__(self) -> None:
        if not isinstance(self.params, TwinParams):
            raise DDFFInputError(f"params must be a TwinParams, got {type(self.params).__name__}")
        dt = positive_float("dt", self.dt)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "_sampled", _build(self.params, dt))

    # ------------------------------------------------------------------ linear part
    @property
    def delay(self) -> tuple[int, float]:
        """``(m, f)``: the dead time is ``(m + f) dt``."""
        return self._sampled["delay"]

    def linear_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact discrete state space ``(A, B, C, D)`` of the linear part, u -> [y_mot, y_mir].

        The state is the twin's continuous state at the sample instant followed by the
        ``m + 1`` past commands ``u[k-1], ..., u[k-m-1]`` (delay line). Coulomb
        friction, quantization, saturation and noise are not part of it.
        """
        mm = self._sampled
        n, (m, _) = mm["n"], mm["delay"]
        nd = m + 1
        a = np.zeros((n + nd, n + nd))
        b = np.zeros((n + nd, 1))
        a[:n, :n] = mm["phi_slip"]
        # u[k-m-1] is delay-line entry m (0-based), u[k-m] is entry m-1 or u[k] if m == 0
        a[:n, n + m] += mm["ga_slip"]
        if m == 0:
            b[:n, 0] += mm["gb_slip"]
        else:
            a[:n, n + m - 1] += mm["gb_slip"]
        b[n, 0] = 1.0
        for i in range(1, nd):
            a[n + i, n + i - 1] = 1.0
        c = np.zeros((2, n + nd))
        c[0, :n] = mm["c_mot"]
        c[1, :n] = mm["c_mir"]
        return a, b, c, np.zeros((2, 1))

    def to_control(self) -> Any:
        """:meth:`linear_ss` as a :class:`control.StateSpace` (outputs y_mot, y_mir)."""
        import control

        a, b, c, d = self.linear_ss()
        return control.ss(a, b, c, d, self.dt, inputs=["u"], outputs=["y_mot", "y_mir"])

    def _tf(self, row: int) -> DiscreteTF:
        from scipy import signal

        a, b, c, d = self.linear_ss()
        num, den = signal.ss2tf(a, b, c[row : row + 1], d[row : row + 1])
        num = np.asarray(num[0], dtype=float)
        # positive powers of z of equal degree -> coefficients of z^-k directly
        return DiscreteTF(num, den, self.dt)

    def linear_motor(self) -> DiscreteTF:
        """Linear part ``u -> y_mot`` as a :class:`DiscreteTF` (for FRFs and plots).

        Obtained from :meth:`linear_ss` by ``ss2tf``: the rigid-body poles sit at
        ``z = 1`` only to rounding, so simulate with the twin itself, not with this.
        """
        return self._tf(0)

    def linear_mirror(self) -> DiscreteTF:
        """Linear part ``u -> y_mir`` as a :class:`DiscreteTF` (see :meth:`linear_motor`)."""
        return self._tf(1)

    def _freqresp(self, freq_hz: object, row: int, discrete: bool) -> np.ndarray:
        f = np.asarray(freq_hz, dtype=float)
        fl = np.atleast_1d(f).ravel()
        if discrete:
            a, b, c, _ = self.linear_ss()
            lam = np.exp(2j * np.pi * fl * self.dt)
        else:
            mm = self._sampled
            a, b, c = mm["a"], mm["bu"][:, None], np.vstack([mm["c_mot"], mm["c_mir"]])
            lam = 2j * np.pi * fl
        eye = np.eye(a.shape[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.array([c[row] @ np.linalg.solve(lk * eye - a, b[:, 0]) if lk != 0 else np.inf for lk in lam])
        if not discrete:
            h = h * np.exp(-lam * self.params.dead_time_s)
        return h.reshape(f.shape)

    def freqresp_motor(self, freq_hz: object, *, discrete: bool = True) -> np.ndarray:
        """Frequency response ``u -> y_mot`` (rad/V) at ``freq_hz`` (Hz, > 0).

        ``discrete=True``: the sampled system the DSP sees (ZOH, exact delay), from
        :meth:`linear_ss`. ``discrete=False``: the continuous ``C (sI - A)^-1 B e^{-s L_d}``
        with amplifier lag and viscous friction but without the ZOH.
        """
        return self._freqresp(freq_hz, 0, discrete)

    def freqresp_mirror(self, freq_hz: object, *, discrete: bool = True) -> np.ndarray:
        """Frequency response ``u -> y_mir`` (rad/V); see :meth:`freqresp_motor`."""
        return self._freqresp(freq_hz, 1, discrete)


def measurement_noise(params: TwinParams, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """White encoder and mirror noise for ``n`` samples (zeros where switched off)."""
    nmot = rng.standard_normal(n) * params.encoder_noise_rms_rad if params.encoder_noise_rms_rad else np.zeros(n)
    nmir = rng.standard_normal(n) * params.mirror_noise_rms_rad if params.mirror_noise_rms_rad else np.zeros(n)
    return nmot, nmir


def quantize(y: np.ndarray, step_rad: float) -> np.ndarray:
    """Round to the nearest multiple of ``step_rad`` (identity for 0)."""
    return np.floor(y / step_rad + 0.5) * step_rad if step_rad else y


def _build(p: TwinParams, dt: float) -> dict[str, Any]:
    cm = _continuous(p)
    n = cm["n"]
    m, frac = _delay_split(p.dead_time_s, dt)
    tb = frac * dt
    ns = p.friction_substeps
    h = dt / ns
    out: dict[str, Any] = dict(cm, delay=(m, frac), dt=dt, h=h, tb=tb)
    gfh = _zoh(cm["a"], cm["bf"], h)[1][:, 0]
    gf_dt = _zoh(cm["a"], cm["bf"], dt)[1][:, 0]
    for tag, a, bu, gf in (("slip", cm["a"], cm["bu"], gfh), ("stk", cm["a_stk"], cm["bu_stk"], 0.0 * gfh)):
        # whole sample (constant friction), acting on [x, u_old, u_new, f]
        phi = _zoh(a, bu, dt)[0]
        ga, gb = _input_columns(a, bu, 0.0, dt, tb)
        cols = np.column_stack([phi, ga, gb, gf_dt if tag == "slip" else np.zeros(n)])
        out["phi_" + tag], out["ga_" + tag], out["gb_" + tag] = phi, ga, gb
        out["m_" + tag] = np.vstack([cols, cm["c_mot"] @ cols, cm["c_mir"] @ cols])
        # from the start of sub-step j: the states at the ends of sub-steps j .. ns-1
        phih = _zoh(a, bu, h)[0]
        subs = [_input_columns(a, bu, jj * h, (jj + 1) * h, tb) for jj in range(ns)]
        stacks = []
        for j in range(ns):
            chain = np.hstack([np.eye(n), np.zeros((n, 3))])
            rows = []
            for jj in range(j, ns):
                chain = phih @ chain
                chain[:, n] += subs[jj][0]
                chain[:, n + 1] += subs[jj][1]
                chain[:, n + 2] += gf
                rows.append(chain)
            stacks.append(np.vstack(rows))
        out["stack_" + tag] = stacks
    out["gfh"] = gfh
    # rows: next state, next y_mot, next y_mir, omega_0 at every sub-step end (sign check)
    out["m_slip"] = np.vstack([out["m_slip"], out["stack_slip"][0][1::n]])
    # which command drives (amplifier off) just before the end / from the start of sub-step jj
    out["end_uses_old"] = [(jj + 1) * h <= tb for jj in range(ns)]
    out["start_uses_old"] = [jj * h < tb for jj in range(ns)]
    out["after_end_uses_old"] = np.array([(jj + 1) * h < tb for jj in range(ns)])
    if cm["amp"]:  # amplifier current decay over [0, tb) and [tb, dt): stuck-sample check
        wa = 2.0 * math.pi * p.amp_bandwidth_hz
        out["amp_decay"] = (math.exp(-wa * tb), math.exp(-wa * (dt - tb)))
    return out
