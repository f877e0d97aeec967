"""Formation planning: which vehicle takes which slot, and where the formation sits.

Solves the paper's formation-generation problem (eq. 11-13) jointly with slot
assignment (eq. 14); docs/model.md, sections 3 and 4.  All in the formation frame
(x forward, y left), metres, radians.

A :class:`FormationTask` is a tuple of sub-formations j, each a centred shape
``S_j`` (slots at scale 1), scale bounds ``a_min <= a_j <= a_max``, a box
``[region_lo, region_hi]`` for its centroid ``d_j`` and a free or fixed rotation.
Slots are numbered by concatenating the sub-formations in order.  A plan for
positions ``P`` (N, 2) is a permutation ``pi`` (vehicle i -> slot ``pi[i]``) and
a pose ``(a_j, R_j, d_j)`` per sub-formation.  Two norms are used, on purpose:

* the **pose** is a least-squares fit (eq. 11-13 minimise the Frobenius norm
  ``||P_j - Q_j||``), in closed form (:func:`uuv_env.shapes.align_similarity`);
* the **assignment** minimises the task cost ``sum_i c(p_i, q_pi(i))``, ``c`` =
  distance (``cost="distance"``: eq. 14, total path length) or squared distance
  (``cost="squared"``: CAPT, whose optimum gives non-crossing straight paths;
  Turpin, Michael & Kumar 2014).

With ``"squared"`` both steps minimise the same objective, so the alternation
below decreases it monotonically to a local minimum.  With ``"distance"`` the
pose step is a least-squares surrogate; every visited (assignment, poses) pair is
scored by the task cost and the best is returned.

JointPlanner
------------
1. Starts: ``theta_k = 2 pi k / starts`` for every free-rotation sub-formation
   (fixed ones keep their angle), nominal scale ``clip(1, a_min, a_max)``.
   Centroid: with one sub-formation, the vehicles' centroid projected onto the
   box (optimal for every assignment); with several, the box centre on every
   axis where the box is bounded, else the vehicles' centroid offset by their
   RMS radius in direction ``theta_k + 2 pi j / m`` (spreads the sub-formations
   apart), projected onto the box.  Identical starts are run once.
2. From each start alternate: assignment on the task cost matrix, then the
   least-squares pose of every sub-formation given its vehicles; stop when an
   assignment repeats one seen before (in any start: from there on the path is
   the same) or after ``max_iter`` assignments.
3. Several sub-formations with a free rotation: the best few distinct
   allocations (which vehicles form which sub-formation) are polished: each
   free sub-formation is re-solved alone on its vehicles from all rotation
   starts (costs add over sub-formations), then step 2 resumes from there.

The best pair by task cost wins (earliest on ties).  The starts do not use the
rng, so a plan is deterministic given the rng state the assigner sees.  Typical
times of one exact plan (one core of a shared Xeon): n = 9, one free sub-formation 0.35 ms, two
fixed-rotation sub-formations in regions 0.17 ms, two free ones 1.4 ms; n = 50:
3 ms, 0.5 ms, 13 ms.  For one sub-formation the squared-cost plan matched brute
force (all permutations x optimal pose) on every tested instance with n <= 6;
with several sub-formations it is a heuristic (allocation local minima exist).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from uuv_env.pose import pose_from_moments, start_centroid, wrap_angle
from uuv_env.registry import Registry
from uuv_env.shapes import Alignment
from uuv_env.task import COST_KINDS, FormationTask, SubFormation

__all__ = [
    "COST_KINDS", "Assigner", "ExactPlanner", "FixedPlanner", "FormationTask", "JointPlanner",
    "PlanResult", "Planner", "SubFormation", "cost_matrix", "formation_error_free",
    "list_planners", "lsa_assigner", "make_planner", "register_planner",
]

_POLISH_CANDIDATES = 3  # distinct allocations polished per plan (several sub-formations)

Assigner = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""cost (n, n) (rows vehicles, columns slots), rng -> perm (n,), perm[i] = slot of vehicle i."""


# ------------------------------------------------------------------- assignment
def cost_matrix(P: np.ndarray, Q: np.ndarray, kind: str = "distance") -> np.ndarray:
    """(n, m) cost of vehicle i (row of P) to slot j (row of Q): distance or squared (m, m^2)."""
    if kind not in COST_KINDS:
        raise ValueError(f"cost kind={kind!r} is invalid; expected one of {COST_KINDS}")
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if P.ndim != 2 or Q.ndim != 2 or P.shape[1] != 2 or Q.shape[1] != 2:
        raise ValueError(f"P shape {P.shape}, Q shape {Q.shape}; expected (n, 2) and (m, 2)")
    return _cost_z(P[:, 0] + 1j * P[:, 1], Q[:, 0] + 1j * Q[:, 1], kind == "squared")


def _cost_z(pz: np.ndarray, qz: np.ndarray, squared: bool) -> np.ndarray:
    """Cost matrix from complex positions (x + i y): rows pz, columns qz."""
    d = pz[:, None] - qz
    return (d * d.conj()).real if squared else np.abs(d)


def lsa_assigner(cost: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """Exact linear assignment (Jonker-Volgenant, scipy); ``rng`` is unused."""
    from scipy.optimize import linear_sum_assignment  # here: scipy loads only when a plan needs it

    return linear_sum_assignment(cost)[1]


# ---------------------------------------------------------------------- planners
@dataclass
class PlanResult:
    """slots (N, 2): target slot of each vehicle (m, formation frame); assignment (N,):
    slot index per vehicle; group (N,): sub-formation of each vehicle; cost: task cost of
    the assignment (m or m^2); alignments: pose per sub-formation; info: diagnostics."""

    slots: np.ndarray
    assignment: np.ndarray
    group: np.ndarray
    cost: float
    alignments: tuple[Alignment, ...]
    info: dict = field(default_factory=dict)


@runtime_checkable
class Planner(Protocol):
    name: str

    def plan(self, positions: np.ndarray, task: FormationTask,
             rng: np.random.Generator) -> PlanResult: ...


def _check_inputs(positions, task: FormationTask) -> np.ndarray:
    if not isinstance(task, FormationTask):
        raise TypeError(f"task={task!r} is invalid; expected a FormationTask")
    P = np.asarray(positions, dtype=float)
    if P.shape != (task.num_slots, 2):
        raise ValueError(f"positions have shape {P.shape}; expected ({task.num_slots}, 2)")
    if not np.all(np.isfinite(P)):
        raise ValueError("positions contain NaN or inf; expected finite metres")
    return P


Pose = tuple[float, float, float, float]  # (theta rad, scale, centroid x m, centroid y m)


class _Problem:
    """Vehicles and sub-formations of one (sub-)problem, in complex form x + i y (hot path)."""

    def __init__(self, P: np.ndarray, subs: tuple[SubFormation, ...], squared: bool) -> None:
        self.P, self.subs, self.squared = P, subs, squared
        self.pz = P[:, 0] + 1j * P[:, 1]
        bounds = np.cumsum([0] + [s.num_slots for s in subs]).tolist()
        self.ranges = [(bounds[j], bounds[j + 1]) for j in range(len(subs))]
        self.sz = [s.shape[:, 0] + 1j * s.shape[:, 1] for s in subs]
        self.sconj = [z.conj() for z in self.sz]
        self.ss = [float(np.sum(s.shape * s.shape)) for s in subs]
        self.box = [(tuple(s.region_lo.tolist()), tuple(s.region_hi.tolist())) for s in subs]
        self.n = P.shape[0]
        self.arange = np.arange(self.n)

    def part(self, j: int, pose: Pose) -> np.ndarray:
        """Complex slots of sub-formation j: ``a e^{i theta} s + c``."""
        theta, a, cx, cy = pose
        return self.sz[j] * complex(a * math.cos(theta), a * math.sin(theta)) + complex(cx, cy)

    def slots(self, poses: list[Pose]) -> np.ndarray:  # complex (N,)
        if len(poses) == 1:
            return self.part(0, poses[0])
        return np.concatenate([self.part(j, pose) for j, pose in enumerate(poses)])

    def inverse(self, perm: np.ndarray) -> np.ndarray:
        inv = np.empty_like(perm)
        inv[perm] = self.arange
        return inv

    def fit(self, perm: np.ndarray) -> list[Pose]:
        """Least-squares pose per sub-formation given the assignment; complex moments
        ``A + i B = sum conj(s_k) p_k`` (shapes module docstring)."""
        inv, poses = self.inverse(perm), []
        for j, s in enumerate(self.subs):
            a, b = self.ranges[j]
            pj = self.pz[inv[a:b]]
            g = complex(np.dot(self.sconj[j], pj))
            m = complex(pj.sum()) / (b - a)
            lo, hi = self.box[j]
            poses.append(pose_from_moments(g.real, g.imag, m.real, m.imag, self.ss[j],
                                            s.a_min, s.a_max, lo, hi, s.rotation))
        return poses

    def part_cost(self, j: int, vehicles: np.ndarray, pose: Pose) -> float:
        """Task cost of sub-formation j's slots (in order) taken by ``vehicles``."""
        d = np.abs(self.pz[vehicles] - self.part(j, pose))
        return float(np.sum(d * d) if self.squared else np.sum(d))


def _result(prob: _Problem, group: np.ndarray, perm: np.ndarray, poses: list[Pose],
            info: dict) -> PlanResult:
    qz = prob.slots(poses)
    Q = np.column_stack([qz.real, qz.imag])
    perm = np.asarray(perm, dtype=np.intp).copy()
    inv = prob.inverse(perm)
    aligns = []
    for (lo, hi), (theta, a, cx, cy) in zip(prob.ranges, poses):
        d = prob.P[inv[lo:hi]] - Q[lo:hi]
        rms = math.sqrt(float(np.sum(d * d)) / (hi - lo))
        aligns.append(Alignment(wrap_angle(theta), float(a), np.array([cx, cy]), Q[lo:hi].copy(), rms))
    d2 = np.sum((prob.P - Q[perm]) ** 2, axis=1)
    cost = float(d2.sum() if prob.squared else np.sqrt(d2).sum())
    return PlanResult(slots=Q[perm], assignment=perm, group=group[perm], cost=cost,
                      alignments=tuple(aligns), info=info)


def _check_perm(perm, n: int, who: str) -> np.ndarray:
    perm = np.asarray(perm)
    if (perm.shape != (n,) or not np.issubdtype(perm.dtype, np.integer)
            or not np.array_equal(np.sort(perm), np.arange(n))):
        raise ValueError(f"assigner {who!r} returned {perm!r}; expected a permutation of 0..{n-1}")
    return perm.astype(np.intp, copy=False)


class JointPlanner:
    """Alternating assignment / least-squares pose fit from several starts (module docstring).

    name: registry name.  assigner: :data:`Assigner`.  starts: number of initial
    rotations (>= 1).  max_iter: assignments per start (>= 1).  ``info`` reports
    ``starts`` (distinct outer starts), ``assignments`` (assigner calls, including
    sub-problems), ``subproblems``, ``best_start`` and ``best_iteration``.
    """

    def __init__(self, name: str, assigner: Assigner, starts: int = 8,
                 max_iter: int = 20) -> None:
        if not callable(assigner):
            raise TypeError(f"JointPlanner assigner={assigner!r} is invalid; expected callable")
        for fld, v in (("starts", starts), ("max_iter", max_iter)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"JointPlanner {fld}={v!r} is invalid; expected an integer >= 1")
        self.name, self.assigner = str(name), assigner
        self.starts, self.max_iter = int(starts), int(max_iter)

    def plan(self, positions: np.ndarray, task: FormationTask,
             rng: np.random.Generator) -> PlanResult:
        prob = _Problem(_check_inputs(positions, task), task.subformations,
                        task.cost == "squared")
        stats = {"assignments": 0, "subproblems": 0, "polish_rounds": 0}
        inits = self._inits(prob)
        found = self._search(prob, rng, inits, stats)
        best = min(found, key=lambda r: r[0])
        if len(prob.subs) > 1 and any(s.rotation is None for s in prob.subs):
            memo: dict = {}
            group, allocations = task.slot_group, set()
            for cand in sorted(found, key=lambda r: r[0]):
                key = group[cand[1]].tobytes()
                if len(allocations) == _POLISH_CANDIDATES:
                    break
                if key in allocations:
                    continue
                allocations.add(key)
                for _ in range(3):  # polish: per-sub-formation multi-start, then re-alternate
                    poses, perm, cost = self._polish(prob, cand[1], cand[2], rng, memo, stats)
                    if not cost < cand[0]:
                        break
                    stats["polish_rounds"] += 1
                    again = self._search(prob, rng, [poses], stats)[0]
                    cand = again if again[0] < cost else (cost, perm, poses, cand[3], cand[4])
                if cand[0] < best[0]:
                    best = cand
            stats["subproblems"] = len(memo)
        cost, perm, poses, k, it = best
        return _result(prob, task.slot_group, perm, poses,
                       dict(stats, starts=len(inits), best_start=k, best_iteration=it))

    def _inits(self, prob: _Problem) -> list[list[Pose]]:
        """Distinct initial poses, one list per start (module docstring, step 1)."""
        m, P = len(prob.subs), prob.P
        px, py = (float(v) for v in P.mean(axis=0))
        radius = math.sqrt(float(np.mean(np.abs(prob.pz - complex(px, py)) ** 2)))
        out: list[list[Pose]] = []
        for k in range(self.starts):
            theta = 2.0 * math.pi * k / self.starts
            poses = []
            for j, s in enumerate(prob.subs):
                lo, hi = prob.box[j]
                if m == 1:  # optimal for every assignment
                    c = (min(max(px, lo[0]), hi[0]), min(max(py, lo[1]), hi[1]))
                else:
                    phi = theta + 2.0 * math.pi * j / m
                    c = start_centroid(lo, hi, (px + radius * math.cos(phi),
                                                 py + radius * math.sin(phi)))
                rot = theta if s.rotation is None else s.rotation
                poses.append((rot, s.nominal_scale, *c))
            if poses not in out:
                out.append(poses)
        return out

    def _search(self, prob: _Problem, rng, inits: list[list[Pose]], stats: dict):
        """Alternate assignment and least-squares pose fit from every start.

        Returns, per start, the best ``(cost, perm, poses, start, iteration)`` by the task cost.
        """
        seen: set[bytes] = set()
        trusted = self.assigner is lsa_assigner
        ar, pz = prob.arange, prob.pz
        found = []
        for k, poses in enumerate(inits):
            best, prev = (math.inf, None, None, k, 0), None
            for it in range(self.max_iter + 1):
                C = _cost_z(pz, prob.slots(poses), prob.squared)
                if prev is not None:  # the previous assignment on its refitted poses
                    cost = float(C[ar, prev].sum())
                    if cost < best[0]:
                        best = (cost, prev, poses, k, it)
                if it == self.max_iter:
                    break
                perm = self.assigner(C, rng)
                if not trusted:
                    perm = _check_perm(perm, prob.n, self.name)
                stats["assignments"] += 1
                cost = float(C[ar, perm].sum())
                if cost < best[0]:
                    best = (cost, perm, poses, k, it + 1)
                key = perm.tobytes()
                if key in seen:
                    break
                seen.add(key)
                poses, prev = prob.fit(perm), perm
            found.append(best)
        return found

    def _polish(self, prob: _Problem, perm: np.ndarray, poses: list[Pose], rng, memo: dict,
                stats: dict):
        """Keep the allocation of vehicles to sub-formations and re-solve every free-rotation
        sub-formation on its own vehicles from all rotation starts (memoised by vehicle
        set); costs are additive over sub-formations.  Returns (poses, perm, cost)."""
        inv, new, out, total = prob.inverse(perm), perm.copy(), [], 0.0
        for j, (a, b) in enumerate(prob.ranges):
            vehicles = inv[a:b]
            c_now = prob.part_cost(j, vehicles, poses[j])
            key = (j, np.sort(vehicles).tobytes())
            if prob.subs[j].rotation is None and b - a > 1 and key not in memo:
                vs = np.sort(vehicles)
                sub = _Problem(prob.P[vs], (prob.subs[j],), prob.squared)
                c, p, ps, _, _ = min(self._search(sub, rng, self._inits(sub), stats),
                                     key=lambda r: r[0])
                memo[key] = (c, vs, p, ps[0])
            if key in memo and memo[key][0] < c_now:
                c, vs, p, pose = memo[key]
                new[vs] = a + p
                out.append(pose)
                total += c
            else:
                out.append(poses[j])
                total += c_now
        return out, new, total


class FixedPlanner:
    """Vehicle i -> slot i (index order); poses fitted to that correspondence."""

    name = "fixed"

    def plan(self, positions: np.ndarray, task: FormationTask,
             rng: np.random.Generator | None = None) -> PlanResult:
        prob = _Problem(_check_inputs(positions, task), task.subformations,
                        task.cost == "squared")
        return _result(prob, task.slot_group, prob.arange, prob.fit(prob.arange), {})


def ExactPlanner(starts: int = 8, max_iter: int = 20) -> JointPlanner:
    """JointPlanner named "exact" with the exact LSA assigner."""
    return JointPlanner("exact", lsa_assigner, starts=starts, max_iter=max_iter)


# ---------------------------------------------------------------------- registry
PLANNERS: Registry[Callable[[], Planner]] = Registry("planner")
"""Planner name -> factory returning a new :class:`Planner`."""


def register_planner(name: str, factory: Callable[[], Planner]) -> None:
    """Register (or replace) a planner factory under ``name``."""
    if not callable(factory):
        raise TypeError(f"planner factory={factory!r} for {name!r} is invalid; expected callable")
    PLANNERS.register(name, factory, replace=True)


def list_planners() -> list[str]:
    """Sorted names of the registered planners."""
    return PLANNERS.list()


def make_planner(name_or_planner) -> Planner:
    """A new planner from its registered name, or the given Planner instance unchanged."""
    if isinstance(name_or_planner, str):
        return PLANNERS.get(name_or_planner)()
    if callable(getattr(name_or_planner, "plan", None)):
        return name_or_planner
    raise ValueError(
        f"planner={name_or_planner!r} is invalid; expected a name in {list_planners()} "
        "or an object with a plan(positions, task, rng) method"
    )


register_planner("exact", ExactPlanner)
register_planner("fixed", FixedPlanner)


# ------------------------------------------------------------------------ metric
_FREE_PLANNER = JointPlanner("free", lsa_assigner, starts=16, max_iter=30)


def formation_error_free(P: np.ndarray, task: FormationTask,
                         rng: np.random.Generator | None = None) -> float:
    """Pose- and permutation-free formation error (m), docs/model.md, section 3.

    ``sqrt(min sum_i |p_i - q_pi(i)|^2 / N)`` over assignments and, per
    sub-formation, a similarity with scale in its bounds, free rotation and
    free centroid (regions and fixed rotations are ignored).  Computed with a
    JointPlanner (exact LSA, squared cost, 16 rotation starts).  One
    sub-formation: no miss found against brute force (n <= 6).  Several: an
    upper bound; exact in tests when the groups are apart, but groups that
    overlap can be mis-allocated.  ``rng`` is only passed to the assigner.
    """
    if not isinstance(task, FormationTask):
        raise TypeError(f"task={task!r} is invalid; expected a FormationTask")
    free = FormationTask(
        tuple(SubFormation(s.shape, s.a_min, s.a_max, rotation=None, name=s.name)
              for s in task.subformations),
        cost="squared",
    )
    rng = np.random.default_rng(0) if rng is None else rng
    res = _FREE_PLANNER.plan(P, free, rng)
    return math.sqrt(max(res.cost, 0.0) / res.assignment.size)
