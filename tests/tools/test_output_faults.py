"""Issue 19, items 5 and 12: outputs are written atomically (a SIGKILL mid-write leaves the old
file or the new one, complete), and read_result refuses cut or corrupted files with one
InvalidInput instead of a shorter trajectory or a traceback."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from marks import quick_first

import resolver as rs
from resolver.errors import InvalidInput
from resolver.tools.bench import line_path
from resolver.tools.output import FORMATS, read_result, write_result

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def solved() -> rs.Resolution:
    arm = rs.Arm.iiwa14()
    res = rs.resolve(arm, *line_path(arm, 60, 3.0), config=0)
    assert res.ok
    return res


def big(res: rs.Resolution, n: int, shift: float) -> rs.Resolution:
    """An n-row result with distinct values (writing it takes long enough to be killed in)."""
    rng = np.random.default_rng(int(n + 10 * shift))
    return dataclasses.replace(
        res,
        t=np.linspace(0.0, n * 0.01, n) + shift,
        q=rng.uniform(-2, 2, (n, 7)),
        qd=rng.uniform(-1, 1, (n, 7)),
        qdd=rng.uniform(-1, 1, (n, 7)),
        alpha=rng.uniform(-3, 3, n),
        elbow=np.zeros((n, 3)),
        clearance=rng.uniform(0, 1, n),
        joint_margin=np.zeros(n),
    )


def same(data: dict, res: rs.Resolution) -> bool:
    if len(data["t"]) != len(res.t):
        return False
    # ROS stamps are whole nanoseconds from the start: compare the times to that precision.
    return bool(
        np.allclose(data["t"] - data["t"][0], res.t - res.t[0], rtol=0, atol=1e-9)
        and np.array_equal(data["q"], res.q)
    )


# ---------------------------------------------------------------- truncation


@pytest.mark.parametrize("suffix", FORMATS)
def test_every_cut_of_a_file_is_refused(solved, tmp_path, suffix):
    path = write_result(solved, tmp_path / f"r{suffix}")
    whole = path.read_bytes()
    cuts = sorted({0, 1, len(whole) - 1, len(whole) - 2, *range(7, len(whole), len(whole) // 37)})
    for cut in cuts:
        if cut >= len(whole):
            continue
        path.write_bytes(whole[:cut])
        if suffix != ".npz" and cut == len(whole) - 1:
            assert same(read_result(path), solved)  # only the final newline is gone
            continue
        with pytest.raises(InvalidInput):
            read_result(path)


def test_a_csv_cut_at_a_row_boundary_is_refused(solved, tmp_path):
    # The old reader read these back as a shorter trajectory without a word.
    path = write_result(solved, tmp_path / "r.csv")
    lines = path.read_text().splitlines(keepends=True)
    for keep in (2, len(lines) // 2, len(lines) - 1):
        path.write_text("".join(lines[:keep]))
        with pytest.raises(InvalidInput, match="cut short"):
            read_result(path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_corrupted_files_raise_invalid_input_only(solved, tmp_path, suffix):
    path = write_result(solved, tmp_path / f"r{suffix}")
    whole = bytearray(path.read_bytes())
    rng = np.random.default_rng(len(suffix))
    for _ in range(150):
        data = bytearray(whole)
        kind = rng.integers(4)
        at = int(rng.integers(len(data)))
        if kind == 0:
            data[at] ^= 1 << int(rng.integers(8))
        elif kind == 1:
            data[at : at + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        elif kind == 2:
            del data[at : at + int(rng.integers(1, 50))]
        else:
            data[at:at] = b'\xff\x00{["9e999'
        path.write_bytes(bytes(data))
        try:
            out = read_result(path)
        except InvalidInput:
            continue
        # A change the format cannot see (a digit in a number) still reads as a whole file.
        assert len(out["t"]) == len(solved.t)


def test_non_files_are_refused(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(InvalidInput, match="not a regular file"):
        read_result(tmp_path / "d.json")
    with pytest.raises(InvalidInput, match="not a regular file"):
        read_result(tmp_path / "missing.csv")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(solved, tmp_path):
    path = write_result(solved, tmp_path / "r.json")
    before = path.read_bytes()
    bad = dataclasses.replace(solved, report=object())  # json cannot write it
    with pytest.raises(TypeError):
        write_result(bad, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_file_mode_follows_the_umask(solved, tmp_path):
    path = write_result(solved, tmp_path / "r.csv")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


# ---------------------------------------------------------------- SIGKILL mid-write

# The writers are forked from one process that imported resolver once: each is a process of
# its own, killed mid-write like a freshly started one, without 1.5 s of imports per kill.
# After each fork it reports the writer's pid, then (when the test has killed it) its wait
# status.
FORK_WRITERS = textwrap.dedent(
    """
    import os, pickle, sys
    from resolver.tools.output import write_result
    with open(sys.argv[1], "rb") as f:
        results = pickle.load(f)
    while sys.stdin.readline().strip() == "fork":
        pid = os.fork()
        if pid == 0:  # the writer: writes until killed, never returns to the loop
            try:
                k = 0
                while True:
                    write_result(results[k % 2], sys.argv[2])
                    k += 1
            finally:
                os._exit(1)
        print(pid, flush=True)
        print(os.waitpid(pid, 0)[1], flush=True)
    """
)


def _kill_during_writes(solved, tmp_path, suffix, kills, rng):
    a, b = big(solved, 6_000, 0.0), big(solved, 4_000, 1.0)
    results = tmp_path / "results.pkl"
    results.write_bytes(pickle.dumps((a, b)))
    path = tmp_path / f"out{suffix}"
    write_result(a, path)
    # One BLAS thread: the forking process holds no thread pool a writer could inherit.
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1"}  # fmt: skip
    seen = set()
    forker = subprocess.Popen(
        [sys.executable, "-c", FORK_WRITERS, str(results), str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env=env,
    )
    pid = None
    try:
        for _ in range(kills):
            forker.stdin.write(b"fork\n")
            forker.stdin.flush()
            pid = int(forker.stdout.readline())
            time.sleep(float(rng.uniform(0.05, 0.6)))
            os.kill(pid, signal.SIGKILL)
            status = int(forker.stdout.readline())
            pid = None
            # Killed while it was writing, not ended by an error of its own.
            assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, status
            data = read_result(path)  # never raises: the file is always complete
            assert same(data, a) or same(data, b)
            seen.add(len(data["t"]))
    finally:
        if pid is not None:  # a writer left running by a failure above
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        forker.stdin.close()
        forker.wait(timeout=30)
        forker.stdout.close()
    return seen


@pytest.mark.parametrize("suffix", quick_first(FORMATS))
@pytest.mark.slow
def test_sigkill_during_a_write_leaves_the_old_or_the_new_file(solved, tmp_path, suffix):
    _kill_during_writes(solved, tmp_path, suffix, 2, np.random.default_rng(5))


@pytest.mark.slow
@pytest.mark.parametrize("suffix", FORMATS)
def test_sigkill_during_writes_many_times(solved, tmp_path, suffix):
    seen = _kill_during_writes(solved, tmp_path, suffix, 12, np.random.default_rng(6))
    assert seen <= {6_000, 4_000}
