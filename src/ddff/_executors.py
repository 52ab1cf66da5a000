"""Run one function over many items: in this process, in a local process pool, or on Dask.

:func:`map_unordered` is the one entry point (``ddff.sweep`` uses it). It yields
``(item, fn(item))`` in completion order whatever runs the work, so a caller that
needs the input order sorts by item (a sweep draw depends only on its seed and
index, so the result is the same however it was run; see docs/cluster.md).

* ``workers=1`` (and no scheduler): a plain loop in this process, no pool.
* ``workers>1``: a :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``spawn`` start method (the same on Linux, macOS and Windows, safe with threads);
  ``fn`` must be a module-level function and the items picklable.
* ``scheduler="tcp://host:port"``: an existing Dask cluster, through
  ``distributed.Client`` (an optional dependency: ``pip install 'ddff[dask]'``).
  Dask reschedules the tasks of a worker that dies; ``retries`` re-runs a task whose
  ``fn`` raised.

In every mode an exception of ``fn`` propagates (the first one, after the pending work
is cancelled), Ctrl-C cancels the pending work and re-raises, and closing the generator
early (``break`` in a ``for`` loop, then the generator is collected, or an explicit
``close()``) cancels what is left: pool processes are terminated, Dask tasks cancelled
and the client closed.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from .errors import DDFFInputError

__all__ = ["map_unordered", "CONNECT_TIMEOUT_S"]

T = TypeVar("T")
R = TypeVar("R")

#: Seconds to wait for a Dask scheduler to answer before the address is refused.
CONNECT_TIMEOUT_S = 10.0

#: Seconds a terminated pool process may take to exit before it is killed.
_TERMINATE_GRACE_S = 5.0

_NO_DASK = "scheduler needs dask.distributed: pip install 'ddff[dask]'"


def map_unordered(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    retries: int = 3,
) -> Iterator[tuple[T, R]]:
    """Yield ``(item, fn(item))`` as each call finishes, in completion order.

    Parameters
    ----------
    fn : callable
        Called once per item with the item as its only argument. For a pool or a Dask
        cluster it must be a module-level function (pickled by reference: the workers
        import its module, so they need the same ddff installed).
    items : iterable
        The arguments. Picklable for a pool or a cluster; for a cluster all of them
        are submitted at once.
    workers : int, default 2
        Processes of the local pool; ``1`` runs everything in this process, no pool.
        Ignored with ``scheduler`` (the cluster has its own workers). The pool
        starts its processes with ``spawn``: a script that asks for ``workers > 1``
        needs the usual ``if __name__ == "__main__":`` guard.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://host:8786"``, or the
        ``scheduler_address`` of a ``distributed.LocalCluster``). Needs
        ``dask.distributed`` installed.
    retries : int, default 3
        With ``scheduler``: how many times Dask re-runs a task whose ``fn`` raised
        before the error propagates (tasks of a worker that died are rescheduled
        regardless). Unused otherwise.

    Returns
    -------
    iterator of (item, result)
        A generator: each item exactly once, with its result, as soon as it is ready.
        Closing it early cancels the rest and shuts the pool (or the Dask client) down.

    Raises
    ------
    DDFFInputError
        ``workers`` < 1 or ``retries`` < 0; ``scheduler`` given but
        ``dask.distributed`` is not installed (raised at the call), or no scheduler
        answers at that address within :data:`CONNECT_TIMEOUT_S` (raised at the
        first ``next``).
    Exception
        The first exception raised by ``fn``, after the pending work is cancelled.

    Examples
    --------
    >>> sorted(map_unordered(abs, [-2, 1, -3], workers=1))
    [(-3, 3), (-2, 2), (1, 1)]
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise DDFFInputError(f"workers must be an integer >= 1, got {workers!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise DDFFInputError(f"retries must be an integer >= 0, got {retries!r}")
    if scheduler is not None:
        if isinstance(scheduler, str) and not scheduler.strip():
            raise DDFFInputError("scheduler must be the address of a Dask scheduler (tcp://host:port), got ''")
        try:
            import distributed  # noqa: F401 - checked here, used in _on_dask
        except ImportError:
            raise DDFFInputError(_NO_DASK) from None
        return _on_dask(fn, items, scheduler, retries)
    if workers == 1:
        return _in_process(fn, items)
    return _in_pool(fn, items, workers)


def _in_process(fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
    """``(item, fn(item))`` one after the other, in this process."""
    for item in items:
        yield item, fn(item)


#: Thread pools of the numerical libraries, one thread in each pool process: ``workers``
#: processes already use the cores, and small matrices on oversubscribed BLAS threads are
#: slower (``benchmarks/README.md``, section *Limits, constants and the test suite*). A value the
#: user set is kept.
_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _in_pool(fn: Callable[[T], R], items: Iterable[T], workers: int) -> Iterator[tuple[T, R]]:
    """``(item, fn(item))`` from a spawn process pool, at most ``2 * workers`` in flight."""
    todo = iter(items)
    added = [k for k in _ONE_THREAD if k not in os.environ]
    for k in added:  # read by the spawned processes when they import numpy
        os.environ[k] = "1"
    try:
        yield from _pool_items(fn, todo, workers)
    finally:
        for k in added:
            os.environ.pop(k, None)


def _pool_items(fn: Callable[[T], R], todo: Iterator[T], workers: int) -> Iterator[tuple[T, R]]:
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    pending: dict[Future, Any] = {}
    complete = False
    try:
        for item in itertools.islice(todo, 2 * workers):
            pending[pool.submit(fn, item)] = item
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                item = pending.pop(fut)
                result = fut.result()  # the exception of fn, if it raised
                for nxt in itertools.islice(todo, 1):  # keep the pool busy while the caller works
                    pending[pool.submit(fn, nxt)] = nxt
                yield item, result
        complete = True
    finally:
        if complete:
            pool.shutdown(wait=True)
        else:  # an exception of fn, Ctrl-C, or the caller stopped early
            _stop_pool(pool, pending)


def _stop_pool(pool: ProcessPoolExecutor, pending: dict[Future, Any]) -> None:
    """Cancel the queued calls and end the pool's processes, running calls included."""
    for fut in pending:
        fut.cancel()
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:  # shutdown() would wait for the running calls to finish
        with contextlib.suppress(Exception):
            if proc.is_alive():
                proc.terminate()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(_TERMINATE_GRACE_S)
            if proc.is_alive():
                proc.kill()
                proc.join(_TERMINATE_GRACE_S)


def _connect(scheduler: Any) -> Any:
    """A ``distributed.Client`` of ``scheduler``, or a DDFFInputError naming the address."""
    import distributed
    from distributed.comm.addressing import parse_address, parse_host_port

    if isinstance(scheduler, str):  # before the Client: a half-made one prints a traceback when collected
        try:
            protocol, location = parse_address(scheduler)
            if protocol in ("tcp", "tls"):
                parse_host_port(location)
        except ValueError as exc:
            raise DDFFInputError(
                f"scheduler: {scheduler!r} is not a Dask scheduler address such as tcp://host:8786 ({exc})"
            ) from None
    try:
        return distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DDFFInputError(
            f"scheduler: cannot connect to a Dask scheduler at {scheduler!r} within {CONNECT_TIMEOUT_S:g} s ({why})"
        ) from None


def _on_dask(fn: Callable[[T], R], items: Iterable[T], scheduler: Any, retries: int) -> Iterator[tuple[T, R]]:
    """``(item, fn(item))`` from the Dask cluster at ``scheduler``."""
    import distributed

    client = _connect(scheduler)
    pending: dict[Any, tuple[Any, Any]] = {}  # key -> (future, item)
    try:
        items = list(items)
        futures = client.map(fn, items, pure=False, retries=retries)
        pending = {fut.key: (fut, item) for fut, item in zip(futures, items, strict=True)}
        del futures
        for fut in distributed.as_completed([f for f, _ in pending.values()], loop=client.loop):
            result = fut.result()  # the exception of fn (after the retries), if it raised
            _, item = pending.pop(fut.key)
            fut.release()
            yield item, result
    finally:
        with contextlib.suppress(Exception):
            if pending:
                client.cancel([f for f, _ in pending.values()], force=True)
        with contextlib.suppress(Exception):
            client.close()
