"""Tests for uuv_env.shapes: the shape library and the closed-form similarity fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uuv_env.shapes import (
    SHAPE_NAMES,
    Alignment,
    align_similarity,
    custom_shape,
    formation_error,
    make_shape,
    min_slot_spacing,
)

SIZES = [2, 3, 4, 5, 6, 7, 9, 10, 16, 17]


def rot(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def sq_error(P, Q) -> float:
    return float(np.sum((np.asarray(P) - np.asarray(Q)) ** 2))


def brute_force(P, S, a_min=0.0, a_max=math.inf, region=None, rotation=None, n_theta=1440,
                n_scale=161):
    """Minimum of sum |a R S + d - P|^2 over a rotation grid x scale grid, with the
    centroid for each grid point chosen by projecting the free optimum onto the box
    (exact for a box-constrained separable quadratic).  Evaluated directly, not via
    the moments used by the implementation."""
    P, S = np.asarray(P, float), np.asarray(S, float)
    thetas = np.array([rotation]) if rotation is not None else np.linspace(
        -math.pi, math.pi, n_theta, endpoint=False)
    Pc = P - P.mean(axis=0)
    hi = min(a_max, math.sqrt(np.sum(Pc**2) / np.sum((S - S.mean(0)) ** 2)) * 1.05 + 1e-9)
    scales = np.unique(np.clip(np.linspace(a_min, max(hi, a_min), n_scale), a_min, a_max))
    c, s = np.cos(thetas), np.sin(thetas)
    RS = np.stack([c[:, None] * S[:, 0] - s[:, None] * S[:, 1],
                   s[:, None] * S[:, 0] + c[:, None] * S[:, 1]], axis=-1)  # (T, n, 2)
    Q = scales[None, :, None, None] * RS[:, None]  # (T, K, n, 2)
    d = (P - Q).mean(axis=2, keepdims=True)  # free optimal translation per grid point
    if region is not None:
        d = np.clip(d, region[0], region[1])
    cost = np.sum((Q + d - P) ** 2, axis=(2, 3))
    return float(cost.min())


def check_feasible(al: Alignment, S, a_min, a_max, region, rotation):
    """Alignment is a proper similarity of S inside the constraints."""
    S = np.asarray(S, float)
    np.testing.assert_allclose(al.slots, al.scale * S @ rot(al.rotation).T + al.translation,
                               atol=1e-9)
    assert a_min - 1e-12 <= al.scale <= a_max + 1e-12
    if region is not None:
        centroid = al.slots.mean(axis=0)
        assert np.all(centroid >= np.asarray(region[0]) - 1e-9)
        assert np.all(centroid <= np.asarray(region[1]) + 1e-9)
    if rotation is not None:
        assert math.isclose(math.remainder(al.rotation - rotation, 2 * math.pi), 0.0,
                            abs_tol=1e-12)


# ----------------------------------------------------------------------- shapes
@pytest.mark.parametrize("name", SHAPE_NAMES)
@pytest.mark.parametrize("n", SIZES)
def test_shape_is_centred_with_n_slots_at_the_given_spacing(name, n):
    """Catches a shape with the wrong slot count, a non-zero mean (the region would
    then not constrain the centroid), NaNs, or neighbours closer/farther than spacing."""
    for spacing in (10.0, 2.5):
        S = make_shape(name, n, spacing)
        assert S.shape == (n, 2) and S.dtype == float
        assert np.all(np.isfinite(S))
        np.testing.assert_allclose(S.mean(axis=0), 0.0, atol=1e-9 * spacing)
        assert min_slot_spacing(S) == pytest.approx(spacing, rel=1e-9)


@pytest.mark.parametrize("name", SHAPE_NAMES)
def test_shape_scales_linearly_with_spacing(name):
    """Catches a builder that ignores spacing on one axis (e.g. rows fixed at 1 m)."""
    np.testing.assert_allclose(make_shape(name, 9, 4.0), 4.0 * make_shape(name, 9, 1.0),
                               atol=1e-12)


def test_shape_orientation_conventions():
    """Catches x/y swapped or apex pointing backwards: x is forward, y is left."""
    line = make_shape("line_abreast", 4)
    assert np.allclose(line[:, 0], 0.0) and np.all(np.diff(line[:, 1]) < 0)  # slot 0 left
    col = make_shape("column", 4)
    assert np.allclose(col[:, 1], 0.0) and np.all(np.diff(col[:, 0]) < 0)  # slot 0 in front
    for name in ("wedge", "v", "triangle", "diamond"):
        S = make_shape(name, 7)
        assert np.argmax(S[:, 0]) == 0 and S[0, 0] > S[1:, 0].max() + 1.0, name
        assert abs(S[0, 1] - S[:, 1].mean()) < 2.0, name  # apex near the axis
    assert np.all(make_shape("v", 5)[1::2, 1] > make_shape("v", 5)[2::2, 1].max())
    c = make_shape("circle", 6)
    np.testing.assert_allclose(np.hypot(c[:, 0], c[:, 1]), 10.0)  # hexagon: radius = chord
    d = make_shape("diamond", 4)
    np.testing.assert_allclose(sorted(np.round(np.hypot(*(d - d[0]).T), 9)),
                               [0, 10, 10, 10 * math.sqrt(2)])


@pytest.mark.parametrize("bad", ["custom", "hexagon", "", None, 3, "Wedge"])
def test_unknown_shape_name_raises(bad):
    """Catches a silent fallback shape (or a KeyError) for a misspelt name."""
    with pytest.raises(ValueError, match="shape name"):
        make_shape(bad, 4)


@pytest.mark.parametrize("bad", [1, 0, -3, 2.5, True, "4", None])
def test_bad_slot_count_raises(bad):
    """Catches n < 2, non-integer or bool n producing a degenerate or truncated shape."""
    with pytest.raises(ValueError, match="n="):
        make_shape("wedge", bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x"])
def test_bad_spacing_raises(bad):
    """Catches zero/negative/NaN spacing giving overlapping or NaN slots."""
    with pytest.raises(ValueError, match="spacing"):
        make_shape("grid", 4, bad)


def test_custom_shape_validates_and_centres():
    """Catches custom shapes accepted with NaN, wrong shape, <2 or overlapping slots,
    and a returned shape that is not centred or aliases the caller's array."""
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 5.0]])
    S = custom_shape(pts)
    np.testing.assert_allclose(S.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(S - S[0], pts - pts[0])
    S[0, 0] = 99.0
    assert pts[0, 0] == 0.0
    for bad in ([[0, 0]], [[0, 0, 0], [1, 1, 1]], [[0, 0], [math.nan, 1]], [[1, 1], [1, 1]],
                [[0, 0], [1e-9, 0], [10, 0]], "abc", [[0, 0], [0, math.inf]]):
        with pytest.raises(ValueError, match="custom shape"):
            custom_shape(bad)


def test_min_slot_spacing_and_formation_error_values():
    """Catches off-by-a-factor metrics: min spacing of a 3-4-5 triangle is 3 m; the RMS
    error of offsets (3,4) and (0,0) is sqrt(25/2) m."""
    assert min_slot_spacing([[0, 0], [3, 0], [0, 4]]) == pytest.approx(3.0)
    assert min_slot_spacing([[1, 2]]) == math.inf
    assert formation_error([[3, 4], [0, 0]], [[0, 0], [0, 0]]) == pytest.approx(math.sqrt(12.5))
    with pytest.raises(ValueError):
        formation_error(np.zeros((3, 2)), np.zeros((2, 2)))


# -------------------------------------------------------------------- alignment
CASES = [  # (a_min, a_max, region, rotation)
    (0.0, math.inf, None, None),
    (0.8, 1.2, None, None),
    (2.0, 3.0, None, None),
    (0.0, 0.3, None, None),
    (0.0, math.inf, ((-1.0, -1.0), (1.0, 0.5)), None),
    (0.5, 2.0, ((3.0, -10.0), (20.0, -4.0)), None),
    (0.0, math.inf, None, 0.0),
    (0.5, 2.0, ((-2.0, -2.0), (2.0, 2.0)), 1.0),
    (0.0, math.inf, ((5.0, 5.0), (5.0, 5.0)), -2.5),
]


@pytest.mark.parametrize("index", range(len(CASES)))
def test_align_matches_brute_force(index):
    """Catches a wrong closed form (rotation sign, scale clipped before the rotation,
    centroid not projected, fixed rotation ignored): the fit must be feasible, never
    beaten by a fine rotation x scale grid, and within grid resolution of its minimum."""
    a_min, a_max, region, rotation = CASES[index]
    rng = np.random.default_rng(100 + index)
    for _ in range(6):
        n = int(rng.integers(3, 8))
        S = custom_shape(rng.normal(size=(n, 2)) * 3.0)
        P = rng.normal(size=(n, 2)) * rng.uniform(0.5, 6.0) + rng.normal(size=2) * 3.0
        al = align_similarity(P, S, a_min, a_max, region, rotation)
        check_feasible(al, S, a_min, a_max, region, rotation)
        cost = sq_error(al.slots, P)
        assert al.rms == pytest.approx(math.sqrt(cost / n))
        grid = brute_force(P, S, a_min, a_max, region, rotation)
        assert cost <= grid + 1e-9 * (1.0 + grid)
        assert grid <= cost + 2e-4 * (1.0 + cost)


def test_align_centroid_is_optimal_over_a_box_grid():
    """Catches a centroid clipped per-axis in the wrong frame or not clipped at all:
    no centroid on a fine grid over the box does better at the fitted rotation/scale."""
    rng = np.random.default_rng(3)
    S = make_shape("wedge", 5, 2.0)
    for _ in range(5):
        P = rng.normal(size=(5, 2)) * 3 + rng.uniform(-8, 8, size=2)
        region = (np.array([-2.0, 1.0]), np.array([1.0, 3.0]))
        al = align_similarity(P, S, 0.5, 1.5, region)
        base = al.slots - al.translation
        xs, ys = np.meshgrid(np.linspace(-2, 1, 121), np.linspace(1, 3, 81))
        d = np.stack([xs.ravel(), ys.ravel()], axis=1)
        costs = np.sum((base[None] + d[:, None] - P[None]) ** 2, axis=(1, 2))
        assert sq_error(al.slots, P) <= costs.min() + 1e-9


def test_align_never_reflects():
    """Catches an SVD/Kabsch fit without the det(R) = +1 correction: fitting a shape to
    its mirror image must give a proper rotation and a non-zero residual."""
    rng = np.random.default_rng(4)
    S = custom_shape([[0, 0], [4, 0], [0, 1], [1, 3]])  # chiral (no mirror symmetry)
    for _ in range(20):
        mirror = np.diag([1.0, -1.0]) if rng.random() < 0.5 else np.diag([-1.0, 1.0])
        P = rng.uniform(0.5, 2) * S @ (rot(rng.uniform(-3, 3)) @ mirror).T + rng.normal(size=2)
        al = align_similarity(P, S)
        M, *_ = np.linalg.lstsq(S, al.slots - al.translation, rcond=None)
        assert np.linalg.det(M) > 0.0
        np.testing.assert_allclose(M.T / al.scale, rot(al.rotation), atol=1e-9)
        assert al.rms > 1e-3


def test_align_recovers_exact_similarity():
    """Catches scale/rotation/translation mixed up: P = a R S + d (S not centred too)
    must be recovered exactly, with zero residual."""
    rng = np.random.default_rng(5)
    for name in SHAPE_NAMES[:3] + ("custom",):
        S = rng.normal(size=(6, 2)) + 5.0 if name == "custom" else make_shape(name, 6)
        theta, a, d = rng.uniform(-3, 3), rng.uniform(0.2, 5), rng.normal(size=2) * 10
        P = a * S @ rot(theta).T + d
        al = align_similarity(P, S)
        assert al.scale == pytest.approx(a, rel=1e-9)
        assert math.remainder(al.rotation - theta, 2 * math.pi) == pytest.approx(0, abs=1e-9)
        np.testing.assert_allclose(al.translation, d, atol=1e-8)
        np.testing.assert_allclose(al.slots, P, atol=1e-8)
        assert al.rms < 1e-8
        assert -math.pi < al.rotation <= math.pi


def test_align_degenerate_inputs():
    """Catches NaN from atan2(0, 0) or 0/0 when all vehicles sit on one point."""
    S = make_shape("grid", 4)
    al = align_similarity(np.ones((4, 2)), S, 0.5, 2.0)
    assert al.scale == 0.5 and al.rotation == 0.0 and np.all(np.isfinite(al.slots))
    np.testing.assert_allclose(al.translation, [1.0, 1.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [({"a_min": -1.0}, "a_min"), ({"a_min": 2.0, "a_max": 1.0}, "a_max"),
     ({"a_min": math.nan}, "a_min"), ({"a_max": math.nan}, "a_max"),
     ({"region": ((1, 1), (0, 0))}, "region"), ({"region": "box"}, "region"),
     ({"rotation": math.inf}, "rotation")],
)
def test_align_rejects_bad_constraints(kwargs, match):
    """Catches constraints silently accepted (a_min > a_max, NaN, inverted box)."""
    S = make_shape("diamond", 4)
    with pytest.raises(ValueError, match=match):
        align_similarity(S, S, **kwargs)


def test_align_rejects_bad_arrays():
    """Catches mismatched or non-finite P/S being broadcast instead of rejected."""
    S = make_shape("diamond", 4)
    for P in (np.zeros((3, 2)), np.zeros((4, 3)), np.full((4, 2), math.nan)):
        with pytest.raises(ValueError):
            align_similarity(P, S)
