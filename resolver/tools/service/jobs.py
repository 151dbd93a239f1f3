"""Durable jobs: an SQLite store of every accepted job, and the runner that feeds them to the
worker pool.

A job's request is committed before its id is returned, and its result before its state says
done, in SQLite's write-ahead log: a server killed at any moment (SIGKILL included) finds every
accepted job on restart and runs again the ones not finished.
"""

from __future__ import annotations

import asyncio
import contextlib
import sqlite3
import time
import uuid
from pathlib import Path
from typing import Any

from .limits import Limits
from .pool import PRIORITY_JOB, Cancelled, TimeLimit, WorkerFailed, WorkerPool

STATES = ("queued", "running", "done", "failed", "cancelled")
FINAL = ("done", "failed", "cancelled")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    seq INTEGER NOT NULL,
    state TEXT NOT NULL,
    request BLOB NOT NULL,
    result BLOB,
    error TEXT,
    detail TEXT,
    created REAL NOT NULL,
    updated REAL NOT NULL
)
"""


class JobStore:
    """The jobs table in ``<data>/jobs.sqlite3``.

    Args:
        data: the folder of the database; created if missing.
    """

    def __init__(self, data: Path) -> None:
        data.mkdir(parents=True, exist_ok=True)
        self.path = data / "jobs.sqlite3"
        self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self._db.execute("PRAGMA journal_mode=WAL")
        # NORMAL in WAL mode survives the process being killed; only a power cut may lose the
        # last commits.
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute(_SCHEMA)

    def close(self) -> None:
        """Close the database."""
        self._db.close()

    def add(self, request: bytes) -> str:
        """Store a new queued job; its id (committed when this returns)."""
        job = uuid.uuid4().hex
        now = time.time()
        (seq,) = self._db.execute("SELECT COALESCE(MAX(seq), 0) + 1 FROM jobs").fetchone()
        self._db.execute(
            "INSERT INTO jobs (id, seq, state, request, created, updated) VALUES (?,?,?,?,?,?)",
            (job, seq, "queued", request, now, now),
        )
        return job

    def get(self, job: str) -> dict[str, Any] | None:
        """The job's row as a dict (without its request), or None."""
        row = self._db.execute(
            "SELECT id, state, result, error, detail, created, updated FROM jobs WHERE id = ?",
            (job,),
        ).fetchone()
        if row is None:
            return None
        keys = ("id", "state", "result", "error", "detail", "created", "updated")
        return dict(zip(keys, row, strict=True))

    def request(self, job: str) -> bytes:
        """The job's request body."""
        (body,) = self._db.execute("SELECT request FROM jobs WHERE id = ?", (job,)).fetchone()
        return bytes(body)

    def set_state(
        self,
        job: str,
        state: str,
        *,
        result: bytes | None = None,
        error: str | None = None,
        detail: str | None = None,
    ) -> None:
        """Record a state change (with the result or error of a finished job)."""
        self._db.execute(
            "UPDATE jobs SET state = ?, result = ?, error = ?, detail = ?, updated = ? "
            "WHERE id = ?",
            (state, result, error, detail, time.time(), job),
        )

    def unfinished(self) -> list[str]:
        """Ids of the jobs queued or running, oldest first."""
        rows = self._db.execute(
            "SELECT id FROM jobs WHERE state IN ('queued', 'running') ORDER BY seq"
        ).fetchall()
        return [r[0] for r in rows]

    def count(self, state: str) -> int:
        """How many jobs are in ``state``."""
        (n,) = self._db.execute("SELECT COUNT(*) FROM jobs WHERE state = ?", (state,)).fetchone()
        return int(n)


class JobRunner:
    """Runs the store's jobs on the pool, one asyncio task per job waiting for a worker.

    Args:
        store: the job store.
        pool: the worker pool.
        limits: the limits each job runs under (``job_time_limit``).
    """

    def __init__(self, store: JobStore, pool: WorkerPool, limits: Limits) -> None:
        self.store = store
        self.pool = pool
        self.limits = limits
        self.progress: dict[str, tuple[str, int, int]] = {}
        self._cancel: dict[str, asyncio.Event] = {}
        self._tasks: dict[str, asyncio.Task] = {}

    @property
    def queued(self) -> int:
        """Jobs accepted and not yet running."""
        return sum(1 for j in self._tasks if j not in self.progress)

    @property
    def running(self) -> int:
        """Jobs in a worker now."""
        return sum(1 for j in self._tasks if j in self.progress)

    def resume(self) -> int:
        """Queue again every job the store holds unfinished (after a restart); how many."""
        jobs = self.store.unfinished()
        for job in jobs:
            self.store.set_state(job, "queued")
            self._start(job)
        return len(jobs)

    def submit(self, request: bytes) -> str:
        """Store and queue a job; its id."""
        job = self.store.add(request)
        self._start(job)
        return job

    def cancel(self, job: str) -> bool:
        """Cancel a queued or running job; False when it had already finished."""
        event = self._cancel.get(job)
        if event is None:
            return False
        self.store.set_state(job, "cancelled", error="cancelled", detail="cancelled by a client")
        event.set()
        return True

    async def close(self) -> None:
        """Stop waiting for the running jobs (they stay unfinished in the store)."""
        for task in self._tasks.values():
            task.cancel()
        await asyncio.gather(*self._tasks.values(), return_exceptions=True)

    def _start(self, job: str) -> None:
        self._cancel[job] = asyncio.Event()
        self._tasks[job] = asyncio.create_task(self._run(job))

    async def _run(self, job: str) -> None:
        def progress(stage: str, done: int, total: int) -> None:
            if job not in self.progress:
                self.store.set_state(job, "running")
            self.progress[job] = (stage, done, total)

        try:
            result = await self.pool.run(
                "resolve",
                self.store.request(job),
                self.limits,
                timeout=self.limits.job_time_limit,
                priority=PRIORITY_JOB,
                progress=progress,
                cancel=self._cancel[job],
            )
        except Cancelled:
            pass  # cancel() stored the state
        except TimeLimit as exc:
            self.store.set_state(job, "failed", error="timeout", detail=str(exc))
        except WorkerFailed as exc:
            detail = str(exc)
            if exc.errors:
                detail = "; ".join(f"{p}: {m}" for p, m in exc.errors)
            kind = "invalid_input" if exc.kind == "invalid" else exc.kind
            self.store.set_state(job, "failed", error=kind, detail=detail)
        else:
            if not self._cancel[job].is_set():  # a cancel that crossed the result wins
                self.store.set_state(job, "done", result=result)
        finally:
            self.progress.pop(job, None)
            self._cancel.pop(job, None)
            with contextlib.suppress(KeyError):
                del self._tasks[job]
