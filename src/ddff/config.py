"""Axis configuration files (TOML): sample time, plant model, feedback, conditions.

``ddff init PATH`` writes :data:`TEMPLATE`, the paper's galvano axis, commented.
:func:`load_config` reads a file strictly: an unknown key, a value of the wrong type
or a missing required value raises :class:`~ddff.errors.ConfigError` naming the key
(``plant.modes[1].damping``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import paper
from ._checks import as_path, checked_api
from ._textparse import parse_document
from .data import read_input_file
from .errors import ConfigError, DDFFInputError

try:
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from .feedback import PID, FeedbackDesign, LowPass, Notch
from .plant import DT_RANGE_S as PLANT_DT_RANGE_S
from .plant import ModalPlant, Mode, TFPlant, dead_time_tf
from .scenarios import Condition
from .systems import DelayedSystem, DiscreteTF

if TYPE_CHECKING:
    import numpy as np

    from .structure import FeedforwardStructure

__all__ = [
    "AxisConfig",
    "load_config",
    "parse_config",
    "paper_config",
    "TEMPLATE",
    "config_to_toml",
    "config_to_dict",
]


def _readable(x: float) -> str:
    """``x`` as a TOML float an engineer reads at a glance (``20e-6``), exactly ``x`` when parsed."""
    if x != 0.0 and abs(x) < 0.1:
        for e in (-3, -6, -9):
            text = f"{round(x * 10.0**-e, 9):g}e{e}"
            if 1.0 <= abs(float(text[: text.index("e")])) < 1000.0 and float(text) == x:
                return text
    return repr(float(x))


#: Sample times a config may declare, s: 1 ns (1 GHz) to 10 s (:data:`ddff.plant.DT_RANGE_S`).
DT_RANGE_S = PLANT_DT_RANGE_S

_MODES_COMMENT = "              # one table per vibration mode: k / (s^2 + 2 zeta w s + w^2)"
_CONDITIONS_COMMENT = "              # stroke and target settling time; window = settling .. settling + window_length"


def _template() -> str:
    """The ``ddff init`` template: the paper's axis, generated from :mod:`ddff.paper`."""
    v = _readable
    tp, (m1, m2) = paper.TABLE2_PLANT, paper.TABLE2_MODES
    pid, notches = paper.DEFAULT_PID, paper.DEFAULT_NOTCHES
    lines = [
        "# ddff axis configuration: the galvano scanner of the paper (Table II, k1 = 0.40).",
        "# SI units throughout: s, Hz, rad, V. Every key below is read; unknown keys are errors.",
        "",
        "[axis]",
        'name = "galvo"',
        f"dt_s = {v(paper.SAMPLE_TIME_S):<22}# control period T_s",
        '# unit = "rad"                # position unit of every signal and printed figure ("m" for a stage)',
        f"# band = {v(paper.SETTLING_BAND_RAD):<20}# settling band +-band, in that unit (default: the paper's)",
        '# command_unit = "V"          # unit of the commands u ("N" or "A" for a stage)',
        "",
        "[plant]                      # design model P~(s), eq. (1)",
        '# form = "modal"              # or "tf": num, den (descending powers of s; z^-1 coefficients with',
        '#                             # domain = "z"), dead_time_s -- docs/plant.md',
        f"ksa_nm_per_v = {v(tp['ksa_nm_per_v']):<14}# servo amplifier gain K_sa",
        f"inertia_kgm2 = {v(tp['inertia_kgm2']):<14}# moment of inertia J",
        f"dead_time_s = {v(tp['dead_time_s']):<15}# equivalent dead time L (1 sample computation + 1/2 ZOH)",
    ]
    for i, (f, z, k) in enumerate((m1, m2)):
        lines += [
            "",
            "[[plant.modes]]" + (_MODES_COMMENT if i == 0 else ""),
            f"freq_hz = {v(f)}",
            f"damping = {v(z)}",
            f"coefficient = {v(k)}",
        ]
    lines += [
        "",
        "[plant.discretization]",
        '# method = "tustin"           # or "zoh" (exact hold; then dead_time_s is the transport delay only)',
        'prewarp = "modes"            # "modes" (each mode at its own frequency), "none", or a frequency in Hz',
        'dead_time = "integer+thiran" # "integer+thiran", "thiran", "pade" or "integer"',
        "thiran_order = 1",
        "pade_order = 2",
        "",
        "[feedback]                   # C(z): PID in series with second-order notches, Tustin",
        '# form = "pid+notch"          # or "sos": sos = [[b0, b1, b2, a0, a1, a2], ...]; or "tf": num, den (z^-1)',
        f'prewarp_hz = {v(paper.DEFAULT_PID_PREWARP_HZ):<16}# prewarp frequency of the PID ("none" for plain Tustin)',
        "",
        "[feedback.pid]",
        f"kp = {v(pid['kp']):<24}# V/rad",
        f"integral_hz = {v(pid['integral_hz'])}",
        f"derivative_hz = {v(pid['derivative_hz'])}",
        f"derivative_filter_hz = {v(pid['derivative_filter_hz'])}",
    ]
    for n in notches:
        lines += ["", "[[feedback.notches]]"] + [f"{key} = {v(n[key])}" for key in ("freq_hz", "depth_db", "width_hz")]
    lines += [
        "",
        "# [[feedback.lowpasses]]     # low-pass filters after the notches, Tustin prewarped at the corner",
        "# freq_hz = 8000.0",
        "# order = 2                  # 1: 1/(1 + s/w); 2: w^2/(s^2 + 2 damping w s + w^2)",
        "# damping = 0.7071",
    ]
    lines += [
        "",
        "[design]                     # the data-driven additive FF, Sect. III",
        f"order = {paper.FIR_ORDER:<21}# N: N + 1 FIR taps",
        'basis = "fir"                # "fir" (eq. (21)) or "difference" (same filters, better conditioned)',
        'method = "safe"              # ddff\'s design (below); "paper": motor error only, unconstrained',
        "weights = { motor = 1.0, mirror = 1.0 }  # outputs in the cost (mirror: when the run has y_mir)",
        'effort = "auto"              # weight of |u_aff|^2: "auto" (the knee: +10 % RMS at most), a number, 0',
        "settling = true              # settled inside the band from the target time (a constraint)",
        "margin = 0.1                 # fraction of the band kept for the prediction's miss",
        "max_order = 15               # limits not met with N: try N + 2, N + 4 ... up to this",
        "",
        "[actuator]                   # hard limits of the safe design (the run's u column is needed for u)",
        f"u_limit_v = {v(12.0):<17}# |u| <= 12 V over the record (the model FF alone peaks at 11.5 V in C3)",
        "u_aff_limit_v = 3.0          # |u_aff| <= 3 V: the additive FF is a correction",
        "# slew_limit_v_per_s = 1e6   # |du/dt|",
    ]
    for i, (name, (stroke, n_s)) in enumerate(paper.CONDITIONS_TABLE1.items()):
        lines += [
            "",
            f"[conditions.{name}]" + (_CONDITIONS_COMMENT if i == 0 else ""),
            f"stroke_rad = {v(stroke)}",
            f"settling_samples = {n_s}",
            f"window_length = {paper.WINDOW_LENGTH_SAMPLES}",
        ]
    lines += [
        "",
        "# [feedforward]              # where r, the feedforward and F_a's input come from (docs/design.md)",
        '# structure = "paper"        # r = P~ u_mff, F_a fed by r\' = P~\' u_mff; or "filters": one trajectory x',
        '# [feedforward.reference]    # and, for "filters", three tables of z^-1 coefficients: r = G_r x,',
        "# num = [1.0]                # [feedforward.feedforward] (u_ff = G_u x), [feedforward.fa_input] (s = G_s x)",
        "# den = [1.0]",
        "",
        "[sweep]                      # `ddff sweep`: the spread of the plants drawn around the twin",
        "freq_rel = 0.05              # each modal frequency +-5 % (uniform)",
        "damping_rel = 0.3            # each damping +-30 % (uniform)",
        "coefficient_rel = 0.05       # each modal gain +-5 % (uniform)",
        "gain_rel = 0.05              # the overall gain +-5 % (uniform)",
        "amp_bandwidth_hz = [8e3, 20e3]  # amplifier bandwidth (log-uniform)",
        "dead_time_delta_s = 2e-6     # dead time: the twin's +-2 us (uniform)",
        "friction_scale = [0.5, 2.0]  # Coulomb and viscous friction x0.5..2 (log-uniform)",
        "",
        "[twin]                       # `ddff simulate` and `ddff measure-frf` only",
        'model = "galvo"              # the paper\'s galvano twin (docs/twin.md); "axis" (the default): the',
        "seed = 0                     # plant above as the true machine, with optional deviations:",
        "# gain_error = 0.03           # relative; lag_hz, dead_time_s, noise_rms, quantization, u_limit;",
        "# mode_freq_error, mode_damping_error, coulomb_friction (modal plants) -- docs/plant.md",
    ]
    return "\n".join(lines) + "\n"


#: The ``ddff init`` template (see :func:`_template`).
TEMPLATE = _template()


@dataclass(frozen=True)
class AxisConfig:
    """A parsed axis configuration.

    Attributes
    ----------
    name : str
        Axis label.
    dt : float
        Sample time in s.
    plant : ModalPlant or TFPlant
        Design model: eq. (1) modes (``[plant] form = "modal"``) or a transfer function
        in s or z (``form = "tf"``).
    discretization : dict
        Keyword arguments of the plant's ``discretize`` (``[plant.discretization]``).
    feedback : FeedbackDesign or None
        C(z) as PID + notches (``[feedback] form = "pid+notch"``, the default); None for
        ``"sos"`` / ``"tf"`` (see ``controller_raw``).
    conditions : dict of str to Condition
        Motion conditions.
    order : int
        N of F_a.
    basis : str
        Basis of F_a.
    twin_settings : dict
        The ``[twin]`` table: ``seed``, ``model`` (``"axis"`` or ``"galvo"``) and that
        twin's settings (``"off"`` for None); :meth:`twin` builds the twin from it.
    source : str
        File the configuration came from.
    unit : str
        The position unit (``[axis] unit``, default ``"rad"``): shown in every printed
        figure, with SI prefixes (``format_si``). Signals are in this base unit.
    band : float
        The settling band, in ``unit`` (``[axis] band``, default the paper's 13.2e-6).
    controller_raw : dict or None
        ``[feedback]`` of form ``"sos"`` or ``"tf"``: its coefficients (``feedback`` is
        then None); None for the PID + notches.
    feedforward : dict
        ``[feedforward]``: ``{"structure": "paper"}`` or ``"filters"`` with the
        ``reference``, ``feedforward`` and ``fa_input`` filters (``num``/``den``, z^-1).
    command_unit : str
        The unit of the commands ``u`` (``[axis] command_unit``, default ``"V"``; ``"N"``
        or ``"A"`` for a stage): printed figures and FA.json.
    sweep : dict
        ``[sweep]``: the plant spread of ``ddff sweep`` (:meth:`spread`).
    safe_design : dict
        ``[design]`` ``method`` (``"safe"``, the default, or ``"paper"``), ``weights``,
        ``effort``, ``settling``, ``margin``, ``max_order``, and the ``[actuator]`` limits
        (``u_limit_v``, ``u_aff_limit_v``, ``slew_limit_v_per_s``; None when not set).
    """

    name: str
    dt: float
    plant: ModalPlant | TFPlant
    discretization: dict[str, Any]
    feedback: FeedbackDesign | None
    conditions: dict[str, Condition]
    order: int = paper.FIR_ORDER
    basis: str = "fir"
    twin_settings: dict[str, Any] = field(default_factory=dict)
    source: str = "<string>"
    unit: str = "rad"
    band: float = paper.SETTLING_BAND_RAD
    controller_raw: dict[str, Any] | None = None
    feedforward: dict[str, Any] = field(default_factory=lambda: {"structure": "paper"})
    command_unit: str = "V"
    safe_design: dict[str, Any] = field(
        default_factory=lambda: {
            "method": "safe",
            "weights": {"motor": 1.0, "mirror": 1.0},
            "effort": "auto",
            "settling": True,
            "margin": 0.1,
            "actuator": {"u_limit_v": None, "u_aff_limit_v": None, "slew_limit_v_per_s": None},
            "max_order": None,
        }
    )
    sweep: dict[str, Any] = field(default_factory=lambda: dict(SWEEP_DEFAULTS))

    def model(self) -> DelayedSystem:
        """The discrete design model P~ / P~'."""
        return self.plant.discretize(self.dt, **self.discretization)

    def controller(self) -> DiscreteTF:
        """The discrete feedback controller C(z): the PID + notches, or the given coefficients."""
        if self.feedback is not None:
            return self.feedback.discretize(self.dt)
        return _controller_from_raw(self.controller_raw, self.dt)  # type: ignore[arg-type]

    @property
    def paper_structure(self) -> bool:
        """Whether ``[feedforward]`` is the paper's structure (deadbeat ``u_mff``, ``r``, ``r'``)."""
        return self.feedforward.get("structure", "paper") == "paper"

    def move_commands(self, condition: Condition, n_samples: int) -> tuple[dict[str, np.ndarray], str]:
        """The commands of one move of ``condition`` under ``[feedforward]``, for ``n_samples``.

        The paper's structure: the deadbeat FF designed on the model (:meth:`model`),
        ``u_mff``, ``r`` and ``r_prime``. Any other structure: the minimum-jerk trajectory
        ``x`` (:func:`ddff.structure.point_to_point`) through the structure's filters,
        giving ``u_ff``, ``r`` and ``fa_input``.

        Parameters
        ----------
        condition : Condition
            The move (stroke and target settling samples).
        n_samples : int
            Length of the commands.

        Returns
        -------
        (dict of str to ndarray, str)
            The signals a run file holds (``r``, ``r_prime``, ``u_mff`` for the paper's
            structure; ``x``, ``r``, ``u_ff``, ``fa_input`` otherwise) and a one-line
            description of how they were made.
        """
        if self.paper_structure:
            try:
                ff = condition.design_ff(self.model(), horizon=n_samples)
            except DDFFInputError as exc:  # e.g. a settling_samples the model cannot meet
                raise ConfigError(f"{self.source}: conditions.{condition.name}: {exc}") from exc
            return {"r": ff.r, "r_prime": ff.r_prime, "u_mff": ff.u_mff}, "deadbeat u_mff"
        from .structure import point_to_point

        x = point_to_point(condition.stroke_rad, condition.settling_samples, n_samples)
        sig = self.structure().signals(x)
        signals = {"x": x, "r": sig["r"], "u_ff": sig["u_ff"], "fa_input": sig["fa_input"]}
        return signals, "minimum-jerk trajectory x through the config's filters"

    def structure(self) -> FeedforwardStructure:
        """The two-degree-of-freedom structure of ``[feedforward]`` (the paper's by default).

        Returns
        -------
        FeedforwardStructure
        """
        from .structure import FeedforwardStructure

        if self.paper_structure:
            return FeedforwardStructure.paper(self.model())
        f = {k: DiscreteTF(v["num"], v["den"], self.dt) for k, v in self.feedforward.items() if k != "structure"}
        return FeedforwardStructure(f["reference"], f["feedforward"], f["fa_input"])

    @property
    def twin_seed(self) -> int:
        """Noise seed of the ``[twin]`` table (default 0)."""
        return int(self.twin_settings.get("seed", 0))

    def design_options(
        self, signals: dict[str, Any], *, fa_input: Any = None, rho0_miss_rms: float | None = None
    ) -> tuple[dict[str, Any], list[str]]:
        """Keyword arguments of :func:`ddff.design_additive_ff` for ``[design]`` and ``[actuator]``.

        The safe design takes what the run holds: the mirror when ``y_mir`` was
        measured, the command limits when ``u`` was, the effort term and the ``u_aff``
        limit when F_a's input is known; what it lacks is said in the notes.

        Parameters
        ----------
        signals : dict
            The run's ``"y_mir"`` and ``"u"`` (None or absent when not measured).
        fa_input : array_like, optional
            F_a's input of the run (``r'`` in the paper's structure).
        rho0_miss_rms : float, optional
            The last prediction's miss (guarded iteration), when designing with ``rho0``.

        Returns
        -------
        (dict, list of str)
            The keyword arguments (empty for ``method = "paper"``) and the notes.
        """
        from .constrained import DesignLimits

        sd = self.safe_design
        if sd["method"] != "safe":
            return {}, []
        notes: list[str] = []
        w = {k: v for k, v in sd["weights"].items() if v > 0}
        opts: dict[str, Any] = {}
        y_mir, u = signals.get("y_mir"), signals.get("u")
        if "mirror" in w:
            if y_mir is not None:
                opts["outputs"] = {"y_mir": y_mir}
            else:
                w.pop("mirror")
                notes.append("no y_mir column: the mirror is not in the cost")
        if not w:
            raise ConfigError(
                f"{self.source}: design.weights: only the mirror has a weight and the run has no y_mir column"
            )
        opts["weights"] = w
        act = sd["actuator"]
        if u is not None:
            opts["u"] = u
        elif act["u_limit_v"] is not None or act["slew_limit_v_per_s"] is not None:
            notes.append("no u column: the command limits of [actuator] are not applied")
        if fa_input is not None:
            opts["fa_input"] = fa_input
            opts["effort"] = sd["effort"] or None
        elif sd["effort"] or act["u_aff_limit_v"] is not None:
            notes.append("no F_a input (r_prime, u_mff or fa_input column): no effort term, no u_aff limit")
        opts["limits"] = DesignLimits(
            u_limit=act["u_limit_v"] if u is not None else None,
            u_aff_limit=act["u_aff_limit_v"] if fa_input is not None else None,
            slew_limit=act["slew_limit_v_per_s"] if u is not None else None,
            band=self.band if sd["settling"] else None,
            margin=sd["margin"],
        )
        if sd.get("max_order"):
            opts["max_order"] = max(int(sd["max_order"]), 1)
        if rho0_miss_rms is not None:
            opts["rho0_miss_rms"] = rho0_miss_rms
        return opts, notes

    def spread(self) -> Any:
        """The ``[sweep]`` spread around this config's twin (dead time: the twin's +- the delta).

        Returns
        -------
        PlantSpread
        """
        from .spread import PlantSpread
        from .twin import GalvoTwin

        sw = self.sweep
        base = self.twin()
        dead = float(base.params.dead_time_s) if isinstance(base, GalvoTwin) else 0.0
        delta = float(sw["dead_time_delta_s"])
        try:
            return PlantSpread(
                freq_rel=sw["freq_rel"],
                damping_rel=sw["damping_rel"],
                coefficient_rel=sw["coefficient_rel"],
                gain_rel=sw["gain_rel"],
                amp_bandwidth_hz=tuple(sw["amp_bandwidth_hz"]),
                dead_time_s=(max(dead - delta, 0.0), dead + delta),
                friction_scale=tuple(sw["friction_scale"]),
            )
        except DDFFInputError as exc:
            raise ConfigError(f"{self.source}: [sweep]: {exc}") from exc

    @property
    def twin_model(self) -> str:
        """``[twin] model``: ``"axis"`` (the config's own plant, the default) or ``"galvo"``."""
        return str(self.twin_settings.get("model", "axis"))

    def with_plant(self, plant: ModalPlant | TFPlant) -> AxisConfig:
        """This config with another ``[plant]`` (e.g. the one :func:`ddff.fit_modal` identified).

        Parameters
        ----------
        plant : ModalPlant or TFPlant
            The new plant model.

        Returns
        -------
        AxisConfig
        """
        import dataclasses

        if not isinstance(plant, (ModalPlant, TFPlant)):
            raise DDFFInputError(f"plant must be a ModalPlant or a TFPlant, got {type(plant).__name__}")
        return dataclasses.replace(self, plant=plant)

    def twin(self) -> Any:
        """The digital twin of the ``[twin]`` table at the axis' sample time.

        ``model = "galvo"`` (what the paper's template selects): the galvano twin
        :class:`~ddff.twin.GalvoTwin`, the table's other keys overriding
        :class:`~ddff.twin.TwinParams`. ``model = "axis"`` (the default): the config's
        own plant as the true machine, built by :func:`ddff.axis_twin.axis_twin` --
        linear and exactly the model unless the table sets deviations
        (:data:`AXIS_TWIN_KEYS`; ``"off"`` is None).

        Returns
        -------
        GalvoTwin or AxisTwin

        Raises
        ------
        ConfigError
            A ``[twin]`` value the twin does not accept (naming the key).
        """
        over = {k: (None if v == "off" else v) for k, v in self.twin_settings.items() if k not in ("seed", "model")}
        if self.twin_model == "axis":
            from .axis_twin import axis_twin

            hold = self.discretization.get("method", "tustin") == "tustin" and (
                not isinstance(self.plant, TFPlant) or self.plant.domain == "s"
            )
            for key, value in over.items():
                if isinstance(value, (bool, str, list)):
                    raise ConfigError(f"{self.source}: twin.{key}: expected a number, got {_short(value)}")
            try:
                return axis_twin(self.plant, self.dt, hold_in_model=hold, **over)
            except DDFFInputError as exc:
                raise ConfigError(f"{self.source}: [twin]: {exc}") from exc
        from .twin import GalvoTwin, TwinParams

        for key, value in over.items():
            try:
                TwinParams(**{key: value})
            except DDFFInputError as exc:
                raise ConfigError(f"{self.source}: twin.{key}: {exc}") from exc
        try:
            return GalvoTwin(TwinParams(**over), dt=self.dt)
        except DDFFInputError as exc:
            raise ConfigError(f"{self.source}: [twin]: {exc}") from exc

    def twin_description(self) -> str:
        """One line saying which twin :meth:`twin` builds (printed by ``ddff simulate``).

        Returns
        -------
        str
        """
        if self.twin_model == "galvo":
            return "the galvano twin (twin.model = 'galvo', docs/twin.md)"
        dev = [k for k in self.twin_settings if k not in ("seed", "model")]
        kind = "modal" if isinstance(self.plant, ModalPlant) else f"TF in {self.plant.domain}"
        return f"the config's plant ({kind}), " + (f"with {', '.join(dev)}" if dev else "linear, no deviations")

    def condition(self, name: str) -> Condition:
        """A condition by name, with a clear error listing the ones defined.

        Parameters
        ----------
        name : str
            The condition's name (a key of ``[conditions]``).

        Returns
        -------
        Condition
        """
        if name not in self.conditions:
            raise ConfigError(
                f"condition {name!r} is not defined in {self.source}; defined: {', '.join(self.conditions)}"
            )
        return self.conditions[name]


# ----------------------------------------------------------------------------- parsing
_NUM = (int, float)
#: Largest integer accepted where an integer is expected (as ddff._checks.integer).
_INT_MAX = 2**53
#: Largest Thiran / Padé order accepted (higher orders are numerically meaningless).
_MAX_APPROX_ORDER = 64


class _Table:
    """A TOML table being read: every key must be used exactly as declared.

    Every error is a :class:`ConfigError` starting with ``source`` (the file) and the
    key's path (``plant.modes[1].damping``).
    """

    def __init__(self, data: Any, path: str, source: str = "<string>") -> None:
        self.source = source
        if not isinstance(data, dict):
            raise self.error(f"{path or 'the document'}: must be a table, got {type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def error(self, message: str) -> ConfigError:
        """A ConfigError naming the file: ``"<source>: <message>"``."""
        return ConfigError(f"{self.source}: {message}")

    def _key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ..., *, check=None) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(f"{self._key(key)}: missing required value")
            return default
        v = self.data[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        ok = isinstance(v, kind) and not (isinstance(v, bool) and kind in (_NUM, int, float))
        if not ok:
            want = " or ".join(k.__name__ for k in kinds)
            raise self.error(f"{self._key(key)}: expected {want}, got {type(v).__name__} {_short(v)}")
        if isinstance(v, float) and not math.isfinite(v):
            raise self.error(f"{self._key(key)}: must be finite, got {v!r}")
        if isinstance(v, int) and not isinstance(v, bool):
            if float in kinds:
                try:
                    float(v)
                except OverflowError:
                    raise self.error(
                        f"{self._key(key)}: expected a number within the double range (|x| < 1.8e308), "
                        f"got an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
                    ) from None
            elif abs(v) > _INT_MAX:
                raise self.error(f"{self._key(key)}: expected an integer of reasonable size (|n| <= 2**53), got {v}")
        if check is not None:
            try:
                check(v)
            except DDFFInputError as exc:
                raise self.error(f"{self._key(key)}: {exc}") from exc
        return v

    def number(self, key: str, default: Any = ..., *, minimum: float | None = None, positive: bool = False) -> float:
        """The number at ``key`` as a float (TOML integers accepted), optionally range-checked."""
        v = float(self.get(key, _NUM, default))
        if (positive and not v > 0) or (minimum is not None and v < minimum):
            want = "> 0" if positive else f">= {minimum:g}"
            raise self.error(f"{self._key(key)}: must be {want}, got {v!r}")
        return v

    def table(self, key: str, default: Any = ...) -> _Table:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(f"{self._key(key)}: missing required table")
            return _Table(default, self._key(key), self.source)
        return _Table(self.data[key], self._key(key), self.source)

    def tables(self, key: str) -> list[_Table]:
        self.used.add(key)
        items = self.data.get(key, [])
        if not isinstance(items, list):
            raise self.error(f"{self._key(key)}: expected an array of tables ([[{self._key(key)}]])")
        return [_Table(t, f"{self._key(key)}[{i}]", self.source) for i, t in enumerate(items)]

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise self.error(
                f"{self._key(extra[0])}: unknown key (known here: {', '.join(sorted(self.used)) or 'none'})"
            )


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _build(ctor: Any, where: str, source: str, **kwargs: Any) -> Any:
    try:
        return ctor(**kwargs)
    except DDFFInputError as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from exc


def _prewarp(v: Any) -> Any:
    return None if v == "none" else v


def _below_nyquist(freq_hz: float, dt: float) -> bool:
    """The test of :func:`ddff.systems.tustin_constant`: can Tustin be prewarped at ``freq_hz``."""
    return 2.0 * math.pi * freq_hz * dt / 2.0 < math.pi / 2.0


def _pid_notch(fb: _Table, dt: float, nyquist: str, source: str) -> FeedbackDesign:
    """``[feedback]`` of form ``"pid+notch"``: the PID and the notches."""
    pid_t = fb.table("pid")
    pid = _build(
        PID,
        "feedback.pid",
        source,
        **{k: pid_t.number(k) for k in ("kp", "integral_hz", "derivative_hz", "derivative_filter_hz")},
    )
    pid_t.done()
    notches = []
    for t in fb.tables("notches"):
        notch = _build(Notch, t.path, source, **{k: t.number(k) for k in ("freq_hz", "depth_db", "width_hz")})
        if not _below_nyquist(notch.freq_hz, dt):
            raise t.error(
                f"{t.path}.freq_hz: {notch.freq_hz!r} Hz is not below {nyquist}; a notch is prewarped at its centre"
            )
        notches.append(notch)
        t.done()
    lowpasses = []
    for t in fb.tables("lowpasses"):
        order = t.get("order", int, 2)
        lp = _build(
            LowPass,
            t.path,
            source,
            freq_hz=t.number("freq_hz"),
            order=order,
            damping=t.number("damping", 0.7071067811865476),
        )
        if not _below_nyquist(lp.freq_hz, dt):
            raise t.error(
                f"{t.path}.freq_hz: {lp.freq_hz!r} Hz is not below {nyquist}; a low-pass is prewarped at its corner"
            )
        lowpasses.append(lp)
        t.done()
    pw = _prewarp(fb.get("prewarp_hz", (str, *_NUM), 1000.0))
    if isinstance(pw, str):
        raise fb.error(f"feedback.prewarp_hz: expected a number or 'none', got {pw!r}")
    if pw is not None:
        if not pw > 0:
            raise fb.error(f"feedback.prewarp_hz: must be > 0 Hz (or 'none'), got {pw!r}")
        if not _below_nyquist(float(pw), dt):
            raise fb.error(f"feedback.prewarp_hz: {pw!r} Hz is not below {nyquist}")
    prewarp_hz = None if pw is None else float(pw)
    feedback = _build(
        FeedbackDesign,
        "feedback",
        source,
        pid=pid,
        notches=tuple(notches),
        prewarp_hz=prewarp_hz,
        lowpasses=tuple(lowpasses),
    )
    try:  # values that each pass but give no controller together (an overflow): name the table
        feedback.discretize(dt)
    except DDFFInputError as exc:
        raise fb.error(f"feedback: {exc}") from exc
    return feedback


def _numbers(t: _Table, key: str) -> list[float]:
    """A non-empty list of finite numbers at ``key``, naming the key when it is not."""
    values = t.get(key, list)
    if not values or not all(isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v) for v in values):
        raise t.error(f"{t._key(key)}: expected a non-empty list of finite numbers, got {values!r}")
    return [float(v) for v in values]


def _controller_raw(fb: _Table, form: str, dt: float) -> dict[str, Any]:
    """``[feedback]`` of form ``"sos"`` or ``"tf"``: the coefficients, checked (z^-1 convention)."""
    if form == "sos":
        rows = fb.get("sos", list)
        if not rows:
            raise fb.error("feedback.sos: expected a non-empty list of sections [b0, b1, b2, a0, a1, a2]")
        sos = []
        for i, row in enumerate(rows):
            ok = isinstance(row, list) and len(row) == 6
            ok = ok and all(isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v) for v in row)
            if not ok or row[3] == 0:
                raise fb.error(
                    f"feedback.sos[{i}]: expected 6 finite numbers [b0, b1, b2, a0, a1, a2] with a0 != 0, got {row!r}"
                )
            sos.append([float(v) for v in row])
        raw: dict[str, Any] = {"form": "sos", "sos": sos}
    else:
        raw = {"form": "tf", "num": _numbers(fb, "num"), "den": _numbers(fb, "den")}
        if raw["den"][0] == 0:
            raise fb.error("feedback.den: den[0] must be nonzero (a causal controller)")
    try:
        _controller_from_raw(raw, dt)
    except DDFFInputError as exc:
        raise fb.error(f"feedback: {exc}") from exc
    return raw


def _controller_from_raw(raw: dict[str, Any], dt: float) -> DiscreteTF:
    """C(z) from the coefficients of a ``"sos"`` or ``"tf"`` controller."""
    if raw["form"] == "tf":
        return DiscreteTF(raw["num"], raw["den"], dt)
    out = DiscreteTF(raw["sos"][0][:3], raw["sos"][0][3:], dt)
    for row in raw["sos"][1:]:
        out = out * DiscreteTF(row[:3], row[3:], dt)
    return out


def _feedforward(top: _Table) -> dict[str, Any]:
    """``[feedforward]``: the paper's structure (default) or three filters (z^-1 coefficients)."""
    ffw = top.table("feedforward", {})
    structure = ffw.get("structure", str, "paper")
    if structure not in ("paper", "filters"):
        raise ffw.error(f"feedforward.structure: expected 'paper' or 'filters', got {structure!r}")
    out: dict[str, Any] = {"structure": structure}
    for name in ("reference", "feedforward", "fa_input"):
        if structure == "paper":
            if name in ffw.data:
                raise ffw.error(f"feedforward.{name}: only with feedforward.structure = 'filters'")
            continue
        t = ffw.table(name)
        out[name] = {"num": _numbers(t, "num"), "den": _numbers(t, "den")}
        if out[name]["den"][0] == 0:
            raise t.error(f"{t.path}.den: den[0] must be nonzero (a causal filter)")
        t.done()
    ffw.done()
    return out


_DEAD_TIME_METHODS = ("integer+thiran", "thiran", "pade", "integer")


def _plant(pl: _Table, dt: float, nyquist: str, source: str) -> tuple[ModalPlant | TFPlant, dict[str, Any]]:
    """``[plant]``: eq. (1) modes (``form = "modal"``, the default) or a TF in s or z."""
    form = pl.get("form", str, "modal")
    if form not in ("modal", "tf"):
        raise pl.error(f"plant.form: expected 'modal' or 'tf', got {form!r}")
    dis = pl.table("discretization", {})
    disc: dict[str, Any] = {}
    mode_tables: list[_Table] = []
    if form == "modal":
        for key in ("domain", "num", "den"):
            if key in pl.data:
                raise pl.error(f"plant.{key}: only with plant.form = 'tf' (this plant is 'modal': eq. (1) modes)")
        modes = []
        mode_tables = pl.tables("modes")
        for t in mode_tables:
            modes.append(
                _build(
                    Mode,
                    t.path,
                    source,
                    freq_hz=t.number("freq_hz"),
                    damping=t.number("damping"),
                    coefficient=t.number("coefficient"),
                    mirror_coefficient=t.number("mirror_coefficient") if "mirror_coefficient" in t.data else None,
                )
            )
            t.done()
        plant: ModalPlant | TFPlant = _build(
            ModalPlant,
            "plant",
            source,
            ksa_nm_per_v=pl.number("ksa_nm_per_v"),
            inertia_kgm2=pl.number("inertia_kgm2"),
            dead_time_s=pl.number("dead_time_s"),
            modes=tuple(modes),
        )
        domain = "s"
    else:
        for key in ("ksa_nm_per_v", "inertia_kgm2", "modes"):
            if key in pl.data:
                raise pl.error(f"plant.{key}: only with plant.form = 'modal' (this plant is 'tf': num and den)")
        domain = pl.get("domain", str, "s")
        if domain not in ("s", "z"):
            raise pl.error(f"plant.domain: expected 's' or 'z', got {domain!r}")
        num, den = _numbers(pl, "num"), _numbers(pl, "den")
        if den[0] == 0:
            raise pl.error("plant.den: den[0] must be nonzero")
        plant = _build(
            TFPlant,
            "plant",
            source,
            num=tuple(num),
            den=tuple(den),
            domain=domain,
            dead_time_s=pl.number("dead_time_s", 0.0),
            dt=dt if domain == "z" else None,
        )
    if domain == "s":
        method = dis.get("method", str, "tustin")
        if method not in ("tustin", "zoh"):
            raise dis.error(f"plant.discretization.method: expected 'tustin' or 'zoh', got {method!r}")
        disc["method"] = method
        default_pw = "modes" if form == "modal" else "none"
        if method == "zoh":
            if "prewarp" in dis.data:
                raise dis.error("plant.discretization.prewarp: applies to method = 'tustin' only (this one is 'zoh')")
            dis.used.add("prewarp")
            pw = None if form == "tf" else "modes"
        else:
            pw = _prewarp(dis.get("prewarp", (str, *_NUM), default_pw))
            allowed = "'modes', 'none' or a number" if form == "modal" else "'none' or a number (a TF has no modes)"
            if isinstance(pw, str) and (pw != "modes" or form == "tf"):
                raise dis.error(f"plant.discretization.prewarp: expected {allowed}, got {pw!r}")
            for t, m in zip(mode_tables, getattr(plant, "modes", ()), strict=True):
                if not _below_nyquist(m.freq_hz, dt):
                    raise t.error(
                        f"{t.path}.freq_hz: {m.freq_hz!r} Hz is not below {nyquist}; Tustin maps it below "
                        "Nyquist at another frequency (prewarped at its own with prewarp = \"modes\"): drop the "
                        'mode, or sample it as it aliases with plant.discretization.method = "zoh"'
                    )
            if pw not in (None, "modes"):
                if not pw > 0:
                    raise dis.error(f"plant.discretization.prewarp: must be > 0 Hz, got {pw!r}")
                if not _below_nyquist(float(pw), dt):
                    raise dis.error(f"plant.discretization.prewarp: {pw!r} Hz is not below {nyquist}")
        disc["prewarp"] = pw
    else:
        for key in ("method", "prewarp"):
            if key in dis.data:
                raise dis.error(f"plant.discretization.{key}: not applicable to plant.domain = 'z' (P~'(z) is given)")
    disc["dead_time"] = dis.get("dead_time", str, "integer+thiran")
    disc["thiran_order"] = dis.get("thiran_order", int, 1)
    disc["pade_order"] = dis.get("pade_order", int, 2)
    if disc["dead_time"] not in _DEAD_TIME_METHODS:
        raise dis.error(
            "plant.discretization.dead_time: expected 'integer+thiran', 'thiran', 'pade' or 'integer', "
            f"got {disc['dead_time']!r}"
        )
    for key in ("thiran_order", "pade_order"):
        if not 1 <= disc[key] <= _MAX_APPROX_ORDER:
            raise dis.error(f"plant.discretization.{key}: expected an integer 1..{_MAX_APPROX_ORDER}, got {disc[key]}")
    if disc["dead_time"] != "pade":  # (Padé has no such limit; it would import python-control)
        try:
            dead_time_tf(plant.dead_time_s, dt, method=disc["dead_time"], thiran_order=disc["thiran_order"])
        except DDFFInputError as exc:
            raise dis.error(f"plant.discretization.thiran_order: {exc}") from exc
    try:
        plant.discretize(dt, **disc)
    except DDFFInputError as exc:
        raise pl.error(f"plant: cannot be discretized at axis.dt_s = {dt!r} s: {exc}") from exc
    dis.done()
    pl.done()
    return plant, disc


def _safe_design(de: _Table, top: _Table) -> dict[str, Any]:
    """``[design]`` method, weights, effort, settling, margin and the ``[actuator]`` limits."""
    method = de.get("method", str, "safe")
    if method not in ("safe", "paper"):
        raise de.error(
            f"design.method: expected 'safe' (ddff's) or 'paper' (motor only, unconstrained), got {method!r}"
        )
    weights = de.get("weights", dict, {"motor": 1.0, "mirror": 1.0})
    for key, value in weights.items():
        if key not in ("motor", "mirror"):
            raise de.error(f"design.weights.{key}: unknown output (known: motor, mirror)")
        if isinstance(value, bool) or not isinstance(value, _NUM) or not (math.isfinite(value) and value >= 0):
            raise de.error(f"design.weights.{key}: expected a number >= 0, got {_short(value)}")
    if not any(v > 0 for v in weights.values()):
        raise de.error("design.weights: at least one weight must be > 0")
    effort = de.get("effort", (str, *_NUM), "auto")
    if isinstance(effort, str) and effort != "auto":
        raise de.error(f"design.effort: expected 'auto' or a number >= 0, got {effort!r}")
    if not isinstance(effort, str) and not effort >= 0:
        raise de.error(f"design.effort: expected 'auto' or a number >= 0, got {effort!r}")
    settling = de.get("settling", bool, True)
    max_order = de.get("max_order", int, None) if "max_order" in de.data else None
    de.used.add("max_order")
    if max_order is not None and not 1 <= max_order <= 64:
        raise de.error(f"design.max_order: expected an integer 1..64 (N of the richest F_a tried), got {max_order}")
    margin = de.number("margin", 0.1, minimum=0.0)
    if not margin < 1.0:
        raise de.error(f"design.margin: must be in [0, 1), got {margin!r}")
    act = top.table("actuator", {})
    limits: dict[str, float | None] = {}
    for key in ("u_limit_v", "u_aff_limit_v", "slew_limit_v_per_s"):
        limits[key] = act.number(key, positive=True) if key in act.data else None
        act.used.add(key)
    act.done()
    return {
        "method": method,
        "weights": {k: float(v) for k, v in weights.items()},
        "effort": effort if isinstance(effort, str) else float(effort),
        "settling": settling,
        "margin": margin,
        "actuator": limits,
        "max_order": max_order,
    }


#: ``[sweep]`` defaults: the spread of ``ddff sweep`` around the config's twin.
SWEEP_DEFAULTS: dict[str, Any] = {
    "freq_rel": 0.05,
    "damping_rel": 0.30,
    "coefficient_rel": 0.05,
    "gain_rel": 0.05,
    "amp_bandwidth_hz": [8e3, 20e3],
    "dead_time_delta_s": 2e-6,
    "friction_scale": [0.5, 2.0],
}


def _sweep(top: _Table) -> dict[str, Any]:
    """``[sweep]``: the plant spread (checked by :class:`ddff.spread.PlantSpread` when used)."""
    t = top.table("sweep", {})
    out: dict[str, Any] = {}
    for key, default in SWEEP_DEFAULTS.items():
        if isinstance(default, list):
            v = t.get(key, list, default)
            if len(v) != 2 or not all(isinstance(x, _NUM) and not isinstance(x, bool) and math.isfinite(x) for x in v):
                raise t.error(f"sweep.{key}: expected [low, high], two finite numbers, got {_short(v)}")
            if not 0 < v[0] <= v[1]:
                raise t.error(f"sweep.{key}: expected 0 < low <= high, got {v!r}")
            out[key] = [float(x) for x in v]
        else:
            out[key] = t.number(key, default, minimum=0.0)
    for key in ("freq_rel", "damping_rel", "coefficient_rel", "gain_rel"):
        if not out[key] < 1.0:
            raise t.error(f"sweep.{key}: a relative spread must be below 1, got {out[key]!r}")
    t.done()
    return out


def parse_config(data: dict[str, Any], source: str = "<string>") -> AxisConfig:
    """Build an :class:`AxisConfig` from a parsed TOML document.

    The document is read strictly, as :func:`load_config` describes; the layout is
    that of :data:`TEMPLATE`. Besides types and ranges, what the model and the
    controller need of the sample time is checked here, naming the key: a mode (with
    ``prewarp = "modes"``), a notch or a prewarp frequency at or above Nyquist, and
    Thiran orders the dead time cannot carry.

    Parameters
    ----------
    data : dict
        The TOML document as nested dicts and lists (what :func:`tomllib.loads` or
        :func:`config_to_dict` returns). ``[axis]``, ``[plant]`` and ``[feedback]``
        are required; ``[design]``, ``[conditions]`` and ``[twin]`` are optional.
    source : str, default "<string>"
        Where the document came from (a file name): stored as
        :attr:`AxisConfig.source` and used in error messages.

    Returns
    -------
    AxisConfig

    Raises
    ------
    ConfigError
        Unknown key, wrong type, missing or invalid value: one line naming ``source``
        and the key.
    """
    source = str(source)
    top = _Table(data, "", source)
    axis = top.table("axis")
    name = axis.get("name", str, "axis")
    unit = axis.get("unit", str, "rad")
    command_unit = axis.get("command_unit", str, "V")
    for key, value, eg in (("unit", unit, '"rad" or "m"'), ("command_unit", command_unit, '"V", "A" or "N"')):
        if not value.strip() or any(not c.isprintable() for c in value) or len(value) > 16 or "*/" in value:
            raise ConfigError(f"{source}: axis.{key}: expected a short unit name such as {eg}, got {value!r}")
    band = axis.number("band", paper.SETTLING_BAND_RAD, positive=True)
    dt = axis.number("dt_s", positive=True)
    if not DT_RANGE_S[0] <= dt <= DT_RANGE_S[1]:
        raise ConfigError(
            f"{source}: axis.dt_s: {dt!r} s is outside {DT_RANGE_S[0]:g}..{DT_RANGE_S[1]:g} s "
            "(a control period in seconds: 20e-6 for 50 kHz)"
        )
    axis.done()
    nyquist = f"the Nyquist frequency {0.5 / dt:.6g} Hz of axis.dt_s = {dt!r} s"

    plant, disc = _plant(top.table("plant"), dt, nyquist, source)

    fb = top.table("feedback")
    form = fb.get("form", str, "pid+notch")
    if form not in ("pid+notch", "sos", "tf"):
        raise fb.error(f"feedback.form: expected 'pid+notch', 'sos' or 'tf', got {form!r}")
    if form != "pid+notch":
        for key in ("pid", "notches", "prewarp_hz"):
            if key in fb.data:
                raise fb.error(f"feedback.{key}: only with feedback.form = 'pid+notch' (this file has {form!r})")
        controller_raw = _controller_raw(fb, form, dt)
        fb.done()
        feedback = None
    else:
        controller_raw = None
        feedback = _pid_notch(fb, dt, nyquist, source)
        fb.done()

    de = top.table("design", {})
    order = de.get("order", int, paper.FIR_ORDER)
    if order < 1:
        raise de.error(f"design.order: must be >= 1 (N + 1 taps; F_a(1) = 0 needs two), got {order}")
    basis = de.get("basis", str, "fir")
    if basis not in ("fir", "difference"):
        raise de.error(f"design.basis: expected 'fir' or 'difference', got {basis!r}")
    safe = _safe_design(de, top)
    de.done()

    conds_t = top.table("conditions", {})
    conditions = {}
    for cname in list(conds_t.data):
        t = conds_t.table(cname)
        if "stroke" in t.data and "stroke_rad" in t.data:
            raise t.error(f"{t.path}: give stroke or stroke_rad (the same value), not both")
        stroke = t.number("stroke") if "stroke" in t.data else t.number("stroke_rad")
        t.used.update(("stroke", "stroke_rad"))
        conditions[cname] = _build(
            Condition,
            t.path,
            source,
            name=cname,
            stroke_rad=stroke,
            settling_samples=t.get("settling_samples", int),
            window_length=t.get("window_length", int, 100),
            dt=dt,
        )
        t.done()
    conds_t.done()

    feedforward = _feedforward(top)
    sweep = _sweep(top)
    twin_t = top.table("twin", {})
    twin = _twin_overrides(twin_t)
    top.done()
    return AxisConfig(
        name,
        dt,
        plant,
        disc,
        feedback,
        conditions,
        order,
        basis,
        twin,
        source,
        unit,
        band,
        controller_raw,
        feedforward,
        command_unit,
        safe,
        sweep,
    )


#: ``[twin]`` keys of the axis twin (``model = "axis"``): arguments of :func:`ddff.axis_twin.axis_twin`.
AXIS_TWIN_KEYS = (
    "gain_error",
    "mode_freq_error",
    "mode_damping_error",
    "lag_hz",
    "dead_time_s",
    "noise_rms",
    "quantization",
    "u_limit",
    "coulomb_friction",
)


def _twin_overrides(t: _Table) -> dict[str, Any]:
    """``[twin]``: ``model``, ``seed`` and the overrides of that twin (checked when built)."""
    from .twin import TwinParams

    out: dict[str, Any] = {"seed": t.get("seed", int, 0)}
    if out["seed"] < 0:
        raise t.error(f"twin.seed: must be an integer >= 0, got {out['seed']}")
    model = t.get("model", str, "axis")
    if model not in ("axis", "galvo"):
        raise t.error(
            f"twin.model: expected 'axis' (the config's own plant) or 'galvo' (the paper's twin), got {model!r}"
        )
    out["model"] = model
    galvo = {f.name for f in fields(TwinParams)}
    allowed = galvo if model == "galvo" else set(AXIS_TWIN_KEYS)
    for key in list(t.data):
        if key in ("seed", "model"):
            continue
        if key not in allowed:
            if model == "axis" and key in galvo:
                raise t.error(
                    f"twin.{key}: a parameter of the galvano twin (twin.model = 'galvo'); the axis twin "
                    f"(twin.model = 'axis', the default) takes {', '.join(AXIS_TWIN_KEYS)}"
                )
            if model == "galvo" and key in AXIS_TWIN_KEYS:
                raise t.error(
                    f"twin.{key}: a parameter of the axis twin (twin.model = 'axis'); the galvano twin "
                    "takes the fields of ddff.twin.TwinParams (docs/twin.md)"
                )
            t.done()  # raises "unknown key"
        out[key] = t.get(key, (*_NUM, bool, str, list))
    t.done()
    return out


def paper_config() -> AxisConfig:
    """The paper's axis: the config ``ddff init`` writes (:data:`TEMPLATE`), parsed.

    Returns
    -------
    AxisConfig
    """
    return parse_config(tomllib.loads(TEMPLATE), "the paper's axis")


def load_config(path: str | Path) -> AxisConfig:
    """Read and validate an axis configuration file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file (UTF-8; a leading byte-order mark is dropped), laid out as
        :data:`TEMPLATE`.

    Returns
    -------
    AxisConfig
        The configuration, with ``source`` set to ``path``.

    Raises
    ------
    ConfigError
        Missing file, a directory, not UTF-8 text, TOML syntax error, unknown key,
        wrong type, missing or invalid value (see :func:`parse_config`).
    """

    p = as_path("path", path)
    label = f"config file {path}"
    text = read_input_file(p, label, ConfigError)
    data = parse_document(tomllib.loads, text, label, ConfigError, tomllib.TOMLDecodeError, "TOML", "a config file")
    return parse_config(data, str(p))


_PID_KEYS = ("kp", "integral_hz", "derivative_hz", "derivative_filter_hz")


def _plant_to_dict(cfg: AxisConfig) -> dict[str, Any]:
    """``[plant]`` of :func:`config_to_dict`."""
    d = cfg.discretization
    dis: dict[str, Any] = {}
    if "method" in d:
        dis["method"] = d["method"]
        if d["method"] == "tustin":
            pw = d.get("prewarp")
            dis["prewarp"] = "none" if pw is None else (float(pw) if isinstance(pw, (int, float)) else pw)
    dis.update(
        dead_time=d.get("dead_time", "integer+thiran"),
        thiran_order=int(d.get("thiran_order", 1)),
        pade_order=int(d.get("pade_order", 2)),
    )
    p = cfg.plant
    if isinstance(p, TFPlant):
        return {
            "form": "tf",
            "domain": p.domain,
            "num": [float(v) for v in p.num],
            "den": [float(v) for v in p.den],
            "dead_time_s": float(p.dead_time_s),
            "discretization": dis,
        }
    return {
        "ksa_nm_per_v": p.ksa_nm_per_v,
        "inertia_kgm2": p.inertia_kgm2,
        "dead_time_s": p.dead_time_s,
        "modes": [
            {"freq_hz": m.freq_hz, "damping": m.damping, "coefficient": m.coefficient}
            | ({} if m.mirror_coefficient is None else {"mirror_coefficient": m.mirror_coefficient})
            for m in p.modes
        ],
        "discretization": dis,
    }


def config_to_dict(cfg: AxisConfig) -> dict[str, Any]:
    """``cfg`` as the TOML document :func:`parse_config` reads (nested dicts and lists).

    Parameters
    ----------
    cfg : AxisConfig
        The configuration.

    Returns
    -------
    dict
    """
    if not isinstance(cfg, AxisConfig):
        raise DDFFInputError(f"cfg must be an AxisConfig, got {type(cfg).__name__}")
    fb = cfg.feedback
    doc: dict[str, Any] = {
        "axis": {
            "name": cfg.name,
            "dt_s": float(cfg.dt),
            "unit": cfg.unit,
            "command_unit": cfg.command_unit,
            "band": float(cfg.band),
        },
        "plant": _plant_to_dict(cfg),
        "feedback": dict(cfg.controller_raw)
        if fb is None
        else {
            "prewarp_hz": "none" if fb.prewarp_hz is None else float(fb.prewarp_hz),
            "pid": {k: float(getattr(fb.pid, k)) for k in _PID_KEYS},
            "notches": [{"freq_hz": n.freq_hz, "depth_db": n.depth_db, "width_hz": n.width_hz} for n in fb.notches],
            **(
                {
                    "lowpasses": [
                        {"freq_hz": lp.freq_hz, "order": lp.order, "damping": lp.damping} for lp in fb.lowpasses
                    ]
                }
                if fb.lowpasses
                else {}
            ),
        },
        "design": {
            "order": int(cfg.order),
            "basis": cfg.basis,
            "method": cfg.safe_design["method"],
            "weights": dict(cfg.safe_design["weights"]),
            "effort": cfg.safe_design["effort"],
            "settling": bool(cfg.safe_design["settling"]),
            "margin": float(cfg.safe_design["margin"]),
            **({"max_order": int(cfg.safe_design["max_order"])} if cfg.safe_design.get("max_order") else {}),
        },
        "conditions": {
            c.name: {
                "stroke_rad": c.stroke_rad,
                "settling_samples": c.settling_samples,
                "window_length": c.window_length,
            }
            for c in cfg.conditions.values()
        },
    }
    if cfg.sweep != SWEEP_DEFAULTS:
        doc["sweep"] = {k: (list(v) if isinstance(v, list) else v) for k, v in cfg.sweep.items()}
    act = {k: float(v) for k, v in cfg.safe_design["actuator"].items() if v is not None}
    if act:
        doc["actuator"] = act
    if not cfg.paper_structure:
        doc["feedforward"] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in cfg.feedforward.items()}
    if cfg.twin_settings:
        doc["twin"] = dict(cfg.twin_settings)
    return doc


def config_to_toml(cfg: AxisConfig, *, header: str = "") -> str:
    """Write ``cfg`` back as TOML (round-trips through :func:`load_config`).

    The document is written by ``tomli-w`` (strings of any content are quoted
    correctly); ``header`` becomes ``#`` comment lines on top.

    Parameters
    ----------
    cfg : AxisConfig
        The configuration.
    header : str
        Text for the leading comment (any number of lines).

    Returns
    -------
    str
    """
    import tomli_w

    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + tomli_w.dumps(config_to_dict(cfg))


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
