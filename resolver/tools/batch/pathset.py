"""Path sets: one template problem and a table of many paths, read as a stream.

A template is a problem file without ``task`` (arm, scene, solve options). The paths come from

- a Parquet or CSV table with the columns ``path_id, t, x, y, z, qw, qx, qy, qz`` (any order:
  the quaternion's order is named by its column names; times in s, positions in m, base
  frame), the rows of each path consecutive and its times increasing;
- or an NPZ file with ``poses`` (P, N, 4, 4) and ``times`` (P, N), and optionally ``path_id``
  (P,) as text.

:meth:`PathSet.validate` reads the whole table once, in blocks, and reports every bad cell with
its row (Parquet, from 1), line (CSV, the header is line 1) or path index (NPZ) and column.
Iterating a PathSet reads it again, one path at a time, so that 100,000 paths never sit in
memory together.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import resolver as rs

from ...model.pose import as_pose_array
from ...problem.yaml_loader import parse_json as _parse_json
from ...problem.yaml_loader import parse_yaml as _parse_yaml

TABLE_COLUMNS = ("path_id", "t", "x", "y", "z", "qw", "qx", "qy", "qz")
TABLE_SUFFIXES = (".parquet", ".csv", ".npz")
BLOCK_ROWS = 65_536  # rows per block read from a table
MAX_REPORTED = 20  # errors listed in one message; the rest are counted
MIN_POSES = 3  # resolve needs at least this many waypoints

# A valid stand-in task: the template is checked by the problem schema, which requires one.
_PLACEHOLDER_TASK = {
    "waypoints": [{"matrix": np.eye(4).tolist(), "t": float(t)} for t in range(MIN_POSES)]
}


class PathSetError(rs.InvalidInput):
    """A path set's template or table is invalid; ``errors`` lists ``(where, message)``."""

    def __init__(self, source: Path, errors: list[tuple[str, str]], more: int = 0) -> None:
        self.source = source
        self.errors = tuple(errors)
        count = len(errors) + more
        lines = [f"{source}: invalid path set, {count} error{'' if count == 1 else 's'}:"]
        lines += [f"  {where}: {message}" for where, message in errors]
        if more:
            lines.append(f"  ... and {more} more")
        super().__init__("\n".join(lines))

    def __reduce__(self):
        return (type(self), (self.source, list(self.errors)))


# ---------------------------------------------------------------- template


@dataclass(frozen=True, eq=False)
class Template:
    """A validated template: the problem every path of a set shares.

    Attributes:
        problem: the :class:`resolver.Problem` with a placeholder path.
        digest: SHA-256 of the template's validated contents (for resume hashes).
        source: the template file, or None.
    """

    problem: rs.Problem
    digest: str
    source: Path | None

    @classmethod
    def load(cls, path: str | Path) -> Template:
        """Read and validate a template file (YAML, or JSON for ``.json``).

        Raises:
            ProblemError: the file is unreadable, has a task or ``solve.q_start_deg`` (one
                start cannot fit every path), or any field is invalid.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise rs.ProblemError([("(file)", f"cannot read {path}: {exc}")], path) from None
        parse = _parse_json if path.suffix.lower() == ".json" else _parse_yaml
        return cls.from_dict(parse(text, path), path.parent, source=path)

    @classmethod
    def from_dict(
        cls, data: object, base_dir: str | Path = ".", *, source: Path | None = None
    ) -> Template:
        """Validate a template given as a dict (the keys of a problem file, without task).

        Raises:
            ProblemError: as :meth:`load`.
        """
        path = source
        if not isinstance(data, dict):
            raise rs.ProblemError([("(top level)", "expected a mapping of keys")], path)
        if "task" in data:
            raise rs.ProblemError(
                [("task", "a path-set template has no task: the table gives the paths")], path
            )
        solve = data.get("solve")
        if isinstance(solve, dict) and "q_start_deg" in solve:
            raise rs.ProblemError(
                [("solve.q_start_deg", "not allowed in a template: one start for every path")],
                path,
            )
        task = {"task": _PLACEHOLDER_TASK}
        problem = rs.parse_problem({**data, **task}, Path(base_dir), source=path)
        canonical = json.dumps(data, sort_keys=True, default=str).encode()
        return cls(problem, hashlib.sha256(canonical).hexdigest(), path)


@dataclass(frozen=True, eq=False)
class PathJob:
    """One path of a set, built into its problem on the worker (see ``engine.Job``).

    Attributes:
        template: the template's problem.
        name: the path's key.
        poses: (N, 4, 4) TCP poses, base frame, m.
        times: (N,) s.
    """

    template: rs.Problem
    name: str
    poses: np.ndarray
    times: np.ndarray

    def build(self) -> rs.Problem:
        return dataclasses.replace(
            self.template, name=self.name, poses=self.poses, times=self.times, source=None
        )


# ---------------------------------------------------------------- path sets


class PathSet:
    """The paths of one table under one template.

    Args:
        template: a :class:`Template` or the path of a template file.
        table: a ``.parquet``, ``.csv`` or ``.npz`` file.

    Iterating yields ``(key, PathJob)`` pairs for :func:`resolve_many`, reading the table one
    path at a time; :meth:`paths` yields the raw ``(key, poses, times)``.
    """

    def __init__(self, template: Template | str | Path, table: str | Path) -> None:
        self.template = template if isinstance(template, Template) else Template.load(template)
        self.table = Path(table)
        suffix = self.table.suffix.lower()
        if suffix not in TABLE_SUFFIXES:
            raise rs.InvalidInput(
                f"table: expected a file ending in {', '.join(TABLE_SUFFIXES)}, got "
                f"{str(self.table)!r}"
            )
        if not self.table.is_file():
            raise rs.InvalidInput(f"table: not found: {self.table}")
        self.kind = suffix

    def validate(self) -> int:
        """Read the whole table once and check every path; returns the number of paths.

        Raises:
            PathSetError: every bad cell or path (up to 20 listed), each with its row or line
                and column, or the path index and waypoint for NPZ.
        """
        errors: list[tuple[str, str]] = []
        count = 0
        for _ in self._read(errors):
            count += 1
        if errors:
            raise PathSetError(
                self.table, errors[:MAX_REPORTED], max(0, len(errors) - MAX_REPORTED)
            )
        return count

    def paths(self) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
        """``(key, poses (N, 4, 4), times (N,))`` one path at a time.

        Raises:
            PathSetError: at the first bad path (call :meth:`validate` first to see them all).
        """
        errors: list[tuple[str, str]] = []
        for item in self._read(errors):
            if errors:
                break
            yield item
        if errors:
            raise PathSetError(self.table, errors[:1])

    def __iter__(self) -> Iterator[tuple[str, PathJob]]:
        template = self.template.problem
        for key, poses, times in self.paths():
            yield key, PathJob(template, key, poses, times)

    def _read(self, errors: list) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
        if self.kind == ".npz":
            return _read_npz(self.table, errors)
        return _read_table(self.table, self.kind, errors)


# ---------------------------------------------------------------- tables


def _blocks(path: Path, kind: str, errors: list):
    """Column blocks of a Parquet or CSV table: dicts of numpy arrays, or nothing after an
    error that stops reading (recorded in ``errors``)."""
    import pyarrow as pa

    if kind == ".parquet":
        import pyarrow.parquet as pq

        try:
            handle = pq.ParquetFile(path)
        except (pa.ArrowException, OSError) as exc:
            errors.append(("(file)", f"not a readable Parquet file: {exc}"))
            return
        names = handle.schema_arrow.names
        if not _has_columns(names, errors):
            return
        kind_of = handle.schema_arrow.field("path_id").type
        if not (
            pa.types.is_string(kind_of)
            or pa.types.is_large_string(kind_of)
            or pa.types.is_integer(kind_of)
        ):
            errors.append(("column path_id", f"expected text or integers, got {kind_of}"))
            return
        for name in TABLE_COLUMNS[1:]:
            kind_of = handle.schema_arrow.field(name).type
            if not (pa.types.is_floating(kind_of) or pa.types.is_integer(kind_of)):
                errors.append((f"column {name}", f"expected numbers, got {kind_of}"))
        if errors:
            return
        batches = handle.iter_batches(batch_size=BLOCK_ROWS, columns=list(TABLE_COLUMNS))
    else:
        import pyarrow.csv as pacsv

        header = _csv_header(path, errors)
        if header is None or not _has_columns(header, errors):
            return
        types = {name: pa.float64() for name in TABLE_COLUMNS[1:]}
        types["path_id"] = pa.string()
        try:
            batches = pacsv.open_csv(
                path,
                read_options=pacsv.ReadOptions(block_size=1 << 22),
                convert_options=pacsv.ConvertOptions(
                    column_types=types, include_columns=list(TABLE_COLUMNS)
                ),
            )
        except pa.ArrowInvalid:
            _locate_csv_error(path, header, errors)
            return
    try:
        for batch in batches:
            yield {name: batch.column(name) for name in TABLE_COLUMNS}
    except pa.ArrowInvalid:
        _locate_csv_error(path, _csv_header(path, []) or [], errors)


def _has_columns(names: list[str], errors: list) -> bool:
    missing = [n for n in TABLE_COLUMNS if n not in names]
    if missing:
        errors.append(
            (
                "header",
                f"missing column {', '.join(missing)}; expected {', '.join(TABLE_COLUMNS)}"
                f" (found {', '.join(names)})",
            )
        )
    return not missing


def _csv_header(path: Path, errors: list) -> list[str] | None:
    try:
        with path.open(encoding="utf-8", newline="") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError) as exc:
        errors.append(("(file)", f"cannot read: {exc}"))
        return None
    if not first.strip():
        errors.append(("line 1", "expected a header row"))
        return None
    import csv

    return [h.strip() for h in next(csv.reader([first]))]


def _locate_csv_error(path: Path, header: list[str], errors: list) -> None:
    """Arrow says a cell is not a number but not which; find the first such cell, slowly."""
    import csv

    index = {name: header.index(name) for name in TABLE_COLUMNS if name in header}
    with path.open(encoding="utf-8", newline="") as f:
        reader = csv.reader(f)
        next(reader, None)
        for line, row in enumerate(reader, start=2):
            if len(row) != len(header):
                errors.append((f"line {line}", f"expected {len(header)} cells, got {len(row)}"))
                return
            for name in TABLE_COLUMNS[1:]:
                cell = row[index[name]]
                try:
                    float(cell)
                except ValueError:
                    errors.append(
                        (f"line {line}, column {name}", f"expected a number, got {cell!r}")
                    )
                    return
    errors.append(("(file)", "the CSV reader failed; no bad cell found"))


def _read_table(path: Path, kind: str, errors: list):
    """Paths of a Parquet or CSV table, gathered across blocks; checks every cell."""
    where = (lambda r: f"line {r + 2}") if kind == ".csv" else (lambda r: f"row {r + 1}")
    finished: set[str] = set()
    current: str | None = None
    parts: list[np.ndarray] = []  # (n, 8) rows of t, x, y, z, qw, qx, qy, qz
    first_row = offset = 0

    def finish():
        nonlocal parts
        data = np.concatenate(parts) if len(parts) > 1 else parts[0]
        parts = []
        finished.add(current)
        return _path_from_rows(current, data, first_row, where, errors)

    for block in _blocks(path, kind, errors):
        n = len(block["t"])
        ids_column = block["path_id"]
        if ids_column.null_count:
            r = offset + int(np.flatnonzero(ids_column.is_null().to_numpy(zero_copy_only=False))[0])
            errors.append((f"{where(r)}, column path_id", "expected a path id, got nothing"))
        ids = np.asarray(ids_column.cast("string").to_numpy(zero_copy_only=False), dtype=object)
        empty = ids == ""
        if empty.any():
            r = offset + int(np.flatnonzero(empty)[0])
            errors.append((f"{where(r)}, column path_id", "expected a path id, got empty text"))
        columns = []
        for name in TABLE_COLUMNS[1:]:
            col = block[name]
            values = col.cast("double").to_numpy(zero_copy_only=False).astype(float)
            bad = ~np.isfinite(values)
            if bad.any():
                r = int(np.flatnonzero(bad)[0])
                got = "nothing" if col[r].as_py() is None else f"{values[r]}"
                errors.append(
                    (
                        f"{where(offset + r)}, column {name}",
                        f"expected a finite number, got {got}"
                        + (f" ({int(bad.sum())} bad in this block)" if bad.sum() > 1 else ""),
                    )
                )
            columns.append(values)
        rows = np.column_stack(columns)
        # Split the block where the path id changes.
        change = np.flatnonzero(ids[1:] != ids[:-1]) + 1 if n > 1 else np.array([], int)
        starts = [0, *change.tolist()]
        ends = [*change.tolist(), n]
        for s, e in zip(starts, ends, strict=True):
            pid = ids[s]
            if pid != current:
                if current is not None:
                    out = finish()
                    if out is not None:
                        yield out
                if pid in finished:
                    errors.append(
                        (
                            f"{where(offset + s)}, column path_id",
                            f"path {pid!r} continues here after other paths; a path's rows must be "
                            "consecutive",
                        )
                    )
                current, first_row = pid, offset + s
            parts.append(rows[s:e])
        offset += n
    if current is not None and parts:
        out = finish()
        if out is not None:
            yield out
    elif current is None and not errors:
        errors.append(("(file)", "the table has no rows"))


def _path_from_rows(pid, data: np.ndarray, first_row: int, where, errors: list):
    n = len(data)
    if n < MIN_POSES:
        errors.append(
            (
                f"{where(first_row)}, column path_id",
                f"path {pid!r} has {n} pose{'s' if n != 1 else ''}; resolve needs at least "
                f"{MIN_POSES}",
            )
        )
        return None
    if not np.isfinite(data).all():
        return None  # already reported cell by cell
    t = data[:, 0]
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        errors.append(
            (
                f"{where(first_row + k)}, column t",
                f"path {pid!r}: times must increase, got {t[k]:g} s after {t[k - 1]:g} s",
            )
        )
        return None
    wxyz = data[:, 4:8]
    norms = np.sqrt((wxyz**2).sum(axis=1))
    if (norms < 1e-9).any():
        k = int(np.flatnonzero(norms < 1e-9)[0])
        errors.append(
            (
                f"{where(first_row + k)}, columns qw, qx, qy, qz",
                f"path {pid!r}: expected a non-zero quaternion, got norm {norms[k]:.3g}",
            )
        )
        return None
    poses = np.zeros((n, 4, 4))
    poses[:, :3, :3] = _rotations(wxyz / norms[:, None])
    poses[:, :3, 3] = data[:, 1:4]
    poses[:, 3, 3] = 1.0
    return str(pid), poses, t.copy()


def _rotations(wxyz: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of unit quaternions (n, 4), scalar first."""
    w, x, y, z = wxyz.T
    R = np.empty((len(w), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


# ---------------------------------------------------------------- NPZ


def _npy_header(f, name: str, errors: list):
    try:
        version = np.lib.format.read_magic(f)
        read = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }.get(version)
        if read is None:
            raise ValueError(f"unsupported .npy version {version}")
        shape, fortran, dtype = read(f)
    except ValueError as exc:
        errors.append((name, f"not a .npy array: {exc}"))
        return None
    if fortran:
        errors.append((name, "expected a C-ordered array, got Fortran order"))
        return None
    return shape, dtype


def _read_npz(path: Path, errors: list):
    """Paths of an NPZ file, read from its members one path at a time (never whole)."""
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        errors.append(("(file)", f"not a readable NPZ file: {exc}"))
        return
    with archive:
        members = set(archive.namelist())
        missing = [m for m in ("poses", "times") if f"{m}.npy" not in members]
        if missing:
            found = ", ".join(sorted(m.removesuffix(".npy") for m in members))
            errors.append(("(file)", f"missing array {', '.join(missing)} (found {found})"))
            return
        ids = None
        if "path_id.npy" in members:
            with archive.open("path_id.npy") as f:
                ids = np.lib.format.read_array(f, allow_pickle=False)
        with archive.open("poses.npy") as fp, archive.open("times.npy") as ft:
            hp, ht = _npy_header(fp, "poses", errors), _npy_header(ft, "times", errors)
            if hp is None or ht is None:
                return
            (shape, dtype), (tshape, tdtype) = hp, ht
            if len(shape) != 4 or shape[2:] != (4, 4):
                errors.append(("poses", f"expected shape (P, N, 4, 4), got {shape}"))
            if tshape != shape[:2]:
                errors.append(
                    ("times", f"expected shape {shape[:2]} (P, N) to match poses, got {tshape}")
                )
            for name, dt in (("poses", dtype), ("times", tdtype)):
                if dt.kind != "f":
                    errors.append((name, f"expected floating-point numbers, got dtype {dt}"))
            if ids is not None and (ids.shape != shape[:1] or ids.dtype.kind not in "UO"):
                errors.append(
                    ("path_id", f"expected {shape[0]} texts, got {ids.dtype} {ids.shape}")
                )
            if ids is not None and len(set(ids.tolist())) != len(ids):
                seen: dict = {}
                p = next(i for i, v in enumerate(ids.tolist()) if seen.setdefault(v, i) != i)
                errors.append((f"path_id[{p}]", f"{ids[p]!r} is already path_id[{seen[ids[p]]}]"))
            if errors:
                return
            P, N = shape[:2]
            if N < MIN_POSES:
                errors.append(("poses", f"expected at least {MIN_POSES} poses per path, got {N}"))
                return
            width = len(str(max(P - 1, 0)))
            for p in range(P):
                poses = np.frombuffer(fp.read(N * 16 * dtype.itemsize), dtype=dtype)
                times = np.frombuffer(ft.read(N * tdtype.itemsize), dtype=tdtype)
                poses = poses.astype(float).reshape(N, 4, 4)
                times = times.astype(float)
                key = str(ids[p]) if ids is not None else f"{p:0{width}d}"
                try:
                    as_pose_array(poses, f"poses[{p}]")
                except rs.InvalidInput as exc:
                    field, _, message = str(exc).partition(": ")
                    errors.append((f"path {p} ({key}), {field}", message))
                    continue
                if not np.isfinite(times).all():
                    k = int(np.flatnonzero(~np.isfinite(times))[0])
                    errors.append(
                        (f"path {p} ({key}), times[{p}][{k}]", "expected a finite time in s")
                    )
                    continue
                steps = np.diff(times)
                if (steps <= 0).any():
                    k = int(np.flatnonzero(steps <= 0)[0]) + 1
                    errors.append(
                        (
                            f"path {p} ({key}), times[{p}][{k}]",
                            f"times must increase, got {times[k]:g} s after {times[k - 1]:g} s",
                        )
                    )
                    continue
                yield key, poses, times
