"""Path-set readers: tables read back exactly, and bad tables rejected with row and column."""

from __future__ import annotations

import zipfile

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from batch_helpers import paths, write_template
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.tools.batch.dataset import write_table
from resolver.tools.batch.pathset import PathSet, PathSetError, Template


@pytest.fixture
def template(tmp_path):
    return write_template(tmp_path)


@pytest.mark.parametrize(
    ("suffix", "order"), [(".parquet", "wxyz"), (".csv", "xyzw"), (".npz", "wxyz")]
)
def test_round_trip(tmp_path, template, suffix, order):
    data = paths(4)
    table = write_table(tmp_path / f"p{suffix}", data, order)
    ps = PathSet(template, table)
    assert ps.validate() == 4
    back = list(ps.paths())
    assert [k for k, _, _ in back] == [k for k, _, _ in data]
    for (_, P, T), (_, P2, T2) in zip(data, back, strict=True):
        np.testing.assert_allclose(P2, P, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(T2, T)
    # Jobs build the template's problem with the path in it.
    key, job = next(iter(ps))
    problem = job.build()
    assert problem.name == key and problem.arm.name == "iiwa14"
    np.testing.assert_array_equal(problem.poses, back[0][1])


def test_quaternion_read_by_column_name(tmp_path, template):
    # The same rotation with its columns in either order, and not normalised: one pose.
    rot = Rotation.from_euler("xyz", [170, 10, 20], degrees=True)
    x, y, z, w = 2.0 * rot.as_quat()
    rows = {"path_id": ["a"] * 3, "t": [0.0, 1.0, 2.0], "x": [0.5] * 3, "y": [0.0] * 3}
    rows["z"] = [0.4, 0.45, 0.5]
    for name, columns in {"wxyz.csv": "qw,qx,qy,qz", "xyzw.csv": "qx,qy,qz,qw"}.items():
        values = dict(zip(["qw", "qx", "qy", "qz"], [w, x, y, z], strict=True))
        header = ["path_id", "t", "x", "y", "z", *columns.split(",")]
        lines = [",".join(header)]
        for k in range(3):
            cells = [rows[c][k] for c in header[:5]] + [values[c] for c in header[5:]]
            lines.append(",".join(str(c) for c in cells))
        (tmp_path / name).write_text("\n".join(lines) + "\n")
        ((_, poses, _),) = PathSet(template, tmp_path / name).paths()
        np.testing.assert_allclose(
            poses[:, :3, :3], np.repeat(rot.as_matrix()[None], 3, 0), atol=1e-12
        )
        np.testing.assert_allclose(
            poses[:, :3, 3], np.column_stack([[0.5] * 3, [0] * 3, rows["z"]])
        )


def _csv(tmp_path, template, edit):
    table = write_table(tmp_path / "p.csv", paths(3), "wxyz")
    lines = table.read_text().splitlines()
    edit(lines)
    table.write_text("\n".join(lines) + "\n")
    with pytest.raises(PathSetError) as info:
        PathSet(template, table).validate()
    return str(info.value)


def _cell(lines, line, column, value):
    header = [h.strip('"') for h in lines[0].split(",")]
    cells = lines[line - 1].split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells)


def test_csv_text_in_a_number_column(tmp_path, template):
    message = _csv(tmp_path, template, lambda lines: _cell(lines, 9, "qx", "0.3x"))
    assert "line 9, column qx: expected a number, got '0.3x'" in message


def test_csv_empty_cell(tmp_path, template):
    message = _csv(tmp_path, template, lambda lines: _cell(lines, 5, "z", ""))
    assert "line 5, column z: expected a finite number, got nothing" in message


def test_csv_missing_column(tmp_path, template):
    def drop_t(lines):
        for i, line in enumerate(lines):
            cells = line.split(",")
            del cells[1]
            lines[i] = ",".join(cells)

    message = _csv(tmp_path, template, drop_t)
    assert "header: missing column t" in message


def test_csv_times_must_increase(tmp_path, template):
    message = _csv(tmp_path, template, lambda lines: _cell(lines, 6, "t", "0.0"))
    assert "line 6, column t: path 'line_0': times must increase, got 0 s after" in message


def test_csv_path_rows_must_be_consecutive(tmp_path, template):
    def move(lines):
        lines.append(lines[1])  # the first path's first row again, at the end

    message = _csv(tmp_path, template, move)
    last = 1 + 3 * 12 + 1  # header, 3 paths of 12 rows, the moved row
    assert f"line {last}, column path_id: path 'line_0' continues here after other paths" in message


def test_csv_zero_quaternion(tmp_path, template):
    def zero(lines):
        for column in ("qw", "qx", "qy", "qz"):
            _cell(lines, 20, column, "0")

    message = _csv(tmp_path, template, zero)
    assert (
        "line 20, columns qw, qx, qy, qz: path 'line_1': expected a non-zero quaternion" in message
    )


def test_every_error_is_listed(tmp_path, template):
    def two(lines):
        _cell(lines, 3, "x", "nan")
        _cell(lines, 30, "y", "inf")

    message = _csv(tmp_path, template, two)
    assert "2 errors" in message
    assert "line 3, column x" in message and "line 30, column y" in message


def _parquet(tmp_path, template, change):
    table = write_table(tmp_path / "p.parquet", paths(3), "wxyz")
    data = pq.read_table(table).to_pydict()
    change(data)
    pq.write_table(pa.table(data), table)
    with pytest.raises(PathSetError) as info:
        PathSet(template, table).validate()
    return str(info.value)


def test_parquet_nan_and_null(tmp_path, template):
    def bad(data):
        data["x"][4] = float("nan")
        data["qz"][17] = None

    message = _parquet(tmp_path, template, bad)
    assert "row 5, column x: expected a finite number, got nan" in message
    assert "row 18, column qz: expected a finite number, got nothing" in message


def test_parquet_too_short_path(tmp_path, template):
    def short(data):
        for column in data.values():
            del column[14:24]  # line_1 keeps rows 13 and 14 only

    message = _parquet(tmp_path, template, short)
    assert "row 13, column path_id: path 'line_1' has 2 poses; resolve needs at least 3" in message


def test_parquet_text_column(tmp_path, template):
    def text(data):
        data["y"] = [str(v) for v in data["y"]]

    message = _parquet(tmp_path, template, text)
    assert "column y: expected numbers, got string" in message


def test_npz_bad_pose_and_times(tmp_path, template):
    P = np.stack([p for _, p, _ in paths(3)])
    T = np.stack([t for _, _, t in paths(3)])
    P[1, 4, :3, :3] *= 1.01  # not a rotation
    T[2, 7] = T[2, 6]
    np.savez(tmp_path / "p.npz", poses=P, times=T)
    with pytest.raises(PathSetError) as info:
        PathSet(template, tmp_path / "p.npz").validate()
    message = str(info.value)
    assert "path 1 (1), poses[1][4]: rotation is not orthonormal" in message
    assert "path 2 (2), times[2][7]: times must increase" in message


def test_npz_shapes_and_members(tmp_path, template):
    np.savez(tmp_path / "a.npz", poses=np.zeros((2, 5, 4, 4)), times=np.zeros((2, 4)))
    with pytest.raises(PathSetError, match=r"times: expected shape \(2, 5\)"):
        PathSet(template, tmp_path / "a.npz").validate()
    np.savez(tmp_path / "b.npz", poses=np.zeros((2, 5, 4, 4)))
    with pytest.raises(PathSetError, match="missing array times"):
        PathSet(template, tmp_path / "b.npz").validate()
    (tmp_path / "c.npz").write_bytes(b"not a zip")
    with pytest.raises(PathSetError, match="not a readable NPZ"):
        PathSet(template, tmp_path / "c.npz").validate()


def test_npz_is_read_without_loading_it_whole(tmp_path, template):
    # A compressed archive streams too: read path by path from the zip member.
    P = np.stack([p for _, p, _ in paths(3)])
    T = np.stack([t for _, _, t in paths(3)])
    np.savez_compressed(tmp_path / "z.npz", poses=P, times=T)
    with zipfile.ZipFile(tmp_path / "z.npz") as z:
        assert z.getinfo("poses.npy").compress_type == zipfile.ZIP_DEFLATED
    back = list(PathSet(template, tmp_path / "z.npz").paths())
    np.testing.assert_array_equal(np.stack([p for _, p, _ in back]), P)


def test_template_must_not_have_a_task(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text(
        "schema_version: 1\nname: x\ndescription: y\narm: {preset: iiwa7}\n"
        "task: {line: {start: {position: [0.5, 0, 0.5], rpy_deg: [180, 0, 0]}, "
        "end: {position: [0.5, 0.1, 0.5], rpy_deg: [180, 0, 0]}, speed: 0.1, samples: 5}}\n"
    )
    with pytest.raises(rs.ProblemError, match="task: a path-set template has no task"):
        Template.load(path)
    path.write_text("schema_version: 1\nname: x\ndescription: y\narm: {preset: iiwa7, d_bs: 1}\n")
    with pytest.raises(rs.ProblemError, match=r"arm\.d_bs: not allowed with preset"):
        Template.load(path)


def test_unknown_table_kind(tmp_path, template):
    (tmp_path / "p.txt").write_text("x")
    with pytest.raises(rs.InvalidInput, match=r"table: expected a file ending in \.parquet"):
        PathSet(template, tmp_path / "p.txt")
