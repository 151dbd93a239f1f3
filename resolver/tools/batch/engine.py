"""Solve many problems at once: :func:`resolve_many` and the engines that run it.

An engine runs ``Problem.solve`` (the same call as ``resolver solve``) on workers:

- ``"serial"``: in this process, one after the other (the reference the others must equal);
- ``None`` or an int: a pool of local worker processes (one per core by default);
- a ``dask.distributed.Client``: the tasks go to that cluster's workers (several machines).

Inputs are pulled from the caller's iterable only when a worker is free, so a generator of
100,000 paths never sits in memory at once. A worker process that dies (killed, out of memory)
loses nothing: the path it held is sent to another worker, up to ``retries`` more times, and
every input ends with exactly one ``(key, outcome)``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import traceback
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Protocol

import resolver as rs

Outcome = "rs.Resolution | rs.ResolverError"
Progress = Callable[[int, int, "int | None"], None]
"""``progress(done, failed, total)``: after every outcome; ``total`` is None when unknown."""

RETRIES = 2
"""How many more times a path goes to a new worker after the one solving it died."""

_STOP = None  # sent to a local worker: finish and exit
_READY = "ready"  # a local worker's first message: it started and imported resolver
START_FAILURES = 3
"""Workers that die before they are ready, in a row, before the local engine gives up."""


class BatchError(rs.ResolverError):
    """A path gave no result for a reason outside its problem: its worker died ``attempts``
    times, or the solve raised an unexpected exception (``remote_traceback`` holds it)."""

    def __init__(self, message: str, attempts: int = 1, remote_traceback: str = "") -> None:
        super().__init__(message)
        self.attempts = attempts
        self.remote_traceback = remote_traceback

    def __reduce__(self):  # keeps the attributes through pickling (Dask, process pools)
        return (type(self), (str(self), self.attempts, self.remote_traceback))


class WorkerLost(BatchError):
    """Every worker that took this path died before returning it."""


class Job(Protocol):
    """Anything that builds its :class:`resolver.Problem` where it is solved (on the worker).

    Path sets use it so that a worker receives arrays and a shared template, not files.
    """

    def build(self) -> rs.Problem: ...


@dataclass(frozen=True)
class _Failure:
    """A picklable record of an exception raised on a worker, rebuilt on the driver.

    ``ProblemError`` cannot go through pickle as it is (its constructor takes the error
    list, not the message), so errors travel as their class, message and fields.
    """

    kind: str
    message: str
    errors: tuple = ()
    source: str | None = None
    remote_traceback: str = ""

    def exception(self) -> rs.ResolverError:
        if self.kind == "ProblemError":
            src = None if self.source is None else Path(self.source)
            return rs.ProblemError(self.errors, src)
        cls = {
            "InvalidInput": rs.InvalidInput,
            "Unreachable": rs.Unreachable,
            "Infeasible": rs.Infeasible,
            "ResolverError": rs.ResolverError,
        }.get(self.kind)
        if cls is not None:
            return cls(self.message)
        return BatchError(self.message, remote_traceback=self.remote_traceback)


def build_problem(item: Any) -> rs.Problem:
    """The problem of one input: a Problem, a problem file's path, or a :class:`Job`."""
    if isinstance(item, rs.Problem):
        return item
    if isinstance(item, (str, os.PathLike)):
        return rs.load_problem(item)
    build = getattr(item, "build", None)
    if build is None:
        raise rs.InvalidInput(
            f"problems: expected a resolver.Problem, a problem file's path or a job with "
            f"build(), got {type(item).__name__}"
        )
    return build()


def solve_one(item: Any) -> rs.Resolution | _Failure:
    """Build and solve one input exactly as ``resolver solve`` does; never raises."""
    try:
        return build_problem(item).solve()
    except rs.ProblemError as exc:
        src = None if exc.source is None else str(exc.source)
        return _Failure("ProblemError", str(exc), exc.errors, src)
    except rs.ResolverError as exc:
        kind = type(exc).__name__
        known = kind in ("InvalidInput", "Unreachable", "Infeasible", "ResolverError")
        return _Failure(kind if known else "ResolverError", str(exc))
    except Exception as exc:  # a bug, not the input's fault: reported, and the batch goes on
        text = f"unexpected {type(exc).__name__} while solving: {exc}"
        return _Failure("unexpected", text, remote_traceback=traceback.format_exc())


def _outcome(raw: rs.Resolution | _Failure) -> rs.Resolution | rs.ResolverError:
    return raw.exception() if isinstance(raw, _Failure) else raw


def _keyed(problems: Any) -> Iterator[tuple[Hashable, Any]]:
    """(key, item) pairs: a Mapping's items, given pairs, or the input's position as key."""
    if isinstance(problems, Mapping):
        yield from problems.items()
        return
    for index, entry in enumerate(problems):
        if isinstance(entry, tuple) and len(entry) == 2:
            yield entry
        else:
            yield index, entry


def _cores() -> int:
    """The cores this process may run on (fewer than the machine's in a container)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _is_dask_client(engine: object) -> bool:
    cls = type(engine)
    return cls.__name__ == "Client" and cls.__module__.startswith("distributed")


def resolve_many(
    problems: Iterable[Any] | Mapping[Hashable, Any],
    *,
    engine: Any = None,
    progress: Progress | None = None,
    retries: int = RETRIES,
) -> Iterator[tuple[Hashable, rs.Resolution | rs.ResolverError]]:
    """Solve many problems, yielding ``(key, outcome)`` as each completes (in any order).

    Args:
        problems: a Mapping key → item, an iterable of ``(key, item)`` pairs, or of bare items
            (keyed by their position, 0, 1, ...). An item is a :class:`resolver.Problem`, the
            path of a problem file, or a :class:`Job`. Generators are consumed lazily: at most
            a few items per worker are held at a time.
        engine: ``None`` (local processes, one per core), an int ≥ 1 (that many local
            processes), ``"serial"`` (in this process) or a ``dask.distributed.Client``.
        progress: called as ``progress(done, failed, total)`` after each outcome; ``failed``
            counts outcomes that are errors or unsolved results, ``total`` is ``len(problems)``
            when it has one, else None.
        retries: how many more workers a path is sent to when the one solving it dies.

    Yields:
        ``(key, outcome)``: the :class:`resolver.Resolution` of ``Problem.solve()`` (solved or
        not), or the :class:`resolver.ResolverError` it raised (``ProblemError`` for a bad
        file, :class:`WorkerLost` when every worker that took it died, :class:`BatchError`
        for an unexpected exception). One bad path never stops the others.

    Raises:
        InvalidInput: ``engine`` or ``retries`` is not one of the accepted values.
    """
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise rs.InvalidInput(f"retries: expected an integer ≥ 0, got {retries!r}")
    total = len(problems) if hasattr(problems, "__len__") else None
    if engine == "serial":
        stream = _serial(_keyed(problems))
    elif engine is None or (isinstance(engine, int) and not isinstance(engine, bool)):
        workers = _cores() if engine is None else engine
        if workers < 1:
            raise rs.InvalidInput(f"engine: expected at least 1 worker process, got {engine}")
        stream = _local(_keyed(problems), workers, retries)
    elif _is_dask_client(engine):
        stream = _dask(_keyed(problems), engine)
    else:
        raise rs.InvalidInput(
            "engine: expected None (local processes), an int ≥ 1, 'serial' or a "
            f"dask.distributed.Client, got {engine!r}"
        )
    done = failed = 0
    try:
        for key, raw in stream:
            out = _outcome(raw)
            done += 1
            failed += not (isinstance(out, rs.Resolution) and out.ok)
            if progress is not None:
                progress(done, failed, total)
            yield key, out
    finally:
        stream.close()  # stops the workers when the caller stops early (break, Ctrl-C)


# ---------------------------------------------------------------- serial


def _serial(items: Iterator[tuple[Hashable, Any]]) -> Iterator[tuple[Hashable, Any]]:
    for key, item in items:
        yield key, solve_one(item)


# ---------------------------------------------------------------- local processes


def _worker_main(conn) -> None:
    """A local worker: solve what arrives on ``conn`` until told to stop or the pipe closes."""
    # Ctrl-C reaches the whole process group; the driver decides when its workers stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        conn.send(_READY)
    except (BrokenPipeError, OSError):
        return
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is _STOP:
            return
        task, item = message
        try:
            conn.send((task, solve_one(item)))
        except (BrokenPipeError, OSError):
            return


THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 (unless already set) for the local workers: one BLAS thread each, as Dask's nanny
does, so that two workers on two cores do not run four threads."""


@contextlib.contextmanager
def _one_thread_each():
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _context():
    # forkserver: workers fork from a clean server that has imported resolver once, so a
    # (re)started worker is ready in milliseconds and never inherits the driver's threads.
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["resolver", "osqp", __name__])
        return ctx
    return multiprocessing.get_context("spawn")


class _Worker:
    def __init__(self, ctx) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.task: int | None = None  # the task it holds, if any
        self.ready = False

    def stop(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.conn.send(_STOP)

    def close(self, timeout: float) -> None:
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(1.0)
        self.conn.close()


def _local(
    items: Iterator[tuple[Hashable, Any]], workers: int, retries: int
) -> Iterator[tuple[Hashable, Any]]:
    """Each worker holds one task at a time: a send never blocks on a busy worker, and a
    dead worker's sentinel tells exactly which task to send elsewhere."""
    ctx = _context()
    # The forkserver starts with the first worker and keeps the environment it started with.
    with _one_thread_each():
        pool = [_Worker(ctx) for _ in range(workers)]
    held: dict[int, tuple[Hashable, Any, int]] = {}  # task → (key, item, attempts so far)
    again: deque[int] = deque()  # tasks whose worker died, to send first
    next_task = start_failures = 0
    exhausted = False
    try:
        while True:
            ready_out: list[tuple[Hashable, Any]] = []
            for w in pool:
                while w.task is None:
                    if again:
                        task = again.popleft()
                    elif not exhausted:
                        try:
                            key, item = next(items)
                        except StopIteration:
                            exhausted = True
                            break
                        task, next_task = next_task, next_task + 1
                        held[task] = (key, item, 0)
                    else:
                        break
                    key, item, attempts = held[task]
                    held[task] = (key, item, attempts + 1)
                    try:
                        w.conn.send((task, item))
                        w.task = task
                    except (BrokenPipeError, OSError):
                        again.appendleft(task)  # its sentinel will fire; retry elsewhere
                        held[task] = (key, item, attempts)
                        break
            if not held:
                return
            sentinels = {w.process.sentinel: w for w in pool}
            conns = {w.conn: w for w in pool if w.task is not None or not w.ready}
            for ready in wait([*conns, *sentinels]):
                w = conns.get(ready)
                if w is not None:
                    try:
                        message = w.conn.recv()
                    except (EOFError, OSError):
                        continue  # died mid-send: handled by its sentinel
                    if message == _READY:
                        w.ready, start_failures = True, 0
                        continue
                    task, raw = message
                    key, _, _ = held.pop(task)
                    w.task = None
                    ready_out.append((key, raw))
            for i, w in enumerate(pool):
                if w.process.is_alive():
                    continue
                while w.task is not None and w.conn.poll():  # it sent its result, then died
                    try:
                        message = w.conn.recv()
                    except (EOFError, OSError):
                        break
                    if message == _READY:
                        w.ready = True
                        continue
                    task, raw = message
                    ready_out.append((held.pop(task)[0], raw))
                    w.task = None
                if not w.ready:
                    # Died while starting: not the task's fault (it is sent again, uncounted).
                    start_failures += 1
                    if w.task is not None:
                        key, item, attempts = held[w.task]
                        held[w.task] = (key, item, attempts - 1)
                        again.appendleft(w.task)
                        w.task = None
                    if start_failures >= START_FAILURES:
                        raise BatchError(
                            f"local workers: {start_failures} worker processes in a row died "
                            f"while starting (last exit code {w.process.exitcode}); a script "
                            "that calls resolve_many must do so under "
                            "'if __name__ == \"__main__\":' (the workers import the main "
                            "module)"
                        )
                if w.task is not None:
                    key, item, attempts = held[w.task]
                    if attempts > retries:
                        del held[w.task]
                        lost = WorkerLost(
                            f"{key}: every worker that took this path died ({attempts} "
                            f"attempts; last exit code {w.process.exitcode})",
                            attempts,
                        )
                        ready_out.append((key, lost))
                    else:
                        again.append(w.task)
                w.close(0.0)
                pool[i] = _Worker(ctx)
            yield from ready_out
    finally:
        for w in pool:
            w.stop()
        for w in pool:
            w.close(2.0)


# ---------------------------------------------------------------- Dask distributed


def _dask(items: Iterator[tuple[Hashable, Any]], client) -> Iterator[tuple[Hashable, Any]]:
    """Dask reschedules the tasks of a worker that died (``distributed.scheduler.allowed-
    failures`` times, then ``KilledWorker``). A window of tasks in flight keeps the inputs
    streaming; it is wide enough (4 per thread, at least 16) that the round trip through the
    scheduler hides behind the solves."""
    from distributed import as_completed

    window = max(16, 4 * sum(client.nthreads().values()))
    pending: dict[Any, Hashable] = {}
    flow = as_completed()

    def submit() -> bool:
        try:
            key, item = next(items)
        except StopIteration:
            return False
        future = client.submit(solve_one, item, pure=False)
        pending[future] = key
        flow.add(future)
        return True

    try:
        for _ in range(window):
            if not submit():
                break
        for future in flow:
            key = pending.pop(future)
            try:
                raw = future.result()
            except Exception as exc:  # KilledWorker, lost connection: the path has no result
                raw = WorkerLost(f"{key}: no result from the cluster: {type(exc).__name__}: {exc}")
            future.release()
            submit()
            yield key, raw
    finally:
        if pending:
            client.cancel(list(pending))
