"""A saved training run against the consensus baseline on fixed seeds, with 95 % CIs.

``python -m baselines.evaluation.compare RUN [--seeds N] [--first S] [--set KEY=VALUE ...]`` loads a run
directory written by ``baselines.learning.train``, evaluates it deterministically at its own decision
period (``baselines.learning.curves.evaluate_deterministic``) and the consensus baseline on the
scenario's shipped defaults, both on the same seeds and overrides (a delay, a planner, ...),
and prints the per-policy mean and 95 % CI half-width of each team metric as JSON. A residual
run (``baselines/learning/residual.py``, its ``config.json`` has ``"residual"``) is evaluated with its
scripted baseline underneath and labelled "PPO residual on consensus" (``learned_label``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


from baselines.evaluation.stats import mean_ci95
from baselines.learning.curves import evaluate_deterministic

__all__ = ["compare_with_consensus", "summarise", "main"]


def compare_with_consensus(run: str | Path, seeds: Sequence[int],
                           overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """A saved run (``baselines.learning.train`` directory) against the consensus baseline on ``seeds``:
    the learned policy deterministic at its decision period, consensus on the scenario's
    shipped defaults; both with the same ``max_cycles`` and ``overrides`` (e.g. a delay).
    Returns per-policy mean and 95 % CI half-width (``baselines.evaluation.stats``) of each metric."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.base import run_batched
    from baselines.learning.residual import residual_of
    from baselines.learning.train import _resolve_path, load_trained
    from uuv_env import make_config

    model, config, stats = load_trained(run)
    residual = residual_of(_resolve_path(run))
    overrides = dict(overrides or {})
    config = config.with_overrides(**overrides)
    learned = evaluate_deterministic(model, config, seeds, stats, residual)["per_seed"]
    base = make_config(config.scenario, max_cycles=config.max_cycles, **overrides)
    cons = run_batched(make_policy("consensus", base), base, list(seeds)).summary
    out: dict[str, Any] = {"run": str(run), "seeds": list(seeds), "overrides": overrides,
                           "learned_label": residual.label if residual is not None else "learned"}
    for label, per in (("learned", learned), ("consensus", {k: cons[k] for k in learned})):
        out[label] = {key: summarise(values) for key, values in per.items()}
    return out


def summarise(values: Any) -> dict[str, float]:
    """Mean and 95 % half-width of the finite ``values`` (the t-based convention of
    :func:`baselines.evaluation.stats.mean_ci95`; NaN when fewer than two), and how many were
    finite."""
    mean, half, n = mean_ci95(values)
    return {"mean": mean, "ci95": half, "finite": n}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """``python -m baselines.evaluation.compare RUN [--seeds N] [--first S] [--set KEY=VALUE]``: a saved
    run against the consensus baseline on N seeds (default 20 seeds from 10000)."""
    import argparse
    import json

    from baselines.learning.train import parse_overrides

    p = argparse.ArgumentParser(prog="python -m baselines.evaluation.compare", description=main.__doc__)
    p.add_argument("run")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first", type=int, default=10000)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    res = compare_with_consensus(args.run, range(args.first, args.first + args.seeds),
                                 parse_overrides(args.overrides))
    print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
