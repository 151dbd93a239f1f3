"""Bounds on everything a problem file can make large, checked before the memory is taken.

A few bytes of YAML can ask for billions of values (aliases), a typo for millions of waypoints
(``samples: 5e7``, ``dt: 1e-7``, a via point at 550000.0 m), and a data file can be a device
that never ends. Every such quantity has a limit here; :func:`resolver.problem.load_problem`
and :func:`resolver.problem.parse_problem` take a :class:`Limits` to raise or lower them, and
the ``resolver`` command line has ``--allow-data-outside`` for :attr:`Limits.data_outside`.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, fields
from pathlib import Path

from ..errors import InvalidInput
from ..validate import brief


@dataclass(frozen=True)
class Limits:
    """The largest problem a file may describe.

    Attributes:
        file_bytes: size of the problem file, bytes. PyYAML parses about 50 KB of numbers a
            second, so the default keeps a file's parse under about a minute.
        data_bytes: size of each data file the problem names (CSV), bytes.
        waypoints: poses in the path (a line's or arc's samples, a via path's steps, CSV rows,
            listed waypoints), counted before they are generated.
        obstacles: entries of ``scene``.
        triangles: faces of one mesh obstacle.
        points: vertices of one mesh obstacle.
        nodes: values in the parsed file (every list item, key and scalar), counted with YAML
            aliases expanded, before any is built.
        depth: nesting of lists and mappings in the file.
        data_outside: whether a data file (``task.csv.file``) may lie outside the problem
            file's folder (an absolute path, ``..`` or a symlink leading out). Off by default:
            a problem file from elsewhere must not read files it was not given.
    """

    file_bytes: int = 4 * 1024 * 1024
    data_bytes: int = 256 * 1024 * 1024
    waypoints: int = 1_000_000
    obstacles: int = 100_000
    triangles: int = 1_000_000
    points: int = 1_000_000
    nodes: int = 2_000_000
    depth: int = 32
    data_outside: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "data_outside":
                if not isinstance(value, bool):
                    raise InvalidInput(
                        f"Limits.data_outside: expected True or False, got {brief(value)}"
                    )
            elif isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidInput(f"Limits.{f.name}: expected an integer ≥ 1, got {brief(value)}")

    def check(self, name: str, count: int, field: str, what: str) -> None:
        """InvalidInput naming ``field`` when ``count`` exceeds the limit ``name``."""
        limit = getattr(self, name)
        if count > limit:
            raise InvalidInput(
                f"{field}: {what} {_count(count)}, more than the limit of {limit:,} (Limits.{name})"
            )


DEFAULT_LIMITS = Limits()


def _count(n: int) -> str:
    return f"{n:,}" if n < 10**30 else f"about 2^{n.bit_length()}"


def read_bounded(path: Path, limit: int, field: str, name: str = "file_bytes") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; InvalidInput otherwise.

    FIFOs, devices (``/dev/zero``) and directories are refused before reading (a FIFO would
    block, a device never end), and at most ``limit + 1`` bytes are read even if the file
    grows meanwhile. Messages name the file, never its contents.
    """
    try:
        # O_NONBLOCK: opening a FIFO with no writer must not hang before it can be refused.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InvalidInput(f"{field}: not found: {path}") from None
    except OSError as exc:
        raise InvalidInput(f"{field}: cannot read {path}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InvalidInput(f"{field}: {path} is not a regular file")
        if info.st_size > limit:
            raise InvalidInput(
                f"{field}: {path} has {info.st_size:,} bytes, more than the limit of "
                f"{limit:,} (Limits.{name})"
            )
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise InvalidInput(f"{field}: {path} grew past {limit:,} bytes (Limits.{name})")
        return b"".join(chunks)
    except OSError as exc:
        raise InvalidInput(f"{field}: cannot read {path}: {exc.strerror}") from None
    finally:
        os.close(fd)


def data_path(base_dir: Path, name: str, limits: Limits, field: str) -> Path:
    """Where a data file named in a problem file is: relative to the problem's folder, and,
    unless ``limits.data_outside``, inside that folder once symlinks are resolved."""
    given = Path(name)
    path = given if given.is_absolute() else base_dir / given
    if limits.data_outside:
        return path
    if given.is_absolute():
        raise InvalidInput(
            f"{field}: {name!r} is an absolute path; data files must be given relative to the "
            "problem file's folder (or allow others with Limits(data_outside=True), "
            "--allow-data-outside)"
        )
    root = base_dir.resolve()
    real = path.resolve()
    if real != root and root not in real.parents:
        raise InvalidInput(
            f"{field}: {name!r} leads outside the problem file's folder (through '..' or a "
            "symlink); allow it with Limits(data_outside=True) or --allow-data-outside"
        )
    return path
