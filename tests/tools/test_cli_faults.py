"""Issue 19, item 9: the CLI checks every output before solving, gives I/O failures exit code 3,
SIGINT 130, and never a traceback for a closed pipe, an ASCII terminal, deep or huge input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from resolver.tools.cli import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_IO, main

ROOT = Path(__file__).resolve().parents[2]
SMALL = textwrap.dedent(
    """\
    schema_version: 1
    name: small
    description: A short line — with an α in the report
    arm: {preset: iiwa14%s}
    task:
      waypoints:
        - {t: 0.0, position: [0.5, -0.1, 0.4], rpy_deg: [180, 0, 0]}
        - {t: %s, position: [0.5, 0.0, 0.4], rpy_deg: [180, 0, 0]}
        - {t: %s, position: [0.5, 0.1, 0.4], rpy_deg: [180, 0, 0]}
    """
)


def small(tmp_path: Path, arm_extra: str = "", t1: str = "1.0", t2: str = "2.0") -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(SMALL % (arm_extra, t1, t2))
    return path


def cli(*args: str, env: dict | None = None, timeout: float = 120.0):
    return subprocess.run(
        [sys.executable, "-m", "resolver.tools.cli", *args],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
        timeout=timeout,
    )


def one_line(stderr: str) -> str:
    assert "Traceback" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) >= 1
    return lines[0]


@pytest.mark.parametrize(
    "outputs, code, words",
    [
        (["-o", "missing/x.json"], EXIT_IO, "does not exist"),
        (["-o", "DIR.json"], EXIT_IO, "is a directory"),
        (["-o", "a.json", "-o", "b.txt"], EXIT_BAD_INPUT, "-o b.txt"),
        (["--plot", "figure.xyz"], EXIT_BAD_INPUT, "--plot"),
        (["--plot", "missing/f.png"], EXIT_IO, "does not exist"),
    ],
)
def test_outputs_are_checked_before_solving(tmp_path, capsys, monkeypatch, outputs, code, words):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "DIR.json").mkdir()
    problem = small(tmp_path)
    assert main(["solve", str(problem), *outputs]) == code
    captured = capsys.readouterr()
    assert words in one_line(captured.err)
    assert captured.out == ""  # nothing solved, nothing printed
    assert not (tmp_path / "a.json").exists()  # no output written before the bad one


def test_a_write_failure_after_the_solve_is_exit_3(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    problem = small(tmp_path)
    out = tmp_path / "ro"
    out.mkdir()
    import resolver.tools.output as output

    def fail(*_args, **_kwargs):
        raise OSError(28, "No space left on device", str(out / "x.json"))

    monkeypatch.setattr(output, "_atomic_write", fail)
    assert main(["solve", str(problem), "-o", str(out / "x.json")]) == EXIT_IO
    assert "No space left" in one_line(capsys.readouterr().err)


def test_huge_integers_and_far_times_name_the_field(tmp_path, capsys):
    problem = small(tmp_path, arm_extra=", upper_deg: {1: " + "9" * 400 + "}")
    assert main(["check", str(problem)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "arm.upper_deg" in err and "Traceback" not in err and len(err) < 600
    problem = small(tmp_path, t1="1e80", t2="2e80")
    assert main(["solve", str(problem)]) == EXIT_BAD_INPUT
    assert "times" in one_line(capsys.readouterr().err)


def test_deep_json_is_exit_2(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text('{"a": ' * 50_000 + "1" + "}" * 50_000)
    assert main(["check", str(path)]) == EXIT_BAD_INPUT
    assert "nested" in capsys.readouterr().err


def test_data_outside_the_folder_needs_the_flag(tmp_path, capsys):
    inner = tmp_path / "inner"
    inner.mkdir()
    (tmp_path / "path.csv").write_text(
        "t,x,y,z,qw,qx,qy,qz\n"
        + "".join(f"{k},0.5,{-0.1 + 0.05 * k},0.4,0,1,0,0\n" for k in range(5))
    )
    problem = inner / "p.yaml"
    problem.write_text(
        "schema_version: 1\nname: c\ndescription: csv\narm: {preset: iiwa14}\n"
        "task: {csv: {file: ../path.csv}}\n"
    )
    assert main(["check", str(problem)]) == EXIT_BAD_INPUT
    assert "outside" in capsys.readouterr().err
    assert main(["check", "--allow-data-outside", str(problem)]) == 0


@pytest.mark.slow
def test_an_ascii_terminal_gets_no_traceback(tmp_path):
    done = cli("solve", str(small(tmp_path)), env={"PYTHONIOENCODING": "ascii"})
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "\\u2014" in done.stdout or "\\u03b1" in done.stdout  # escaped, not lost


@pytest.mark.slow
def test_a_closed_pipe_is_one_line_and_exit_3():
    reader = subprocess.Popen(["head", "-c", "1"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    writer = subprocess.Popen(
        [sys.executable, "-m", "resolver.tools.cli", "ik", "--json"],
        stdout=reader.stdin,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    reader.stdin.close()
    reader.wait(timeout=60)
    _, err = writer.communicate(timeout=120)
    # Exit 0 if everything fit in the pipe before head left, 3 if the write hit the closed end.
    assert writer.returncode in (0, EXIT_IO)
    assert b"Traceback" not in err


@pytest.mark.slow
def test_a_closed_pipe_during_a_long_print(tmp_path):
    lines = "".join(
        f"  - {{t: {k * 0.05}, position: [0.5, {-0.2 + 0.0004 * k}, 0.4], rpy_deg: [180, 0, 0]}}\n"
        for k in range(1000)
    )
    problem = tmp_path / "long.yaml"
    problem.write_text(
        "schema_version: 1\nname: long\ndescription: many lines\narm: {preset: iiwa14}\n"
        "task:\n  waypoints:\n" + lines
    )
    code = (
        "import sys, resolver.tools.cli as c\n"
        "c._run_check = lambda a: [print('x' * 100) for _ in range(100000)] and 0\n"
        "sys.exit(c.main(sys.argv[1:]))\n"
    )
    reader = subprocess.Popen(
        ["head", "-c", "10"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL
    )
    writer = subprocess.Popen(
        [sys.executable, "-c", code, "check", str(problem)],
        stdout=reader.stdin,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    reader.stdin.close()
    reader.wait(timeout=60)
    _, err = writer.communicate(timeout=120)
    assert writer.returncode == EXIT_IO, err
    assert b"Traceback" not in err
    assert err.decode().strip() == "resolver: output pipe closed"


@pytest.mark.slow
def test_sigint_exits_130_with_one_line(tmp_path):
    code = (
        "import sys, time, resolver.tools.cli as c\n"
        "def slow(args):\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(60)\n"
        "c._run_check = slow\n"
        "sys.exit(c.main(sys.argv[1:]))\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, "check", str(small(tmp_path))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert child.stdout.readline().strip() == b"ready"
        time.sleep(0.2)
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == EXIT_INTERRUPTED
    assert err.decode().strip() == "resolver: interrupted"


def test_a_good_solve_still_writes_every_output(tmp_path, capsys):
    problem = small(tmp_path)
    outs = [str(tmp_path / f"r{s}") for s in (".json", ".csv", ".npz", ".ros.json")]
    argv = ["solve", str(problem)]
    for o in outs:
        argv += ["-o", o]
    assert main(argv) == 0
    assert all(Path(o).stat().st_size > 0 for o in outs)
    assert json.loads(Path(outs[0]).read_text())["ok"] is True
