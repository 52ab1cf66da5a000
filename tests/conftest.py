import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """One ``ddff reproduce --joint --out DIR --seed 0`` per test session, shared by every
    test that needs its files (schema, figures, report, determinism, the joint designs).

    ``--joint`` writes everything the plain run writes, the same bytes for the plain part
    (the joint designs run after the three conditions, from their own random streams), plus
    the joint section: one run serves the tests of both."""
    from ddff.cli import main

    d = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--joint", "--out", str(d), "--seed", "0"]) == 0
    return d
