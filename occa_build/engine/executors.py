"""Executors: where ``execute`` calls run. Same bytes whichever one is used."""

from __future__ import annotations

import concurrent.futures as cf
from collections.abc import Callable
from typing import Any, Protocol


class Executor(Protocol):
    def submit(self, fn: Callable[..., Any], *args: Any) -> Any: ...
    def wait_any(self, futures: list[Any]) -> list[Any]: ...
    def cancel(self, futures: list[Any]) -> None: ...
    def close(self) -> None: ...


class SerialExecutor:
    """Runs each call at once in this process (futures already resolved)."""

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


class PoolExecutor:
    """Independent tasks in a pool of worker processes."""

    def __init__(self, jobs: int):
        import multiprocessing as mp

        from occa_build.engine import progress

        ctx = mp.get_context("forkserver")
        self.reports = progress.ReportPipe(ctx)
        self.pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=progress.worker_init,
                                           initargs=(self.reports,))
        self.drain = progress.Drain(self.reports)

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


def make_executor(jobs: int = 1, kind: str = "local", scheduler: str | None = None) -> Executor:
    """``kind`` "local": serial for one job, a process pool for more; "dask": a Dask cluster."""
    if kind == "dask":
        return DaskExecutor(scheduler, workers=max(jobs, 1))
    return SerialExecutor() if jobs <= 1 else PoolExecutor(jobs)


class DaskExecutor:
    """Each task is one call on a Dask cluster; workers share the cache folder (a shared path)."""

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
