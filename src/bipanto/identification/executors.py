"""Where simulations run: in process, in worker processes, or on a Dask cluster.

Every executor maps a picklable function over a list of tasks and returns the
results in order. Results do not depend on the executor (each task is a
deterministic solve), so a fit gives bit-identical numbers serially, with
``workers=N`` or on Dask.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol


class Executor(Protocol):
    """Maps a function over tasks (results in task order)."""

    description: str

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        """``[fn(t) for t in tasks]``, possibly in parallel."""
        ...

    def close(self) -> None:
        """Release workers."""
        ...


class SerialExecutor:
    """Runs tasks one after another in this process."""

    description = "serial"

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        return [fn(t) for t in tasks]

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
        self._pool: ProcessPoolExecutor | None = None

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=_context())
        futures = [self._pool.submit(fn, t) for t in tasks]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise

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
                "'dask[distributed]'`)") from None
        self.address = address
        self.description = f"dask scheduler {address}"
        try:
            self._client = Client(address, timeout="20s", set_as_default=False)
        except OSError as err:
            raise ConnectionError(f"cannot reach the Dask scheduler at {address}: {err}") from None

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        futures = self._client.map(fn, list(tasks), pure=False)
        return self._client.gather(futures)

    def close(self) -> None:
        self._client.close()


def make_executor(workers: int = 1, dask: str | None = None) -> Executor:
    """Serial (``workers=1``), process pool (``workers > 1``) or Dask (``dask`` address)."""
    if dask:
        return DaskExecutor(dask)
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
