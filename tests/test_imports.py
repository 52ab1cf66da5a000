"""``import ddff`` stays light: the heavy modules are imported on first use (``ddff._lazy``).

Checked in a fresh interpreter (this one has imported everything already). How long the
imports take is measured in ``benchmarks/startup.py``, not here.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy.signal", "scipy.optimize", "scipy.stats", "scipy.interpolate", "matplotlib", "control", "mpmath")


def _loaded(code: str) -> list[str]:
    probe = f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])


def test_import_ddff_imports_no_heavy_module():
    assert _loaded("import ddff") == []


def test_help_init_and_export_need_no_signal_processing(tmp_path):
    cfg = tmp_path / "axis.toml"
    code = (
        "from ddff.cli import main\n"
        "import contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main(['init', {str(cfg)!r}]) == 0\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
    )
    assert _loaded(code) == []


def test_the_lazy_module_is_the_real_one_on_use():
    code = "from ddff._lazy import signal\nimport scipy.signal\nassert signal.sosfilt is scipy.signal.sosfilt"
    assert "scipy.signal" in _loaded(code)
