"""``resolver batch``: solve many paths, one output file each, a summary table, resumable.

::

    resolver batch problems/ more/*.yaml -o out/                     # problem files
    resolver batch template.yaml paths.parquet -o out/ --workers 2   # a path set
    resolver batch template.yaml paths.npz -o out/ --scheduler tcp://host:8786

Every input is validated before anything is solved (exit code 2 with every error found).
Outputs go to ``OUTDIR/<key>.<format>`` (``<key>.error.json`` when solving raised), each written
to a temporary file and renamed, with a manifest ``OUTDIR/.resolver-batch/<key>.json`` holding
the input's SHA-256 and the summary row. A second run skips every path whose manifest matches
its input's hash and whose output exists, so an interrupted run (Ctrl-C, a lost machine)
continues where it stopped. ``summary.csv`` and ``summary.parquet`` get one row per path.

Exit codes: 0 every path solved, 1 some infeasible or unreachable, 2 a bad input, 130
interrupted.
"""

from __future__ import annotations

import argparse
import csv
import glob
import hashlib
import json
import math
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import resolver as rs

from ..output import write_result
from .engine import resolve_many
from .pathset import TABLE_SUFFIXES, PathJob, PathSet, Template

EXIT_OK, EXIT_INFEASIBLE, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
FORMATS = ("json", "npz", "csv", "ros.json")
PROBLEM_SUFFIXES = (".yaml", ".yml", ".json")
STATE_DIR = ".resolver-batch"
SUMMARY_COLUMNS = (
    "key",
    "status",
    "config",
    "waypoints",
    "time_s",
    "cost",
    "min_joint_margin_rad",
    "min_clearance_m",
    "stretch_factor",
    "error",
    "output",
    "input_hash",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``resolver batch`` arguments."""
    parser.add_argument(
        "inputs",
        nargs="+",
        help="problem files, folders of them or glob patterns; or one template problem (no "
        "task) with path tables (.parquet, .csv: path_id,t,x,y,z,qw,qx,qy,qz; .npz: poses, "
        "times)",
    )
    parser.add_argument("-o", "--output-dir", required=True, help="folder for the outputs")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", help="a Dask scheduler's address, e.g. tcp://host:8786")
    parser.add_argument(
        "--format", choices=FORMATS, default="json", help="per-path output format (default json)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------- inputs


def _expand(inputs: list[str]) -> list[Path]:
    """Files named, found in folders (recursively) or matched by glob patterns, in order."""
    out: list[Path] = []
    for text in inputs:
        path = Path(text)
        if path.is_dir():
            found = sorted(p for p in path.rglob("*") if p.suffix.lower() in PROBLEM_SUFFIXES)
            if not found:
                raise rs.InvalidInput(f"inputs: folder {text!r} holds no .yaml, .yml or .json file")
            out += found
        elif path.is_file():
            out.append(path)
        elif glob.has_magic(text):
            found = sorted(Path(p) for p in glob.glob(text, recursive=True) if Path(p).is_file())
            if not found:
                raise rs.InvalidInput(f"inputs: pattern {text!r} matches no file")
            out += found
        else:
            raise rs.InvalidInput(f"inputs: not found: {text!r}")
    return list(dict.fromkeys(out))  # a file named twice is solved once


def _file_keys(files: list[Path]) -> list[str]:
    """Each file's stem, or its path from the files' common folder when stems repeat."""
    stems = [f.stem for f in files]
    if len(set(stems)) == len(stems):
        return stems
    root = Path(os.path.commonpath([f.resolve().parent for f in files]))
    return [str(f.resolve().relative_to(root).with_suffix("")) for f in files]


def _safe(key: str) -> str:
    """A file stem for the key: itself when harmless, else sanitised plus a short hash."""
    clean = re.sub(r"[^A-Za-z0-9._-]", "_", key)[:100]
    if clean == key and not key.startswith("."):
        return key
    return f"{clean.lstrip('.')}-{hashlib.sha1(key.encode()).hexdigest()[:8]}"


def _sha(*parts: bytes) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()


class _Inputs:
    """The validated inputs: problem files, or one template with path tables."""

    def __init__(self, inputs: list[str]) -> None:
        paths = _expand(inputs)
        tables = [p for p in paths if p.suffix.lower() in TABLE_SUFFIXES]
        others = [p for p in paths if p not in tables]
        self.files: list[tuple[str, Path]] = []
        self.sets: list[tuple[str, PathSet]] = []
        errors: list[str] = []
        if tables:
            if len(others) != 1:
                raise rs.InvalidInput(
                    f"inputs: path tables need exactly one template problem file, got "
                    f"{len(others)} ({', '.join(map(str, others)) or 'none'})"
                )
            stems = [t.stem for t in tables]
            if len(set(stems)) != len(stems):
                raise rs.InvalidInput(f"inputs: two path tables share a name: {stems}")
            try:
                template = Template.load(others[0])
            except rs.ProblemError as exc:
                raise rs.InvalidInput(str(exc)) from None
            prefix = len(tables) > 1
            for table in tables:
                self.sets.append((f"{table.stem}." if prefix else "", PathSet(template, table)))
        else:
            self.files = list(zip(_file_keys(others), others, strict=True))
        self.total = 0
        for _, path in self.files:
            try:
                rs.load_problem(path)
                self.total += 1
            except rs.ResolverError as exc:
                errors.append(str(exc))
        for _, ps in self.sets:
            try:
                self.total += ps.validate()
            except rs.ResolverError as exc:
                errors.append(str(exc))
        if errors:
            raise rs.InvalidInput("\n".join(errors))

    def stream(self) -> Iterator[tuple[str, Any, str, rs.Arm]]:
        """``(key, item for resolve_many, input hash, arm)`` one path at a time."""
        for key, path in self.files:
            problem = rs.load_problem(path)
            digest = _sha(path.read_bytes(), problem.poses.tobytes(), problem.times.tobytes())
            yield key, problem, digest, problem.arm
        for prefix, ps in self.sets:
            template = ps.template
            for pid, poses, times in ps.paths():
                key = prefix + pid
                digest = _sha(template.digest.encode(), poses.tobytes(), times.tobytes())
                job = PathJob(template.problem, key, poses, times)
                yield key, job, digest, template.problem.arm


# ---------------------------------------------------------------- outputs


def _remove_partial_writes(*folders: Path) -> None:
    """Delete the temporary files of writes that never reached their rename."""
    for folder in folders:
        for stale in folder.glob(".*.tmp-*"):
            stale.unlink(missing_ok=True)


def _atomic_json(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _atomic_result(res: rs.Resolution, path: Path, arm: rs.Arm, fmt: str) -> None:
    # write_result picks the format from the name's end, so the temporary name keeps it.
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.{fmt}")
    write_result(res, tmp, arm=arm)
    os.replace(tmp, path)


def _previous_output(manifest: Path) -> str | None:
    try:
        return json.loads(manifest.read_text(encoding="utf-8"))["row"]["output"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _row(key: str, out: Any, output: str, digest: str) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(SUMMARY_COLUMNS)
    row.update(key=key, output=output, input_hash=digest)
    if isinstance(out, rs.Resolution):
        margin = out.joint_margin[np.isfinite(out.joint_margin)]
        clearance = out.clearance[~np.isnan(out.clearance)]
        row.update(
            status=out.status.value,
            config=None if out.config is None else out.config.index,
            waypoints=len(out.t),
            time_s=_finite(out.timings.get("total", math.nan)),
            cost=_finite(out.cost),
            min_joint_margin_rad=_finite(margin.min()) if margin.size else None,
            min_clearance_m=_finite(clearance.min()) if clearance.size else None,
            stretch_factor=max((f for _, _, f in out.stretch), default=None),
        )
        if not out.ok:
            row["error"] = out.report.strip().splitlines()[0] if out.report else None
    else:
        row.update(status="error", error=f"{type(out).__name__}: {out}")
    return row


def _write_summary(outdir: Path, rows: list[dict[str, Any]]) -> list[Path]:
    path = outdir / "summary.csv"
    tmp = path.with_name(f".summary.csv.tmp-{os.getpid()}")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    os.replace(tmp, path)
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        print("resolver batch: pyarrow is not installed; no summary.parquet", file=sys.stderr)
        return written
    types = {
        "config": pa.int64(),
        "waypoints": pa.int64(),
        "time_s": pa.float64(),
        "cost": pa.float64(),
        "min_joint_margin_rad": pa.float64(),
        "min_clearance_m": pa.float64(),
        "stretch_factor": pa.float64(),
    }
    schema = pa.schema([(c, types.get(c, pa.string())) for c in SUMMARY_COLUMNS])
    table = pa.Table.from_pylist(rows, schema=schema)
    path = outdir / "summary.parquet"
    tmp = path.with_name(f".summary.parquet.tmp-{os.getpid()}")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return [*written, path]


# ---------------------------------------------------------------- the command


def _engine(args: argparse.Namespace):
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise rs.InvalidInput(
                "--scheduler: needs dask.distributed; pip install 'resolver[batch]'"
            ) from None
        try:
            return Client(args.scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise rs.InvalidInput(f"--scheduler: cannot reach {args.scheduler!r}: {exc}") from None
    if args.workers is not None and args.workers < 1:
        raise rs.InvalidInput(f"--workers: expected at least 1, got {args.workers}")
    return args.workers


def run(args: argparse.Namespace) -> int:
    """Run ``resolver batch``; returns the exit code (see the module docstring)."""
    try:
        inputs = _Inputs(args.inputs)
    except rs.ResolverError as exc:
        print(f"resolver batch: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    outdir = Path(args.output_dir)
    state = outdir / STATE_DIR
    state.mkdir(parents=True, exist_ok=True)
    _remove_partial_writes(outdir, state)  # of a run that was killed mid-write
    engine = _engine(args)
    suffix = f".{args.format}"
    rows: dict[str, dict[str, Any]] = {}
    order: list[str] = []
    waiting: dict[str, tuple[str, str, rs.Arm]] = {}  # key → (stem, hash, arm) while solving
    skipped = 0

    def todo() -> Iterator[tuple[str, Any]]:
        nonlocal skipped
        for key, item, digest, arm in inputs.stream():
            stem = _safe(key)
            order.append(key)
            manifest = state / f"{stem}.json"
            if manifest.is_file():
                try:
                    done = json.loads(manifest.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    done = {}
                output = done.get("row", {}).get("output")
                same = done.get("input_hash") == digest and done.get("format") == args.format
                if same and output and (outdir / output).is_file():
                    rows[key] = done["row"]
                    skipped += 1
                    bar.advance(skipped=1, failed=done["row"]["status"] != "solved")
                    continue
            waiting[key] = (stem, digest, arm)
            yield key, item

    bar = _Bar(inputs.total, quiet=args.quiet)
    interrupted = False
    try:
        with bar:
            for key, out in resolve_many(todo(), engine=engine):
                stem, digest, arm = waiting.pop(key)
                if isinstance(out, rs.Resolution):
                    name = stem + suffix
                    _atomic_result(out, outdir / name, arm, args.format)
                else:
                    name = f"{stem}.error.json"
                    error = {"key": key, "error": type(out).__name__, "message": str(out)}
                    _atomic_json(outdir / name, error)
                row = _row(key, out, name, digest)
                manifest = state / f"{stem}.json"
                before = _previous_output(manifest)
                _atomic_json(manifest, {"input_hash": digest, "format": args.format, "row": row})
                if before and before != name:  # an earlier run's output (other format, error)
                    (outdir / before).unlink(missing_ok=True)
                rows[key] = row
                bar.advance(failed=row["status"] != "solved")
    except KeyboardInterrupt:
        interrupted = True
        # Ctrl-C can land inside a write: its temporary file goes, the result is redone next run.
        _remove_partial_writes(outdir, state)
    finally:
        if args.scheduler and engine is not None:
            engine.close()
    written = _write_summary(outdir, [rows[k] for k in order if k in rows])
    statuses = [rows[k]["status"] for k in order if k in rows]
    solved = statuses.count("solved")
    print(
        f"{len(statuses)} of {inputs.total} paths: {solved} solved, "
        f"{len(statuses) - solved} not solved ({skipped} done before, skipped); wrote "
        f"{', '.join(map(str, written))}"
    )
    if interrupted:
        print("resolver batch: interrupted; run the same command again to finish", file=sys.stderr)
        return EXIT_INTERRUPTED
    bad = any(
        r["status"] == "error" and str(r["error"]).startswith(("InvalidInput", "ProblemError"))
        for r in rows.values()
    )
    if bad:
        return EXIT_BAD_INPUT
    return EXIT_OK if solved == len(statuses) else EXIT_INFEASIBLE


class _Bar:
    """A rich progress bar on stderr with done, failed and the time left; silent if quiet."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.quiet = total, quiet
        self.done = self.failed = self.skipped = 0
        self._progress = None

    def __enter__(self) -> _Bar:
        if not self.quiet:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("batch"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("failed {task.fields[failed]}, skipped {task.fields[skipped]}"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self._progress.__enter__()
            self._task = self._progress.add_task("batch", total=self.total, failed=0, skipped=0)
        return self

    def advance(self, skipped: int = 0, failed: bool = False) -> None:
        self.done += 1
        self.failed += failed
        self.skipped += skipped
        if self._progress is not None:
            self._progress.update(
                self._task, completed=self.done, failed=self.failed, skipped=self.skipped
            )

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
