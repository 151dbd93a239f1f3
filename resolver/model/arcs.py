"""Closed sets of arcs on the circle of angles, used for the redundancy angle α.

Feasible ranges of α coming from joint limits and obstacles are intersected many times per pose,
so the core operations work on plain Python floats and lists; numpy is only used for vectorized
membership tests.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

from resolver.errors import Infeasible, InvalidInput
from resolver.validate import brief

PI = math.pi
TAU = 2.0 * math.pi
_TOL = 1e-12
_FULL = ((-PI, PI),)

Interval = tuple[float, float]


def _wrap(x: float) -> float:
    """Wrap an angle into [-π, π] (rad); exact, since math.remainder does not round."""
    if -PI <= x <= PI:
        return x
    return math.remainder(x, TAU)


def _circ_dist(a: float, b: float) -> float:
    """Distance between two angles along the circle, in [0, π] (rad)."""
    return abs(math.remainder(a - b, TAU))


def _show(x: object) -> str:
    if isinstance(x, Real) and not isinstance(x, bool):
        try:
            return repr(float(x))
        except OverflowError:
            pass
    return brief(x)


def _real(x: object) -> float | None:
    """Return x as a finite float, or None if it is not a finite real number."""
    if type(x) is not float:
        if isinstance(x, bool) or not isinstance(x, Real):
            return None
        try:
            x = float(x)
        except OverflowError:  # an integer beyond the float range
            return None
    return x if math.isfinite(x) else None


def _angle(x: object, name: str) -> float:
    value = _real(x)
    if value is None:
        raise InvalidInput(f"{name}: expected a finite angle in rad, got {_show(x)}")
    return _wrap(value)


def _add_arc(lo: float, length: float, out: list[Interval]) -> None:
    """Append the pieces of the arc of `length` (rad, < 2π) starting at `lo`, split at ±π."""
    lo = _wrap(lo)
    hi = lo + length
    if hi <= PI:
        out.append((lo, hi))
    else:
        out.append((lo, PI))
        out.append((-PI, hi - TAU))


def _normalize(pieces: list[Interval]) -> tuple[Interval, ...]:
    """Canonical form of intervals in [-π, π] with lo <= hi, sorted by lo (overlaps allowed)."""
    if not pieces:
        return ()
    merged: list[Interval] = []
    it = iter(pieces)
    cur_lo, cur_hi = next(it)
    for lo, hi in it:
        if lo - cur_hi <= _TOL:
            if hi > cur_hi:
                cur_hi = hi
        else:
            merged.append((cur_lo, cur_hi))
            cur_lo, cur_hi = lo, hi
    merged.append((cur_lo, cur_hi))

    wrap_gap = (PI - merged[-1][1]) + (merged[0][0] + PI)
    if wrap_gap > _TOL:
        return tuple(iv for iv in merged if iv[1] - iv[0] > _TOL)
    if len(merged) == 1:
        return _FULL
    # The first and last pieces are one true arc through ±π: snap them to the split and judge
    # degeneracy on the arc's whole length, not on each piece.
    head = (-PI, merged[0][1])
    tail = (merged[-1][0], PI)
    out = [iv for iv in merged[1:-1] if iv[1] - iv[0] > _TOL]
    if (head[1] - head[0]) + (tail[1] - tail[0]) > _TOL:
        # A zero-length piece would be the point ±π again, already part of the other piece.
        if head[1] > head[0]:
            out.insert(0, head)
        if tail[1] > tail[0]:
            out.append(tail)
    return tuple(out)


def _make(intervals: tuple[Interval, ...]) -> ArcSet:
    s = object.__new__(ArcSet)
    s._iv = intervals
    return s


def _has(intervals: tuple[Interval, ...], a: float) -> bool:
    """Membership of a wrapped angle, inclusive within TOL and across ±π."""
    # The same angle seen from the other side of ±π; far outside [-π, π] unless a is near ±π.
    alt = a - TAU if a > 0.0 else a + TAU
    return any(lo - _TOL <= a <= hi + _TOL or lo - _TOL <= alt <= hi + _TOL for lo, hi in intervals)


def _fmt_deg(x: float) -> str:
    text = f"{math.degrees(x):.4f}".rstrip("0")
    if text.endswith("."):
        text += "0"
    if text == "-0.0":
        text = "0.0"
    return text + "°"


class ArcSet:
    """Immutable set of closed arcs on the circle of angles (rad).

    Each input pair (lo, hi) is the arc counter-clockwise from lo to hi. Angles may be any finite
    reals and are wrapped into [-π, π]; after wrapping, lo <= hi is an ordinary arc and lo > hi an
    arc through π, i.e. [lo, π] ∪ [-π, hi]. A pair with raw hi - lo >= 2π, and the pair (-π, π),
    is the full circle.

    Edge rules:
        * Sets are closed. Touching or overlapping arcs merge, and so do arcs whose gap is <= TOL.
        * Degenerate arcs (length <= TOL, i.e. single points) are dropped everywhere, including
          in the constructor: a point set is empty and ``A & ~A`` is empty. The complement of a
          closed set is returned as its closure, so ``A | ~A`` is full.
        * Membership (``alpha in s``, :meth:`contains`) is inclusive within TOL of the ends and
          works across the wrap: π and -π are the same angle.
        * The full circle is represented as [(-π, π)]; ``~full`` is empty and ``~empty`` is full.

    Sets compare equal (and hash) exactly on their normalized :attr:`intervals`; use
    :meth:`isclose` to compare results of floating-point computations.

    Example:
        >>> s = ArcSet([(3.0, -3.0)])  # through π
        >>> s.intervals
        [(-3.141592653589793, -3.0), (3.0, 3.141592653589793)]
        >>> s.arcs
        [(3.0, -3.0)]
    """

    __slots__ = ("_iv",)

    # Tolerance (rad) for merging arcs, dropping degenerate arcs and membership tests.
    TOL = _TOL

    _iv: tuple[Interval, ...]

    def __init__(self, arcs: Iterable[tuple[float, float]] = ()) -> None:
        """Build the union of arcs.

        Args:
            arcs: Pairs (lo, hi) of finite angles (rad), each the arc counter-clockwise from lo
                to hi.

        Raises:
            InvalidInput: If arcs is not iterable, a pair does not have two elements, or an
                angle is not a finite real number.
        """
        try:
            items = iter(arcs)
        except TypeError:
            raise InvalidInput(
                f"arcs: expected an iterable of (lo, hi) pairs in rad, got {brief(arcs)}"
            ) from None
        pieces: list[Interval] = []
        full = False
        for k, pair in enumerate(items):
            try:
                raw_lo, raw_hi = pair
            except (TypeError, ValueError, OverflowError):
                raise InvalidInput(
                    f"arcs[{k}]: expected a pair (lo, hi) of finite angles in rad, "
                    f"got {brief(pair)}"
                ) from None
            lo = _real(raw_lo)
            hi = _real(raw_hi)
            if lo is None or hi is None:
                raise InvalidInput(
                    f"arcs[{k}]: expected two finite angles in rad, "
                    f"got ({_show(raw_lo)}, {_show(raw_hi)})"
                )
            if hi - lo >= TAU:
                full = True
                continue
            lo = _wrap(lo)
            hi = _wrap(hi)
            if lo <= hi:
                pieces.append((lo, hi))
            else:
                pieces.append((lo, PI))
                pieces.append((-PI, hi))
        if full:
            self._iv = _FULL
        else:
            pieces.sort()
            self._iv = _normalize(pieces)

    @classmethod
    def from_normalized(cls, intervals: list[Interval]) -> ArcSet:
        """Wrap intervals already in the canonical form of :attr:`intervals`, unchecked.

        For hot paths only: the caller guarantees sorted, disjoint, merged intervals within
        [-π, π] with non-degenerate arcs, exactly as :attr:`intervals` returns them; otherwise
        equality, hashing and the operators give wrong results.
        """
        return _make(tuple(intervals))

    @classmethod
    def union(cls, sets: Iterable[ArcSet]) -> ArcSet:
        """The union of many sets at once: one sort and merge, not one per set."""
        pieces = sorted(iv for s in sets for iv in s.pieces)
        return _make(_normalize(pieces))

    @classmethod
    def full(cls) -> ArcSet:
        """The whole circle."""
        return _make(_FULL)

    @classmethod
    def empty(cls) -> ArcSet:
        """The empty set."""
        return _make(())

    # ----------------------------------------------------------------------------- views

    @property
    def intervals(self) -> list[tuple[float, float]]:
        """Sorted, disjoint, merged intervals (lo, hi) within [-π, π] with lo <= hi (rad).

        An arc through ±π appears as (lo, π) and (-π, hi); the full circle is [(-π, π)].
        """
        return list(self._iv)

    @property
    def pieces(self) -> tuple[Interval, ...]:
        """The same intervals as :attr:`intervals`, as the set's own immutable tuple (no copy)."""
        return self._iv

    def _wraps(self) -> bool:
        iv = self._iv
        return len(iv) > 1 and iv[0][0] == -PI and iv[-1][1] == PI

    @property
    def arcs(self) -> list[tuple[float, float]]:
        """The true arcs (lo, hi) on the circle (rad), sorted by lo.

        An arc through ±π is one pair with lo > hi; the full circle is [(-π, π)].
        """
        iv = self._iv
        if self._wraps():
            return [*iv[1:-1], (iv[-1][0], iv[0][1])]
        return list(iv)

    @property
    def boundaries(self) -> list[float]:
        """Ends (rad) of the true arcs, in the order of :attr:`arcs`; empty for full or empty."""
        if self._iv == _FULL:
            return []
        return [end for arc in self.arcs for end in arc]

    @property
    def measure(self) -> float:
        """Total length of the set (rad)."""
        return sum(hi - lo for lo, hi in self._iv)

    @property
    def is_empty(self) -> bool:
        """True if the set contains no arc."""
        return not self._iv

    @property
    def is_full(self) -> bool:
        """True if the set is the whole circle."""
        return self._iv == _FULL

    def __iter__(self) -> Iterator[tuple[float, float]]:
        return iter(self.arcs)

    def turned(self, angle: float) -> ArcSet:
        """The set turned by ``angle`` (rad): α is in it exactly where α − angle is in this
        one. For re-measuring arcs from a reference turned by −angle."""
        if not self._iv or self._iv == _FULL:
            return self
        pieces: list[Interval] = []
        for lo, hi in self._iv:
            _add_arc(lo + angle, hi - lo, pieces)
        pieces.sort()
        return _make(_normalize(pieces))

    # ------------------------------------------------------------------------ set algebra

    def __and__(self, other: ArcSet) -> ArcSet:
        if not isinstance(other, ArcSet):
            return NotImplemented
        a, b = self._iv, other.pieces
        if a == _FULL or not b:
            return other
        if b == _FULL or not a:
            return self
        out: list[Interval] = []
        i = j = 0
        na, nb = len(a), len(b)
        while i < na and j < nb:
            a_lo, a_hi = a[i]
            b_lo, b_hi = b[j]
            lo = a_lo if a_lo > b_lo else b_lo
            if a_hi < b_hi:
                hi = a_hi
                i += 1
            else:
                hi = b_hi
                j += 1
            if hi > lo:
                out.append((lo, hi))
        return _make(_normalize(out))

    def __or__(self, other: ArcSet) -> ArcSet:
        if not isinstance(other, ArcSet):
            return NotImplemented
        a, b = self._iv, other.pieces
        if a == _FULL or not b:
            return self
        if b == _FULL or not a:
            return other
        return _make(_normalize(sorted(a + b)))

    def __invert__(self) -> ArcSet:
        iv = self._iv
        if not iv:
            return _make(_FULL)
        out: list[Interval] = []
        prev = -PI
        for lo, hi in iv:
            if lo > prev:
                out.append((prev, lo))
            prev = hi
        if prev < PI:
            out.append((prev, PI))
        return _make(_normalize(out))

    def __sub__(self, other: ArcSet) -> ArcSet:
        if not isinstance(other, ArcSet):
            return NotImplemented
        return self & ~other

    def __contains__(self, alpha: object) -> bool:
        return _has(self._iv, _angle(alpha, "alpha"))

    def contains(self, alphas: ArrayLike) -> NDArray[np.bool_]:
        """Vectorized membership, with the same tolerance rules as ``alpha in s``.

        Args:
            alphas: Array of finite angles (rad), any shape.

        Returns:
            Boolean array of the same shape as alphas.

        Raises:
            InvalidInput: If alphas is not numeric or holds NaN or infinite values.
        """
        try:
            a = np.asarray(alphas, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise InvalidInput(
                f"alphas: expected an array of finite angles in rad, got {brief(alphas)}"
            ) from None
        bad = ~np.isfinite(a)
        if bad.any():
            index = tuple(int(k) for k in np.argwhere(bad)[0])
            raise InvalidInput(
                f"alphas: expected finite angles in rad, got {a[bad][0]} at index {index}"
            )
        w = np.where(np.abs(a) <= PI, a, a - TAU * np.round(a / TAU))
        alt = np.where(w > 0.0, w - TAU, w + TAU)
        mask = np.zeros(a.shape, dtype=bool)
        for lo, hi in self._iv:
            mask |= (w >= lo - _TOL) & (w <= hi + _TOL)
            mask |= (alt >= lo - _TOL) & (alt <= hi + _TOL)
        return mask

    # ------------------------------------------------------------------------ geometry

    def _closest_boundary(self, a: float) -> tuple[float, float]:
        """(boundary, circular distance) of the boundary nearest to a; the set is not full."""
        best = best_d = math.inf
        for b in self.boundaries:
            d = _circ_dist(a, b)
            if d < best_d:
                best, best_d = b, d
        return best, best_d

    def _require_nonempty(self, what: str) -> None:
        if not self._iv:
            raise Infeasible(f"{what}: the ArcSet is empty, there is no angle to choose")

    def nearest(self, alpha: float) -> float:
        """The member of the set closest to alpha along the circle.

        Args:
            alpha: Finite angle (rad).

        Returns:
            alpha wrapped into (-π, π] if it is in the set, else the nearest arc end, in
            (-π, π] (rad). Of two equally near ends, the first in the order of
            :attr:`boundaries` wins.

        Raises:
            Infeasible: If the set is empty.
            InvalidInput: If alpha is not a finite real number.
        """
        a = _angle(alpha, "alpha")
        self._require_nonempty(f"nearest({brief(alpha)})")
        if not _has(self._iv, a):
            a = self._closest_boundary(a)[0]
        return PI if a == -PI else a

    def distance(self, alpha: float) -> float:
        """Circular distance (rad) from alpha to the set; 0 within TOL of the set.

        Raises:
            Infeasible: If the set is empty.
            InvalidInput: If alpha is not a finite real number.
        """
        a = _angle(alpha, "alpha")
        self._require_nonempty(f"distance({brief(alpha)})")
        if _has(self._iv, a):
            return 0.0
        return self._closest_boundary(a)[1]

    def arc_containing(self, alpha: float) -> tuple[float, float]:
        """The true arc (lo, hi) that contains alpha (rad), lo > hi if it goes through ±π.

        Raises:
            InvalidInput: If alpha is not a finite real number or not in the set.
        """
        a = _angle(alpha, "alpha")
        alt = a - TAU if a > 0.0 else a + TAU
        for lo, hi in self.arcs:
            if lo <= hi:
                inside = lo - _TOL <= a <= hi + _TOL or lo - _TOL <= alt <= hi + _TOL
            else:
                inside = a >= lo - _TOL or a <= hi + _TOL
            if inside:
                return lo, hi
        raise InvalidInput(f"alpha = {_fmt_deg(a)} ({a!r} rad) is not in {self!r}")

    def shrink(self, margin: float) -> ArcSet:
        """Remove margin (rad) from both ends of every true arc.

        An arc through ±π is one arc and is not shrunk at the split. Arcs no longer than
        2·margin vanish, and the full circle stays full. A negative margin grows the arcs,
        merging those that meet; an arc grown to 2π or more makes the set full.

        Raises:
            InvalidInput: If margin is not a finite real number.
        """
        m = _real(margin)
        if m is None:
            raise InvalidInput(f"margin: expected a finite length in rad, got {_show(margin)}")
        iv = self._iv
        if m == 0.0 or not iv or iv == _FULL:
            return self
        pieces: list[Interval] = []
        for lo, hi in self.arcs:
            length = (hi - lo if lo <= hi else hi - lo + TAU) - 2.0 * m
            if length >= TAU:
                return _make(_FULL)
            if length > _TOL:
                _add_arc(lo + m, length, pieces)
        pieces.sort()
        return _make(_normalize(pieces))

    # ------------------------------------------------------------------------ comparison

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArcSet):
            return NotImplemented
        return self._iv == other.pieces

    def __hash__(self) -> int:
        return hash(self._iv)

    def isclose(self, other: ArcSet, tol: float = 1e-9) -> bool:
        """True if the two sets differ only by moving arc ends by at most tol (rad).

        The arcs must pair up in circular order, with both ends of each pair within tol along
        the circle. A set is close to the full circle if it misses at most tol in total, and
        close to the empty set if its measure is at most tol.
        """
        if self.is_full or other.is_full:
            return TAU - self.measure <= tol and TAU - other.measure <= tol
        if self.is_empty or other.is_empty:
            return self.measure <= tol and other.measure <= tol
        a, b = self.arcs, other.arcs
        n = len(a)
        if len(b) != n:
            return False
        # Arcs near ±π may sit at opposite ends of the two sorted lists, so try every rotation.
        return any(
            all(
                _circ_dist(a[i][0], b[(i + r) % n][0]) <= tol
                and _circ_dist(a[i][1], b[(i + r) % n][1]) <= tol
                for i in range(n)
            )
            for r in range(n)
        )

    def __repr__(self) -> str:
        if not self._iv:
            return "ArcSet(empty)"
        if self._iv == _FULL:
            return "ArcSet(full)"
        body = ", ".join(f"[{_fmt_deg(lo)}, {_fmt_deg(hi)}]" for lo, hi in self.arcs)
        return f"ArcSet({body})"
