import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """One ``ddff reproduce --out DIR --seed 0`` per test session, shared by every test that
    needs its files (schema, figures, report, determinism, the docs)."""
    from ddff.cli import main

    d = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(d), "--seed", "0"]) == 0
    return d
