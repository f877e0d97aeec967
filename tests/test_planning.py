"""Tests for uuv_env.planning: task validation, assignment, joint pose + slot planning."""

from __future__ import annotations

import itertools
import math

import numpy as np
from brute_force import brute_joint_squared
import pytest
from scipy.optimize import linear_sum_assignment

from uuv_env.planning import (
    FixedPlanner,
    FormationTask,
    JointPlanner,
    Planner,
    SubFormation,
    cost_matrix,
    formation_error_free,
    list_planners,
    lsa_assigner,
    make_planner,
    register_planner,
)
from uuv_env.shapes import SHAPE_NAMES, align_similarity, custom_shape, make_shape


def rot(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def perms(n: int) -> np.ndarray:
    return np.array(list(itertools.permutations(range(n))))


brute_joint = brute_joint_squared


def random_similarity(S, rng, scale=(0.5, 3.0), shift=10.0):
    return rng.uniform(*scale) * S @ rot(rng.uniform(-math.pi, math.pi)).T + \
        rng.normal(size=2) * shift


def check_plan(res, P, task):
    """Structural invariants every plan must satisfy."""
    n = task.num_slots
    assert sorted(res.assignment.tolist()) == list(range(n))  # every slot used once
    np.testing.assert_array_equal(res.group, task.slot_group[res.assignment])
    for j, (s, al) in enumerate(zip(task.subformations, res.alignments)):
        assert s.a_min - 1e-12 <= al.scale <= s.a_max + 1e-12
        np.testing.assert_allclose(al.slots, al.scale * s.shape @ rot(al.rotation).T
                                   + al.translation, atol=1e-9)
        c = al.slots.mean(axis=0)
        assert np.all(c >= s.region_lo - 1e-9) and np.all(c <= s.region_hi + 1e-9)
        if s.rotation is not None:
            assert math.remainder(al.rotation - s.rotation, 2 * math.pi) == pytest.approx(0)
        mine = res.group == j
        ref = al.slots[res.assignment[mine] - np.flatnonzero(task.slot_group == j)[0]]
        np.testing.assert_allclose(res.slots[mine], ref, atol=1e-12)
    d = np.linalg.norm(P - res.slots, axis=1)
    expected = np.sum(d**2) if task.cost == "squared" else np.sum(d)
    assert res.cost == pytest.approx(expected, rel=1e-9, abs=1e-12)


# ------------------------------------------------------------------ assignment
@pytest.mark.parametrize("kind", ["distance", "squared"])
@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7])
def test_fixed_pose_assignment_is_the_exact_lap(kind, n):
    """Catches a non-optimal assignment (wrong cost kind, transposed matrix, inverted
    permutation): with the pose pinned (a_min = a_max, fixed rotation, point region)
    the plan must equal the best of all n! permutations."""
    rng = np.random.default_rng(n)
    for _ in range(4):
        S = custom_shape(rng.normal(size=(n, 2)) * 5)
        a, theta, d = rng.uniform(0.5, 2), rng.uniform(-3, 3), rng.normal(size=2) * 4
        sub = SubFormation(S, a, a, d, d, theta)
        task = FormationTask((sub,), cost=kind)
        P = rng.normal(size=(n, 2)) * 8
        res = JointPlanner("exact", lsa_assigner).plan(P, task, rng)
        Q = a * S @ rot(theta).T + d
        np.testing.assert_allclose(res.alignments[0].slots, Q, atol=1e-9)
        C = cost_matrix(P, Q, kind)
        all_p = perms(n)
        assert res.cost == pytest.approx(C[np.arange(n), all_p].sum(axis=1).min(), rel=1e-12)
        check_plan(res, P, task)
        assert res.info["starts"] == 1 and res.info["assignments"] <= 2  # nothing to search


def test_single_iteration_returns_the_refitted_pose():
    """Catches a search that only scores poses *before* the pose step: with one start
    and one assignment the plan must be that assignment with its least-squares pose."""
    rng = np.random.default_rng(17)
    S = make_shape("diamond", 4, 1.0)
    task = FormationTask((SubFormation(S, 0.5, 3.0),), "squared")
    for _ in range(5):
        P = random_similarity(S, rng) + rng.normal(size=(4, 2)) * 0.3
        res = JointPlanner("one", lsa_assigner, starts=1, max_iter=1).plan(P, task, rng)
        C = cost_matrix(P, S + P.mean(axis=0), "squared")  # the start: scale 1, angle 0
        perm = lsa_assigner(C, rng)
        np.testing.assert_array_equal(res.assignment, perm)
        al = align_similarity(P[np.argsort(perm)], S, 0.5, 3.0)
        np.testing.assert_allclose(res.alignments[0].slots, al.slots, atol=1e-9)
        assert res.cost < C[np.arange(4), perm].sum()


BOUNDS = [  # (a_min, a_max, region, rotation)
    (0.0, math.inf, None, None),
    (0.5, 2.0, None, None),
    (1.0, 1.0, None, None),
    (0.5, 3.0, ((-1.0, -1.0), (1.0, 1.0)), None),
    (0.0, math.inf, None, 0.0),
]


@pytest.mark.parametrize("index", range(len(BOUNDS)))
def test_joint_squared_plan_matches_brute_force(index):
    """Catches local minima from too few starts, a pose step that ignores the bounds or
    region, and a best-of-starts selection by the wrong cost: the squared-cost plan must
    reach the global optimum over all permutations x optimal poses (n <= 6)."""
    a_min, a_max, region, rotation = BOUNDS[index]
    rng = np.random.default_rng(10 + index)
    lo, hi = region if region else ((-np.inf,) * 2, (np.inf,) * 2)
    for t in range(8):
        n = 3 + t % 4
        name = SHAPE_NAMES[(t + index) % len(SHAPE_NAMES)]
        S = make_shape(name, n, 1.0) if t % 2 else custom_shape(rng.normal(size=(n, 2)))
        task = FormationTask((SubFormation(S, a_min, a_max, lo, hi, rotation),), "squared")
        P = rng.normal(size=(n, 2)) * rng.uniform(0.5, 3.0)
        res = JointPlanner("exact", lsa_assigner).plan(P, task, rng)
        check_plan(res, P, task)
        best = brute_joint(P, task)
        assert best - 1e-9 <= res.cost <= best * (1 + 1e-9) + 1e-12


def test_joint_plan_beats_an_independent_rotation_scale_grid():
    """Catches an error shared by the planner and the closed-form pose: for a grid of
    rotations x scales (centroid fixed at the vehicles' mean, exact LAP per grid point)
    the planner must do at least as well as every grid point."""
    rng = np.random.default_rng(21)
    for _ in range(2):
        S = make_shape("wedge", 5, 1.0)
        task = FormationTask((SubFormation(S, 0.5, 2.0),), "squared")
        P = random_similarity(S, rng, (0.5, 2.0)) + rng.normal(size=(5, 2)) * 0.4
        res = JointPlanner("exact", lsa_assigner).plan(P, task, rng)
        grid = math.inf
        for theta in np.linspace(-math.pi, math.pi, 180, endpoint=False):
            for a in np.linspace(0.5, 2.0, 16):
                C = cost_matrix(P, a * S @ rot(theta).T + P.mean(axis=0), "squared")
                r, c = linear_sum_assignment(C)
                grid = min(grid, C[r, c].sum())
        assert res.cost <= grid + 1e-9


def test_distance_cost_plan_is_feasible_and_scored_by_path_length():
    """Catches the distance-cost plan reporting a squared cost, or a pose outside its
    constraints when the pose (least squares) and the assignment use different norms."""
    rng = np.random.default_rng(7)
    sub = SubFormation(make_shape("triangle", 6), 0.5, 2.0, (-20, -20), (20, 20))
    task = FormationTask((sub,), cost="distance")
    for _ in range(5):
        P = rng.normal(size=(6, 2)) * 30
        res = make_planner("exact").plan(P, task, rng)
        check_plan(res, P, task)
        fixed_pose = FixedPlanner().plan(P, task)  # a feasible plan is never better
        C = cost_matrix(P, fixed_pose.alignments[0].slots, "distance")
        r, c = linear_sum_assignment(C)
        assert res.cost <= C[r, c].sum() + 1e-9


# ------------------------------------------------------------ sub-formations
def two_groups(rotation=None):
    a = SubFormation(make_shape("triangle", 6, 8.0), 0.7, 1.5, (-10, 5), (10, 30), name="tri")
    b = SubFormation(make_shape("column", 3, 8.0), 0.8, 1.2, (-10, -30), (10, -5), rotation,
                     name="col")
    return FormationTask((a, b), cost="distance")


@pytest.mark.parametrize("rotation", [None, 0.0])
def test_two_subformations_allocate_vehicles_within_constraints(rotation):
    """Catches slots used twice, a group array that disagrees with the slots, poses
    outside their regions or scale bounds, and a fixed rotation that is refitted."""
    rng = np.random.default_rng(8)
    task = two_groups(rotation)
    for _ in range(10):
        P = rng.normal(size=(9, 2)) * 25
        res = make_planner("exact").plan(P, task, rng)
        check_plan(res, P, task)
        assert np.sum(res.group == 0) == 6 and np.sum(res.group == 1) == 3
        assert res.info["assignments"] >= 1


def test_two_subformations_match_brute_force_near_their_regions():
    """Catches a wrong allocation of vehicles to sub-formations: vehicles scattered
    near two separated regions must get the global optimum of all 6! allocations."""
    rng = np.random.default_rng(9)
    for t in range(6):
        a = SubFormation(make_shape("triangle", 3, 4.0), 0.5, 2, (-5, 5), (5, 15))
        b = SubFormation(make_shape("column", 3, 4.0), 0.5, 2, (-5, -15), (5, -5),
                         [None, 0.0][t % 2])
        task = FormationTask((a, b), cost="squared")
        P = np.vstack([rng.normal(size=(3, 2)) * 4 + [0, 10],
                       rng.normal(size=(3, 2)) * 4 + [0, -10]])[rng.permutation(6)]
        res = make_planner("exact").plan(P, task, rng)
        check_plan(res, P, task)
        best = brute_joint(P, task)
        assert best - 1e-9 <= res.cost <= best * (1 + 1e-9)


# ------------------------------------------------------------------ planners
def test_fixed_planner_keeps_index_order():
    """Catches FixedPlanner reassigning slots, or fitting a pose to another order."""
    rng = np.random.default_rng(12)
    task = two_groups()
    P = rng.normal(size=(9, 2)) * 20
    res = FixedPlanner().plan(P, task, rng)
    np.testing.assert_array_equal(res.assignment, np.arange(9))
    np.testing.assert_array_equal(res.group, task.slot_group)
    check_plan(res, P, task)
    for j, (lo, hi) in enumerate([(0, 6), (6, 9)]):
        s = task.subformations[j]
        al = align_similarity(P[lo:hi], s.shape, s.a_min, s.a_max, (s.region_lo, s.region_hi),
                              s.rotation)
        np.testing.assert_allclose(res.slots[lo:hi], al.slots, atol=1e-9)


def test_registry_builtins_unknown_names_and_instances():
    """Catches a registry without the built-ins, an unhelpful error for a typo, or
    make_planner wrapping/copying a planner instance it was given."""
    assert {"exact", "fixed"} <= set(list_planners())
    exact = make_planner("exact")
    assert isinstance(exact, JointPlanner) and exact.name == "exact"
    assert isinstance(exact, Planner) and make_planner("fixed").name == "fixed"
    assert make_planner("exact") is not exact  # a fresh planner per call
    with pytest.raises(ValueError, match="exact") as err:
        make_planner("exaxt")
    assert "fixed" in str(err.value)
    mine = JointPlanner("mine", lsa_assigner, starts=2)
    assert make_planner(mine) is mine
    register_planner("test-two-starts", lambda: JointPlanner("test-two-starts", lsa_assigner, 2))
    assert make_planner("test-two-starts").starts == 2
    assert "test-two-starts" in list_planners()
    with pytest.raises(ValueError):
        make_planner(42)
    with pytest.raises(TypeError):
        register_planner("bad", 3)
    with pytest.raises(ValueError):
        register_planner("", JointPlanner)


def random_greedy(cost, rng):
    """A deliberately rng-dependent assigner: vehicles in random order take the
    cheapest free slot."""
    n = cost.shape[0]
    perm, free = np.empty(n, dtype=np.intp), np.ones(n, bool)
    for i in rng.permutation(n):
        j = int(np.argmin(np.where(free, cost[i], np.inf)))
        perm[i], free[j] = j, False
    return perm


def test_plans_are_deterministic_for_a_seed():
    """Catches hidden global randomness or set/dict-order dependence: the same seed
    gives bit-identical plans, for the exact and for an rng-driven assigner."""
    task = two_groups()
    P = np.random.default_rng(13).normal(size=(9, 2)) * 20
    for planner in (make_planner("exact"), JointPlanner("rg", random_greedy, starts=4)):
        r1 = planner.plan(P, task, np.random.default_rng(5))
        r2 = planner.plan(P, task, np.random.default_rng(5))
        np.testing.assert_array_equal(r1.assignment, r2.assignment)
        np.testing.assert_array_equal(r1.slots, r2.slots)
        assert r1.cost == r2.cost and r1.info == r2.info


def test_bad_assigner_output_is_rejected():
    """Catches a broken assigner (duplicate slots) silently producing a plan."""
    task = FormationTask((SubFormation(make_shape("grid", 4)),))
    bad = JointPlanner("bad", lambda c, r: np.zeros(c.shape[0], dtype=int))
    with pytest.raises(ValueError, match="permutation"):
        bad.plan(np.random.default_rng(0).normal(size=(4, 2)), task, np.random.default_rng(0))


# ---------------------------------------------------------------- free error
def test_formation_error_free_zero_for_a_transformed_permuted_copy():
    """Catches a free error that still depends on pose, order or regions: any similarity
    of the shape (within the scale bounds), shuffled, has zero error."""
    rng = np.random.default_rng(14)
    for name in SHAPE_NAMES:
        S = make_shape(name, 7)
        task = FormationTask((SubFormation(S, 0.5, 2.0, (0, 0), (0, 0), 0.0),))
        P = random_similarity(S, rng, (0.5, 2.0), 50.0)[rng.permutation(7)]
        assert formation_error_free(P, task) < 1e-8
    two = two_groups()
    P = np.vstack([random_similarity(two.subformations[0].shape, rng, (0.8, 1.2), 0) + [0, 60],
                   random_similarity(two.subformations[1].shape, rng, (0.9, 1.1), 0) - [0, 60]])
    assert formation_error_free(P[rng.permutation(9)], two) < 1e-8


def test_formation_error_free_finds_equal_sized_groups():
    """Catches a multi-sub-formation search that never re-solves each group's rotation
    (the polish step): two equal-sized, separately rotated groups are often allocated
    the right vehicles but left in a wrong rotation, giving a false non-zero error."""
    rng = np.random.default_rng(16)
    s1, s2 = make_shape("wedge", 4, 1.0), make_shape("line_abreast", 4, 1.0)
    task = FormationTask((SubFormation(s1, 0.5, 3.0), SubFormation(s2, 0.5, 3.0)))
    for _ in range(20):
        P = np.vstack([random_similarity(s1, rng, (0.5, 3.0), 30.0),
                       random_similarity(s2, rng, (0.5, 3.0), 30.0)])[rng.permutation(8)]
        assert formation_error_free(P, task) < 1e-8


def test_formation_error_free_positive_and_permutation_invariant():
    """Catches a free error that is zero for a non-formation or changes when the same
    vehicles are listed in another order; it never exceeds the error of a plan."""
    rng = np.random.default_rng(15)
    task = FormationTask((SubFormation(make_shape("triangle", 6), 0.5, 2.0),))
    for _ in range(5):
        P = rng.normal(size=(6, 2)) * 10
        e = formation_error_free(P, task)
        assert e > 0.1
        assert formation_error_free(P[rng.permutation(6)], task) == pytest.approx(e, rel=1e-9)
        res = FixedPlanner().plan(P, task)
        assert e <= math.sqrt(np.mean(np.sum((P - res.slots) ** 2, axis=1))) + 1e-12
    S = make_shape("circle", 5)
    P = 2.0 * S
    e = formation_error_free(P, FormationTask((SubFormation(S, 0.5, 1.0),)))
    assert e == pytest.approx(math.sqrt(np.mean(np.sum(S**2, axis=1))), rel=1e-9)  # a <= 1


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, match",
    [({"a_min": -0.1}, "a_min"), ({"a_min": 2.0, "a_max": 1.0}, "a_max"),
     ({"a_min": math.nan}, "a_min"), ({"a_max": math.nan}, "a_max"),
     ({"a_min": math.inf, "a_max": math.inf}, "a_min"), ({"a_min": "big"}, "a_min"),
     ({"region_lo": (1, 1), "region_hi": (0, 0)}, "region_lo"),
     ({"region_lo": (math.nan, 0)}, "region_lo"), ({"region_hi": (1, 2, 3)}, "region_hi"),
     ({"rotation": math.nan}, "rotation"), ({"rotation": math.inf}, "rotation"),
     ({"shape": [[0, 0], [0, 0]]}, "overlap"), ({"shape": np.zeros((3, 3))}, "shape"),
     ({"shape": [[0, 0], [1, math.nan]]}, "shape"), ({"shape": "square"}, "shape")],
)
def test_subformation_rejects_bad_values(kwargs, match):
    """Catches invalid sub-formations being accepted (a_min > a_max, negative or NaN
    scale, inverted/NaN region, non-finite rotation, overlapping or malformed slots);
    the message must name the offending field."""
    base = {"shape": make_shape("diamond", 4), "a_min": 0.5, "a_max": 2.0}
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        SubFormation(**base)


def test_subformation_normalises_and_freezes_its_fields():
    """Catches a sub-formation that keeps a caller's mutable, uncentred array."""
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    s = SubFormation(pts, 0.5, 2.0, (-1, -1), (1, 1), 0)
    np.testing.assert_allclose(s.shape.mean(axis=0), 0.0, atol=1e-12)
    assert not s.shape.flags.writeable and isinstance(s.rotation, float)
    pts[0, 0] = 5.0
    assert s.shape[0, 0] == pytest.approx(-10.0 / 3.0)
    assert s.nominal_scale == 1.0 and SubFormation(pts, 2.0, 3.0).nominal_scale == 2.0
    single = SubFormation([[3.0, 4.0]], 1.0, 1.0, (0, 0), (0, 0))
    assert single.num_slots == 1 and np.all(single.shape == 0)


def test_task_validation_slot_group_and_nominal_slots():
    """Catches a bad cost kind or empty task accepted, and slot bookkeeping (groups,
    nominal layout at region centres) that does not follow the sub-formation order."""
    task = two_groups(0.0)
    np.testing.assert_array_equal(task.slot_group, [0] * 6 + [1] * 3)
    assert task.num_slots == 9
    nominal = task.nominal_slots()
    np.testing.assert_allclose(nominal[:6].mean(axis=0), [0.0, 17.5], atol=1e-9)
    np.testing.assert_allclose(nominal[6:], task.subformations[1].shape + [0.0, -17.5])
    for bad in ("l1", "Distance", None):
        with pytest.raises(ValueError, match="cost"):
            FormationTask(task.subformations, cost=bad)
    with pytest.raises(ValueError, match="subformations"):
        FormationTask(())
    with pytest.raises(ValueError, match="subformations"):
        FormationTask((make_shape("v", 3),))


def test_planner_rejects_bad_positions_and_parameters():
    """Catches positions of the wrong count or with NaN reaching the assignment, and
    planners built with zero starts or iterations."""
    task = two_groups()
    planner = make_planner("exact")
    rng = np.random.default_rng(0)
    for P in (np.zeros((8, 2)), np.zeros((9, 3)), np.full((9, 2), math.nan)):
        with pytest.raises(ValueError, match="positions"):
            planner.plan(P, task, rng)
        with pytest.raises(ValueError, match="positions"):
            FixedPlanner().plan(P, task, rng)
    with pytest.raises(TypeError):
        planner.plan(np.zeros((9, 2)), "task", rng)
    for kwargs in ({"starts": 0}, {"max_iter": 0}, {"starts": 2.5}, {"starts": True}):
        with pytest.raises(ValueError):
            JointPlanner("x", lsa_assigner, **kwargs)
    with pytest.raises(TypeError):
        JointPlanner("x", "lsa")


def test_cost_matrix_values_and_kinds():
    """Catches rows/columns swapped, a missing square root, or an unknown kind accepted."""
    P = np.array([[0.0, 0.0], [1.0, 1.0]])
    Q = np.array([[3.0, 4.0], [1.0, 1.0], [0.0, 2.0]])
    np.testing.assert_allclose(cost_matrix(P, Q, "distance"),
                               [[5.0, math.sqrt(2), 2.0], [math.sqrt(13), 0.0, math.sqrt(2)]])
    np.testing.assert_allclose(cost_matrix(P, Q, "squared"), [[25, 2, 4], [13, 0, 2]])
    with pytest.raises(ValueError, match="kind"):
        cost_matrix(P, Q, "manhattan")
    C = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
    assert C[np.arange(3), lsa_assigner(C, None)].sum() == 5.0
