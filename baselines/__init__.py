"""Baselines and tooling around the uuv-env environment, in packages by trade:

- ``baselines.assignment``: slot-assignment planners (IACO, ACO, PSO, exact, greedy);
- ``baselines.scripted``: scripted controllers (consensus, pinning, avoidance) and their registry;
- ``baselines.learning``: Stable-Baselines3 training, recipes, residual policies, model files;
- ``baselines.evaluation``: the evaluation grid, comparisons, tables and plots;
- ``baselines.experiments``: one-off experiment reports (``docs/experiments.md``);
- ``baselines.cli``: the ``uuv-env`` command.

The public API is importable from here; each name is loaded on first use, so
``import baselines`` stays light and the learning stack (torch) is imported only when needed::

    from baselines import make_policy, run_batched
    from baselines import load_policy, evaluate_policy   # a saved model; any policy vs the baselines

``docs/own_policy.md`` walks through them.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> module that defines it.
_EXPORTS: dict[str, str] = {
    "make_policy": "baselines.scripted.registry",
    "POLICY_NAMES": "baselines.scripted.registry",
    "POLICIES": "baselines.scripted.registry",
    "run_batched": "baselines.scripted.base",
    "BatchPolicy": "baselines.scripted.base",
    "load_policy": "baselines.learning.loaded",
    "evaluate_policy": "baselines.evaluation.policy_eval",
    "Shield": "baselines.scripted.shield",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'baselines' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
