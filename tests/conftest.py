import os
import sys
from pathlib import Path

import pytest

# One BLAS/OpenMP thread, unless the environment asks for more. The suite's arrays are
# small: a second thread only spins, and on the shared 2-core machine, with another job
# running, OpenBLAS's waiting threads made some tests ten times slower (test_batch_loop.py
# 11 s against 0.2 s). numpy reads this when it loads, which is after this file (pytest
# imports no numpy first); subprocesses of the tests (ddff commands, pool and Dask
# workers) inherit it. benchmarks/run.py pins the same three for the same reason.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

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


@pytest.fixture(scope="session")
def dask_cluster():
    """A Dask ``LocalCluster`` of 2 single-threaded worker processes on 127.0.0.1 only,
    started once for the session (a start, its workers' first imports and its close are
    ~2.5 s). Skipped without ``distributed``.

    A test that kills a worker starts a cluster of its own: a nanny's replacement of a
    killed worker was not always back within a minute, and the next test needs two."""
    pytest.importorskip("distributed")
    from _cluster import local_cluster

    with local_cluster() as cluster:
        yield cluster
