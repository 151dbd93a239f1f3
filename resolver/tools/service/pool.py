"""A pool of worker processes for the service's CPU-bound work, driven from asyncio.

Each worker is one process with one pipe. A task that runs past its time limit, or is
cancelled, has its process killed and replaced, so the slot is freed and the server's event
loop is never blocked. Tasks wait in one priority queue: synchronous requests before jobs.
Workers exit by themselves when the server process dies (even by SIGKILL).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import resolver as rs

from .limits import Limits
from .work import run_in_worker, warm_up

PRIORITY_REQUEST, PRIORITY_JOB = 0, 1
PROGRESS_EVERY = 0.1
"""s between two progress messages of a worker (stage changes are always sent)."""
START_TIMEOUT = 120.0
WORKER_NICENESS = 10
"""Default added to the workers' nice value: the server's own process is served first."""
"""s a new worker may take to import the package and say it is ready."""


class QueueFull(Exception):
    """Too many requests wait for a worker."""


class TimeLimit(Exception):
    """The task ran past its time limit; its worker was killed and replaced."""


class Cancelled(Exception):
    """The task was cancelled; if it was running, its worker was killed and replaced."""


class WorkerFailed(Exception):
    """The worker raised (the message says what) or died."""

    def __init__(self, kind: str, message: str, errors: list | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.errors = errors


# ---------------------------------------------------------------- in the worker process


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(0)  # the server died: never outlive it


class _Progress:
    """Sends a worker's progress to the server, at most every PROGRESS_EVERY s per stage."""

    def __init__(self, conn: Connection) -> None:
        self.conn, self.last, self.stage = conn, 0.0, ""

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if stage != self.stage or now - self.last >= PROGRESS_EVERY or done == total:
            self.last, self.stage = now, stage
            self.conn.send(("progress", stage, int(done), int(total)))


def _worker_main(conn: Connection, parent: int, niceness: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    with contextlib.suppress(AttributeError, OSError):  # not on Windows
        # Solves yield the CPU to the server's event loop, which keeps answering.
        os.nice(niceness)

    warm_up()  # the first solve of a process pays one-off costs; not the first request
    conn.send(("ready",))
    while True:
        try:
            kind, body, limits = conn.recv()
        except (EOFError, OSError):
            return
        try:
            out = run_in_worker(kind, body, limits, _Progress(conn))
        except rs.ProblemError as exc:
            conn.send(("invalid", list(exc.errors)))
        except rs.ResolverError as exc:
            conn.send(("failed", "invalid_input", str(exc)))
        except Exception as exc:  # reported to the caller as an internal error, never lost
            conn.send(("failed", "internal", f"{type(exc).__name__}: {exc}"))
        else:
            conn.send(("done", out))


# ---------------------------------------------------------------- in the server


@dataclass(order=True)
class _Task:
    priority: int
    seq: int
    kind: str = field(compare=False)
    body: bytes = field(compare=False)
    limits: Limits = field(compare=False)
    timeout: float = field(compare=False)
    progress: Callable[[str, int, int], None] | None = field(compare=False)
    future: asyncio.Future = field(compare=False)
    cancel: asyncio.Event = field(compare=False, default_factory=asyncio.Event)


class _Worker:
    def __init__(self, niceness: int) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main,
            args=(child, os.getpid(), niceness),
            daemon=True,
            name="resolver-worker",
        )
        self.process.start()
        child.close()
        self.inbox: asyncio.Queue = asyncio.Queue()
        # A blocking reader thread, not loop.add_reader: uvloop makes a watched descriptor
        # non-blocking, and a pipe message read half-way would then fail.
        loop = asyncio.get_running_loop()
        self._reader = threading.Thread(
            target=self._read, args=(loop,), daemon=True, name="resolver-worker-reader"
        )
        self._reader.start()

    def _read(self, loop: asyncio.AbstractEventLoop) -> None:
        while True:
            try:
                message = self.conn.recv()
            except (EOFError, OSError, ValueError):
                message = ("dead",)
            try:
                loop.call_soon_threadsafe(self.inbox.put_nowait, message)
            except RuntimeError:  # the loop is closed: the server is stopping
                return
            if message == ("dead",):
                return

    def kill(self) -> None:
        self.process.kill()
        self.process.join(5)
        self.conn.close()


class WorkerPool:
    """``workers`` processes; :meth:`run` sends one task to the next free one.

    Args:
        workers: number of worker processes.
        queue_size: synchronous requests that may wait; more get :class:`QueueFull`.
        niceness: added to the workers' nice value (Unix), so that the server's event loop
            gets the CPU first when every core is busy.
    """

    def __init__(self, workers: int, queue_size: int, niceness: int = WORKER_NICENESS) -> None:
        self.workers = workers
        self.niceness = niceness
        self.queue_size = queue_size
        self._queue: asyncio.PriorityQueue[_Task] = asyncio.PriorityQueue()
        self._seq = itertools.count()
        self._drivers: list[asyncio.Task] = []
        self._busy = 0
        self._ready = 0
        self._waiting = {PRIORITY_REQUEST: 0, PRIORITY_JOB: 0}

    @property
    def busy(self) -> int:
        """Workers running a task."""
        return self._busy

    @property
    def free(self) -> int:
        """Workers started and waiting for a task."""
        return self._ready - self._busy

    @property
    def requests_queued(self) -> int:
        """Synchronous requests waiting for a worker."""
        return self._waiting[PRIORITY_REQUEST]

    async def start(self) -> None:
        """Start the workers; returns once every one has imported the package."""
        started = [asyncio.get_running_loop().create_future() for _ in range(self.workers)]
        self._drivers = [asyncio.create_task(self._drive(f)) for f in started]
        await asyncio.gather(*started)

    async def close(self) -> None:
        """Stop the drivers and kill the workers (their tasks fail with :class:`Cancelled`)."""
        for driver in self._drivers:
            driver.cancel()
        await asyncio.gather(*self._drivers, return_exceptions=True)
        self._drivers = []

    async def run(
        self,
        kind: str,
        body: bytes,
        limits: Limits,
        *,
        timeout: float,
        priority: int = PRIORITY_REQUEST,
        progress: Callable[[str, int, int], None] | None = None,
        cancel: asyncio.Event | None = None,
    ) -> bytes:
        """Run one task in a worker; its JSON bytes.

        Raises:
            QueueFull: a request found ``queue_size`` requests waiting (jobs always queue).
            TimeLimit: the worker ran past ``timeout`` s (it is replaced).
            Cancelled: ``cancel`` was set (a running worker is replaced).
            WorkerFailed: the worker reported an error (kind ``invalid`` carries the field
                errors) or died.
        """
        if priority == PRIORITY_REQUEST and self._waiting[priority] >= self.queue_size:
            raise QueueFull(f"{self._waiting[priority]} requests are waiting for a worker")
        task = _Task(
            priority,
            next(self._seq),
            kind,
            body,
            limits,
            timeout,
            progress,
            asyncio.get_running_loop().create_future(),
            cancel or asyncio.Event(),
        )
        self._waiting[priority] += 1
        await self._queue.put(task)
        try:
            return await task.future
        finally:
            if not task.future.done():  # the caller went away while the task waited
                task.cancel.set()

    async def _drive(self, started: asyncio.Future) -> None:
        worker = await self._spawn(started)
        try:
            while True:
                task = await self._queue.get()
                self._waiting[task.priority] -= 1
                if task.cancel.is_set() or task.future.done():
                    if not task.future.done():
                        task.future.set_exception(Cancelled("cancelled while queued"))
                    continue
                self._busy += 1
                try:
                    replace = await self._one(worker, task)
                finally:
                    self._busy -= 1
                if replace:
                    self._ready -= 1
                    worker.kill()
                    worker = await self._spawn(None)
        finally:
            self._ready -= 1 if worker is not None else 0
            worker.kill()

    async def _spawn(self, started: asyncio.Future | None) -> _Worker:
        for attempt in itertools.count():
            worker = _Worker(self.niceness)
            try:
                message = await asyncio.wait_for(worker.inbox.get(), START_TIMEOUT)
            except asyncio.TimeoutError:
                message = ("dead",)
            if message == ("ready",):
                self._ready += 1
                if started is not None and not started.done():
                    started.set_result(None)
                return worker
            worker.kill()
            await asyncio.sleep(min(0.5 * 2**attempt, 10.0))
        raise AssertionError("unreachable")  # itertools.count never ends

    async def _one(self, worker: _Worker, task: _Task) -> bool:
        """Run ``task`` on ``worker``; True when the worker must be replaced."""
        if task.progress is not None:
            task.progress("started", 0, 0)
        worker.conn.send((task.kind, task.body, task.limits))
        deadline = time.monotonic() + task.timeout
        cancelled = asyncio.create_task(task.cancel.wait())
        try:
            while True:
                left = deadline - time.monotonic()
                receive = asyncio.create_task(worker.inbox.get())
                done, _ = await asyncio.wait(
                    {receive, cancelled}, timeout=max(left, 0.0), return_when="FIRST_COMPLETED"
                )
                if receive not in done:
                    receive.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await receive
                    if cancelled in done:
                        _settle(task, Cancelled("cancelled while running"))
                    else:
                        _settle(task, TimeLimit(f"ran past the time limit of {task.timeout:g} s"))
                    return True
                message = receive.result()
                tag = message[0]
                if tag == "progress":
                    if task.progress is not None:
                        task.progress(*message[1:])
                    continue
                if tag == "done":
                    _settle(task, message[1])
                    return False
                if tag == "invalid":
                    _settle(task, WorkerFailed("invalid", "invalid request", message[1]))
                    return False
                if tag == "failed":
                    _settle(task, WorkerFailed(message[1], message[2]))
                    return False
                _settle(task, WorkerFailed("internal", "the worker process died"))
                return True
        finally:
            cancelled.cancel()


def _settle(task: _Task, outcome: Any) -> None:
    if task.future.done():
        return
    if isinstance(outcome, BaseException):
        task.future.set_exception(outcome)
    else:
        task.future.set_result(outcome)
