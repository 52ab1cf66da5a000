"""Model-based deadbeat feedforward ``F_m``, the trajectory ``r`` and ``r'`` (Sect. II-D).

The paper designs ``F_m`` "in the deadbeat FF control manner" of its ref. [3] and only
says that the objective shapes the input around the two resonances and minimises jerk.
ddff uses the formulation of ``docs/paper-notes.md``, "Deadbeat model-based
feedforward". Write the design model with its dead time as
``P~(z) = B(z) / A(z)`` in powers of ``z^-1``, take the command ``r_c`` as a step of
height ``Y_r`` and a finite sequence ``x = [x_0 ... x_n]`` with ``n = N_s - deg B``:

* ``u_mff = Y_r A(z) X(z) / (1 - z^-1)`` has finite length, because ``A`` contains the
  rigid-body double pole at ``z = 1``;
* ``r = P~ u_mff = Y_r B(z) X(z) / (1 - z^-1)`` is exactly ``Y_r`` from ``t = N_s`` on
  once ``B(1) sum(x) = 1`` (the deadbeat property);
* ``r' = P~' u_mff`` is the same without the dead time;
* ``F_m(z) = A(z) X(z)`` (an FIR filter), so that ``u_mff = F_m r_c``.

``x`` minimises the jerk of the input plus band-limited input energy at the resonances,
``J = w_j ||Delta u_mff||^2 + sum_i lambda_i ||W_i(z) u_mff||^2``, a quadratic form
``x^T H x`` with one linear constraint, solved in closed form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ._checks import ROUNDOFF, checked_api, integer, nonnegative_float, positive_float, sequence_of, side, sum_roundoff
from ._compat import warn_renamed
from ._lazy import signal
from .errors import DDFFInputError, RankDeficientError
from .paper import TABLE2_MODES
from .scenarios import _check_stroke
from .systems import DelayedSystem, DiscreteTF

__all__ = [
    "Band",
    "DEFAULT_SHAPING_BANDS",
    "DeadbeatFF",
    "deadbeat_ff",
    "min_settling_samples",
]

#: Relative size of ``A(1)`` (against ``sum |A|``) below which ``z = 1`` counts as a root.
_UNIT_ROOT_RTOL = 1e-9
#: Default number of samples appended after the settling sample.
_DEFAULT_TAIL_SAMPLES = 200
#: Longest target settling time the deadbeat design takes, in samples (40 ms at 50 kHz,
#: 2 s at 1 kHz). What the algorithm needs: ``H`` has ``N_s - deg B + 1`` rows and is
#: built from dense ``(N_s + deg A)``-square matrices (the Toeplitz autocorrelation of each
#: band and its products), so 2000 samples take about 300 MB and 5 s; and ``cond(H)``
#: grows as ``N_s^4`` (4e14 at 2000 samples, 7e15 -- one over the double's epsilon, no
#: correct digit left -- at 4000). A longer move wants a trajectory, not a deadbeat FF.
MAX_DEADBEAT_SETTLING_SAMPLES = 2000
#: Largest relative miss of ``r`` after the settling sample that the design accepts: 1e-6.
#: It is 1e-16 on the paper's model and grows with the cancellation of ``B(1)`` (1 part in
#: 2e13 misses by 5e-5: a mode coefficient of 1e12); a miss that large is no deadbeat.
_MAX_SETTLED_MISS = 1e-6
#: Longest ``horizon`` (length of the returned signals), samples: 200 s at 50 kHz, four
#: signals of 80 MB each.
MAX_HORIZON_SAMPLES = 10_000_000


@dataclass(frozen=True)
class Band:
    """A frequency-shaping band ``lambda ||W(z) u_mff||^2`` of the deadbeat cost.

    ``W(z)`` is a second-order band-pass (:func:`scipy.signal.iirpeak`): gain 1 at
    ``center_hz``, -3 dB at ``center_hz +- width_hz / 2``, zero gain at DC and Nyquist.

    Parameters
    ----------
    center_hz : float
        Centre frequency in Hz (> 0, below Nyquist; checked against ``dt`` when used).
    width_hz : float
        -3 dB bandwidth in Hz (> 0).
    weight : float
        ``lambda >= 0``, relative to the jerk weight. With unit band gain, weight 1
        penalises a sinusoid at ``center_hz`` ``1 / |1 - e^{-j w dt}|^2`` times (about 7x
        at 2925 Hz, 50 kHz) as much as the jerk term does.

    Examples
    --------
    >>> from ddff.deadbeat import Band
    >>> w = Band(2925.0, 500.0, 30.0).tf(20e-6)
    >>> round(float(abs(w.freqresp(2925.0))), 6)
    1.0
    """

    center_hz: float
    width_hz: float
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_hz", positive_float("center_hz", self.center_hz))
        object.__setattr__(self, "width_hz", positive_float("width_hz", self.width_hz))
        object.__setattr__(self, "weight", nonnegative_float("weight", self.weight))

    def check_nyquist(self, dt: float, name: str = "band") -> None:
        """Raise if the band does not fit below the Nyquist frequency ``1 / (2 dt)``.

        The band fits when ``center_hz + width_hz / 2 < 1 / (2 dt)``.

        Parameters
        ----------
        dt : float
            Sample time in seconds, > 0.
        name : str, default "band"
            How the band is named in the error message (e.g. ``"shaping_bands[1]"``).

        Raises
        ------
        DDFFInputError
            If the upper -3 dB edge reaches the Nyquist frequency.
        """
        nyq = 0.5 / positive_float("dt", dt)
        if self.center_hz + 0.5 * self.width_hz >= nyq:
            raise DDFFInputError(
                f"{name} reaches {self.center_hz + 0.5 * self.width_hz:.6g} Hz "
                f"(center_hz + width_hz/2); it must stay below Nyquist {nyq:.6g} Hz"
            )

    def tf(self, dt: float) -> DiscreteTF:
        """The band-pass ``W(z)`` at sample time ``dt`` (s), as a :class:`DiscreteTF`.

        Parameters
        ----------
        dt : float
            Sample time in seconds.

        Returns
        -------
        DiscreteTF
        """
        dt = positive_float("dt", dt)
        self.check_nyquist(dt)
        b, a = signal.iirpeak(self.center_hz, self.center_hz / self.width_hz, fs=1.0 / dt)
        return DiscreteTF(b, a, dt)

    def filter(self, dt: float) -> DiscreteTF:
        """Deprecated alias of :meth:`tf` (``.filter(x)`` applies a filter; ``.tf`` builds one)."""
        warn_renamed("Band.filter", "Band.tf")
        return self.tf(dt)


#: Default shaping at the two resonances of Table II: widths about 17 % of the centre,
#: weight 30. Chosen so that ``F_m`` has a >= 20 dB notch (see
#: :meth:`DeadbeatFF.notch_depth_db`) at both resonances for C1-C3; see docs/deadbeat.md.
DEFAULT_SHAPING_BANDS: tuple[Band, ...] = tuple(
    Band(f_hz, width_hz, 30.0) for (f_hz, _, _), width_hz in zip(TABLE2_MODES, (500.0, 1000.0), strict=True)
)


@dataclass(frozen=True, eq=False)
class DeadbeatFF:
    """Result of :func:`deadbeat_ff`: ``u_mff``, ``r``, ``r'`` and ``F_m`` (Sect. II-D).

    Sample ``t = 0`` is the first sample of ``u_mff`` (``docs/paper-notes.md``, "Evaluation window (Table III)").
    All signals have ``horizon`` samples and are padded with their steady state
    (``u_mff = 0``, ``r = r' = Y_r``).

    Attributes
    ----------
    stroke_rad : float
        Stroke ``Y_r`` in rad.
    settling_samples : int
        Target settling time ``N_s`` in samples; ``r(t) = Y_r`` for ``t >= N_s``.
    dt : float
        Sample time in seconds.
    x : ndarray, shape (n + 1,)
        Deadbeat coefficients, ``n = N_s - deg B``; ``B(1) sum(x) = 1``.
    u_mff : ndarray, shape (horizon,)
        Model-based FF input, in the model's input unit (V for :class:`ModalPlant`).
        Nonzero only on ``t < u_mff_length``.
    r : ndarray, shape (horizon,)
        Position reference ``r = P~ u_mff`` in rad.
    r_prime : ndarray, shape (horizon,)
        Delay-free reference ``r' = P~' u_mff`` in rad, the input of ``F_a``.
    fm : DiscreteTF
        ``F_m(z) = A(z) X(z)`` (FIR, ``u_mff_length + 1`` taps, coefficients computed as
        ``(1 - z^-1) u_mff / Y_r``): ``fm.filter(stroke_rad * ones)`` equals ``u_mff`` to
        1e-12 relative to its peak, i.e. ``u_mff = F_m r_c`` (Fig. 3).
    u_mff_length : int
        Number of samples of the support of ``u_mff``.
    condition_number : float
        2-norm condition number of the cost matrix ``H``.
    jerk_weight : float
        Weight of ``||Delta u_mff||^2``.
    shaping_bands : tuple of Band
        The frequency-shaping terms used.
    """

    stroke_rad: float
    settling_samples: int
    dt: float
    x: np.ndarray
    u_mff: np.ndarray
    r: np.ndarray
    r_prime: np.ndarray
    fm: DiscreteTF
    u_mff_length: int
    condition_number: float
    jerk_weight: float
    shaping_bands: tuple[Band, ...] = field(default=())

    def __post_init__(self) -> None:
        n = np.asarray(self.u_mff).size
        for name in ("x", "u_mff", "r", "r_prime"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.ndim != 1 or (name != "x" and arr.size != n):
                raise DDFFInputError(f"{name} must be 1-D with {n} samples, got shape {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def horizon(self) -> int:
        """Number of samples of ``u_mff``, ``r`` and ``r_prime``."""
        return int(self.u_mff.size)

    @property
    def time_s(self) -> np.ndarray:
        """Sample instants ``t * dt`` in seconds."""
        return np.arange(self.horizon) * self.dt

    @property
    def cond_h(self) -> float:
        """Deprecated alias of :attr:`condition_number`."""
        warn_renamed("DeadbeatFF.cond_h", "DeadbeatFF.condition_number")
        return self.condition_number

    @property
    def peak_u_mff(self) -> float:
        """``max |u_mff|`` in the model's input unit (V for :class:`ModalPlant`)."""
        return float(np.max(np.abs(self.u_mff)))

    @property
    def target_settling_s(self) -> float:
        """Target settling time ``N_s * dt`` in seconds."""
        return self.settling_samples * self.dt

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """Complex frequency response of ``F_m`` at ``freq_hz`` (Hz), as in Fig. 4.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz, any shape, finite.

        Returns
        -------
        ndarray of complex, same shape as ``freq_hz``
            ``F_m(e^{j 2 pi f dt})`` in the model's input unit per rad of the command
            ``r_c`` (V/rad for :class:`ModalPlant`), as ``u_mff = F_m r_c``.
        """
        return self.fm.freqresp(freq_hz)

    def notch_depth_db(self, center_hz: float, width_hz: float) -> float:
        """Depth of the notch of ``F_m`` at ``center_hz`` relative to its neighbours, in dB.

        The neighbours are the flanks ``[c - 2w, c - w]`` and ``[c + w, c + 2w]``
        (``c = center_hz``, ``w = width_hz``); each flank's level is its mean power
        gain (400 points, which averages out the lobes of the short FIR). The result is
        the smaller of the two flank levels minus ``|F_m(c)|``, both in dB.

        Parameters
        ----------
        center_hz : float
            Notch frequency ``c`` in Hz, > 0.
        width_hz : float
            Flank offset ``w`` in Hz, > 0; the flanks ``[c - 2w, c + 2w]`` must lie
            inside ``(0, 1 / (2 dt))``.

        Returns
        -------
        float
            Notch depth in dB; positive when ``F_m`` has a notch at ``c``.

        Raises
        ------
        DDFFInputError
            If an argument is not > 0 or the flanks leave ``(0, Nyquist)``.
        """
        c = positive_float("center_hz", center_hz)
        w = positive_float("width_hz", width_hz)
        nyq = 0.5 / self.dt
        if c - 2.0 * w <= 0.0 or c + 2.0 * w >= nyq:
            raise DDFFInputError(
                f"the flanks center_hz +- 2 width_hz = [{c - 2 * w:.6g}, {c + 2 * w:.6g}] Hz "
                f"must lie inside (0, {nyq:.6g}) Hz"
            )

        def flank_db(lo: float, hi: float) -> float:
            g = np.abs(self.freqresp(np.linspace(lo, hi, 400)))
            return 10.0 * math.log10(float(np.mean(g**2)))

        centre = 20.0 * math.log10(float(np.abs(self.freqresp(c))))
        return min(flank_db(c - 2 * w, c - w), flank_db(c + w, c + 2 * w)) - centre

    def summary(self) -> str:
        """A short human-readable report."""
        lines = [
            f"deadbeat FF: stroke {self.stroke_rad * 1e3:.4g} mrad, settling {self.settling_samples} "
            f"samples ({self.target_settling_s * 1e3:.4g} ms), {self.x.size} coefficients",
            f"  peak |u_mff| = {self.peak_u_mff:.4g}, u_mff support {self.u_mff_length} samples, "
            f"cond(H) = {self.condition_number:.3g}",
        ]
        for b in self.shaping_bands:
            if 2 * b.width_hz < b.center_hz and b.center_hz + 2 * b.width_hz < 0.5 / self.dt:
                depth = self.notch_depth_db(b.center_hz, b.width_hz)
                lines.append(f"  notch at {b.center_hz:.6g} Hz: {depth:.1f} dB (weight {b.weight:.3g})")
        return "\n".join(lines)


def min_settling_samples(model: DelayedSystem) -> int:
    """Shortest target settling time the deadbeat design allows, ``deg B`` samples.

    ``deg B`` is the index of the last nonzero coefficient of the numerator of ``P~``
    (leading zeros, i.e. whole samples of delay, count: ``r`` cannot settle before the
    delayed numerator has passed).

    Parameters
    ----------
    model : DelayedSystem
        Design model with its dead time, e.g. ``ModalPlant().discretize(20e-6)``.

    Returns
    -------
    int
        ``deg B``, the smallest ``settling_samples`` :func:`deadbeat_ff` accepts.

    Raises
    ------
    DDFFInputError
        If ``model`` is not a :class:`DelayedSystem`.

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.deadbeat import min_settling_samples
    >>> model = ModalPlant().discretize(20e-6, dead_time="integer+thiran")
    >>> min_settling_samples(model)   # deg B = 1 (z^-1) + 6 (P~') + 1 (Thiran)
    8
    """
    _check_model(model)
    return int(model.full.num.size - 1)  # DiscreteTF drops trailing zeros


def deadbeat_ff(
    model: DelayedSystem,
    stroke_rad: float,
    settling_samples: int,
    *,
    jerk_weight: float = 1.0,
    shaping_bands: tuple[Band, ...] | list[Band] = DEFAULT_SHAPING_BANDS,
    horizon: int | None = None,
) -> DeadbeatFF:
    """Design the deadbeat model-based FF ``F_m`` and its signals (Sect. II-D, Fig. 4-5).

    Parameters
    ----------
    model : DelayedSystem
        Design model ``P~ = B / A`` with its dead time (``model.full``) and without it
        (``model.delay_free``), e.g. ``ModalPlant().discretize(20e-6)``. It must contain
        at least one pole at ``z = 1`` (rigid body), so that ``u_mff`` is finite.
    stroke_rad : float
        Stroke ``Y_r`` in rad (> 0, at most :data:`ddff.scenarios.MAX_STROKE` = 1e6).
    settling_samples : int
        Target settling time ``N_s`` in samples (Table I); at least
        :func:`min_settling_samples`, at most :data:`MAX_DEADBEAT_SETTLING_SAMPLES`
        (2000: the size and the conditioning of the cost matrix grow with it).
    jerk_weight : float
        Weight of the input jerk ``||Delta u_mff||^2`` (>= 0).
    shaping_bands : sequence of Band
        Frequency-shaping terms ``lambda_i ||W_i u_mff||^2``; default
        :data:`DEFAULT_SHAPING_BANDS` (the two resonances of Table II).
    horizon : int, optional
        Length of the returned signals in samples; default ``N_s + 200``. Must cover
        the support of ``u_mff`` and sample ``N_s``; at most
        :data:`MAX_HORIZON_SAMPLES` (10^7).

    Returns
    -------
    DeadbeatFF

    Raises
    ------
    DDFFInputError
        Bad arguments; each message names the argument.
    RankDeficientError
        If the cost matrix is not positive definite, or the model is beyond the design's
        precision (``r`` misses ``Y_r`` after ``N_s`` by more than 1e-6 relative: its
        numerator cancels at ``z = 1``, e.g. a mode coefficient of 1e12).

    Notes
    -----
    With ``A_1 = A / (1 - z^-1)`` (a polynomial), ``u_mff = Y_r T x`` and
    ``Delta u_mff = Y_r T_A x`` with ``T``, ``T_A`` the convolution matrices of ``A_1``
    and ``A``. The shaping terms are exact infinite-horizon energies,
    ``||W_i u||^2 = u^T G_i u`` with ``G_i`` the Toeplitz matrix of the autocorrelation
    of the impulse response of ``W_i`` (from a discrete Lyapunov equation), so no
    truncated IIR tail enters. Then ``H = w_j T_A^T T_A + sum_i lambda_i T^T G_i T`` and
    ``x* = H^{-1} 1 / (1^T H^{-1} 1) / B(1)`` (Cholesky, no regularisation; ``H`` is
    positive definite whenever ``jerk_weight > 0`` or some ``lambda_i > 0``).

    The roots of ``A`` at ``z = 1`` are removed by exact synthetic division: ``A`` is
    divided by ``(1 - z^-1)`` while the remainder ``A(1)`` is below 1e-9 of
    ``sum |A|`` (the floating-point coefficients of the Table II model leave a
    rounding residue of order 1e-15, or 0 by luck); the remainder is dropped and ``A``
    is rebuilt as
    ``(1 - z^-1)^m A_m``. ``u_mff`` is thus exactly zero after ``deg A + n`` samples and
    sums to zero (to rounding) for a double pole. Finally ``x`` is rescaled once by the
    computed steady state of ``B X / (1 - z^-1)`` so that ``r`` settles to ``Y_r`` to
    rounding (a relative change of order 1e-15).

    ``r' = P~' u_mff = Y_r B'(z) D(z) X(z) / (1 - z^-1)`` where ``B'`` is the numerator
    of ``P~'`` and ``D`` the denominator of the dead-time factor (``A = A' D``).

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.deadbeat import deadbeat_ff
    >>> model = ModalPlant().discretize(20e-6, dead_time="integer+thiran")
    >>> ff = deadbeat_ff(model, 0.5e-3, 24)              # C1: 0.5 mrad in 0.48 ms
    >>> ff.x.size, ff.u_mff_length                       # n = 24 - deg B = 16
    (17, 23)
    >>> round(ff.peak_u_mff, 2)                          # V
    10.75
    >>> bool(abs(ff.r[24:] / 0.5e-3 - 1.0).max() < 1e-12)
    True
    """
    _check_model(model)
    dt = model.dt
    y_r = _check_stroke("stroke_rad", stroke_rad)
    n_s = integer("settling_samples", settling_samples, minimum=1)
    if n_s > MAX_DEADBEAT_SETTLING_SAMPLES:
        raise DDFFInputError(
            f"settling_samples={n_s:,} is beyond the deadbeat design's {MAX_DEADBEAT_SETTLING_SAMPLES:,} samples: "
            "its cost matrix grows with the square of it and loses every digit to its condition number"
        )
    jerk_weight = nonnegative_float("jerk_weight", jerk_weight)
    bands = _check_bands(shaping_bands, dt)
    if jerk_weight == 0.0 and all(b.weight == 0.0 for b in bands):
        raise DDFFInputError(
            "jerk_weight and every shaping_bands[i].weight are 0: the cost is empty; "
            "give jerk_weight > 0 or some band weight > 0"
        )

    full = model.full
    b_num = full.num
    deg_b = b_num.size - 1
    n = n_s - deg_b
    if n < 0:
        raise DDFFInputError(
            f"settling_samples={n_s} is shorter than the model allows: r = B X / (1 - z^-1) "
            f"cannot settle before deg B = {deg_b} samples; use settling_samples >= {deg_b}"
        )
    b1 = float(np.sum(b_num))
    if side(b1, 0.0, sum_roundoff(b_num)) == 0:  # x divides by B(1): 0 to round-off is 0
        raise RankDeficientError(
            f"the model's numerator B cancels at z = 1 to round-off (B(1) = {b1:.3g}, within "
            f"{float(sum_roundoff(b_num)):.2g} of 0): no finite u_mff moves it to a stroke (the deadbeat "
            "design divides by B(1)); a zero at z = 1 cancels the rigid body"
        )
    a_exact, a_1 = _deflate_unit_roots(full.den)  # a_exact = A with exact roots at z = 1
    b_prime = np.convolve(model.delay_free.num, model.dead_time.den)
    u_len = a_1.size + n  # support of conv(a_1, x)
    horizon = _check_horizon(horizon, max(n_s, b_prime.size - 1 + n), u_len)

    h = _cost_matrix(a_exact, a_1, n + 1, jerk_weight, bands, dt)
    cond_h = float(np.linalg.cond(h))
    try:
        chol = scipy.linalg.cho_factor(h, lower=True)
    except np.linalg.LinAlgError as exc:
        raise RankDeficientError(
            f"the deadbeat cost matrix H is not positive definite (cond {cond_h:.3g}); "
            "check jerk_weight and shaping_bands"
        ) from exc
    y = scipy.linalg.cho_solve(chol, np.ones(n + 1))
    with np.errstate(all="ignore"):  # a model beyond the design's precision: checked below
        x = y / np.sum(y) / np.sum(b_num)
        x = x / _step_response(b_num, x, horizon)[-1]
        r = y_r * _step_response(b_num, x, horizon)
        miss = float(np.max(np.abs(r[n_s:] / y_r - 1.0)))
    # miss is relative (r / Y_r - 1): good to ROUNDOFF; at the limit to round-off, settled
    if not side(miss, _MAX_SETTLED_MISS, ROUNDOFF) <= 0:
        b1 = float(np.sum(b_num))
        how = f"misses the stroke by {miss:.3g} (relative)" if math.isfinite(miss) else "is not finite"
        cancel = f"to 1 part in {float(np.sum(np.abs(b_num))) / abs(b1):.3g}"  # B(1) is not 0: checked above
        raise RankDeficientError(
            f"the deadbeat design is lost to rounding on this model: r {how} after settling_samples; the "
            f"model's numerator B cancels at z = 1 {cancel} (a mode coefficient k_i far above the rigid body's 1?)"
        )

    u = np.zeros(horizon)
    u[:u_len] = y_r * np.convolve(a_1, x)
    # F_m = A X = (1 - z^-1) u_mff / Y_r: taking the difference of u_mff (instead of
    # convolving A with the large, alternating x) keeps F_m.filter(step) == u_mff exact
    # to rounding of u_mff itself
    fm = DiscreteTF(np.convolve(u[:u_len] / y_r, [1.0, -1.0]), [1.0], dt)
    return DeadbeatFF(
        stroke_rad=y_r,
        settling_samples=n_s,
        dt=dt,
        x=x,
        u_mff=u,
        r=r,
        r_prime=y_r * _step_response(b_prime, x, horizon),
        fm=fm,
        u_mff_length=u_len,
        condition_number=cond_h,
        jerk_weight=jerk_weight,
        shaping_bands=bands,
    )


# --------------------------------------------------------------------------- helpers
def _check_model(model: object) -> None:
    if not isinstance(model, DelayedSystem):
        raise DDFFInputError(
            f"model must be a DelayedSystem (P~ with and without dead time, e.g. "
            f"ModalPlant().discretize(dt)), got {type(model).__name__}"
        )


def _check_bands(bands: object, dt: float) -> tuple[Band, ...]:
    out = sequence_of("shaping_bands", bands, Band)
    for i, b in enumerate(out):
        b.check_nyquist(dt, f"shaping_bands[{i}]")
    return out


def _check_horizon(horizon: object, n_s: int, u_len: int) -> int:
    """``n_s``: last sample at which ``r`` or ``r'`` may still move; ``u_len``: support of u."""
    need = max(n_s + 1, u_len)
    if horizon is None:
        return max(n_s + _DEFAULT_TAIL_SAMPLES, need)
    h = integer("horizon", horizon, minimum=1)
    if h > MAX_HORIZON_SAMPLES:
        raise DDFFInputError(f"horizon={h:,} must be at most {MAX_HORIZON_SAMPLES:,} samples (200 s at 50 kHz)")
    if h < need:
        raise DDFFInputError(
            f"horizon={h} is too short: it must cover u_mff ({u_len} samples) and the "
            f"settling sample {n_s} of r and r', i.e. horizon >= {need}"
        )
    return h


def _deflate_unit_roots(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(A_exact, A_1)`` with ``A_exact = (1 - z^-1)^m A_m``, ``A_1 = A_exact/(1 - z^-1)``.

    ``m >= 1`` is the multiplicity of the root at ``z = 1`` found by repeated synthetic
    division (remainder ``< 1e-9 sum |A|``).
    """
    tol = _UNIT_ROOT_RTOL * float(np.sum(np.abs(a)))
    q, m = np.asarray(a, dtype=float), 0
    while q.size > 1 and side(float(np.sum(q)), 0.0, tol + sum_roundoff(q)) == 0:
        q = np.cumsum(q)[:-1]  # synthetic division by (1 - z^-1); remainder sum(q) dropped
        m += 1
    if m == 0:
        raise DDFFInputError(
            f"model has no pole at z = 1 (|A(1)| = {abs(float(np.sum(a))):.3g}): the deadbeat "
            "formulation needs the rigid-body pole so that u_mff has finite length"
        )
    a_1 = q
    for _ in range(m - 1):
        a_1 = np.convolve(a_1, [1.0, -1.0])
    return np.convolve(a_1, [1.0, -1.0]), a_1


def _conv_matrix(c: np.ndarray, ncol: int) -> np.ndarray:
    """``T`` with ``T @ x == np.convolve(c, x)`` for ``x`` of length ``ncol``."""
    t = np.zeros((c.size + ncol - 1, ncol))
    for j in range(ncol):
        t[j : j + c.size, j] = c
    return t


def _autocorrelation(w: DiscreteTF, n_lags: int) -> np.ndarray:
    """Exact ``sum_t h(t) h(t + k)`` of the impulse response of stable ``w``, k < n_lags."""
    size = max(w.num.size, w.den.size)
    num = np.r_[w.num, np.zeros(size - w.num.size)]
    den = np.r_[w.den, np.zeros(size - w.den.size)]
    a, b, c, d = signal.tf2ss(num, den)
    p = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
    out = np.empty(n_lags)
    out[0] = (d @ d.T + c @ p @ c.T).item()
    v = a @ p @ c.T + b @ d.T
    for k in range(1, n_lags):
        out[k] = (c @ v).item()
        v = a @ v
    return out


def _cost_matrix(
    a_exact: np.ndarray,
    a_1: np.ndarray,
    n_x: int,
    jerk_weight: float,
    bands: tuple[Band, ...],
    dt: float,
) -> np.ndarray:
    """``H`` of ``J = x^T H x`` (per unit stroke squared), see :func:`deadbeat_ff`."""
    t_a = _conv_matrix(a_exact, n_x)
    t_u = _conv_matrix(a_1, n_x)
    h = jerk_weight * (t_a.T @ t_a)
    for band in bands:
        if band.weight == 0.0:
            continue
        g = scipy.linalg.toeplitz(_autocorrelation(band.tf(dt), t_u.shape[0]))
        h = h + band.weight * (t_u.T @ g @ t_u)
    return 0.5 * (h + h.T)


def _step_response(b: np.ndarray, x: np.ndarray, horizon: int) -> np.ndarray:
    """``B(z) X(z) / (1 - z^-1)`` over ``horizon`` samples: convolution then cumsum."""
    c = np.convolve(b, x)
    out = np.zeros(horizon)
    k = min(c.size, horizon)
    out[:k] = c[:k]
    return np.cumsum(out)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
