"""Slot-assignment solvers for formation reconfiguration (paper eq. 14, MODEL.md section 4).

Every solver has the same protocol::

    result = SOLVERS[name](cost, rng, **params)   # or solve(name, cost, rng, **params)

``cost`` is (n, n), rows = vehicles, columns = slots (metres for the paper's distance
cost), ``rng`` a ``np.random.Generator`` (the only randomness), and ``result`` an
:class:`AssignmentResult` (``perm``, ``cost``, ``best_iteration``, ``history``,
``evaluations``, ``name``).

Solvers: ``"exact"`` (scipy Jonker-Volgenant oracle), ``"greedy"`` (cheapest pair first),
``"aco"`` (standard ant colony, eq. 15-17), ``"iaco"`` (the paper's improved ant colony =
Ant Colony System, eq. 15, 18-19, Table 1 parameters), ``"pso"`` (random-key PSO). The
heuristics accept ``local_search`` (False, True = 2-opt the final best, "iteration").

``as_assigner(name, **params)`` wraps a solver as a ``uuv_env.planning.Assigner`` and
``register_planners()`` (called on import) registers the planners "iaco", "aco", "pso" and
"greedy" (``JointPlanner`` with that assigner) with ``uuv_env.planning``; the environment
itself never imports this package.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import aco, exact, greedy, iaco, pso
from ._common import AssignmentResult, validate_cost
from .local_search import LOCAL_SEARCH_MODES, two_opt

SOLVERS: dict[str, Callable[..., AssignmentResult]] = {
    "exact": exact.solve,
    "greedy": greedy.solve,
    "aco": aco.solve,
    "iaco": iaco.solve,
    "pso": pso.solve,
}
"""Solver name -> ``solve(cost, rng, **params) -> AssignmentResult``."""

PLANNER_SOLVERS: tuple[str, ...] = ("iaco", "aco", "pso", "greedy")
"""Solvers registered as ``uuv_env.planning`` planners by :func:`register_planners`."""

__all__ = [
    "LOCAL_SEARCH_MODES", "PLANNER_SOLVERS", "SOLVERS", "AssignmentResult", "as_assigner",
    "register_planners", "solve", "two_opt", "validate_cost",
]


def _solver(name: str) -> Callable[..., AssignmentResult]:
    if name not in SOLVERS:
        raise ValueError(f"assignment solver {name!r} is unknown; known solvers: {sorted(SOLVERS)}")
    return SOLVERS[name]


def solve(name: str, cost: np.ndarray, rng: np.random.Generator,
          **params: object) -> AssignmentResult:
    """Run solver ``name`` on ``cost`` (n, n) with ``rng``; ``params`` go to the solver."""
    return _solver(name)(cost, rng, **params)


def as_assigner(name: str, **params: object) -> Callable[[np.ndarray, np.random.Generator],
                                                         np.ndarray]:
    """An ``Assigner`` (cost, rng) -> perm (n,) running solver ``name`` with ``params``.

    The parameters are checked once here, on a 2 x 2 problem, so a typo fails at
    construction rather than inside a planner.
    """
    fn = _solver(name)
    fn(np.array([[0.0, 1.0], [1.0, 0.0]]), np.random.default_rng(0), **params)

    def assigner(cost: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return fn(cost, rng, **params).perm

    assigner.__name__ = f"{name}_assigner"
    assigner.__doc__ = f"Assigner running baselines.assignment solver {name!r} with {params!r}."
    return assigner


def _factory(name: str):
    def make():
        from uuv_env.planning import JointPlanner

        return JointPlanner(name, as_assigner(name))

    make.__name__ = f"make_{name}_planner"
    return make


def register_planners() -> None:
    """Register "iaco", "aco", "pso", "greedy" as ``uuv_env.planning`` planners.

    Each factory returns ``JointPlanner(name, as_assigner(name))`` with the solver's
    default parameters. ``uuv_env.planning`` is imported here, not at module level.
    """
    from uuv_env.planning import register_planner

    for name in PLANNER_SOLVERS:
        register_planner(name, _factory(name))


register_planners()
