"""Where simulations run: in process, in worker processes, or on a Dask cluster.

Every executor maps a picklable function over a list of tasks and returns the
results in order (:meth:`~Executor.map`), or yields ``(index, result)`` pairs
as tasks finish (:meth:`~Executor.as_completed`, for checkpointing sweeps).
Results do not depend on the executor (each task is a deterministic solve),
so a fit gives bit-identical numbers serially, with ``workers=N`` or on Dask.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as _futures_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol


class WorkerError(RuntimeError):
    """A worker process died (crash, out of memory, killed) while running tasks."""


def _worker_died(err: BaseException, where: str) -> WorkerError:
    return WorkerError(
        f"a worker of the {where} died while running a task ({type(err).__name__}: "
        f"{err}); finished work is kept in the checkpoint, rerun to resume"
    )


class Executor(Protocol):
    """Maps a function over tasks (results in task order)."""

    description: str
    #: tasks run on this machine (workers can write the caller's files)
    local: bool

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        """``[fn(t) for t in tasks]``, possibly in parallel."""
        ...

    def close(self) -> None:
        """Release workers."""
        ...


class SerialExecutor:
    """Runs tasks one after another in this process."""

    description = "serial"
    local = True

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        return [fn(t) for t in tasks]

    def as_completed(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """``(index, fn(task))`` one task after another."""
        for i, t in enumerate(tasks):
            yield i, fn(t)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` with ``workers`` processes.

    Workers are started lazily and reused across calls; each keeps its own
    cache of built experiments. They are forked from a clean *forkserver*
    that has imported bipanto once (``spawn`` where there is no forkserver),
    never from the caller's process with its threads and solver state.
    """

    def __init__(self, workers: int) -> None:
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.description = f"{workers} processes"
        self.local = True
        self._pool: ProcessPoolExecutor | None = None

    def _submit(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=_context())
        return [self._pool.submit(fn, t) for t in tasks]

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        futures = self._submit(fn, tasks)
        try:
            return [f.result() for f in futures]
        except BrokenProcessPool as err:
            self._pool = None
            raise _worker_died(err, self.description) from None
        except BaseException:
            for f in futures:
                f.cancel()
            raise

    def as_completed(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """``(index, result)`` in completion order; unfinished tasks are cancelled on exit."""
        futures = self._submit(fn, tasks)
        index = {f: i for i, f in enumerate(futures)}
        try:
            for f in _futures_completed(futures):
                yield index[f], f.result()
        except BrokenProcessPool as err:
            self._pool = None
            raise _worker_died(err, self.description) from None
        finally:
            for f in futures:
                f.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _context():
    """Forkserver preloaded with the solver (cheap worker start), else spawn."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["bipanto.identification.tasks"])
        return ctx
    return multiprocessing.get_context("spawn")


class DaskExecutor:
    """Tasks on a Dask ``distributed`` scheduler (``tcp://host:port``).

    Dask is optional (``pip install bipanto[dask]``); it is imported here only.
    The workers need the same ``bipanto`` installed.
    """

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise ImportError(
                "a Dask scheduler address was given but dask.distributed is not installed; "
                "install it with `pip install 'bipanto[dask]'` (or `pip install "
                "'dask[distributed]'`)"
            ) from None
        self.address = address
        self.description = f"dask scheduler {address}"
        self.local = False
        try:
            self._client = Client(address, timeout="20s", set_as_default=False)
        except OSError as err:
            raise ConnectionError(f"cannot reach the Dask scheduler at {address}: {err}") from None

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        from distributed import KilledWorker

        futures = self._client.map(fn, list(tasks), pure=False)
        try:
            return self._client.gather(futures)
        except KilledWorker as err:
            raise _worker_died(err, self.description) from None

    def as_completed(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """``(index, result)`` in completion order; unfinished tasks are cancelled on exit."""
        from distributed import KilledWorker, as_completed

        futures = self._client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures, loop=self._client.loop):
                yield index[f.key], f.result()
        except KilledWorker as err:
            raise _worker_died(err, self.description) from None
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self._client.close()


class LocalDaskExecutor(DaskExecutor):
    """A Dask ``LocalCluster`` started here and shut down by :meth:`close`.

    ``workers`` worker processes with one thread each (the solver is not
    thread-parallel; one thread per process keeps every task deterministic).
    """

    def __init__(self, workers: int) -> None:
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ImportError(
                "--dask local needs dask.distributed; install it with `pip install "
                "'bipanto[dask]'` (or `pip install 'dask[distributed]'`)"
            ) from None
        self.workers = workers
        self.address = "local"
        self.description = f"dask LocalCluster ({workers} workers)"
        self.local = True
        # no dashboard; the scheduler's small HTTP server on a free localhost port
        # (not 8787, which may be taken: distributed would warn on stderr)
        self._cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,
        )
        try:
            self._client = Client(self._cluster, set_as_default=False)
        except BaseException:
            self._cluster.close()
            raise

    def close(self) -> None:
        try:
            self._client.close()
        finally:
            self._cluster.close()


def make_executor(workers: int = 1, dask: str | None = None) -> Executor:
    """Where tasks run.

    Parameters
    ----------
    workers : int
        1: serially in this process; N > 1: a pool of N processes; with
        ``dask="local"``: the number of workers of the local cluster.
    dask : str, optional
        ``"local"`` starts a Dask ``LocalCluster`` (``workers`` processes, one
        thread each) that :meth:`~Executor.close` shuts down; any other string
        is the address of a running scheduler (``tcp://host:port``).
    """
    if dask == "local":
        return LocalDaskExecutor(workers)
    if dask:
        return DaskExecutor(dask)
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)


def completed(
    executor: Executor, fn: Callable[[Any], Any], tasks: Sequence[Any]
) -> Iterator[tuple[int, Any]]:
    """``(index, result)`` pairs as tasks finish (any executor; order is not guaranteed).

    Executors without ``as_completed`` (user-supplied ones) fall back to ``map``.
    """
    if hasattr(executor, "as_completed"):
        yield from executor.as_completed(fn, tasks)
    else:
        yield from enumerate(executor.map(fn, tasks))
