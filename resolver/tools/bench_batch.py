"""``resolver bench batch``: what the batch engines gain over solving paths one by one.

200 generated lines of N = 300 waypoints (:func:`resolver.tools.batch.dataset.line_paths`) are
split into blocks; each block is solved serially, by 2 local processes and by a Dask
``LocalCluster`` of 2 worker processes, interleaved so that a change in the machine's load
hits all three alike. The table gives medians over the blocks:

- throughput / serial: serial wall time over the engine's wall time for the same block;
- overhead per path: the engine's wall time times its workers, less the time the workers spent
  inside ``Problem.solve`` (``Resolution.timings["total"]``), per path;
- the driver's memory: the peak resident size of a fresh process that streams 100,000 paths of
  N = 300 through 2 local processes. These paths are moved out of reach, so each solve stops
  at its first check in milliseconds and the run takes minutes, not hours; the driver queues,
  sends and receives every one of them exactly as for solvable paths.

Start-up (the forkserver and the cluster) is paid once per process and reported on its own.
"""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np

import resolver as rs

from .batch.dataset import line_paths
from .batch.engine import resolve_many
from .batch.pathset import PathJob, Template
from .bench_table import Row, format_rows

PATHS, SAMPLES, SPEED = 200, 300, 0.03  # speed in m/s: lines of 7 to 12 s
MEMORY_PATHS = 100_000
TEMPLATE = {
    "schema_version": 1,
    "name": "bench_batch",
    "description": "generated lines for resolver bench batch",
    "arm": {"preset": "iiwa14"},
    "solve": {"config": "auto"},
}


def _jobs(count: int, seed: int = 0) -> list[tuple[str, PathJob]]:
    template = Template.from_dict(TEMPLATE).problem
    return [
        (key, PathJob(template, key, poses, times))
        for key, poses, times in line_paths(count, SAMPLES, seed=seed, speed=SPEED)
    ]


def _cpu_of_descendants() -> float:
    """CPU time (s) used so far by this process's descendants that are still running."""
    import psutil

    total = 0.0
    for p in psutil.Process().children(recursive=True):
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:  # exited meanwhile
            pass
    return total


def _timed(jobs, engine) -> tuple[float, float, int, float]:
    """(wall time s, Σ solve time s in the workers, solved count, CPU time s) of one batch.

    The CPU time is the driver's own for the serial engine, else the workers' (sampled at
    the last outcome, while they still run)."""
    serial = engine == "serial"
    cpu0 = time.process_time() if serial else _cpu_of_descendants()
    cpu = cpu0
    t0 = time.perf_counter()
    inside = 0.0
    solved = 0
    for _, out in resolve_many(jobs, engine=engine):
        if isinstance(out, rs.Resolution):
            inside += out.timings.get("total", 0.0)
            solved += out.ok
        cpu = time.process_time() if serial else _cpu_of_descendants()
    return time.perf_counter() - t0, inside, solved, cpu - cpu0


def _unreachable(count: int):
    """``count`` distinct paths of N = 300 out of reach: resolve stops at its first check."""
    template = Template.from_dict(TEMPLATE).problem
    ((_, poses, times),) = line_paths(1, SAMPLES, seed=1, speed=SPEED)
    far = poses.copy()
    far[:, 0, 3] += 2.0
    for p in range(count):
        shifted = far.copy()
        shifted[:, 2, 3] += 1e-6 * p  # a distinct array per path, as a reader makes
        yield f"far_{p}", PathJob(template, f"far_{p}", shifted, times)


def _memory_probe(count: int) -> None:
    """Run in a fresh process: stream ``count`` unreachable paths of N = 300 through 2 local
    processes and print the driver's resident sizes (MiB) after imports and at its peak."""
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    n = sum(1 for _ in resolve_many(_unreachable(count), engine=2))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{n} {base:.1f} {peak:.1f} {time.perf_counter() - t0:.1f}")


def _memory(count: int) -> tuple[float, float, float]:
    code = f"from resolver.tools.bench_batch import _memory_probe; _memory_probe({count})"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    n, base, peak, seconds = int(out[0]), float(out[1]), float(out[2]), float(out[3])
    if n != count:
        raise RuntimeError(f"memory probe: {n} outcomes for {count} paths")
    return base, peak, seconds


def suite_batch(quick: bool = False) -> list[Row]:
    """The issue's four measures, medians over interleaved blocks."""
    from distributed import Client, LocalCluster

    count = 40 if quick else PATHS
    blocks = 2 if quick else 4
    jobs = _jobs(count)
    t0 = time.perf_counter()
    _timed(_jobs(2, seed=99), 2)  # starts the forkserver, once per process
    local_start = time.perf_counter() - t0
    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    _timed(_jobs(2, seed=99), client)
    dask_start = time.perf_counter() - t0
    ratios: dict[str, list[float]] = {"local": [], "dask": []}
    overhead: dict[str, list[float]] = {"local": [], "dask": []}
    solved = {"serial": 0, "local": 0, "dask": 0}
    dispatch: dict[str, float] = {}
    cpu_ratio: dict[str, list[float]] = {"local": [], "dask": []}
    busy: dict[str, list[float]] = {"local": [], "dask": []}
    try:
        fast = 500 if quick else 2000
        serial_fast = time.perf_counter()
        for _ in resolve_many(_unreachable(fast), engine="serial"):
            pass
        serial_fast = time.perf_counter() - serial_fast
        for name, engine in (("local", 2), ("dask", client)):
            wall = time.perf_counter()
            for _ in resolve_many(_unreachable(fast), engine=engine):
                pass
            dispatch[name] = (2 * (time.perf_counter() - wall) - serial_fast) / fast
        size = count // blocks
        for b in range(blocks):
            block = jobs[b * size : (b + 1) * size]
            serial, _, ok, serial_cpu = _timed(block, "serial")
            solved["serial"] += ok
            for name, engine in (("local", 2), ("dask", client)):
                wall, inside, ok, cpu = _timed(block, engine)
                solved[name] += ok
                ratios[name].append(serial / wall)
                overhead[name].append((2 * wall - inside) / len(block))
                cpu_ratio[name].append(cpu / serial_cpu)
                busy[name].append(cpu / (2 * wall))
    finally:
        client.close()
        cluster.close()
    memory_paths = 10_000 if quick else MEMORY_PATHS
    base, peak, seconds = _memory(memory_paths)

    def med(values: list[float], scale: float = 1.0) -> float:
        return float(np.median(values)) * scale

    agree = "same solved count" if len(set(solved.values())) == 1 else f"solved {solved}"
    spread: Callable[[list[float]], str] = lambda v: f"blocks {min(v):.2f}–{max(v):.2f}"  # noqa: E731
    return [
        Row(
            "2 local processes, throughput/serial",
            med(ratios["local"]),
            "×",
            1.8,
            "higher",
            f"{spread(ratios['local'])}; {agree}",
        ),
        Row(
            "Dask LocalCluster 2 workers, /serial",
            med(ratios["dask"]),
            "×",
            1.7,
            "higher",
            spread(ratios["dask"]),
        ),
        Row(
            "overhead per path, local processes",
            med(overhead["local"], 1e3),
            "ms",
            5.0,
            note="2·wall − Σ solve, per path; includes the idle tail of each block",
        ),
        Row("overhead per path, Dask", med(overhead["dask"], 1e3), "ms", 5.0, note="the same"),
        Row(
            "dispatch per path, local processes",
            dispatch["local"] * 1e3,
            "ms",
            5.0,
            note=f"{fast:,} paths that fail in ms: (2·wall − serial wall) / paths",
        ),
        Row("dispatch per path, Dask", dispatch["dask"] * 1e3, "ms", 5.0, note="the same"),
        Row(
            f"driver memory, {memory_paths:,} paths queued",
            peak,
            "MiB",
            1024.0,
            note=f"{base:.0f} MiB after imports; {seconds:.0f} s",
        ),
        Row(
            "CPU time of the solves, local / serial",
            med(cpu_ratio["local"]),
            "×",
            note=f"workers' CPU over their cores' wall time: {med(busy['local']):.2f}",
        ),
        Row(
            "CPU time of the solves, Dask / serial",
            med(cpu_ratio["dask"]),
            "×",
            note=f"workers' CPU over their cores' wall time: {med(busy['dask']):.2f}",
        ),
        Row("start-up: forkserver and 2 workers", local_start, "s", note="once per process"),
        Row("start-up: LocalCluster of 2 workers", dask_start, "s"),
    ]


def run(quick: bool = False) -> int:
    """Print the batch benchmark's table; returns 0."""
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, {os.cpu_count()} "
        f"cores, Python {platform.python_version()}, numpy {np.__version__}; "
        f"{PATHS if not quick else 40} paths of N = {SAMPLES}"
    )
    # Other processes compete for the cores: the load average says how much.
    before = os.getloadavg()[0]
    rows = suite_batch(quick)
    print(f"load average (1 min) before and after: {before:.2f}, {os.getloadavg()[0]:.2f}")
    print()
    print(format_rows("== batch ==", rows))
    return 0
