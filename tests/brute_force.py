"""Brute-force references shared by the planning tests (not a test module)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from uuv_env.shapes import align_similarity
from uuv_env.task import FormationTask


def brute_joint_squared(P: np.ndarray, task: FormationTask) -> float:
    """Exact optimum of the squared joint problem: every permutation, each with its optimal
    constrained pose per sub-formation (closed form, itself checked against a rotation x scale
    grid in test_shapes)."""
    group, best = task.slot_group, math.inf
    for perm in itertools.permutations(range(len(P))):
        inv = np.argsort(perm)  # inv[slot] = vehicle
        total = 0.0
        for j, s in enumerate(task.subformations):
            V = inv[group == j]
            al = align_similarity(P[V], s.shape, s.a_min, s.a_max, (s.region_lo, s.region_hi),
                                  s.rotation)
            total += float(np.sum((al.slots - P[V]) ** 2))
        best = min(best, total)
    return best
