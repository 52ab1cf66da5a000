"""Every public function, class and method documents each of its parameters.

As python-control's docstring test does: for every name a module lists in ``__all__``
(and the public methods and properties of public classes), every parameter of the
signature appears in the numpydoc ``Parameters`` section (classes: ``Parameters`` or
``Attributes``), either alone (``rho : ...``) or in a group (``r, y0 : ...``). A
parameter named only in prose does not count. Deprecated aliases, documented as
such, are exempt from listing parameters (they point to the new name).
"""

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import ddff

MODULES = sorted(
    m.name for m in pkgutil.iter_modules(ddff.__path__) if not m.name.startswith("_") and not m.name.startswith("cli")
)


def _sections(doc: str) -> dict[str, str]:
    """numpydoc sections of ``doc`` by title."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {}
    current = "summary"
    i = 0
    while i < len(lines):
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()) and lines[i].strip():
            current = lines[i].strip()
            i += 2
            continue
        out.setdefault(current, []).append(lines[i])
        i += 1
    return {k: "\n".join(v) for k, v in out.items()}


def _documented(section: str) -> set[str]:
    names = set()
    for line in section.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0] if " : " in line else line
            for part in head.split(","):
                names.add(part.strip().lstrip("*"))
    return names


def _params(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [
        p.name
        for p in sig.parameters.values()
        if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ] + [f"**{p.name}" for p in sig.parameters.values() if p.kind is p.VAR_KEYWORD]


def _deprecated(obj) -> bool:
    return "deprecated" in (inspect.getdoc(obj) or "").lower()[:200]


def _targets():
    seen = set()
    for mod_name in MODULES:
        mod = importlib.import_module(f"ddff.{mod_name}")
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or id(obj) in seen:
                continue
            if getattr(obj, "__module__", "").split(".")[0] != "ddff":
                continue
            seen.add(id(obj))
            yield f"{mod_name}.{name}", obj, "class" if inspect.isclass(obj) else "function"
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if isinstance(meth, (staticmethod, classmethod)):
                        meth = meth.__func__  # the function behind it: its parameters count too
                    if meth_name.startswith("_") or not inspect.isfunction(meth):
                        continue
                    yield f"{mod_name}.{name}.{meth_name}", meth, "method"


TARGETS = list(_targets())


@pytest.mark.parametrize(("qualname", "obj", "kind"), TARGETS, ids=[t[0] for t in TARGETS])
def test_parameters_are_documented(qualname, obj, kind):
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{qualname} has no docstring"
    if _deprecated(obj):
        return
    if kind == "class":
        params = [f.name for f in dataclasses.fields(obj) if f.init] if dataclasses.is_dataclass(obj) else _params(obj)
        if getattr(obj, "_is_protocol", False):
            params = []  # a typing.Protocol's signature is typing's own (*args, **kwargs)
        sec = _sections(doc)
        documented = _documented(sec.get("Parameters", "")) | _documented(sec.get("Attributes", ""))
    else:
        params = _params(obj)
        documented = _documented(_sections(doc).get("Parameters", ""))
    missing = [p for p in params if p not in documented and p.lstrip("*") not in documented]
    assert not missing, f"{qualname}: parameters not in its Parameters section: {missing}"


def test_the_test_sees_a_missing_parameter():
    def f(a: int, b: int) -> int:
        """Add.

        Parameters
        ----------
        a : int
            One.
        """
        return a + b

    documented = _documented(_sections(f.__doc__).get("Parameters", ""))
    assert [p for p in _params(f) if p not in documented] == ["b"]
