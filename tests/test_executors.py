"""ddff._executors.map_unordered: in this process, a local process pool, a Dask cluster.

The functions the workers run live in a small module written to a temporary directory
that is put on ``sys.path`` (and on ``PYTHONPATH`` for the ``dask worker`` processes):
pool and cluster workers import it by name, as they import ``ddff.sweep`` in real use.
The Dask tests start their clusters on 127.0.0.1 only and are skipped without
``distributed``.

Nothing here measures speed. A test waits for the event it checks (the processes gone,
the scheduler's tasks forgotten, the client closed) up to :data:`DEADLINE_S`, which only
bounds a hang: on a loaded 2-core machine a pool's processes take seconds to start and
to end. Where a test must tell "terminated" from "waited for", the calls that must not
be waited for sleep :data:`SLOW_CALL_S`, twice the deadline.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import multiprocessing
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import ddff._executors as ex
from _cluster import local_cluster
from _events import DEADLINE_S, wait_until
from ddff.errors import DDFFInputError

#: Seconds the calls sleep that a test must see terminated, not waited for.
SLOW_CALL_S = 2 * DEADLINE_S

HELPERS = "ddff_executor_test_helpers"
HELPERS_SOURCE = textwrap.dedent(
    '''
    """Functions for tests/test_executors.py, importable by pool and cluster workers."""
    import os
    import signal
    import time


    def square_slowly(x):
        time.sleep(0.001)
        return x * x


    def square_50ms(x):
        time.sleep(0.05)
        return x * x


    def fail_on_five(x):
        if x == 5:
            raise ValueError(f"bad input {x}")
        time.sleep(0.01)
        return x


    def describe(job):
        return repr(job)


    def first_fast(x):
        time.sleep(0 if x == 0 else SLOW_CALL_S)
        return x


    def first_fast_1s(x):
        time.sleep(0 if x == 0 else 1)
        return x


    def interrupt_parent_1s(x):
        if x == 0:
            os.kill(os.getppid(), signal.SIGINT)
        time.sleep(1)
        return x


    def interrupt_parent(x):
        if x == 0:
            os.kill(os.getppid(), signal.SIGINT)
        time.sleep(SLOW_CALL_S)
        return x
    '''
)

EXPECTED = {(i, i * i) for i in range(50)}


@pytest.fixture(scope="module")
def helpers(tmp_path_factory):
    """The helper module, importable here and in every worker started after this."""
    d = tmp_path_factory.mktemp("executor_helpers")
    (d / f"{HELPERS}.py").write_text(HELPERS_SOURCE.replace("SLOW_CALL_S", repr(SLOW_CALL_S)), encoding="utf-8")
    sys.path.insert(0, str(d))
    try:
        mod = importlib.import_module(HELPERS)
        mod.directory = d
        yield mod
    finally:
        sys.path.remove(str(d))
        sys.modules.pop(HELPERS, None)


@pytest.fixture
def cluster(helpers, dask_cluster):
    """The session's LocalCluster (tests/conftest.py), its workers able to import the helper
    module: the directory is put on their ``sys.path`` (they may have started before it was
    on this process's)."""
    distributed = pytest.importorskip("distributed")
    with distributed.Client(dask_cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=DEADLINE_S)
        d = str(helpers.directory)
        client.run(lambda: sys.path.insert(0, d) if d not in sys.path else None)  # a lambda: pickled by value
    return dask_cluster


def _scheduler_address(path: Path) -> str | None:
    """The address in a ``--scheduler-file``, None while it is not (completely) written."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))["address"]
    except (OSError, ValueError, KeyError):
        return None


def _new_children(before: set[int]) -> list[multiprocessing.process.BaseProcess]:
    return [p for p in multiprocessing.active_children() if p.pid not in before]


# (1) every backend gives the same (item, result) pairs -----------------------------------


@pytest.mark.parametrize("workers", [1, 2])
def test_in_process_and_pool_give_every_result(helpers, workers):
    got = list(ex.map_unordered(helpers.square_slowly, range(50), workers=workers))
    assert len(got) == 50 and set(got) == EXPECTED


def test_in_process_runs_here_in_order():
    pid = os.getpid()
    got = list(ex.map_unordered(lambda x: (x, os.getpid()), [3, 1, 2], workers=1))
    assert got == [(3, (3, pid)), (1, (1, pid)), (2, (2, pid))]


def test_local_cluster_gives_the_same_results(helpers, cluster):
    got = list(ex.map_unordered(helpers.square_slowly, range(50), scheduler=cluster.scheduler_address))
    assert len(got) == 50 and set(got) == EXPECTED


def test_tuple_items_reach_fn_unchanged(helpers, cluster):
    """Items shaped like a sweep's jobs (config JSON, source, seed, index, None)."""
    jobs = [('{"axis": {"dt_s": 2e-05}}', "axis.toml", 0, i, None) for i in range(6)]
    expected = sorted((job, repr(job)) for job in jobs)
    assert sorted(ex.map_unordered(helpers.describe, jobs, workers=2)) == expected
    assert sorted(ex.map_unordered(helpers.describe, jobs, scheduler=cluster.scheduler_address)) == expected


def test_dask_cli_cluster_gives_the_same_results(helpers, tmp_path):
    """A real ``dask scheduler`` and two ``dask worker`` processes."""
    distributed = pytest.importorskip("distributed")
    sched_file = tmp_path / "scheduler.json"
    path = [str(helpers.directory), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    dask = [sys.executable, "-m", "dask"]
    procs: list[subprocess.Popen] = []
    logs = []

    def start(name: str, args: list[str]) -> None:
        log = open(tmp_path / f"{name}.log", "wb")  # noqa: SIM115 - closed in the finally
        logs.append(log)
        procs.append(subprocess.Popen(dask + args, env=env, stdout=log, stderr=subprocess.STDOUT))

    try:
        start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                            "--scheduler-file", str(sched_file)])  # fmt: skip
        assert wait_until(lambda: _scheduler_address(sched_file) is not None), "no scheduler file"
        address = _scheduler_address(sched_file)
        for i in range(2):
            start(f"worker{i}", ["worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                 "--no-dashboard", "--host", "127.0.0.1"])  # fmt: skip
        with distributed.Client(address, timeout=DEADLINE_S, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=DEADLINE_S)
        got = list(ex.map_unordered(helpers.square_slowly, range(50), scheduler=address))
        assert len(got) == 50 and set(got) == EXPECTED
    finally:
        # the workers first (their nanny says goodbye to the scheduler), then the scheduler
        for group in (procs[1:], procs[:1]):
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=5)
        for log in logs:
            log.close()


# (2) a worker killed mid-run: every item still comes back exactly once ---------------------


@pytest.mark.filterwarnings("ignore::UserWarning")  # the scheduler's note on the lost worker
def test_killed_worker_loses_no_item_and_repeats_none(helpers):
    """On a cluster of its own (started after the helper module is on sys.path): the
    session's cluster must keep its two workers for the other tests."""
    distributed = pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    with (
        local_cluster() as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        pids = list(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        got = []
        for pair in ex.map_unordered(helpers.square_50ms, range(20), scheduler=cluster.scheduler_address):
            got.append(pair)
            if len(got) == 5:
                psutil.Process(pids[0]).kill()  # SIGKILL: no goodbye to the scheduler
        assert not psutil.pid_exists(pids[0]) or psutil.Process(pids[0]).status() == psutil.STATUS_ZOMBIE
    assert sorted(got) == [(i, i * i) for i in range(20)]


# (3) an exception of fn propagates ---------------------------------------------------------


@pytest.mark.parametrize("workers", [1, 2])
def test_exception_propagates_in_process_and_pool(helpers, workers):
    before = {p.pid for p in multiprocessing.active_children()}
    with pytest.raises(ValueError, match="bad input 5"):
        for _ in ex.map_unordered(helpers.fail_on_five, range(20), workers=workers):
            pass
    assert wait_until(lambda: not _new_children(before)), "pool processes left running"


def test_exception_propagates_from_cluster(helpers, cluster):
    with pytest.raises(ValueError, match="bad input 5"):
        for _ in ex.map_unordered(helpers.fail_on_five, range(20), scheduler=cluster.scheduler_address, retries=1):
            pass


# (4) stopping early leaves nothing running -------------------------------------------------


@pytest.mark.parametrize("how", ["close", "break"])
def test_stopping_early_ends_the_pool_processes(helpers, how):
    """The other calls sleep SLOW_CALL_S: the processes are terminated, not waited for."""
    before = {p.pid for p in multiprocessing.active_children()}
    t0 = time.monotonic()
    gen = ex.map_unordered(helpers.first_fast, range(10), workers=2)
    if how == "close":
        assert next(gen) == (0, 0)
        assert _new_children(before), "no pool processes?"
        gen.close()
    else:
        for pair in gen:
            assert pair == (0, 0)
            break
        del gen  # a for loop's generator is closed when collected
    assert wait_until(lambda: not _new_children(before)), "pool processes left running"
    assert time.monotonic() - t0 < DEADLINE_S, "the pool waited for the calls instead of ending them"


@pytest.fixture
def ctrl_c():
    """SIGINT raises KeyboardInterrupt in this process while the test runs, whatever it
    inherited: a suite started in the background of a script (``... &``, as CI runners and
    ``nohup`` do) has SIGINT ignored, and the Ctrl-C a test sends would never arrive."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to the parent process")
def test_ctrl_c_ends_the_pool_processes(helpers, ctrl_c):
    before = {p.pid for p in multiprocessing.active_children()}
    with pytest.raises(KeyboardInterrupt):
        for _ in ex.map_unordered(helpers.interrupt_parent, range(6), workers=2):
            pass
    assert wait_until(lambda: not _new_children(before)), "pool processes left running"


def test_ctrl_c_in_process_propagates():
    def interrupted(x):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        list(ex.map_unordered(interrupted, range(3), workers=1))


def test_stopping_early_cancels_the_cluster_work(helpers, cluster):
    scheduler = cluster.scheduler
    clients_before = set(scheduler.clients)
    gen = ex.map_unordered(helpers.first_fast_1s, range(20), scheduler=cluster.scheduler_address)
    assert next(gen) == (0, 0)
    assert len(scheduler.tasks) > 0 and set(scheduler.clients) != clients_before
    gen.close()
    # the 19 seconds of queued work are forgotten and our client is gone
    assert wait_until(lambda: not scheduler.tasks), f"{len(scheduler.tasks)} tasks left on the scheduler"
    assert wait_until(lambda: set(scheduler.clients) == clients_before), "the client was not closed"


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to the parent process")
def test_ctrl_c_cancels_the_cluster_work(helpers, cluster, ctrl_c):
    """A LocalCluster's worker processes are children of this one (of its nannies)."""
    scheduler = cluster.scheduler
    clients_before = set(scheduler.clients)
    with pytest.raises(KeyboardInterrupt):
        for _ in ex.map_unordered(helpers.interrupt_parent_1s, range(20), scheduler=cluster.scheduler_address):
            pass
    assert wait_until(lambda: not scheduler.tasks), f"{len(scheduler.tasks)} tasks left on the scheduler"
    assert wait_until(lambda: set(scheduler.clients) == clients_before), "the client was not closed"


# (5) bad input: no dask, no scheduler at the address, bad arguments ------------------------


def test_missing_dask_is_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    with pytest.raises(DDFFInputError) as info:
        ex.map_unordered(abs, [1], scheduler="tcp://127.0.0.1:8786")
    assert str(info.value) == "scheduler needs dask.distributed: pip install 'ddff[dask]'"


def test_unreachable_scheduler_names_the_address(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(ex, "CONNECT_TIMEOUT_S", 0.25)  # nobody listens: the whole wait is this
    with contextlib.closing(__import__("socket").socket()) as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    t0 = time.monotonic()
    with pytest.raises(DDFFInputError, match=r"scheduler: cannot connect .*" + address.replace(".", r"\.")) as info:
        list(ex.map_unordered(abs, [1], scheduler=address))
    assert "\n" not in str(info.value) and "within 0.25 s" in str(info.value)
    assert time.monotonic() - t0 < DEADLINE_S


@pytest.mark.parametrize("address", ["bogus", "tcp://host-without-port"])
def test_a_malformed_address_is_one_line_and_no_client(tmp_path, address, monkeypatch, capsys):
    """`ddff sweep --scheduler bogus` once printed its error, then (20 s later, when the
    half-made Client was collected) an "Exception ignored ... TimeoutError" traceback.
    The address is parsed before any Client exists: with no Client made, nothing is left
    to be collected (checked in this process, where the Client is replaced by a trap)."""
    distributed = pytest.importorskip("distributed")
    from ddff.cli import main

    made = []

    def trap(*args, **kwargs):
        made.append(args)
        raise AssertionError(f"a Client was made for {address!r}")

    monkeypatch.setattr(distributed, "Client", trap)
    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    capsys.readouterr()
    argv = ["sweep", "--config", str(cfg), "--draws", "2", "--out", str(tmp_path / "s"), "--scheduler", address]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler" in err and "tcp://host:8786" in err
    assert not made and not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"workers": 0}, "workers must be an integer >= 1, got 0"),
        ({"workers": 1.5}, "workers must be"),
        ({"retries": -1}, "retries must be an integer >= 0"),
        ({"scheduler": " "}, "scheduler must be the address"),
    ],
)
def test_bad_arguments_are_refused_at_the_call(kwargs, match):
    with pytest.raises(DDFFInputError, match=match):
        ex.map_unordered(abs, [1], **kwargs)


def test_empty_items_yield_nothing(helpers):
    assert list(ex.map_unordered(helpers.square_slowly, [], workers=1)) == []
    assert list(ex.map_unordered(helpers.square_slowly, [], workers=2)) == []


def test_more_workers_than_items(helpers):
    assert sorted(ex.map_unordered(helpers.square_slowly, iter([3, 4]), workers=4)) == [(3, 9), (4, 16)]


def test_dask_import_is_checked_before_any_work(monkeypatch):
    """Nothing of the sweep starts (no generator to iterate) when dask is missing."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    calls = []
    with pytest.raises(DDFFInputError):
        ex.map_unordered(calls.append, [1, 2], scheduler="tcp://127.0.0.1:8786")
    assert calls == []
