"""Several measured runs: grouped by move, averaged, matched to a condition, checked.

What ``ddff design`` does with its ``--data`` runs before it designs, as library
functions on :class:`~ddff.data.MeasuredRun`:

* :func:`same_move` / :func:`group_moves`: a move is known by its reference ``r``
  (and its length); runs of the same move are grouped, in the order given.
* :func:`mean_run`: several runs of one move, made with the same F_a, averaged
  sample by sample -- after checking that they are one move and that their ``y_mot``
  differ by no more than their noise (a run of another F_a would be averaged into
  nonsense).
* :func:`condition_of`: the config's condition whose deadbeat reference is a run's
  ``r`` (with several moves each run's window is its condition's).
* :func:`check_run_structure`: the logged command signals checked against the
  config's feedforward structure; F_a's input signal (for the peak ``|u_aff|``).
* :func:`design_provenance`: the ``provenance`` of an FA.json designed from run files.

Every function names the runs in its messages by ``labels`` (default: each run's
:attr:`~ddff.data.MeasuredRun.source`), so a caller can name them as its user typed
them (``ddff design`` passes ``"--data PATH"``). Bad input raises
:class:`~ddff.errors.DDFFInputError`.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._checks import ROUNDOFF, as_path, checked_api, positive_float, side
from .data import MeasuredRun, read_input_file
from .errors import DataFileError, DDFFInputError, RunDataError

if TYPE_CHECKING:
    from .config import AxisConfig
    from .scenarios import Condition
    from .systems import DelayedSystem

__all__ = [
    "SAME_MOVE_RTOL",
    "CONDITION_RTOL",
    "NOISE_FACTOR",
    "same_move",
    "group_moves",
    "mean_run",
    "condition_of",
    "check_run_structure",
    "check_run_data",
    "check_stroke",
    "design_provenance",
]

#: Two runs are one move when their ``r`` agree to this times ``max |r|`` (a logged
#: reference is the same numbers each time the move is made).
SAME_MOVE_RTOL = 1e-9

#: A run is a condition's move when its ``r`` and the condition's deadbeat reference
#: agree to this times ``max |r|`` (the run's ``r`` went through a file).
CONDITION_RTOL = 1e-6

#: Runs averaged may differ in ``y_mot`` by up to ``NOISE_FACTOR * sqrt(2)`` times the
#: largest noise RMS estimated from their second differences
#: (:func:`ddff.constrained.estimate_noise_rms`): the difference of two runs of white
#: noise of RMS ``s`` has RMS ``sqrt(2) s``.
NOISE_FACTOR = 5.0

#: Sample times of runs averaged agree to this (relative): files read against one
#: config's ``dt_s`` always do.
_DT_RTOL = 1e-4


def _check_runs(runs: object, name: str = "runs") -> list[MeasuredRun]:
    """``runs`` as a list of :class:`MeasuredRun`, or a DDFFInputError naming ``name``."""
    if isinstance(runs, MeasuredRun) or not isinstance(runs, Sequence):
        raise DDFFInputError(f"{name} must be a list of MeasuredRun, got {type(runs).__name__}")
    out = list(runs)
    for k, run in enumerate(out):
        if not isinstance(run, MeasuredRun):
            raise DDFFInputError(f"{name}[{k}] must be a MeasuredRun, got {type(run).__name__}")
    return out


def _check_run(run: object, name: str = "run") -> MeasuredRun:
    if not isinstance(run, MeasuredRun):
        raise DDFFInputError(f"{name} must be a MeasuredRun, got {type(run).__name__}")
    return run


def _labels(labels: Sequence[str] | None, runs: list[MeasuredRun]) -> list[str]:
    if labels is None:
        return [run.source for run in runs]
    if isinstance(labels, str) or not isinstance(labels, Sequence):
        raise DDFFInputError(f"labels must be a list of str, got {type(labels).__name__}")
    out = [str(label) for label in labels]
    if len(out) != len(runs):
        raise DDFFInputError(f"labels must name each of the {len(runs)} runs, got {len(out)}")
    return out


def _scale(r: np.ndarray) -> float:
    """``max |r|``, or 1 for a reference that is zero throughout."""
    return float(np.max(np.abs(r))) or 1.0


def same_move(a: MeasuredRun, b: MeasuredRun, *, rtol: float = SAME_MOVE_RTOL) -> bool:
    """True when ``b`` is a run of ``a``'s move: the same length and the same ``r``.

    Parameters
    ----------
    a : MeasuredRun
        The reference run; its ``max |r|`` sets the scale.
    b : MeasuredRun
        The run compared with it.
    rtol : float, default :data:`SAME_MOVE_RTOL`
        Largest ``max |a.r - b.r|`` accepted, relative to ``max |a.r|`` (> 0).

    Returns
    -------
    bool
        ``a.n_samples == b.n_samples`` and ``max |a.r - b.r| <= rtol * max |a.r|``
        (a reference zero throughout: ``<= rtol``).

    Raises
    ------
    DDFFInputError
        ``a`` or ``b`` is not a :class:`~ddff.data.MeasuredRun`, or ``rtol`` not > 0.
    """
    a, b = _check_run(a, "a"), _check_run(b, "b")
    rtol = positive_float("rtol", rtol)
    return a.n_samples == b.n_samples and _within(a["r"], b["r"], rtol)


def _within(r: np.ndarray, other: np.ndarray, rtol: float) -> bool:
    """``max |r - other| <= rtol max |r|``, a difference at the limit to round-off included.

    The samples are positions of magnitude up to ``max(|r|, |other|)``, each good to
    :data:`ddff._checks.ROUNDOFF` of it (a reference computed by a design, written and read
    back), so their difference is too: one within that of the limit is at the limit.
    """
    scale = _scale(r)
    magnitude = max(float(np.max(np.abs(r))), float(np.max(np.abs(other))))
    return bool(side(float(np.max(np.abs(r - other))), rtol * scale, ROUNDOFF * magnitude) <= 0)


def group_moves(runs: Sequence[MeasuredRun], *, rtol: float = SAME_MOVE_RTOL) -> list[list[int]]:
    """The runs grouped by move (the same ``r``), as indices into ``runs``.

    A run joins the first group whose first run it is the move of (:func:`same_move`);
    the groups come in the order of their first run, the indices in each in the order
    given.

    Parameters
    ----------
    runs : sequence of MeasuredRun
        The runs (may be empty).
    rtol : float, default :data:`SAME_MOVE_RTOL`
        Tolerance of :func:`same_move`.

    Returns
    -------
    list of list of int
        One list of indices per move; together they hold each index once.

    Raises
    ------
    DDFFInputError
        ``runs`` is not a sequence of :class:`~ddff.data.MeasuredRun`, or ``rtol`` not > 0.

    Examples
    --------
    >>> import numpy as np
    >>> from ddff.data import MeasuredRun
    >>> from ddff.runs import group_moves
    >>> run = lambda s: MeasuredRun({"r": s * np.ones(4), "y_mot": s * np.ones(4)}, 1e-3)
    >>> group_moves([run(1.0), run(2.0), run(1.0)])
    [[0, 2], [1]]
    """
    runs = _check_runs(runs)
    rtol = positive_float("rtol", rtol)
    groups: list[list[int]] = []
    for k, run in enumerate(runs):
        for group in groups:
            if same_move(runs[group[0]], run, rtol=rtol):
                group.append(k)
                break
        else:
            groups.append([k])
    return groups


def mean_run(runs: Sequence[MeasuredRun], *, labels: Sequence[str] | None = None) -> MeasuredRun:
    """One run, or the sample-by-sample mean of several runs of one move made with the same F_a.

    Averaging runs of one move lowers the measurement noise in the design's data by
    ``sqrt(n)``. The runs must be one move (:func:`same_move` with the first), share
    their sample time, and their ``y_mot`` must differ from the first's by at most
    ``NOISE_FACTOR * sqrt(2)`` times the largest noise RMS of the runs (estimated from
    second differences, :func:`ddff.constrained.estimate_noise_rms`) plus
    ``SAME_MOVE_RTOL * max |r|``: a run made with another F_a (or another machine
    state) differs by its changed motion and is refused.

    Parameters
    ----------
    runs : sequence of MeasuredRun
        At least one run. A single run is returned as it is.
    labels : sequence of str, optional
        How messages name each run (default: their ``source``), e.g. ``"--data a.csv"``.

    Returns
    -------
    MeasuredRun
        The mean of the columns all runs have, with the first run's ``dt`` and
        ``meta`` and ``source`` ``"mean of n runs"`` (no ``ignored`` columns).

    Raises
    ------
    DDFFInputError
        No run; not a sequence of :class:`~ddff.data.MeasuredRun`; ``labels`` not one
        per run; a run of another move (another ``r`` or length) or sample time; a
        ``y_mot`` that differs from the first's by far more than the noise.

    Examples
    --------
    >>> import numpy as np
    >>> from ddff.data import MeasuredRun
    >>> from ddff.runs import mean_run
    >>> r = np.linspace(0.0, 1.0, 50)
    >>> noise = 1e-6 * np.random.default_rng(0).standard_normal((2, 50))
    >>> a = MeasuredRun({"r": r, "y_mot": r + noise[0]}, 1e-3)
    >>> b = MeasuredRun({"r": r, "y_mot": r + noise[1]}, 1e-3)
    >>> m = mean_run([a, b])
    >>> bool(np.allclose(m["y_mot"], (a["y_mot"] + b["y_mot"]) / 2, rtol=0.0, atol=1e-15)), m.source
    (True, 'mean of 2 runs')
    >>> shifted = MeasuredRun({"r": r, "y_mot": r + noise[1] + 1e-4}, 1e-3)  # another F_a
    >>> try:
    ...     mean_run([a, shifted], labels=["a.csv", "b.csv"])
    ... except ValueError as exc:
    ...     print(str(exc).split(",")[0])
    b.csv: its y_mot differs from a.csv's by 9.99e-05 RMS
    """
    runs = _check_runs(runs)
    names = _labels(labels, runs)
    if not runs:
        raise DDFFInputError("runs must hold at least one MeasuredRun, got none")
    if len(runs) == 1:
        return runs[0]
    first = runs[0]
    scale = _scale(first["r"])
    for label, other in zip(names[1:], runs[1:], strict=True):
        if not same_move(first, other):
            raise DDFFInputError(
                f"{label}: not the move of {names[0]} (another r or length); runs averaged must be runs of the "
                "same move made with the same F_a"
            )
        if not math.isclose(other.dt, first.dt, rel_tol=_DT_RTOL):
            raise DDFFInputError(
                f"{label}: sample time {other.dt!r} s differs from {names[0]}'s {first.dt!r} s; runs averaged "
                "must share one sample time"
            )
    from .constrained import estimate_noise_rms

    noise = max(estimate_noise_rms(r["y_mot"], 0) for r in runs)
    for label, other in zip(names[1:], runs[1:], strict=True):
        diff = float(np.sqrt(np.mean((other["y_mot"] - first["y_mot"]) ** 2)))
        limit = NOISE_FACTOR * math.sqrt(2.0) * noise + SAME_MOVE_RTOL * scale
        magnitude = max(float(np.max(np.abs(other["y_mot"]))), float(np.max(np.abs(first["y_mot"]))))
        if side(diff, limit, ROUNDOFF * magnitude) > 0:  # differences of positions: good to ROUNDOFF of them
            raise DDFFInputError(
                f"{label}: its y_mot differs from {names[0]}'s by {diff:.3g} RMS, far more than their "
                f"noise ({noise:.3g} RMS): runs averaged must be made with the same F_a (and the same machine state)"
            )
    columns = [k for k in first.signals if all(k in r.signals for r in runs)]
    mean = {k: np.mean([r[k] for r in runs], axis=0) for k in columns}
    return MeasuredRun(mean, first.dt, source=f"mean of {len(runs)} runs", meta=dict(first.meta))


def condition_of(
    run: MeasuredRun,
    cfg: AxisConfig,
    *,
    model: DelayedSystem | None = None,
    rtol: float = CONDITION_RTOL,
    label: str | None = None,
) -> Condition:
    """The config's condition whose deadbeat reference is this run's ``r`` (a move is known by its r).

    Each condition's deadbeat FF (:meth:`ddff.scenarios.Condition.design_ff`, over the
    run's length) gives its reference ``r``; the first that equals the run's to
    ``rtol * max |r|`` is the run's condition. With runs of several moves, each run's
    window and stroke are its condition's.

    Parameters
    ----------
    run : MeasuredRun
        A run made with the deadbeat FF of one of the config's conditions.
    cfg : AxisConfig
        The axis config: its ``conditions``.
    model : DelayedSystem, optional
        The design model (default ``cfg.model()``; pass it to avoid discretizing again).
    rtol : float, default :data:`CONDITION_RTOL`
        Largest ``max |r - r_condition|`` accepted, relative to ``max |r|`` (> 0).
    label : str, optional
        How the message names the run (default: its ``source``).

    Returns
    -------
    Condition
        The condition of the run's move.

    Raises
    ------
    DDFFInputError
        ``run`` not a :class:`~ddff.data.MeasuredRun`, ``rtol`` not > 0, or the run's
        ``r`` is the move of none of the config's conditions.
    """
    run = _check_run(run)
    rtol = positive_float("rtol", rtol)
    label = run.source if label is None else str(label)
    if model is None:
        model = cfg.model()
    for cond in cfg.conditions.values():
        r = cond.design_ff(model, horizon=run.n_samples).r
        if r.size == run.n_samples and _within(run["r"], r, rtol):
            return cond
    raise DDFFInputError(
        f"{label}: its r is the move of none of the config's conditions ({', '.join(cfg.conditions)}); "
        "with several moves each run's window is its condition's (simulate them with ddff simulate --condition, "
        "or add the condition to [conditions])"
    )


def check_run_structure(
    run: MeasuredRun,
    cfg: AxisConfig,
    *,
    model: DelayedSystem | None = None,
    label: str | None = None,
) -> np.ndarray | None:
    """Check what a run's logged commands say of how it was made against the config's structure.

    With the paper's structure (``[feedforward] structure = "paper"``) the logged
    ``u_mff`` and ``r_prime`` must follow ``r = P~ u_mff`` and ``r' = P~' u_mff``; with
    ``"filters"`` the logged ``u_ff`` and ``fa_input`` must follow the config's
    ``G_r``, ``G_u``, ``G_s`` (:func:`ddff.structure.check_structure`). What is not
    logged is not checked.

    Parameters
    ----------
    run : MeasuredRun
        The learning run.
    cfg : AxisConfig
        The axis config: its ``[feedforward]`` structure and design model.
    model : DelayedSystem, optional
        The design model (default ``cfg.model()``).
    label : str, optional
        How the message names the run (default: its ``source``).

    Returns
    -------
    ndarray or None
        F_a's input signal, for the peak ``|u_aff|``: the logged ``r_prime`` (paper;
        else ``P~'`` applied to a logged ``u_mff``) or ``fa_input`` (filters); None when
        the run logs neither.

    Raises
    ------
    DDFFInputError
        ``run`` not a :class:`~ddff.data.MeasuredRun`, or a logged signal that does not
        follow the structure (its relative residual, named in the paper's column names
        ``u_mff`` / ``r_prime`` for the paper's structure).
    """
    from .structure import FeedforwardStructure, check_structure

    run = _check_run(run)
    label = run.source if label is None else str(label)
    paper_structure = cfg.paper_structure
    if paper_structure and model is None:
        model = cfg.model()
    if paper_structure and (run.get("u_mff") is not None or run.get("r_prime") is not None):
        try:
            check_structure(
                FeedforwardStructure.paper(model), run["r"], u_ff=run.get("u_mff"), fa_input=run.get("r_prime")
            )
        except DDFFInputError as exc:
            _swapped(FeedforwardStructure.paper(model), run, label, "u_mff", "r_prime", exc)
            text = str(exc).replace("u_ff ", "u_mff ", 1).replace("fa_input ", "r_prime ", 1)
            raise DDFFInputError(
                f"{label}: {text}; the design assumes r = P~ u_mff and F_a fed by r' = P~' u_mff "
                "with the config's P~ (docs/checks.md)"
            ) from exc
    if not paper_structure and (run.get("u_ff") is not None or run.get("fa_input") is not None):
        try:
            check_structure(cfg.structure(), run["r"], u_ff=run.get("u_ff"), fa_input=run.get("fa_input"))
        except DDFFInputError as exc:
            _swapped(cfg.structure(), run, label, "u_ff", "fa_input", exc)
            raise DDFFInputError(
                f"{label}: {exc}; the design assumes r = G_r x, u_ff = G_u x and F_a fed by G_s x with "
                "the config's [feedforward] filters (docs/checks.md)"
            ) from exc
    fa_input = run.get("r_prime") if paper_structure else run.get("fa_input")
    if paper_structure and fa_input is None and run.get("u_mff") is not None:
        fa_input = model.delay_free.filter(run["u_mff"])  # type: ignore[union-attr]
    return fa_input


def _swapped(structure: object, run: MeasuredRun, label: str, ff: str, fa: str, exc: Exception) -> None:
    """The logged commands fit ``y_mot`` where they do not fit ``r``: say the columns are swapped."""
    from .structure import check_structure

    try:
        check_structure(structure, run["y_mot"], u_ff=run.get(ff), fa_input=run.get(fa))  # type: ignore[arg-type]
    except DDFFInputError:
        return
    raise RunDataError(
        f"{label}: the columns r and y_mot look swapped: the logged {ff} gives the column y_mot as its reference "
        "(r = P~ u_mff), not the column r"
    ) from exc


def design_provenance(
    data: str,
    paths: Sequence[str | Path],
    *,
    config: str | Path,
    command: str,
    created: _dt.datetime | None = None,
) -> dict[str, str]:
    """The ``provenance`` of an FA.json designed from run files (:func:`ddff.fafile.save_fa`).

    Parameters
    ----------
    data : str
        How the design names its data (``"a.csv + b.csv"``, ``"C1.csv ; C2.csv"``).
    paths : sequence of str or Path
        The run files, each hashed (SHA-256) in this order.
    config : str or Path
        The axis config the design used.
    command : str
        The command line that made the design (``"ddff design --config ..."``).
    created : datetime, optional
        When (default: now); a naive datetime is taken as UTC.

    Returns
    -------
    dict of str to str
        ``data``, ``data_sha256`` (the files' hex digests, space-separated),
        ``config``, ``created_utc`` (``YYYY-MM-DDTHH:MM:SSZ``) and ``command``.

    Raises
    ------
    DataFileError
        A run file that cannot be read.
    DDFFInputError
        A path that is not a str or Path.
    """
    digests = []
    for k, p in enumerate(paths):
        path = as_path(f"paths[{k}]", p)
        raw = read_input_file(path, f"data file {p}", DataFileError, binary=True)
        digests.append(hashlib.sha256(raw).hexdigest())
    when = _dt.datetime.now(_dt.timezone.utc) if created is None else created
    if when.tzinfo is not None:
        when = when.astimezone(_dt.timezone.utc)
    return {
        "data": str(data),
        "data_sha256": " ".join(digests),
        "config": str(config),
        "created_utc": when.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "command": str(command),
    }


def check_run_data(run: MeasuredRun, window: tuple[int, int], *, label: str | None = None) -> None:
    """Refuse a learning run the design cannot use, before anything else is checked of it.

    The checks of :func:`ddff.sanity.check_learning_runs` (``r`` moves, the record
    starts at rest, ``y_mot`` follows ``r``) that :func:`ddff.design_additive_ff` makes
    too, run first, so that a run of the wrong kind is refused for what is wrong with it
    rather than for a consequence (its logged commands not matching the structure). Its
    warnings are left to the design, which repeats the checks.

    Parameters
    ----------
    run : MeasuredRun
        The learning run.
    window : (int, int)
        ``(M_st, M_ed)`` of the design.
    label : str, optional
        How to name the run (default ``run.source``).

    Raises
    ------
    RunDataError
        The run is too short for the window, or fails a check (the message says which).
    """
    import warnings

    from ._checks import check_window
    from .errors import DataWarning
    from .sanity import check_learning_runs

    if not isinstance(run, MeasuredRun):
        raise DDFFInputError(f"run must be a MeasuredRun, got {type(run).__name__}")
    name = label if label is not None else run.source
    r, y = run["r"], run["y_mot"]
    window = check_window(window, r.size, data="the run")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            check_learning_runs(r[None, :], y[None, :], window)
    except RunDataError as exc:
        raise RunDataError(f"{name}: {exc}") from exc


def check_stroke(run: MeasuredRun, stroke: float, m_ed: int, *, unit: str = "rad", label: str | None = None) -> None:
    """Refuse a run whose ``r`` does not settle at the condition's stroke (another unit, another move).

    The data checks compare ``y_mot`` with ``r`` (:func:`ddff.sanity.check_learning_runs`);
    a file whose every column is in another unit (µrad for rad) passes them. The condition
    the design is for knows the stroke: ``r(M_ed)`` must be within a factor 2 of it.

    Parameters
    ----------
    run : MeasuredRun
        The learning run (``r`` column).
    stroke : float
        The condition's stroke, in ``unit`` (nonzero).
    m_ed : int
        Last sample of the window.
    unit : str
        The position unit, for the message.
    label : str, optional
        How to name the run (default ``run.source``).

    Raises
    ------
    RunDataError
        ``r(M_ed) / stroke`` outside 0.5..2.
    """
    if not isinstance(run, MeasuredRun):
        raise DDFFInputError(f"run must be a MeasuredRun, got {type(run).__name__}")
    name = label if label is not None else run.source
    r = run["r"]
    if not (math.isfinite(stroke) and stroke != 0):
        raise DDFFInputError(f"stroke must be a finite nonzero number, got {stroke!r}")
    if not 0 <= m_ed < r.size:
        raise RunDataError(
            f"{name}: {r.size} samples, too short for the window ending at sample {m_ed} (M_ed): record the "
            "move to its end"
        )
    ratio = float(r[m_ed]) / float(stroke)
    tol = ROUNDOFF * abs(ratio)  # r's last bits: at either end to round-off, the range (inclusive) holds
    if not (side(ratio, 0.5, tol) >= 0 and side(ratio, 2.0, tol) <= 0):
        raise RunDataError(
            f"{name}: r settles at {float(r[m_ed]):.4g} {unit}, {ratio:.3g} times the condition's stroke "
            f"{stroke:g} {unit}: a different unit (the files are in {unit}), or another move?"
        )


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
