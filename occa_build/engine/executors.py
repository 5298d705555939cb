"""Executors: where ``execute`` calls run. Same bytes whichever one is used."""

from __future__ import annotations

import concurrent.futures as cf
import importlib
from collections.abc import Callable, Sequence
from typing import Any, Protocol


class Executor(Protocol):
    """``slots``: how many calls can run at once (None: give it everything ready, it schedules)."""

    slots: int | None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any: ...
    def wait_any(self, futures: list[Any]) -> list[Any]: ...
    def cancel(self, futures: list[Any]) -> None: ...
    def close(self) -> None: ...


class SerialExecutor:
    """Runs each call at once in this process (futures already resolved)."""

    slots: int | None = 1

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - re-raised by fut.result()
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            fut.set_exception(exc)
        return fut

    def wait_any(self, futures: list[Any]) -> list[Any]:
        return futures

    def cancel(self, futures: list[Any]) -> None:
        pass

    def close(self) -> None:
        pass


_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_start(reports: Any) -> None:
    """Pool worker initializer: one BLAS thread unless the user says otherwise (the pool already
    has a process per core; threaded BLAS in each would only spin against the others), and
    progress reports into the pool's pipe."""
    import os

    from occa_build.engine import progress

    for name in _ONE_THREAD:
        os.environ.setdefault(name, "1")
    progress.worker_init(reports)


def preload(modules: Sequence[str]) -> None:
    """Import modules a worker's later tasks will need (those that are not installed are skipped)."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            pass


class PoolExecutor:
    """Independent tasks in a pool of worker processes.

    ``preload`` names modules that all but one worker import at once, while the first tasks (a
    chain, as a build's first tasks usually are) occupy one worker: each worker otherwise pays
    for its imports when its first task of a kind comes, on the build's time."""

    def __init__(self, jobs: int, preload: Sequence[str] = ()):
        import multiprocessing as mp

        from occa_build.engine import progress

        ctx = mp.get_context("forkserver")
        self.reports = progress.ReportPipe(ctx)
        self.pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_start,
                                           initargs=(self.reports,))
        self.drain = progress.Drain(self.reports)
        self.slots: int | None = jobs
        if preload:
            for _ in range(jobs - 1):
                self.pool.submit(globals()["preload"], tuple(preload))

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        return self.pool.submit(fn, *args)

    def wait_any(self, futures: list[Any]) -> list[Any]:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        self.drain.flush()
        return sorted(done, key=futures.index)

    def cancel(self, futures: list[Any]) -> None:
        for f in futures:
            f.cancel()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.drain.stop()


def make_executor(jobs: int = 1, kind: str = "local", scheduler: str | None = None,
                  preload: Sequence[str] = ()) -> Executor:
    """``kind`` "local": serial for one job, a process pool for more (see ``PoolExecutor`` for
    ``preload``); "dask": a Dask cluster."""
    if kind == "dask":
        return DaskExecutor(scheduler, workers=max(jobs, 1))
    return SerialExecutor() if jobs <= 1 else PoolExecutor(jobs, preload)


class DaskExecutor:
    """Each task is one call on a Dask cluster; workers share the cache folder (a shared path)."""

    slots: int | None = None

    def __init__(self, scheduler: str | None = None, workers: int = 2):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise RuntimeError("the dask executor needs the extra: pip install 'occa-build[dask]'") from None
        self.cluster = None
        if scheduler:
            self.client = Client(scheduler, set_as_default=False)
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=None)
            self.client = Client(self.cluster, set_as_default=False)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def wait_any(self, futures: list[Any]) -> list[Any]:
        from distributed import wait

        with self.client.as_current():
            done, _ = wait(futures, return_when="FIRST_COMPLETED")
        return sorted(done, key=futures.index)

    def cancel(self, futures: list[Any]) -> None:
        if futures:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
