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
from typing import Any

from .errors import ConfigError, DDFFInputError

try:
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from .feedback import PID, FeedbackDesign, Notch
from .plant import ModalPlant, Mode
from .scenarios import Condition
from .systems import DelayedSystem, DiscreteTF

__all__ = ["AxisConfig", "load_config", "parse_config", "TEMPLATE", "config_to_toml"]

TEMPLATE = """\
# ddff axis configuration: the galvano scanner of the paper (Table II, k1 = 0.40).
# SI units throughout: s, Hz, rad, V. Every key below is read; unknown keys are errors.

[axis]
name = "galvo"
dt_s = 20e-6                 # control period T_s

[plant]                      # design model P~(s), eq. (1)
ksa_nm_per_v = 3.00e-3       # servo amplifier gain K_sa
inertia_kgm2 = 1.62e-6       # moment of inertia J
dead_time_s = 29.49e-6       # equivalent dead time L (1 sample computation + 1/2 ZOH)

[[plant.modes]]              # one table per vibration mode: k / (s^2 + 2 zeta w s + w^2)
freq_hz = 2925.0
damping = 6.77e-3
coefficient = 0.40

[[plant.modes]]
freq_hz = 6053.0
damping = 8.23e-3
coefficient = -1.54

[plant.discretization]
prewarp = "modes"            # "modes" (each mode at its own frequency), "none", or a frequency in Hz
dead_time = "integer+thiran" # "integer+thiran", "thiran", "pade" or "integer"
thiran_order = 1
pade_order = 2

[feedback]                   # C(z): PID in series with second-order notches, Tustin
prewarp_hz = 1000.0          # prewarp frequency of the PID ("none" for plain Tustin)

[feedback.pid]
kp = 5000.0                  # V/rad
integral_hz = 100.0
derivative_hz = 250.0
derivative_filter_hz = 3000.0

[[feedback.notches]]
freq_hz = 2925.0
depth_db = 20.0
width_hz = 800.0

[[feedback.notches]]
freq_hz = 6053.0
depth_db = 20.0
width_hz = 800.0

[design]                     # the data-driven additive FF, Sect. III
order = 7                    # N: N + 1 FIR taps
basis = "fir"                # "fir" (eq. (21)) or "difference" (same filters, better conditioned)

[conditions.C1]              # stroke and target settling time; window = settling .. settling + window_length
stroke_rad = 0.5e-3
settling_samples = 24
window_length = 100

[conditions.C2]
stroke_rad = 1.0e-3
settling_samples = 32
window_length = 100

[conditions.C3]
stroke_rad = 2.0e-3
settling_samples = 36
window_length = 100

[twin]                       # `ddff simulate` only: overrides of ddff.twin.TwinParams defaults
seed = 0
"""


@dataclass(frozen=True)
class AxisConfig:
    """A parsed axis configuration.

    Attributes
    ----------
    name : str
        Axis label.
    dt : float
        Sample time in s.
    plant : ModalPlant
        Design model parameters, eq. (1).
    discretization : dict
        Keyword arguments of :meth:`ModalPlant.discretize`.
    feedback : FeedbackDesign
        C(z).
    conditions : dict of str to Condition
        Motion conditions.
    order : int
        N of F_a.
    basis : str
        Basis of F_a.
    twin : dict
        Overrides for the digital twin (``seed`` plus TwinParams fields).
    source : str
        File the configuration came from.
    """

    name: str
    dt: float
    plant: ModalPlant
    discretization: dict[str, Any]
    feedback: FeedbackDesign
    conditions: dict[str, Condition]
    order: int = 7
    basis: str = "fir"
    twin: dict[str, Any] = field(default_factory=dict)
    source: str = "<string>"

    def model(self) -> DelayedSystem:
        """The discrete design model P~ / P~'."""
        return self.plant.discretize(self.dt, **self.discretization)

    def controller(self) -> DiscreteTF:
        """The discrete feedback controller C(z)."""
        return self.feedback.discretize(self.dt)

    def condition(self, name: str) -> Condition:
        """A condition by name, with a clear error listing the ones defined."""
        if name not in self.conditions:
            raise ConfigError(
                f"condition {name!r} is not defined in {self.source}; defined: {', '.join(self.conditions)}"
            )
        return self.conditions[name]


# ----------------------------------------------------------------------------- parsing
_NUM = (int, float)


class _Table:
    """A TOML table being read: every key must be used exactly as declared."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{path or 'file'} must be a table, got {type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def _key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ..., *, check=None) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ConfigError(f"{self._key(key)}: missing required value")
            return default
        v = self.data[key]
        ok = isinstance(v, kind) and not (isinstance(v, bool) and kind in (_NUM, int, float))
        if not ok:
            want = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise ConfigError(f"{self._key(key)}: expected {want}, got {type(v).__name__} {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"{self._key(key)}: must be finite, got {v!r}")
        if check is not None:
            try:
                check(v)
            except DDFFInputError as exc:
                raise ConfigError(f"{self._key(key)}: {exc}") from exc
        return v

    def table(self, key: str, default: Any = ...) -> _Table:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ConfigError(f"{self._key(key)}: missing required table")
            return _Table(default, self._key(key))
        return _Table(self.data[key], self._key(key))

    def tables(self, key: str) -> list[_Table]:
        self.used.add(key)
        items = self.data.get(key, [])
        if not isinstance(items, list):
            raise ConfigError(f"{self._key(key)}: expected an array of tables ([[{self._key(key)}]])")
        return [_Table(t, f"{self._key(key)}[{i}]") for i, t in enumerate(items)]

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise ConfigError(
                f"{self._key(extra[0])}: unknown key (known here: {', '.join(sorted(self.used)) or 'none'})"
            )


def _build(ctor: Any, where: str, **kwargs: Any) -> Any:
    try:
        return ctor(**kwargs)
    except DDFFInputError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _prewarp(v: Any) -> Any:
    return None if v == "none" else v


def parse_config(data: dict[str, Any], source: str = "<string>") -> AxisConfig:
    """Build an :class:`AxisConfig` from a parsed TOML document."""
    top = _Table(data, "")
    axis = top.table("axis")
    name = axis.get("name", str, "axis")
    dt = float(axis.get("dt_s", _NUM))
    if dt <= 0:
        raise ConfigError(f"axis.dt_s: must be > 0, got {dt}")
    axis.done()

    pl = top.table("plant")
    modes = []
    for t in pl.tables("modes"):
        modes.append(
            _build(
                Mode,
                t.path,
                freq_hz=float(t.get("freq_hz", _NUM)),
                damping=float(t.get("damping", _NUM)),
                coefficient=float(t.get("coefficient", _NUM)),
            )
        )
        t.done()
    plant = _build(
        ModalPlant,
        "plant",
        ksa_nm_per_v=float(pl.get("ksa_nm_per_v", _NUM)),
        inertia_kgm2=float(pl.get("inertia_kgm2", _NUM)),
        dead_time_s=float(pl.get("dead_time_s", _NUM)),
        modes=tuple(modes),
    )
    dis = pl.table("discretization", {})
    disc = {
        "prewarp": _prewarp(dis.get("prewarp", (str, *_NUM), "modes")),
        "dead_time": dis.get("dead_time", str, "integer+thiran"),
        "thiran_order": dis.get("thiran_order", int, 1),
        "pade_order": dis.get("pade_order", int, 2),
    }
    if isinstance(disc["prewarp"], str) and disc["prewarp"] != "modes":
        raise ConfigError(
            f"plant.discretization.prewarp: expected 'modes', 'none' or a number, got {disc['prewarp']!r}"
        )
    if disc["dead_time"] not in ("integer+thiran", "thiran", "pade", "integer"):
        raise ConfigError(
            "plant.discretization.dead_time: expected 'integer+thiran', 'thiran', 'pade' or 'integer', "
            f"got {disc['dead_time']!r}"
        )
    dis.done()
    pl.done()

    fb = top.table("feedback")
    pid_t = fb.table("pid")
    pid = _build(
        PID,
        "feedback.pid",
        **{
            k: float(pid_t.get(k, _NUM))
            for k in ("kp", "integral_hz", "derivative_hz", "derivative_filter_hz")
        },
    )
    pid_t.done()
    notches = []
    for t in fb.tables("notches"):
        notches.append(
            _build(Notch, t.path, **{k: float(t.get(k, _NUM)) for k in ("freq_hz", "depth_db", "width_hz")})
        )
        t.done()
    pw = _prewarp(fb.get("prewarp_hz", (str, *_NUM), 1000.0))
    if isinstance(pw, str):
        raise ConfigError(f"feedback.prewarp_hz: expected a number or 'none', got {pw!r}")
    feedback = FeedbackDesign(pid, tuple(notches), None if pw is None else float(pw))
    fb.done()

    de = top.table("design", {})
    order = de.get("order", int, 7)
    if order < 0:
        raise ConfigError(f"design.order: must be >= 0, got {order}")
    basis = de.get("basis", str, "fir")
    if basis not in ("fir", "difference"):
        raise ConfigError(f"design.basis: expected 'fir' or 'difference', got {basis!r}")
    de.done()

    conds_t = top.table("conditions", {})
    conditions = {}
    for cname in list(conds_t.data):
        t = conds_t.table(cname)
        conditions[cname] = _build(
            Condition,
            t.path,
            name=cname,
            stroke_rad=float(t.get("stroke_rad", _NUM)),
            settling_samples=t.get("settling_samples", int),
            window_length=t.get("window_length", int, 100),
            dt=dt,
        )
        t.done()
    conds_t.done()

    twin_t = top.table("twin", {})
    twin = _twin_overrides(twin_t)
    top.done()
    return AxisConfig(name, dt, plant, disc, feedback, conditions, order, basis, twin, source)


def _twin_overrides(t: _Table) -> dict[str, Any]:
    from .twin import TwinParams

    allowed = {f.name: f for f in fields(TwinParams)}
    out: dict[str, Any] = {"seed": t.get("seed", int, 0)}
    for key in list(t.data):
        if key == "seed":
            continue
        if key not in allowed:
            t.done()  # raises "unknown key"
        out[key] = t.get(key, (*_NUM, bool, str, list))
    t.done()
    return out


def load_config(path: str | Path) -> AxisConfig:
    """Read and validate an axis configuration file.

    Raises
    ------
    ConfigError
        Missing file, TOML syntax error, unknown key, wrong type or missing value.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise ConfigError(f"config file {path}: not found") from exc
    except OSError as exc:
        raise ConfigError(f"config file {path}: cannot read ({exc.strerror})") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path}: not valid TOML ({exc})") from exc
    return parse_config(data, str(p))


def config_to_toml(cfg: AxisConfig, *, header: str = "") -> str:
    """Write ``cfg`` back as TOML (round-trips through :func:`load_config`)."""

    def num(v: float) -> str:
        return repr(float(v))

    lines = [f"# {ln}" for ln in header.splitlines()] + [
        "[axis]",
        f'name = "{cfg.name}"',
        f"dt_s = {num(cfg.dt)}",
        "",
        "[plant]",
        f"ksa_nm_per_v = {num(cfg.plant.ksa_nm_per_v)}",
        f"inertia_kgm2 = {num(cfg.plant.inertia_kgm2)}",
        f"dead_time_s = {num(cfg.plant.dead_time_s)}",
        "",
    ]
    for m in cfg.plant.modes:
        lines += [
            "[[plant.modes]]",
            f"freq_hz = {num(m.freq_hz)}",
            f"damping = {num(m.damping)}",
            f"coefficient = {num(m.coefficient)}",
            "",
        ]
    d = cfg.discretization
    pw = d.get("prewarp", "modes")
    lines += [
        "[plant.discretization]",
        f"prewarp = {num(pw) if isinstance(pw, (int, float)) else repr(pw or 'none')}",
        f'dead_time = "{d.get("dead_time", "integer+thiran")}"',
        f"thiran_order = {d.get('thiran_order', 1)}",
        f"pade_order = {d.get('pade_order', 2)}",
        "",
    ]
    fb = cfg.feedback
    lines += (
        [
            "[feedback]",
            f"prewarp_hz = {num(fb.prewarp_hz) if fb.prewarp_hz is not None else repr('none')}",
            "",
            "[feedback.pid]",
        ]
        + [
            f"{k} = {num(getattr(fb.pid, k))}"
            for k in ("kp", "integral_hz", "derivative_hz", "derivative_filter_hz")
        ]
        + [""]
    )
    for n in fb.notches:
        lines += [
            "[[feedback.notches]]",
            f"freq_hz = {num(n.freq_hz)}",
            f"depth_db = {num(n.depth_db)}",
            f"width_hz = {num(n.width_hz)}",
            "",
        ]
    lines += ["[design]", f"order = {cfg.order}", f'basis = "{cfg.basis}"', ""]
    for c in cfg.conditions.values():
        lines += [
            f"[conditions.{c.name}]",
            f"stroke_rad = {num(c.stroke_rad)}",
            f"settling_samples = {c.settling_samples}",
            f"window_length = {c.window_length}",
            "",
        ]
    if cfg.twin:
        lines += ["[twin]"] + [f"{k} = {_toml_value(v)}" for k, v in cfg.twin.items()] + [""]
    return "\n".join(lines).replace("'", '"')


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return f'"{v}"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"
