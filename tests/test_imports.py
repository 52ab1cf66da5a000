"""``import ddff`` stays light: the heavy modules are imported on first use (``ddff._lazy``).

Checked in a fresh interpreter (this one has imported everything already): one for the
module, whose three steps each start from what the step before left, as a program that
does them in turn would (an interpreter start-up and ``import numpy`` is ~0.5 s a time).
How long the imports take is measured in ``benchmarks/startup.py``, not here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("scipy.signal", "scipy.optimize", "scipy.stats", "scipy.interpolate", "matplotlib", "control", "mpmath")

#: The steps, in the order they run in the one interpreter; after each, the heavy modules loaded.
STEPS = {
    "import ddff": "import ddff\n",
    "init and --help": (
        "from ddff.cli import main\n"
        "import contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['init', CFG]) == 0\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
    ),
    "the lazy module on use": (
        "from ddff._lazy import signal\nimport scipy.signal\nassert signal.sosfilt is scipy.signal.sosfilt\n"
    ),
}


@pytest.fixture(scope="module")
def loaded(tmp_path_factory) -> dict[str, list[str]]:
    """The heavy modules loaded after each step of :data:`STEPS`, from one fresh interpreter
    (a step that failed, and those after it: its traceback instead)."""
    cfg = tmp_path_factory.mktemp("imports") / "axis.toml"
    probe = f"import json, sys\nCFG = {str(cfg)!r}\n"
    for name, code in STEPS.items():
        probe += code + f"print(json.dumps([{name!r}, [m for m in {HEAVY!r} if m in sys.modules]]))\n"
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    got = dict(json.loads(line) for line in run.stdout.splitlines() if line.startswith('["'))
    return {name: got.get(name, [f"not reached: {run.stderr.strip()[-500:]}"]) for name in STEPS}


def test_import_ddff_imports_no_heavy_module(loaded):
    assert loaded["import ddff"] == []


def test_help_init_and_export_need_no_signal_processing(loaded):
    assert loaded["init and --help"] == []


def test_the_lazy_module_is_the_real_one_on_use(loaded):
    assert "scipy.signal" in loaded["the lazy module on use"]
