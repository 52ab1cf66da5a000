"""ci/oldest.txt pins each direct dependency to the lower bound pyproject.toml declares (extras too).

CI runs the suite a second time on those pins (.ci/run): a bound raised or lowered in one
file and not the other would make that run test something else than what is declared.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
#: ``name[extras]>=version`` with an optional environment marker after ``;``.
REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9._-]+)(?:\[([^\]]*)\])?\s*>=\s*([0-9][0-9.]*)\s*(?:;(.*))?$")


def _name(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _release(version: str) -> tuple[int, ...]:
    """``1.24`` and ``1.24.0`` are the same release."""
    parts = [int(p) for p in version.split(".")]
    while len(parts) > 1 and parts[-1] == 0:
        parts.pop()
    return tuple(parts)


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "ci" / "oldest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep and version.strip(), f"ci/oldest.txt: {line!r} is not a name==version pin"
            pins[_name(name)] = version.strip()
    return pins


def _direct() -> list[tuple[str, list[str], str, str | None]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    out = []
    optional = [req for group in project["optional-dependencies"].values() for req in group]  # test, dask
    for req in [*project["dependencies"], *optional]:
        m = REQUIREMENT.match(req)
        assert m, f"pyproject.toml: {req!r} has no '>=' lower bound"
        name, extras, version, marker = m.groups()
        out.append((_name(name), [_name(e) for e in (extras or "").split(",") if e.strip()], version, marker))
    return out


def test_every_direct_dependency_is_pinned_to_its_lower_bound():
    pins = _pins()
    for name, extras, bound, marker in _direct():
        if marker is not None and name not in pins:
            continue  # for other Pythons only (tomli below 3.11)
        assert name in pins, f"ci/oldest.txt does not pin {name} (pyproject.toml: >={bound})"
        assert _release(pins[name]) == _release(bound), (
            f"{name}: pyproject.toml says >={bound}, ci/oldest.txt {pins[name]}"
        )
        for extra in extras:  # dask[distributed]: distributed is released with dask, same version
            assert _release(pins.get(extra, "0")) == _release(bound), f"ci/oldest.txt must pin {extra}=={pins[name]}"
