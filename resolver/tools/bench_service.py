"""``resolver bench service``: latency and throughput of ``resolver serve`` on this machine.

Starts the service as a subprocess on a free loopback port (never another address), drives it
with a small keep-alive HTTP/1.1 client written on asyncio streams (so the client costs little
of the CPU it shares with the server), and prints medians next to the targets of issue 14.
Every phase is bounded in request count and in time; the server is stopped at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

import resolver as rs

HOST = "127.0.0.1"
START_TIMEOUT = 120.0


def line_problem(samples: int, config: int | None = None) -> dict[str, Any]:
    """A feasible straight line of ``samples`` waypoints in front of an iiwa14, in one
    configuration (``config``, as ``resolver bench trajectory`` does) or the best of all 8."""
    doc: dict[str, Any] = {
        "schema_version": 1,
        "name": f"bench_line_{samples}",
        "description": "A straight line in front of the robot, hand pointing down.",
        "arm": {"preset": "iiwa14"},
        "task": {
            "line": {
                "start": {"position": [0.5, -0.3, 0.4], "rpy_deg": [180, 0, 0]},
                "end": {"position": [0.5, 0.3, 0.4], "rpy_deg": [180, 0, 0]},
                "speed": 0.1,
                "samples": samples,
            }
        },
    }
    if config is not None:
        doc["solve"] = {"config": config}
    return doc


def ik_bodies(count: int, seed: int = 7) -> list[bytes]:
    """Distinct IK requests: poses of random joint values inside the limits, random α."""
    rng = np.random.default_rng(seed)
    arm = rs.Arm.iiwa14()
    q = rng.uniform(arm.lower * 0.8, arm.upper * 0.8, size=(count, 7))
    T = arm.fk(q)
    alpha = rng.uniform(-math.pi, math.pi, count)
    return [
        json.dumps({"pose": {"matrix": T[k].tolist()}, "alpha": float(alpha[k])}).encode()
        for k in range(count)
    ]


# ---------------------------------------------------------------- a small HTTP/1.1 client


def _raw(method: str, path: str, body: bytes = b"") -> bytes:
    head = f"{method} {path} HTTP/1.1\r\nHost: {HOST}\r\n"
    if body or method == "POST":
        head += f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n"
    return head.encode() + b"\r\n" + body


class Connection:
    """One keep-alive connection; :meth:`send` returns (status, body)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def open(self) -> Connection:
        self.reader, self.writer = await asyncio.open_connection(HOST, self.port)
        return self

    async def send(self, raw: bytes, timeout: float = 120.0) -> tuple[int, bytes]:
        if self.writer is None:
            await self.open()
        self.writer.write(raw)
        await self.writer.drain()
        head = await asyncio.wait_for(self.reader.readuntil(b"\r\n\r\n"), timeout)
        status = int(head[9:12])
        length = 0
        for line in head.split(b"\r\n"):
            name, _, value = line.partition(b":")
            if name.strip().lower() == b"content-length":
                length = int(value)
        body = await asyncio.wait_for(self.reader.readexactly(length), timeout)
        if b"connection: close" in head.lower():
            await self.close()
        return status, body

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            with contextlib.suppress(Exception):
                await self.writer.wait_closed()
        self.reader = self.writer = None


# ---------------------------------------------------------------- the server


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


class _Server:
    def __init__(self, data: Path, workers: int, niceness: int) -> None:
        self.port = _free_port()
        command = [sys.executable, "-m", "resolver.tools.cli", "serve", "--host", HOST]
        command += ["--port", str(self.port), "--workers", str(workers), "--data", str(data)]
        command += ["--worker-nice", str(niceness)]
        env = dict(os.environ)
        env.pop("RESOLVER_TOKEN", None)
        self.log = (data / "server.log").open("wb")
        self.process = subprocess.Popen(command, stdout=self.log, stderr=self.log, env=env)

    async def wait_ready(self) -> None:
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError("the server exited; see its log")
            with contextlib.suppress(OSError, asyncio.IncompleteReadError, asyncio.TimeoutError):
                conn = await Connection(self.port).open()
                status, _ = await conn.send(_raw("GET", "/v1/health"), timeout=2)
                await conn.close()
                if status == 200:
                    return
            await asyncio.sleep(0.2)
        raise RuntimeError(f"the server did not answer within {START_TIMEOUT:g} s")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self.log.close()


# ---------------------------------------------------------------- measurements


def _share(count: int, clients: int, i: int) -> int:
    """Client i's part of ``count`` requests (the parts add up to ``count``)."""
    return count // clients + (i < count % clients)


def _percentile(values: list[float], p: float) -> float:
    return float(np.percentile(np.asarray(values), p)) if values else math.nan


async def ik_latency(port: int, bodies: list[bytes], count: int, budget: float) -> dict:
    """One client, one request at a time: latency percentiles in s."""
    conn = await Connection(port).open()
    raws = [_raw("POST", "/v1/ik", b) for b in bodies]
    for raw in raws[:50]:  # warm-up
        await conn.send(raw)
    times, statuses = [], Counter()
    stop = time.monotonic() + budget
    for k in range(count):
        t0 = time.perf_counter()
        status, _ = await conn.send(raws[k % len(raws)])
        times.append(time.perf_counter() - t0)
        statuses[status] += 1
        if time.monotonic() > stop:
            break
    await conn.close()
    return {
        "p50": _percentile(times, 50),
        "p99": _percentile(times, 99),
        "n": len(times),
        "statuses": dict(statuses),
    }


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` in s (Linux /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def ik_throughput(
    port: int, bodies: list[bytes], clients: int, count: int, budget: float, pid: int
) -> dict:
    """``clients`` connections sending back to back: requests per second, and the server
    process's CPU time per request (what the rate would be bound by on a core of its own)."""
    raws = [_raw("POST", "/v1/ik", b) for b in bodies]
    conns = [await Connection(port).open() for _ in range(clients)]
    statuses: Counter = Counter()
    stop = time.monotonic() + budget

    async def client(i: int) -> int:
        done = 0
        for k in range(_share(count, clients, i)):
            status, _ = await conns[i].send(raws[(i * 31 + k) % len(raws)])
            statuses[status] += 1
            done += 1
            if time.monotonic() > stop:
                break
        return done

    cpu0, t0 = cpu_seconds(pid), time.perf_counter()
    done = sum(await asyncio.gather(*(client(i) for i in range(clients))))
    elapsed = time.perf_counter() - t0
    cpu = (cpu_seconds(pid) - cpu0) / max(done, 1)
    for c in conns:
        await c.close()
    return {"rate": done / elapsed, "n": done, "cpu_per_request": cpu, "statuses": dict(statuses)}


async def resolve_ratio(port: int, samples: int, repeats: int) -> dict:
    """Median time of ``POST /v1/resolve`` against in-process parse + resolve, same problem."""
    doc = line_problem(samples, config=0)
    body = json.dumps(doc).encode()
    conn = await Connection(port).open()
    await conn.send(_raw("POST", "/v1/resolve", body))  # warm both workers' caches
    local, remote, statuses = [], [], Counter()
    rs.parse_problem(doc).solve()
    for _ in range(repeats):
        t0 = time.perf_counter()
        status, _ = await conn.send(_raw("POST", "/v1/resolve", body))
        remote.append(time.perf_counter() - t0)
        statuses[status] += 1
        t0 = time.perf_counter()
        rs.parse_problem(doc).solve()
        local.append(time.perf_counter() - t0)
    await conn.close()
    return {
        "http": statistics.median(remote),
        "local": statistics.median(local),
        "ratio": statistics.median(remote) / statistics.median(local),
        "statuses": dict(statuses),
    }


async def health_while_busy(port: int, workers: int, count: int, budget: float) -> dict:
    """Health latency while every worker solves a long job (the jobs are cancelled after)."""
    conn = await Connection(port).open()
    long_job = json.dumps(line_problem(3000)).encode()
    jobs = []
    for _ in range(workers + 2):
        _, answer = await conn.send(_raw("POST", "/v1/jobs", long_job))
        jobs.append(json.loads(answer)["id"])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # until every worker is busy
        _, answer = await conn.send(_raw("GET", "/v1/health"))
        if json.loads(answer)["workers_busy"] == workers:
            break
        await asyncio.sleep(0.05)
    times, busy = [], 0
    stop = time.monotonic() + budget
    for _ in range(count):
        t0 = time.perf_counter()
        _, answer = await conn.send(_raw("GET", "/v1/health"))
        times.append(time.perf_counter() - t0)
        busy += json.loads(answer)["workers_busy"] == workers
        await asyncio.sleep(0.005)
        if time.monotonic() > stop:
            break
    for job in jobs:
        await conn.send(_raw("DELETE", f"/v1/jobs/{job}"))
    await conn.close()
    return {
        "p50": _percentile(times, 50),
        "p99": _percentile(times, 99),
        "n": len(times),
        "all_busy": busy,
    }


async def mixed(port: int, bodies: list[bytes], clients: int, count: int, budget: float) -> dict:
    """``count`` requests of every endpoint from ``clients`` connections; lost and 5xx counted.

    A request is lost when it gets no response (connection error or 120 s without one), and
    every accepted job is followed until it finishes.
    """
    arcs = json.dumps({"pose": {"position": [0.5, 0.1, 0.5], "rpy_deg": [180, 0, 0]}}).encode()
    scene = json.dumps(
        {
            "pose": {"position": [0.5, 0.1, 0.5], "rpy_deg": [180, 0, 0]},
            "config": 0,
            "scene": [
                {"type": "sphere", "name": "lamp", "radius": 0.08, "center": [0.3, 0.3, 0.8]}
            ],
        }
    ).encode()
    small = json.dumps(line_problem(20)).encode()
    bad = b'{"pose": {"position": [0.5, 0.1]}, "alpha": "x"}'
    mix = (
        [("POST", "/v1/ik", b) for b in bodies[:14]]
        + [("POST", "/v1/arcs", arcs)] * 2
        + [("POST", "/v1/arcs", scene)]
        + [("GET", "/v1/health", b""), ("GET", "/v1/arms", b"")]
        + [("POST", "/v1/resolve", small), ("POST", "/v1/jobs", small)]
        + [("POST", "/v1/ik", bad), ("GET", "/v1/jobs/" + "0" * 32, b"")]
    )
    statuses: Counter = Counter()
    lost = 0
    jobs: list[str] = []
    stop = time.monotonic() + budget

    async def client(i: int) -> int:
        nonlocal lost
        conn = await Connection(port).open()
        sent = 0
        for k in range(_share(count, clients, i)):
            method, path, body = mix[(i * 7 + k) % len(mix)]
            sent += 1
            try:
                status, answer = await conn.send(_raw(method, path, body))
            except (OSError, asyncio.IncompleteReadError, asyncio.TimeoutError):
                lost += 1
                await conn.close()
                continue
            statuses[status] += 1
            if path == "/v1/jobs" and status == 202:
                jobs.append(json.loads(answer)["id"])
            if time.monotonic() > stop:
                break
        await conn.close()
        return sent

    t0 = time.perf_counter()
    sent = sum(await asyncio.gather(*(client(i) for i in range(clients))))
    elapsed = time.perf_counter() - t0
    conn = await Connection(port).open()
    unfinished = list(jobs)
    deadline = time.monotonic() + 120
    while unfinished and time.monotonic() < deadline:
        _, answer = await conn.send(_raw("GET", f"/v1/jobs/{unfinished[0]}"))
        if json.loads(answer)["state"] in ("done", "failed", "cancelled"):
            state = json.loads(answer)["state"]
            statuses[f"job {state}"] += 1
            unfinished.pop(0)
        else:
            await asyncio.sleep(0.05)
    await conn.close()
    server_errors = sum(n for s, n in statuses.items() if isinstance(s, int) and s >= 500)
    return {
        "sent": sent,
        "lost": lost + len(unfinished),
        "5xx": server_errors,
        "seconds": elapsed,
        "statuses": {str(k): v for k, v in statuses.items()},
    }


# ---------------------------------------------------------------- the suite


async def _run(quick: bool, workers: int, niceness: int) -> dict:
    scale = 0.25 if quick else 1.0
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="resolver-bench-") as tmp:
        server = _Server(Path(tmp), workers, niceness)
        try:
            await server.wait_ready()
            port = server.port
            bodies = ik_bodies(500)
            results["ik_latency"] = await ik_latency(port, bodies, int(4000 * scale), 30)
            results["ik_throughput"] = await ik_throughput(
                port, bodies, 16, int(16000 * scale), 30, server.process.pid
            )
            results["resolve"] = await resolve_ratio(port, 1000, 5 if not quick else 2)
            results["health_busy"] = await health_while_busy(port, workers, int(600 * scale), 15)
            results["mixed"] = await mixed(port, bodies, 32, 2000, 120)
        finally:
            server.stop()
    return results


def report(results: dict) -> str:
    """The results as a table with the targets."""
    rows = []
    ik = results["ik_latency"]
    rows.append(
        (
            "POST /v1/ik p50 / p99, one client",
            f"{ik['p50'] * 1e3:.2f} / {ik['p99'] * 1e3:.2f} ms",
            "≤ 2 / ≤ 10 ms",
            ik["p50"] <= 2e-3 and ik["p99"] <= 10e-3,
        )
    )
    th = results["ik_throughput"]
    rows.append(
        (
            "POST /v1/ik, 16 clients",
            f"{th['rate']:.0f} req/s (server CPU {th['cpu_per_request'] * 1e6:.0f} µs/request)",
            "≥ 1,000 req/s",
            th["rate"] >= 1000,
        )
    )
    r = results["resolve"]
    rows.append(
        (
            "POST /v1/resolve N=1000 / in-process",
            f"{r['ratio']:.3f} ({r['http']:.3f} s / {r['local']:.3f} s)",
            "≤ 1.15×",
            r["ratio"] <= 1.15,
        )
    )
    h = results["health_busy"]
    rows.append(
        (
            "GET /v1/health p99, workers busy",
            f"{h['p99'] * 1e3:.2f} ms (p50 {h['p50'] * 1e3:.2f}, {h['all_busy']}/{h['n']} busy)",
            "≤ 20 ms",
            h["p99"] <= 20e-3,
        )
    )
    m = results["mixed"]
    rows.append(
        (
            f"{m['sent']} mixed requests, 32 clients",
            f"{m['lost']} lost, {m['5xx']} 5xx ({m['seconds']:.1f} s)",
            "0 lost, 0 5xx",
            m["lost"] == 0 and m["5xx"] == 0,
        )
    )
    width = max(len(row[0]) for row in rows)
    value = max(len(row[1]) for row in rows)
    lines = [f"{'measure':<{width}}  {'result':<{value}}  target"]
    for name, result, target, ok in rows:
        lines.append(f"{name:<{width}}  {result:<{value}}  {target:<14} {'ok' if ok else 'MISS'}")
    lines.append(f"mixed statuses: {m['statuses']}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``resolver bench service`` flags."""
    parser.add_argument("--quick", action="store_true", help="fewer requests, for a smoke test")
    parser.add_argument("--workers", type=int, default=2, help="server worker processes")
    parser.add_argument(
        "--worker-nice", type=int, default=10, help="the server's --worker-nice (default 10)"
    )
    parser.add_argument("--json", help="also write the raw results to this JSON file")


def run(args: argparse.Namespace) -> int:
    """Run the suite and print the table; exit code 0 (timings are not pass/fail)."""
    print(
        f"resolver bench service: loopback, {args.workers} workers at nice +{args.worker_nice}, "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}"
    )
    results = asyncio.run(_run(args.quick, args.workers, args.worker_nice))
    print(report(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m resolver.tools.bench_service``."""
    parser = argparse.ArgumentParser(prog="resolver bench service", description=__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
