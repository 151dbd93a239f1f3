"""resolver batch: one output and one summary row per path, exit codes, resume after SIGINT."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest
from batch_helpers import paths, unreachable, write_template

import resolver as rs
from resolver.tools.batch.dataset import write_table
from resolver.tools.cli import main
from resolver.tools.output import read_result

ROOT = Path(__file__).resolve().parents[2]


def summary(outdir: Path) -> list[dict]:
    with (outdir / "summary.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def outputs(outdir: Path) -> list[str]:
    return sorted(
        p.name for p in outdir.iterdir() if p.is_file() and not p.name.startswith("summary")
    )


@pytest.mark.slow
def test_path_set_with_an_unreachable_path(tmp_path, capsys):
    data = paths(5)
    key, poses, times = data[2]
    data[2] = (key, unreachable(poses), times)
    table = write_table(tmp_path / "lines.parquet", data, "xyzw")
    out = tmp_path / "out"
    code = main(
        [
            "batch",
            str(write_template(tmp_path)),
            str(table),
            "-o",
            str(out),
            "--workers",
            "2",
            "--format",
            "csv",
            "--quiet",
        ]
    )
    assert code == 1  # one path is not solved
    rows = summary(out)
    assert [r["key"] for r in rows] == [k for k, _, _ in data]
    status = {r["key"]: r["status"] for r in rows}
    assert status.pop("line_2") == "unreachable"
    assert "unreachable" not in status.values()
    assert outputs(out) == sorted(f"{k}.csv" for k, _, _ in data)
    parquet = pq.read_table(out / "summary.parquet").to_pylist()
    assert [r["key"] for r in parquet] == [r["key"] for r in rows]
    solved = [r for r in rows if r["status"] == "solved"]
    assert solved
    arm = rs.Arm.iiwa14()
    by_key = {k: (P, T) for k, P, T in data}
    for r in solved:
        got = read_result(out / r["output"])
        P, T = by_key[r["key"]]
        np.testing.assert_array_equal(got["t"], T)
        # An independent check of the written joints: they reach the table's poses.
        np.testing.assert_allclose(arm.fk(got["q"]), P, atol=1e-9)
        assert float(r["min_joint_margin_rad"]) >= 0.0
    assert "5 of 5 paths" in capsys.readouterr().out


@pytest.mark.slow
def test_problem_files_and_resume(tmp_path, capsys):
    folder = tmp_path / "problems"
    folder.mkdir()
    for name in ("fig8_wrist_vertical.yaml", "infeasible_blocked_reach.yaml"):
        (folder / name).write_bytes((ROOT / "problems" / name).read_bytes())
    out = tmp_path / "out"
    args = ["batch", str(folder), "-o", str(out), "--workers", "2", "--quiet"]
    assert main(args) == 1  # the second file is infeasible by design
    first = summary(out)
    assert {r["key"] for r in first} == {"fig8_wrist_vertical", "infeasible_blocked_reach"}
    stamp = {p: p.stat().st_mtime_ns for p in out.glob("*.json")}
    capsys.readouterr()
    assert main(args) == 1
    assert "(2 done before, skipped)" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in out.glob("*.json")} == stamp
    assert summary(out) == first
    # An edited input no longer matches its hash: solved again, the other one skipped.
    edited = folder / "fig8_wrist_vertical.yaml"
    edited.write_text(edited.read_text() + "# edited\n")
    assert main(args) == 1
    assert "(1 done before, skipped)" in capsys.readouterr().out


def test_bad_input_is_exit_2_before_solving(tmp_path, capsys):
    table = write_table(tmp_path / "lines.csv", paths(3), "wxyz")
    lines = table.read_text().splitlines()
    lines[4] = lines[4].replace(lines[4].split(",")[2], "oops", 1)
    table.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    code = main(["batch", str(write_template(tmp_path)), str(table), "-o", str(out), "--quiet"])
    assert code == 2
    assert "line 5, column x: expected a number, got 'oops'" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nothing.yaml"], "not found"),
        (["a.parquet", "b.parquet"], "not found"),
        (["--workers", "0"], "--workers: expected at least 1"),
    ],
)
def test_bad_arguments(tmp_path, capsys, argv, message):
    if argv[0] == "--workers":
        argv = [str(ROOT / "problems" / "fig8_wrist_vertical.yaml"), *argv]
    code = main(["batch", *argv, "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 2
    assert message in capsys.readouterr().err


def test_tables_need_one_template(tmp_path, capsys):
    table = write_table(tmp_path / "lines.npz", paths(3))
    code = main(["batch", str(table), "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 2
    assert "path tables need exactly one template problem file, got 0" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_inside_a_write_leaves_no_partial_file(tmp_path, capsys, monkeypatch):
    """Ctrl-C that lands between a result's temporary file and its rename (the window the
    SIGINT test below hits only now and then): exit 130, no temporary file left, and the
    next run finishes the path."""
    from resolver.tools.batch import runner

    folder = tmp_path / "problems"
    folder.mkdir()
    (folder / "fig8.yaml").write_bytes(
        (ROOT / "problems" / "fig8_wrist_vertical.yaml").read_bytes()
    )
    out = tmp_path / "out"
    args = ["batch", str(folder), "-o", str(out), "--workers", "1", "--quiet"]
    real = runner.write_result

    def interrupted(res, path, arm=None):
        real(res, path, arm=arm)  # the temporary file is on disk
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "write_result", interrupted)
    assert main(args) == 130
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name]
    monkeypatch.setattr(runner, "write_result", real)
    assert main(args) == 0
    assert [r["key"] for r in summary(out)] == ["fig8"]
    capsys.readouterr()


@pytest.mark.slow
def test_sigint_then_restart_completes(tmp_path):
    count = 24
    table = write_table(tmp_path / "lines.npz", paths(count))
    template = write_template(tmp_path)
    out = tmp_path / "out"
    argv = [
        sys.executable,
        "-m",
        "resolver.tools.cli",
        "batch",
        str(template),
        str(table),
        "-o",
        str(out),
        "--workers",
        "2",
        "--quiet",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    state = out / ".resolver-batch"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if state.is_dir() and len(list(state.glob("*.json"))) >= 3:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the batch finished before it could be interrupted"
    helpers = psutil.Process(proc.pid).children(recursive=True)  # forkserver and workers
    assert len(helpers) >= 2
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    done = len(list(state.glob("*.json")))
    assert 3 <= done < count
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name], "a partial file was left"
    assert len(summary(out)) == done
    # No worker outlives the interrupted driver.
    _, alive = psutil.wait_procs(helpers, timeout=10)
    assert not alive, alive
    again = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode in (0, 1), again.stderr
    assert f"({done} done before, skipped)" in again.stdout
    rows = summary(out)
    keys = [r["key"] for r in rows]
    assert len(keys) == count and len(set(keys)) == count
    assert len([p for p in out.iterdir() if p.suffix == ".json"]) == count


@pytest.mark.slow
def test_other_format_replaces_the_outputs(tmp_path, capsys):
    data = paths(3)
    table = write_table(tmp_path / "lines.npz", data)
    out = tmp_path / "out"
    base = ["batch", str(write_template(tmp_path)), str(table), "-o", str(out), "--quiet"]
    assert main([*base, "--workers", "1"]) == 0
    assert outputs(out) == sorted(f"{k}.json" for k, _, _ in data)
    stale = out / ".resolver-batch" / ".line_0.json.tmp-1"
    stale.write_text("{")  # left by a run killed mid-write
    assert main([*base, "--workers", "1", "--format", "npz"]) == 0
    assert "(0 done before, skipped)" in capsys.readouterr().out
    assert outputs(out) == sorted(f"{k}.npz" for k, _, _ in data)  # one output per path
    assert not stale.exists()


@pytest.mark.slow
def test_scheduler_address(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    data = paths(4)
    table = write_table(tmp_path / "lines.parquet", data)
    out = tmp_path / "out"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        argv = ["batch", str(write_template(tmp_path)), str(table), "-o", str(out), "--quiet"]
        assert main([*argv, "--scheduler", cluster.scheduler_address]) == 0
    assert outputs(out) == sorted(f"{k}.json" for k, _, _ in data)
    assert [r["status"] for r in summary(out)] == ["solved"] * 4
    assert main([*argv, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler: cannot reach" in capsys.readouterr().err
