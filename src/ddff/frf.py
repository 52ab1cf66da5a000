"""Frequency response functions: closed-loop multisine measurement and the FRF file.

The paper's design model comes from a measured FRF (its Fig. 2). On the machine the
feedback loop stays closed while it is measured: an excitation ``d`` is added to the
controller output, ``u = C(z)(r - y_mot) + d`` with ``r = 0``, and ``d``, ``u``,
``y_mot``, ``y_mir`` are recorded. Because ``u`` is correlated with the encoder noise
through ``C``, the direct estimate ``Y/U`` from non-periodic data is biased; with a
*periodic* ``d`` the classic remedy is the ratio of the two sensitivity estimates
``P = (Y/D) / (U/D)``, which with averaging over periods is ``mean(Y) / mean(U)`` on the
excited lines (the noise averages out of numerator and denominator separately).

File format (``write_frf`` / ``read_frf``; ``docs/identify.md``): UTF-8 CSV, ``#``
comment lines with ``key: value`` metadata first, then one header line and one row per
frequency::

    # ddff-frf: 1
    # input: u
    # output: y_mot
    # unit: rad/V
    # dt_s: 2e-05
    # n_averages: 8
    freq_hz,re,im,coherence
    50,-0.0181,-1.2e-05,0.99999

Columns: ``freq_hz`` (Hz, increasing, > 0); either ``re,im`` or ``mag_db,phase_deg``
(dB of the unit, degrees); optional ``coherence`` (0..1). Every metadata key is
optional; ``dt_s`` marks a response sampled by a DSP with a zero-order hold at that
sample time.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import EPS, as_array, as_path, as_signal, checked_api, integer, positive_float, side
from ._textparse import FRF_CELL, number_cell
from .data import read_input_file
from .errors import DDFFInputError, FRFFileError
from .paper import SAMPLE_TIME_S

__all__ = [
    "FRFData",
    "FRFMeasurement",
    "Multisine",
    "multisine",
    "estimate_frf",
    "measure_frf",
    "format_frf",
    "parse_frf",
    "write_frf",
    "read_frf",
    "DEFAULT_EXCITATION",
]

#: Most samples a measurement simulates (~1.6 GB of signals): beyond it the request is refused.
MAX_SAMPLES = 100_000_000
#: Largest multisine RMS (a measurement far beyond any amplifier overflows the loop).
MAX_RMS_V = 1e6

FORMAT_VERSION = "1"


@dataclass(frozen=True, eq=False)
class FRFData:
    """A measured (or computed) frequency response ``input -> output``.

    Parameters
    ----------
    freq_hz : array_like, shape (K,)
        Strictly increasing frequencies in Hz (> 0).
    response : array_like of complex, shape (K,)
        Complex response in ``unit`` (rad/V for ``u -> y_mot``).
    coherence : array_like, shape (K,), optional
        Coherence of the estimate, 0..1 (None: unknown, e.g. a computed FRF).
    input_name, output_name, unit : str
        Labels (default ``"u"``, ``"y_mot"``, ``"rad/V"``).
    dt_s : float or None
        Sample time when the response is that of a sampled loop (DSP command held by a
        zero-order hold, sampled encoder); None for a continuous-time response.
    n_averages : int or None
        Number of averaged periods/blocks behind ``coherence``.
    method : str
        Free text: how it was measured.
    """

    freq_hz: np.ndarray
    response: np.ndarray
    coherence: np.ndarray | None = None
    input_name: str = "u"
    output_name: str = "y_mot"
    unit: str = "rad/V"
    dt_s: float | None = None
    n_averages: int | None = None
    method: str = ""

    def __post_init__(self) -> None:
        f = np.array(as_array("freq_hz", self.freq_hz)).ravel()
        h = np.array(as_array("response", self.response, complex)).ravel()
        if f.size < 2:
            raise DDFFInputError(f"freq_hz must have at least 2 frequencies, got {f.size}")
        if not np.all(np.isfinite(f)) or np.any(f <= 0) or np.any(np.diff(f) <= 0):
            raise DDFFInputError("freq_hz must be finite, > 0 and strictly increasing")
        if h.shape != f.shape:
            raise DDFFInputError(f"response must have one value per frequency ({f.size}), got {h.size}")
        if not np.all(np.isfinite(h)):
            raise DDFFInputError(f"response must be finite, got {int(np.sum(~np.isfinite(h)))} bad values")
        arrays = {"freq_hz": f, "response": h}
        if self.coherence is not None:
            c = np.array(self.coherence, dtype=float).ravel()
            if c.shape != f.shape:
                raise DDFFInputError(f"coherence must have one value per frequency ({f.size}), got {c.size}")
            if not np.all((c >= 0) & (c <= 1)):
                raise DDFFInputError("coherence must lie in [0, 1]")
            arrays["coherence"] = c
        for name, arr in arrays.items():
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        if self.dt_s is not None:
            object.__setattr__(self, "dt_s", positive_float("dt_s", self.dt_s))
        if self.n_averages is not None:
            object.__setattr__(self, "n_averages", integer("n_averages", self.n_averages, minimum=1))

    @property
    def band_hz(self) -> tuple[float, float]:
        """``(f_min, f_max)`` in Hz."""
        return float(self.freq_hz[0]), float(self.freq_hz[-1])

    def select(self, f_min_hz: float, f_max_hz: float) -> FRFData:
        """The part with ``f_min_hz <= f <= f_max_hz``.

        Parameters
        ----------
        f_min_hz, f_max_hz : float
            Band edges in Hz, both inclusive; the band must keep at least 2 of the
            FRF's frequencies.

        Returns
        -------
        FRFData
            A copy restricted to the band (coherence too; labels, ``dt_s``,
            ``n_averages`` and ``method`` kept).

        Raises
        ------
        DDFFInputError
            If fewer than 2 frequencies lie in the band.
        """
        k = (self.freq_hz >= f_min_hz) & (self.freq_hz <= f_max_hz)
        if k.sum() < 2:
            raise DDFFInputError(
                f"band {f_min_hz:g}-{f_max_hz:g} Hz keeps {int(k.sum())} of the FRF's frequencies "
                f"({self.band_hz[0]:g}-{self.band_hz[1]:g} Hz); at least 2 are needed"
            )
        coh = None if self.coherence is None else self.coherence[k]
        return dataclasses.replace(self, freq_hz=self.freq_hz[k], response=self.response[k], coherence=coh)


# --------------------------------------------------------------------------- excitation
@dataclass(frozen=True, eq=False)
class Multisine:
    """One period of a multisine ``d(t) = sum_k A cos(2 pi k t / N + phi_k)``.

    Attributes
    ----------
    period : ndarray, shape (N,)
        One period in V.
    bins : ndarray of int
        Excited DFT lines ``k`` (frequency ``k / (N dt)``).
    dt : float
        Sample time in seconds.
    """

    period: np.ndarray
    bins: np.ndarray
    dt: float

    @property
    def n_period(self) -> int:
        """Samples per period."""
        return int(self.period.size)

    @property
    def freq_hz(self) -> np.ndarray:
        """Excited frequencies in Hz."""
        return self.bins / (self.n_period * self.dt)

    def signal(self, n_periods: int) -> np.ndarray:
        """``n_periods`` periods back to back.

        Parameters
        ----------
        n_periods : int
            Number of periods, integer >= 1.

        Returns
        -------
        ndarray, shape (n_periods * N,)
            The excitation in V, one value per sample (sample time ``dt``).
        """
        return np.tile(self.period, integer("n_periods", n_periods, minimum=1))


def multisine(
    dt: float = SAMPLE_TIME_S,
    *,
    resolution_hz: float = 10.0,
    f_min_hz: float = 50.0,
    f_max_hz: float = 12e3,
    rms_v: float = 2.0,
) -> Multisine:
    """Flat-spectrum multisine with Schroeder phases (low crest factor: 1.8 by default).

    Parameters
    ----------
    dt : float
        Sample time in seconds.
    resolution_hz : float
        Line spacing ``1 / (N dt)``; ``N`` is rounded to an integer. Default 10 Hz
        (N = 5000 at 20 us): five lines inside the -3 dB width of a mode with
        ``zeta = 0.009`` at 3 kHz.
    f_min_hz, f_max_hz : float
        Excited band (every line in it is excited). Default 50 Hz - 12 kHz.
    rms_v : float
        RMS of the excitation in V. Default 2.0 (peak about 5.6 V in the twin's loop,
        below the 8 V of a C3 move): friction acts like a damping ``T_c / (J v)`` that
        falls with the velocity ``v``; at 0.5 V RMS it distorts the twin's FRF by 3 %
        at 500-1000 Hz, at 2 V by 0.7 % (docs/identify.md).

    Examples
    --------
    >>> from ddff.frf import multisine
    >>> ms = multisine()
    >>> ms.n_period, ms.bins.size, round(float(ms.period.std()), 6)
    (5000, 1196, 2.0)
    """
    dt = positive_float("dt", dt)
    res = positive_float("resolution_hz", resolution_hz)
    span = res * dt  # may underflow to 0 (5e-324 Hz)
    if span * MAX_SAMPLES < 1.0:
        raise DDFFInputError(
            f"resolution_hz {res:g} needs periods of {1.0 / span if span else math.inf:.3g} samples at dt = {dt:g} s "
            f"(at most {MAX_SAMPLES:.0e}); choose a coarser line spacing"
        )
    n = int(round(1.0 / (res * dt)))
    lo, hi = positive_float("f_min_hz", f_min_hz), positive_float("f_max_hz", f_max_hz)
    fny = 0.5 / dt
    if n < 2:  # a period of 0 or 1 sample: no line below Nyquist
        raise DDFFInputError(f"resolution_hz {res:g} leaves no line below Nyquist {fny:g} Hz at dt = {dt:g} s")
    if not lo < hi < fny:
        raise DDFFInputError(f"need 0 < f_min_hz < f_max_hz < Nyquist {fny:g} Hz, got {lo:g} and {hi:g}")
    rms = positive_float("rms_v", rms_v)  # checked before the period is built (long at a fine resolution)
    if rms > MAX_RMS_V:
        raise DDFFInputError(f"rms_v must be at most {MAX_RMS_V:g} (command unit RMS), got {rms:g}")
    f0 = 1.0 / (n * dt)
    bins = np.arange(int(math.ceil(lo / f0 - 1e-9)), int(math.floor(hi / f0 + 1e-9)) + 1)
    if bins.size == 0:
        raise DDFFInputError(f"no line of spacing {f0:g} Hz lies in {lo:g}-{hi:g} Hz")
    kk = np.arange(1, bins.size + 1)
    phases = -np.pi * kk * (kk - 1) / bins.size  # Schroeder
    spec = np.zeros(n // 2 + 1, complex)
    spec[bins] = np.exp(1j * phases)
    x = np.fft.irfft(spec, n)
    x *= rms / np.sqrt(np.mean(x**2))
    x.flags.writeable = False
    b = bins.copy()
    b.flags.writeable = False
    return Multisine(x, b, dt)


#: The excitation of :func:`measure_frf` by default (``multisine()``'s defaults).
DEFAULT_EXCITATION = {"resolution_hz": 10.0, "f_min_hz": 50.0, "f_max_hz": 12e3, "rms_v": 2.0}


# --------------------------------------------------------------------------- estimation
def _periods(x: np.ndarray, n: int, n_skip: int, name: str) -> np.ndarray:
    n_tot = x.size // n
    if x.size % n:
        raise DDFFInputError(f"{name} must hold whole periods of {n} samples, got {x.size}")
    if n_tot - n_skip < 2:
        raise DDFFInputError(
            f"{name} holds {n_tot} periods; with {n_skip} transient periods dropped at least 2 must "
            "remain (coherence needs averaging)"
        )
    return x.reshape(n_tot, n)[n_skip:]


def _coherence(spectra: np.ndarray) -> np.ndarray:
    """Magnitude-squared coherence with a periodic excitation: ``|sum X|^2 / (P sum |X|^2)``."""
    p = spectra.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        num = np.abs(spectra.sum(axis=0)) ** 2
        den = p * np.sum(np.abs(spectra) ** 2, axis=0)
    big = ~(np.isfinite(num) & np.isfinite(den))
    if big.any():  # |X|^2 overflowed (huge signals): the coherence is scale-free, scale those lines first
        x = spectra[:, big] / np.max(np.abs(spectra[:, big]), axis=0)
        num[big] = np.abs(x.sum(axis=0)) ** 2
        den[big] = p * np.sum(np.abs(x) ** 2, axis=0)
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def estimate_frf(
    excitation: Multisine,
    u: object,
    y: object,
    *,
    n_transient_periods: int = 1,
    output_name: str = "y_mot",
    method: str = "",
) -> FRFData:
    """FRF ``u -> y`` from a closed-loop run excited by a periodic ``d`` (added to u).

    Parameters
    ----------
    excitation : Multisine
        The excitation that was added to the controller output.
    u, y : array_like, shape (P N,)
        Recorded plant input (V) and output (rad), whole periods of the excitation.
    n_transient_periods : int
        Leading periods dropped (the loop's transient). Default 1.
    output_name : str
        Label of ``y``.
    method : str
        Free text stored in the result (default describes the estimator).

    Returns
    -------
    FRFData
        ``H = mean_p Y_p / mean_p U_p`` on the excited lines (the ratio of the
        sensitivity estimates ``Y/D`` and ``U/D``), coherence ``g2(d, y) g2(d, u)``
        (for small noise ``1 - g2`` is the sum of the two channels' noise-to-signal
        ratios, as for the variance of a ratio), ``dt_s`` and ``n_averages`` set.
    """
    if not isinstance(excitation, Multisine):
        raise DDFFInputError(f"excitation must be a Multisine, got {type(excitation).__name__}")
    n = excitation.n_period
    skip = integer("n_transient_periods", n_transient_periods, minimum=0)
    uu = _periods(as_signal("u", u), n, skip, "u")
    yy = _periods(as_signal("y", y), n, skip, "y")
    if uu.shape != yy.shape:
        raise DDFFInputError(f"u and y must have the same length, got {uu.size} and {yy.size} samples")
    bins = excitation.bins
    us = np.fft.rfft(uu, axis=1)[:, bins]
    ys = np.fft.rfft(yy, axis=1)[:, bins]
    with np.errstate(over="ignore", invalid="ignore"):
        u_mean, y_mean = us.mean(axis=0), ys.mean(axis=0)
    if not (np.all(np.isfinite(u_mean)) and np.all(np.isfinite(y_mean))):
        raise DDFFInputError(
            f"u and y are too large for an FRF estimate (|u| up to {np.max(np.abs(uu)):.3g}, |y| up to "
            f"{np.max(np.abs(yy)):.3g}: their spectra overflow)"
        )
    # a line without content comes out of the FFT as round-off, not 0: each period's FFT errs by
    # at most 5 log2(n) eps |FFT x|_2 = 5 log2(n) eps sqrt(n) |x|_2 (Higham, Accuracy and Stability
    # of Numerical Algorithms, Thm. 24.2, its constant rounded up), and so does their mean
    fft_tol = 5.0 * max(math.log2(n), 1.0) * EPS * math.sqrt(n) * float(np.max(np.linalg.norm(uu, axis=1)))
    if np.any(side(np.abs(u_mean), 0.0, fft_tol) == 0):
        raise DDFFInputError("u has no content on some excited line; was the excitation added to u?")
    # a subnormal U overflows inside the complex division: inf, or nan (0 * inf) even for Y = 0
    with np.errstate(over="ignore", invalid="ignore"):
        h = y_mean / u_mean
    if not np.all(np.isfinite(h)):
        raise DDFFInputError(
            f"the FRF estimate Y/U is not finite on {int(np.sum(~np.isfinite(h)))} lines (u too small against y: "
            f"|u| up to {np.max(np.abs(uu)):.3g}, |y| up to {np.max(np.abs(yy)):.3g})"
        )
    coh = _coherence(ys) * _coherence(us)
    return FRFData(
        freq_hz=excitation.freq_hz,
        response=h,
        coherence=np.clip(coh, 0.0, 1.0),
        input_name="u",
        output_name=output_name,
        dt_s=excitation.dt,
        n_averages=uu.shape[0],
        method=method
        or (
            f"closed-loop multisine ({excitation.bins.size} lines, {uu.shape[0]} periods of {n} samples), "
            "H = mean(Y)/mean(U) (ratio of S-estimates), coherence = g2(d,y) g2(d,u)"
        ),
    )


@dataclass(frozen=True, eq=False)
class FRFMeasurement:
    """Result of :func:`measure_frf`: ``u -> y_mot`` and (if the plant has one) ``u -> y_mir``.

    Attributes
    ----------
    motor : FRFData
        Plant FRF ``u -> y_mot`` (rad/V) on the excited lines, with coherence.
    mirror : FRFData or None
        Plant FRF ``u -> y_mir`` (rad/V); None when the run has no mirror output.
    excitation : Multisine
        The excitation added to the controller output.
    n_samples : int
        Samples simulated, transient periods included:
        ``(n_periods + n_transient_periods) * excitation.n_period``.
    """

    motor: FRFData
    mirror: FRFData | None
    excitation: Multisine
    n_samples: int


def measure_frf(
    plant: Any,
    controller: Any,
    *,
    excitation: Multisine | None = None,
    n_periods: int = 8,
    n_transient_periods: int = 1,
    rng: np.random.Generator | int | None = None,
) -> FRFMeasurement:
    """Measure the plant FRF in closed loop, as on the machine (multisine added to u).

    Parameters
    ----------
    plant : GalvoTwin or anything :func:`ddff.loop.simulate_loop` accepts
        The plant, with all its effects (noise, friction, quantization).
    controller : DiscreteTF
        The feedback controller that keeps the loop closed (``r = 0``).
    excitation : Multisine, optional
        Default ``multisine(plant.dt)`` (:data:`DEFAULT_EXCITATION`).
    n_periods : int
        Averaged periods (default 8); ``n_transient_periods`` more are run first.
    n_transient_periods : int
        Periods discarded for the loop's transient (default 1: 100 ms at the default
        resolution, about 24 time constants of the slowest closed-loop pole).
    rng : numpy Generator, int or None
        Seed of the measurement noise.

    Returns
    -------
    FRFMeasurement

    Examples
    --------
    >>> from ddff.feedback import default_feedback
    >>> from ddff.frf import measure_frf, multisine
    >>> from ddff.twin import GalvoTwin, TwinParams
    >>> twin = GalvoTwin(TwinParams().linear())
    >>> m = measure_frf(twin, default_feedback(), n_periods=2)
    >>> h = m.motor.response / twin.freqresp(m.motor.freq_hz)   # exact sampled FRF
    >>> m.motor.freq_hz.size, bool(abs(h - 1).max() < 1e-6)
    (1196, True)
    """
    from .loop import simulate_loop

    if excitation is None:
        dt = getattr(plant, "dt", None)
        if dt is None:
            raise DDFFInputError(f"excitation is required for a plant without dt ({type(plant).__name__})")
        excitation = multisine(float(dt), **DEFAULT_EXCITATION)
    if not isinstance(excitation, Multisine):
        raise DDFFInputError(f"excitation must be a Multisine, got {type(excitation).__name__}")
    n_p = integer("n_periods", n_periods, minimum=2)
    n_t = integer("n_transient_periods", n_transient_periods, minimum=0)
    if (n_p + n_t) * excitation.n_period > MAX_SAMPLES:
        raise DDFFInputError(
            f"n_periods {n_p} (+ {n_t} transient) of {excitation.n_period} samples make "
            f"{(n_p + n_t) * excitation.n_period:.3g} samples to simulate (at most {MAX_SAMPLES:.0e}); "
            "use fewer periods"
        )
    d = excitation.signal(n_p + n_t)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, as one error
        run = simulate_loop(plant, controller, u_mff=d, r=np.zeros(d.size), rng=rng)
    bad = [name for name in ("u", "y_mot", "y_mir") if getattr(run, name) is not None]
    bad = [name for name in bad if not np.all(np.isfinite(getattr(run, name)))]
    if bad:
        raise DDFFInputError(
            f"the closed loop overflowed during the measurement ({', '.join(bad)} not finite): the plant's gain "
            "or noise, or the excitation, is far too large"
        )
    motor = estimate_frf(excitation, run.u, run.y_mot, n_transient_periods=n_t, output_name="y_mot")
    mirror = None
    if run.y_mir is not None:
        mirror = estimate_frf(excitation, run.u, run.y_mir, n_transient_periods=n_t, output_name="y_mir")
    return FRFMeasurement(motor=motor, mirror=mirror, excitation=excitation, n_samples=int(d.size))


# --------------------------------------------------------------------------- file format
def format_frf(frf: FRFData) -> str:
    """The FRF as the text of an FRF file (see the module docstring).

    Parameters
    ----------
    frf : FRFData
        The response to write; stored as ``re,im`` (and ``coherence`` when known)
        at full double precision, with its labels, ``dt_s``, ``n_averages`` and
        ``method`` as metadata.

    Returns
    -------
    str
        The file text; :func:`parse_frf` reads it back.

    Raises
    ------
    DDFFInputError
        If ``frf`` is not an :class:`FRFData`.
    """
    if not isinstance(frf, FRFData):
        raise DDFFInputError(f"frf must be an FRFData, got {type(frf).__name__}")
    meta = {
        "ddff-frf": FORMAT_VERSION,
        "input": frf.input_name,
        "output": frf.output_name,
        "unit": frf.unit,
        "dt_s": None if frf.dt_s is None else repr(frf.dt_s),
        "n_averages": frf.n_averages,
        "method": frf.method.replace("\n", " ") or None,
    }
    lines = [f"# {k}: {v}" for k, v in meta.items() if v is not None]
    cols = ["freq_hz", "re", "im"] + (["coherence"] if frf.coherence is not None else [])
    lines.append(",".join(cols))
    for i, (f, h) in enumerate(zip(frf.freq_hz, frf.response, strict=True)):
        row = [repr(float(f)), repr(float(h.real)), repr(float(h.imag))]
        if frf.coherence is not None:
            row.append(repr(float(frf.coherence[i])))
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def parse_frf(text: str, *, source: str = "<string>") -> FRFData:
    """Read the text of an FRF file; errors name ``source`` and the line.

    Parameters
    ----------
    text : str
        The file content (see the module docstring for the format).
    source : str, default "<string>"
        Where the text came from (a file name), for error messages.

    Returns
    -------
    FRFData
        Missing metadata take the :class:`FRFData` defaults (``u``, ``y_mot``,
        ``rad/V``, no ``dt_s``).

    Raises
    ------
    FRFFileError
        One line naming ``source`` and, where there is one, the line: bad header, a
        row of the wrong length, a value that is not a finite number (``nan``, ``inf``,
        ``1e400``), frequencies not > 0 and increasing, a coherence outside [0, 1],
        bad ``dt_s``/``n_averages`` metadata, no data, an unsupported ``ddff-frf``
        version. A leading byte-order mark is dropped.
    """
    if not isinstance(text, str):
        raise FRFFileError(f"{source}: expected the file's text (a str), got {type(text).__name__}")
    text = text.removeprefix("\ufeff")  # a byte-order mark some editors write
    meta: dict[str, tuple[str, int]] = {}
    header: list[str] | None = None
    rows: list[list[float]] = []
    nos: list[int] = []
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, sep, val = line[1:].partition(":")
            if sep and header is None:
                meta[key.strip()] = (val.strip(), no)
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = [c.lower() for c in cells]
            _check_header(header, source, no)
            continue
        if len(cells) != len(header):
            raise FRFFileError(f"{source}, line {no}: expected {len(header)} values, got {len(cells)}")
        rows.append([number_cell(c, FRFFileError, FRF_CELL, source, no, h) for h, c in zip(header, cells, strict=True)])
        nos.append(no)
    if header is None or not rows:
        raise FRFFileError(f"{source}: no data (expected a header line such as 'freq_hz,re,im,coherence')")
    version = meta.get("ddff-frf", (FORMAT_VERSION, 0))[0]
    if version != FORMAT_VERSION:
        raise FRFFileError(f"{source}: ddff-frf format version {version!r} is not supported (expected 1)")
    data = {name: np.array([r[i] for r in rows]) for i, name in enumerate(header)}
    f = data["freq_hz"]
    for k in range(f.size):
        if not f[k] > 0 or (k and not f[k] > f[k - 1]):
            after = f" after {float(f[k - 1])!r} (line {nos[k - 1]})" if k else ""
            raise FRFFileError(
                f"{source}, line {nos[k]}: freq_hz must be > 0 and strictly increasing, got {float(f[k])!r}{after}"
            )
    if "coherence" in data:
        bad = np.flatnonzero(~((data["coherence"] >= 0) & (data["coherence"] <= 1)))
        if bad.size:
            k = int(bad[0])
            c = float(data["coherence"][k])
            raise FRFFileError(f"{source}, line {nos[k]}: coherence must lie in [0, 1], got {c!r}")
    if "re" in data:
        h = data["re"] + 1j * data["im"]
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            h = 10 ** (data["mag_db"] / 20) * np.exp(1j * np.radians(data["phase_deg"]))
        bad = np.flatnonzero(~np.isfinite(h))
        if bad.size:
            k = int(bad[0])
            raise FRFFileError(
                f"{source}, line {nos[k]}: mag_db {float(data['mag_db'][k])!r} dB is beyond the double range"
            )
    try:
        return FRFData(
            freq_hz=f,
            response=h,
            coherence=data.get("coherence"),
            input_name=meta.get("input", ("u", 0))[0],
            output_name=meta.get("output", ("y_mot", 0))[0],
            unit=meta.get("unit", ("rad/V", 0))[0],
            dt_s=_frf_meta(meta, "dt_s", source),
            n_averages=_frf_meta(meta, "n_averages", source),
            method=meta.get("method", ("", 0))[0],
        )
    except ValueError as exc:  # DDFFInputError is one
        raise FRFFileError(f"{source}: {exc}") from exc


def _frf_meta(meta: dict[str, tuple[str, int]], key: str, source: str) -> float | int | None:
    """The ``dt_s`` (float > 0) or ``n_averages`` (int >= 1) metadata, None when absent."""
    if key not in meta:
        return None
    text, no = meta[key]
    want = "a number > 0 (s)" if key == "dt_s" else "an integer >= 1"
    try:
        v: float | int = float(text) if key == "dt_s" else int(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise FRFFileError(f"{source}, line {no}: metadata {key!r}: expected {want}, got {text!r}")
    return v


def _check_header(header: list[str], source: str, no: int) -> None:
    allowed = ({"freq_hz", "re", "im"}, {"freq_hz", "mag_db", "phase_deg"})
    names = set(header)
    if len(names) != len(header):
        raise FRFFileError(f"{source}, line {no}: repeated column in header {header}")
    base = names - {"coherence"}
    if base not in allowed:
        raise FRFFileError(
            f"{source}, line {no}: header must be 'freq_hz,re,im' or 'freq_hz,mag_db,phase_deg' "
            f"(optionally ',coherence'), got {','.join(header)!r}"
        )


def write_frf(path: str | Path, frf: FRFData) -> Path:
    """Write ``frf`` to ``path`` in the FRF file format; returns the path.

    Parameters
    ----------
    path : str or os.PathLike
        Target file (UTF-8 CSV); its directory must exist. An existing file is
        replaced.
    frf : FRFData
        The response to write (see :func:`format_frf`).

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.
    """
    p = as_path("path", path)
    from ._io import write_atomic

    write_atomic(p, format_frf(frf))
    return p


def read_frf(path: str | Path) -> FRFData:
    """Read an FRF file (see the module docstring for the format).

    Parameters
    ----------
    path : str or os.PathLike
        The FRF file (UTF-8 CSV), as :func:`write_frf` writes it.

    Returns
    -------
    FRFData

    Raises
    ------
    FRFFileError
        If the file is missing, a directory, unreadable or not UTF-8 text, or its
        content is invalid (see :func:`parse_frf`).
    """
    p = as_path("path", path)
    text = read_input_file(p, f"cannot read FRF file {str(p)!r}", FRFFileError)
    return parse_frf(text, source=str(p))


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
