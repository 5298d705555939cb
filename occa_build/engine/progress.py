"""Progress from inside a running task. Stage code takes a plain ``(fraction, message)`` callback;
a task gets one from ``current()`` and the engine routes it to the build's event callback, from
this process (serial) or from pool workers through a queue. Where nobody listens (Dask workers,
direct calls) the callback does nothing. Progress never changes what a task computes."""

from __future__ import annotations

import contextlib
import threading
import time
from contextvars import ContextVar
from typing import Any, Callable, Iterator

Report = Callable[[float, str], None]
Sink = Callable[[str, float, str], None]  # task key, fraction 0..1, message

MIN_INTERVAL = 0.2  # seconds between two reports of one task (the last one always goes)

_sink: Sink | None = None
_key: ContextVar[str | None] = ContextVar("occa_build_task_key", default=None)


def _quiet(fraction: float, message: str) -> None:
    return None


def current() -> Report:
    """The running task's progress callback, rate-limited; a no-op when nobody listens."""
    key, sink = _key.get(), _sink
    if key is None or sink is None:
        return _quiet
    last = [-MIN_INTERVAL]

    def report(fraction: float, message: str) -> None:
        now = time.monotonic()
        if fraction < 1.0 and now - last[0] < MIN_INTERVAL:
            return
        last[0] = now
        try:
            sink(key, min(1.0, max(0.0, float(fraction))), str(message))
        except Exception:  # a display problem must never fail a build
            pass

    return report


@contextlib.contextmanager
def running(key: str) -> Iterator[None]:
    """Reports made inside go out under the task's action key."""
    token = _key.set(key)
    try:
        yield
    finally:
        _key.reset(token)


@contextlib.contextmanager
def listening(sink: Sink | None) -> Iterator[None]:
    """Route this process's reports (and those that pool workers forward) to ``sink``."""
    global _sink
    old, _sink = _sink, sink
    try:
        yield
    finally:
        _sink = old


def forward(key: str, fraction: float, message: str) -> None:
    """Hand a report from a worker to this process's sink, if any."""
    sink = _sink
    if sink is not None:
        sink(key, fraction, message)


class ReportPipe:
    """Reports from pool workers to the parent: one pipe, one writer lock. Every write waits at most
    ``timeout`` for the lock and is dropped otherwise, so a worker that dies mid-write can hold up
    nobody's build."""

    def __init__(self, ctx: Any, timeout: float = 1.0) -> None:
        self.reader, self.writer = ctx.Pipe(duplex=False)
        self.lock = ctx.Lock()
        self.timeout = timeout

    def put(self, item: Any) -> bool:
        if not self.lock.acquire(True, self.timeout):
            return False
        try:
            self.writer.send(item)
        finally:
            self.lock.release()
        return True

    def get(self) -> Any:
        return self.reader.recv()


def worker_init(pipe: ReportPipe) -> None:
    """Pool worker initializer: this process's reports go into ``pipe``."""
    global _sink

    def sink(key: str, fraction: float, message: str) -> None:
        pipe.put((key, fraction, message))

    _sink = sink


class Drain:
    """Forwards the reports that pool workers send, on a daemon thread. ``flush()`` returns once
    every report sent before it has been forwarded: a worker's reports are in the pipe before its
    result, so flushing after a task finishes keeps its reports ahead of its end. Forwarded
    reports reach the sink on this helper thread."""

    _FLUSH = "flush"

    def __init__(self, pipe: ReportPipe) -> None:
        self.pipe = pipe
        self._flushed = threading.Event()
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, name="occa-build-progress", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            try:
                item = self.pipe.get()
            except (EOFError, OSError):
                return
            if item is None:
                return
            if item == self._FLUSH:
                self._flushed.set()
                continue
            try:
                forward(*item)
            except Exception:
                pass

    def flush(self, timeout: float = 5.0) -> None:
        if not self.thread.is_alive():
            return
        with self._lock:
            self._flushed.clear()
            if self.pipe.put(self._FLUSH):
                self._flushed.wait(timeout)

    def stop(self) -> None:
        if self.thread.is_alive() and self.pipe.put(None):
            self.thread.join(timeout=5)
