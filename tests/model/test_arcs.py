"""Tests of resolver.arcs.ArcSet.

Property tests compare every operation against an independent model: a set is represented by
a dense boolean sampling of the circle, built directly from the raw input pairs with numpy, and
results are compared only at sample points farther than 1e-9 rad from any input boundary.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from resolver.errors import Infeasible, InvalidInput
from resolver.model.arcs import ArcSet

PI = math.pi
TAU = 2.0 * math.pi
TOL = ArcSet.TOL

N = 100_003
THETA = -PI + TAU * (np.arange(N) + 0.5) / N
STEP = TAU / N
SAFE = 1e-9

PROPS = settings(derandomize=True, max_examples=150, deadline=None)

# Exact multiples of π/4 and a few round values make touching and shared ends likely.
GRID = [k * PI / 4 for k in range(-4, 5)] + [-1.0, 0.0, 1.0, 2.5]
angles = st.one_of(st.floats(-7.0, 7.0), st.sampled_from(GRID))
short_arcs = st.builds(lambda lo, length: (lo, lo + length), angles, st.floats(0.0, 1.5))
pairs = st.one_of(
    short_arcs,
    short_arcs,  # twice, so that unions of several pairs are not mostly the full circle
    st.tuples(angles, angles),
    st.builds(lambda lo, length: (lo, lo + length), angles, st.sampled_from([0.0, PI, TAU, 6.5])),
)
raw_sets = st.lists(pairs, max_size=5)


# ------------------------------------------------------------------------------- the model


def circ(a, b):
    """Circular distance between angles (rad), numpy-broadcasting."""
    return np.abs(np.remainder(np.asarray(a) - b + PI, TAU) - PI)


def well_posed(raw):
    """Reject pairs whose span is a negative multiple of 2π: rounding decides point vs full."""
    return all(not (hi - lo < -1.0 and abs(math.remainder(hi - lo, TAU)) < SAFE) for lo, hi in raw)


def model_mask(raw):
    """Sampled membership of the union of raw pairs, computed without ArcSet."""
    mask = np.zeros(N, dtype=bool)
    for lo, hi in raw:
        if hi - lo >= TAU:
            mask[:] = True
        else:
            mask |= np.mod(THETA - lo, TAU) <= np.mod(hi - lo, TAU)
    return mask


def safe_mask(*raws):
    """Sample points farther than SAFE from every end of the raw pairs."""
    ok = np.ones(N, dtype=bool)
    for raw in raws:
        for pair in raw:
            for b in pair:
                # Samples are STEP >> SAFE apart: only those next to b can be too close.
                k = int(np.remainder(b + PI, TAU) // STEP)
                near = np.arange(k - 2, k + 3) % N
                ok[near[circ(THETA[near], b) <= SAFE]] = False
    return ok


def sampled(s):
    """Sampled membership of an ArcSet, read from its intervals only."""
    mask = np.zeros(N, dtype=bool)
    for lo, hi in s.intervals:
        mask |= (lo <= THETA) & (hi >= THETA)
    return mask


def check_invariants(s):
    iv = s.intervals
    for lo, hi in iv:
        assert isinstance(lo, float)
        assert isinstance(hi, float)
        assert -PI <= lo < hi <= PI
    for (_, h0), (l1, _) in itertools.pairwise(iv):
        assert l1 - h0 > TOL, "intervals not sorted, overlapping or unmerged"
    assert s.is_empty == (iv == [])
    assert s.is_full == (iv == [(-PI, PI)])
    wraps = len(iv) > 1 and iv[0][0] == -PI and iv[-1][1] == PI
    if iv and not s.is_full and not wraps:
        assert (PI - iv[-1][1]) + (iv[0][0] + PI) > TOL, "gap across ±π not merged"
    arcs = s.arcs
    assert [lo for lo, _ in arcs] == sorted(lo for lo, _ in arcs)
    assert len(arcs) == len(iv) - wraps
    for lo, hi in arcs:
        assert (hi - lo if lo <= hi else hi - lo + TAU) > TOL, "degenerate arc kept"
    assert s.measure == pytest.approx(sum(hi - lo for lo, hi in iv), abs=1e-12)
    assert ArcSet(arcs) == s
    assert ArcSet.from_normalized(iv) == s
    assert hash(ArcSet(arcs)) == hash(s)


def assert_matches(s, expected, safe):
    got = sampled(s)
    bad = np.flatnonzero((got != expected) & safe)
    assert bad.size == 0, f"{s!r} wrong at θ = {THETA[bad[:5]]}, expected {expected[bad[:5]]}"


# --------------------------------------------------------------------- property tests


@PROPS
@given(raw_sets)
def test_constructor_matches_model(raw):
    assume(well_posed(raw))
    s = ArcSet(raw)
    check_invariants(s)
    assert_matches(s, model_mask(raw), safe_mask(raw))


@PROPS
@given(raw_sets, raw_sets)
def test_operators_match_model(raw_a, raw_b):
    assume(well_posed(raw_a) and well_posed(raw_b))
    a, b = ArcSet(raw_a), ArcSet(raw_b)
    ma, mb = model_mask(raw_a), model_mask(raw_b)
    safe = safe_mask(raw_a, raw_b)
    for result, expected in [
        (a & b, ma & mb),
        (a | b, ma | mb),
        (~a, ~ma),
        (a - b, ma & ~mb),
    ]:
        check_invariants(result)
        assert_matches(result, expected, safe)


@PROPS
@given(raw_sets, st.one_of(st.floats(-7.0, 7.0), st.sampled_from(GRID)))
def test_turned_matches_model(raw, angle):
    """Turning by an angle is the model of the pairs turned by it, and the set the old route
    built (the true arcs shifted, through the validating constructor)."""
    assume(well_posed(raw))
    turned = ArcSet(raw).turned(angle)
    check_invariants(turned)
    shifted = [(lo + angle, hi + angle) for lo, hi in raw]
    assert_matches(turned, model_mask(shifted), safe_mask(shifted))
    rebuilt = ArcSet([(lo + angle, hi + angle) for lo, hi in ArcSet(raw).arcs])
    assert turned.measure == pytest.approx(rebuilt.measure, abs=1e-12)
    assert len(turned.intervals) == len(rebuilt.intervals)
    for (a, b), (c, d) in zip(turned.intervals, rebuilt.intervals, strict=True):
        assert abs(a - c) <= 1e-12 and abs(b - d) <= 1e-12


@PROPS
@given(st.lists(raw_sets, min_size=0, max_size=4))
def test_union_of_many_matches_model(raws):
    """ArcSet.union of many sets is the model's union of all their pairs, and the set that
    pairwise ``|`` builds."""
    assume(all(well_posed(raw) for raw in raws))
    union = ArcSet.union(ArcSet(raw) for raw in raws)
    check_invariants(union)
    every = [pair for raw in raws for pair in raw]
    assert_matches(union, model_mask(every), safe_mask(every))
    pairwise = ArcSet.empty()
    for raw in raws:
        pairwise = pairwise | ArcSet(raw)
    assert union == pairwise


nudges = st.lists(st.tuples(st.floats(-0.02, 0.02), st.floats(-0.02, 0.02)), min_size=5, max_size=5)


@PROPS
@given(raw_sets, nudges)
def test_operators_on_nearby_sets_match_model(raw_a, deltas):
    # Ends a little apart are where sweeps over two interval lists go wrong.
    raw_b = [(lo + d_lo, hi + d_hi) for (lo, hi), (d_lo, d_hi) in zip(raw_a, deltas, strict=False)]
    assume(well_posed(raw_a) and well_posed(raw_b))
    a, b = ArcSet(raw_a), ArcSet(raw_b)
    ma, mb = model_mask(raw_a), model_mask(raw_b)
    safe = safe_mask(raw_a, raw_b)
    for result, expected in [(a & b, ma & mb), (a | b, ma | mb), (a - b, ma & ~mb)]:
        check_invariants(result)
        assert_matches(result, expected, safe)


@PROPS
@given(raw_sets, raw_sets)
def test_algebraic_laws(raw_a, raw_b):
    a, b = ArcSet(raw_a), ArcSet(raw_b)
    assert ~~a == a
    assert a & a == a
    assert a | a == a
    assert a & b == b & a
    assert a | b == b | a
    assert (a & ~a).is_empty
    assert (a | ~a).is_full
    assert (~(a | b)).isclose(~a & ~b)
    assert (~(a & b)).isclose(~a | ~b)
    assert (a - b).isclose(a & ~b)
    assert (a | b).measure + (a & b).measure == pytest.approx(a.measure + b.measure, abs=1e-9)


@PROPS
@given(raw_sets)
def test_measure_matches_model(raw):
    assume(well_posed(raw))
    s = ArcSet(raw)
    n_ends = 2 * len(raw) + 2
    assert s.measure == pytest.approx(model_mask(raw).sum() * STEP, abs=n_ends * STEP)
    assert s.measure + (~s).measure == pytest.approx(TAU, abs=1e-12)


@PROPS
@given(raw_sets, st.floats(-10.0, 10.0))
def test_nearest_and_distance_match_model(raw, alpha):
    assume(well_posed(raw))
    s = ArcSet(raw)
    mask = model_mask(raw)
    safe = safe_mask(raw)
    if s.is_empty:
        assert not (mask & safe).any()
        with pytest.raises(Infeasible):
            s.nearest(alpha)
        return
    # Safe samples of the model are members, so none can be nearer than the true distance; and if
    # every arc is wide enough to hold samples, the nearest sample is within a step of it.
    members = mask & safe
    assume(members.any())
    model_d = circ(THETA[members], alpha).min()
    d = s.distance(alpha)
    assert d <= model_d + 1e-12
    if min((hi - lo) % TAU for lo, hi in s.arcs) > 1e-3:
        assert d >= model_d - 2 * STEP
    p = s.nearest(alpha)
    assert -PI < p <= PI
    assert any(lo <= p <= hi or min(circ(p, lo), circ(p, hi)) <= 2 * TOL for lo, hi in s.intervals)
    assert circ(p, alpha) == pytest.approx(d, abs=1e-12)


@PROPS
@given(raw_sets, st.floats(-1.5, 1.5))
def test_shrink_matches_model(raw, margin):
    s = ArcSet(raw)
    # Sampling cannot see arcs or gaps narrower than its step, so keep them well resolved.
    assume(all(circ(x, y) > 1e-3 for x, y in itertools.pairwise(s.boundaries)))
    assume(s.is_full or s.is_empty or circ(s.boundaries[0], s.boundaries[-1]) > 1e-3)
    # The constructor is checked against the model elsewhere; start from the samples of s so that
    # input points dropped as degenerate arcs do not count.
    mask = sampled(s)
    result = s.shrink(margin)
    check_invariants(result)
    # Distance from every sample to the nearest change of membership, i.e. to the boundary.
    change = np.flatnonzero(mask != np.roll(mask, -1))
    if change.size == 0:
        expected = mask
        safe = np.ones(N, dtype=bool)
    else:
        ends = np.sort(THETA[change] + STEP / 2)
        ends = np.concatenate([ends[-1:] - TAU, ends, ends[:1] + TAU])
        k = np.searchsorted(ends, THETA)
        to_end = np.minimum(THETA - ends[k - 1], ends[k] - THETA)
        # Shrinking keeps points at least margin from an end; growing adds those within -margin.
        expected = mask & (to_end >= margin) if margin >= 0 else mask | (to_end <= -margin)
        safe = np.abs(to_end - abs(margin)) > 3 * STEP
    assert_matches(result, expected, safe)


@PROPS
@given(raw_sets, st.lists(st.one_of(st.floats(-10.0, 10.0), st.sampled_from(GRID)), max_size=20))
def test_vectorized_contains_agrees_with_in(raw, alphas):
    s = ArcSet(raw)
    alphas = alphas + s.boundaries + [b + 5e-13 for b in s.boundaries] + [b - 1e-9 for b in GRID]
    got = s.contains(alphas)
    assert got.dtype == bool
    assert got.tolist() == [a in s for a in alphas]


# ------------------------------------------------------------------------------ construction


def test_wrapping_arc():
    s = ArcSet([(3.0, -3.0)])
    assert s.intervals == [(-PI, -3.0), (3.0, PI)]
    assert s.arcs == [(3.0, -3.0)]
    assert list(s) == [(3.0, -3.0)]
    assert s.boundaries == [3.0, -3.0]
    assert s.measure == pytest.approx(TAU - 6.0)


def test_angles_outside_range_are_wrapped():
    s = ArcSet([(TAU + 0.1, TAU + 0.2), (-TAU - 0.5, -TAU - 0.4)])
    assert s.isclose(ArcSet([(0.1, 0.2), (-0.5, -0.4)]), tol=1e-14)
    assert ArcSet([(2.0, 4.0)]).isclose(ArcSet([(2.0, 4.0 - TAU)]))


@pytest.mark.parametrize(
    "pairs",
    [[(-PI, PI)], [(0.0, TAU)], [(5.0, 5.0 + TAU)], [(-1.0, 20.0)], [(0.0, 1.0), (1.0, 0.0)]],
)
def test_full_circle(pairs):
    s = ArcSet(pairs)
    assert s.is_full
    assert s == ArcSet.full()
    assert s.intervals == s.arcs == [(-PI, PI)]
    assert s.boundaries == []
    assert s.measure == TAU


def test_empty_set():
    for s in (ArcSet(), ArcSet([]), ArcSet.empty()):
        assert s.is_empty
        assert s.intervals == s.arcs == s.boundaries == []
        assert s.measure == 0.0
    assert ~ArcSet.full() == ArcSet.empty()
    assert ~ArcSet.empty() == ArcSet.full()


def test_touching_and_close_arcs_merge():
    assert ArcSet([(0.0, 1.0), (1.0, 2.0)]).intervals == [(0.0, 2.0)]
    assert ArcSet([(0.0, 1.5), (1.0, 2.0)]).intervals == [(0.0, 2.0)]
    assert ArcSet([(0.0, 1.0), (1.0 + 5e-13, 2.0)]).intervals == [(0.0, 2.0)]
    assert ArcSet([(0.0, 1.0), (1.0 + 1e-11, 2.0)]).intervals == [(0.0, 1.0), (1.0 + 1e-11, 2.0)]
    # (2, π) and (-π, -2) touch at ±π: one arc through π.
    s = ArcSet([(2.0, PI), (-PI, -2.0)])
    assert s.arcs == [(2.0, -2.0)]
    assert s == ArcSet([(2.0, -2.0)])
    # A gap of less than TOL across ±π closes too.
    assert ArcSet([(2.0, PI - 4e-13), (-PI + 4e-13, -2.0)]).arcs == [(2.0, -2.0)]
    assert ArcSet([(-PI + 1e-13, PI - 1e-13)]).is_full


def test_ends_at_pi_are_canonical():
    assert ArcSet([(3.0, -PI)]) == ArcSet([(3.0, PI)])
    assert ArcSet([(PI, -3.0)]) == ArcSet([(-PI, -3.0)])
    assert ArcSet([(3.0, PI)]).arcs == [(3.0, PI)]


def test_point_arcs_are_dropped():
    assert ArcSet([(1.0, 1.0)]).is_empty
    assert ArcSet([(1.0, 1.0 + 1e-13)]).is_empty
    assert ArcSet([(PI, -PI)]).is_empty
    assert ArcSet([(0.5, 0.5), (1.0, 2.0)]).intervals == [(1.0, 2.0)]
    a = ArcSet([(0.0, 1.0), (2.0, -2.0)])
    assert (a & ~a).is_empty
    assert (ArcSet([(0.0, 1.0)]) & ArcSet([(1.0, 2.0)])).is_empty
    # A tiny arc through ±π is judged on its whole length, not per piece.
    assert ArcSet([(PI - 4e-13, -PI + 4e-13)]).is_empty
    kept = ArcSet([(PI - 1e-11, -PI + 1e-11)])
    assert kept.arcs == [(PI - 1e-11, -PI + 1e-11)]
    assert kept.measure == pytest.approx(2e-11, rel=1e-3)


def test_complement_is_closure():
    s = ArcSet([(0.0, 1.0), (2.0, 3.0)])
    assert (~s).arcs == [(1.0, 2.0), (3.0, 0.0)]
    assert (s | ~s).is_full
    assert (ArcSet([(2.0, -2.0)]) - ArcSet([(3.0, -3.0)])).arcs == [(-3.0, -2.0), (2.0, 3.0)]


def test_from_intervals_trusts_input():
    s = ArcSet.from_normalized([(-PI, -3.0), (0.0, 1.0), (3.0, PI)])
    assert s.arcs == [(0.0, 1.0), (3.0, -3.0)]
    assert s == ArcSet([(0.0, 1.0), (3.0, -3.0)])


# ------------------------------------------------------------------------------ membership


def test_membership_tolerance_and_wrap():
    s = ArcSet([(0.0, 1.0)])
    assert 0.5 in s
    assert 1.0 + 5e-13 in s
    assert -5e-13 in s
    assert 1.0 + 1e-9 not in s
    assert 0.5 + TAU in s
    assert PI in ArcSet([(-PI, -3.0)])
    assert -PI in ArcSet([(3.0, PI)])
    assert PI - 5e-13 in ArcSet([(-PI, -3.0)])
    assert -PI + 5e-13 in ArcSet([(3.0, PI)])
    assert 0.0 not in ArcSet([(3.0, -3.0)])
    assert 0.0 not in ArcSet.empty()
    assert 123.0 in ArcSet.full()


def test_vectorized_contains_keeps_shape():
    s = ArcSet([(3.0, -3.0)])
    got = s.contains(np.array([[PI, 0.0], [-PI, 3.05 + TAU]]))
    assert got.tolist() == [[True, False], [True, True]]
    assert ArcSet.empty().contains([0.0, 1.0]).tolist() == [False, False]


def test_arc_containing():
    s = ArcSet([(0.0, 1.0), (3.0, -3.0)])
    assert s.arc_containing(0.5) == (0.0, 1.0)
    assert s.arc_containing(1.0) == (0.0, 1.0)
    assert s.arc_containing(PI) == (3.0, -3.0)
    assert s.arc_containing(-3.05) == (3.0, -3.0)
    assert s.arc_containing(3.05 - TAU) == (3.0, -3.0)
    assert ArcSet.full().arc_containing(2.0) == (-PI, PI)
    with pytest.raises(
        InvalidInput, match=r"alpha = 114\.5916° \(2\.0 rad\) is not in ArcSet\(\[0\.0°, 57"
    ):
        s.arc_containing(2.0)


# ------------------------------------------------------------------------------ geometry


def test_nearest_across_wrap():
    s = ArcSet([(3.0, 3.1)])
    assert s.nearest(-3.1) == 3.1
    assert s.distance(-3.1) == pytest.approx(TAU - 6.2)
    assert s.nearest(3.05) == 3.05
    assert s.distance(3.05) == 0.0
    # Nearest end -π is reported as π, inside (-π, π].
    assert ArcSet([(-PI, -3.0)]).nearest(0.5) == PI
    assert ArcSet.full().nearest(-PI) == PI
    assert ArcSet([(0.0, 1.0)]).nearest(0.5 + TAU) == pytest.approx(0.5)


def test_nearest_and_distance_on_empty_raise():
    with pytest.raises(Infeasible, match="empty"):
        ArcSet.empty().nearest(0.0)
    with pytest.raises(Infeasible, match="empty"):
        ArcSet([(1.0, 1.0)]).distance(0.0)


def test_shrink_ordinary_and_wrapping_arcs():
    s = ArcSet([(3.0, -3.0)]).shrink(0.1)
    assert s.isclose(ArcSet([(3.1, -3.1)]), tol=1e-14)
    assert len(s.arcs) == 1
    assert ArcSet([(2.0, PI)]).shrink(0.1).isclose(ArcSet([(2.1, PI - 0.1)]), tol=1e-14)
    # A wrapping arc whose shrunk ends land on one side of ±π, and the reverse by growing.
    assert ArcSet([(2.0, -3.0)]).shrink(0.5).boundaries == pytest.approx([2.5, TAU - 3.5])
    assert ArcSet([(2.0, 3.0)]).shrink(-0.5).boundaries == pytest.approx([1.5, 3.5 - TAU])


def test_shrink_to_nothing():
    assert ArcSet([(0.0, 0.1)]).shrink(0.05).is_empty
    assert ArcSet([(0.0, 0.1)]).shrink(0.06).is_empty
    s = ArcSet([(0.0, 0.1), (1.0, 2.0)]).shrink(0.06)
    assert s.isclose(ArcSet([(1.06, 1.94)]))


def test_negative_shrink_grows_and_merges():
    s = ArcSet([(0.0, 1.0), (1.2, 2.0)]).shrink(-0.1)
    assert s.isclose(ArcSet([(-0.1, 2.1)]))
    assert len(s.arcs) == 1
    grown = ArcSet([(3.0, -3.0)]).shrink(-0.2)
    assert grown.isclose(ArcSet([(2.8, -2.8)]))
    assert ArcSet([(0.0, 6.0)]).shrink(-0.2).is_full
    assert ArcSet([(0.0, 1.0)]).shrink(-10.0).is_full
    assert ArcSet([(0.0, 3.0), (3.1, 6.2)]).shrink(-0.1).is_full


def test_shrink_full_and_empty():
    assert ArcSet.full().shrink(1.0).is_full
    assert ArcSet.full().shrink(-1.0).is_full
    assert ArcSet.empty().shrink(-1.0).is_empty
    assert ArcSet([(0.0, 1.0)]).shrink(0.0) == ArcSet([(0.0, 1.0)])


# ------------------------------------------------------------------------------ comparison


def test_equality_and_hash():
    a = ArcSet([(2.0, PI), (-PI, -2.0)])
    b = ArcSet([(2.0, -2.0 + TAU)])
    assert a == b
    assert hash(a) == hash(b)
    assert len({a, b, ArcSet.full(), ArcSet.empty()}) == 3
    assert a != ArcSet([(2.0, -2.0 + 1e-9)])
    assert a != "not an ArcSet"


def test_isclose():
    a = ArcSet([(0.0, 1.0), (3.0, -3.0)])
    assert a.isclose(ArcSet([(1e-10, 1.0 - 1e-10), (3.0, -3.0 + 1e-10)]))
    assert not a.isclose(ArcSet([(0.0, 1.0 + 1e-6), (3.0, -3.0)]))
    assert not a.isclose(ArcSet([(0.0, 1.0)]))
    # Arcs near ±π sort at opposite ends of the two lists.
    near_pi = ArcSet([(0.0, 1.0), (PI - 1e-11, -3.0)])
    assert near_pi.isclose(ArcSet([(-PI + 1e-11, -3.0), (0.0, 1.0)]))
    assert ArcSet.full().isclose(ArcSet([(1e-11, -1e-11)]))
    assert ArcSet.empty().isclose(ArcSet([(0.0, 1e-10)]))
    assert not ArcSet.empty().isclose(ArcSet.full())


def test_no_len_or_bool():
    assert not hasattr(ArcSet, "__len__")
    assert not hasattr(ArcSet, "__bool__")


@pytest.mark.parametrize(
    ("pairs", "text"),
    [
        ([(-170.0, -20.5), (30.0, 90.0)], "ArcSet([-170.0°, -20.5°], [30.0°, 90.0°])"),
        ([(150.0, -170.0)], "ArcSet([150.0°, -170.0°])"),
        ([(10.0, 10.005)], "ArcSet([10.0°, 10.005°])"),
        ([(0.0, 360.0)], "ArcSet(full)"),
        ([], "ArcSet(empty)"),
    ],
)
def test_repr(pairs, text):
    s = ArcSet([(math.radians(lo), math.radians(hi)) for lo, hi in pairs])
    assert repr(s) == text


# ------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("arcs", "message"),
    [
        (
            [(0.0, 1.0), (1.0, 2.0), (math.nan, 1.0)],
            "arcs[2]: expected two finite angles in rad, got (nan, 1.0)",
        ),
        ([(0.0, math.inf)], "arcs[0]: expected two finite angles in rad, got (0.0, inf)"),
        ([("a", 1.0)], "arcs[0]: expected two finite angles in rad, got ('a', 1.0)"),
        ([(True, 1.0)], "arcs[0]: expected two finite angles in rad, got (True, 1.0)"),
        (
            [(0.0, 1.0, 2.0)],
            "arcs[0]: expected a pair (lo, hi) of finite angles in rad, got (0.0, 1.0, 2.0)",
        ),
        ([(0.0, 1.0), None], "arcs[1]: expected a pair (lo, hi) of finite angles in rad, got None"),
        (5, "arcs: expected an iterable of (lo, hi) pairs in rad, got 5"),
    ],
)
def test_bad_arcs_raise(arcs, message):
    with pytest.raises(InvalidInput) as info:
        ArcSet(arcs)
    assert str(info.value) == message
    assert isinstance(info.value, ValueError)


def test_numpy_input_accepted():
    s = ArcSet(np.array([[0.0, 1.0], [np.float32(2.0), 3.0]]))
    assert s.isclose(ArcSet([(0.0, 1.0), (2.0, 3.0)]))
    assert s.nearest(np.float64(1.5)) == 1.0


def test_bad_angles_raise():
    s = ArcSet([(0.0, 1.0)])
    with pytest.raises(InvalidInput, match="alpha: expected a finite angle in rad, got nan"):
        math.nan in s  # noqa: B015
    with pytest.raises(InvalidInput, match="alpha"):
        s.nearest("0.5")
    with pytest.raises(InvalidInput, match=r"index \(1,\)"):
        s.contains([0.0, math.nan])
    with pytest.raises(InvalidInput, match="alphas"):
        s.contains(["a"])
    with pytest.raises(InvalidInput, match="margin: expected a finite length in rad, got inf"):
        s.shrink(math.inf)
