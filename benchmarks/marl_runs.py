"""Learning curves of BenchMARL (MAPPO, IPPO), RLlib (PPO) and TorchRL (MAPPO) on a uuv_env scenario.

Each run trains on the learnable v1 interface of the SB3 recipes (``baselines/learning/recipes.py``:
acceleration actions of at most 0.08 m/s^2, a 0.5 s decision, the predicted-error shaping)
with a small initial exploration noise and one torch thread, and records per iteration the
episode-mean and final formation error (m) of the training episodes that ended in it (with
exploration noise), the mean reward per vehicle and step, env steps, timesteps (env steps x
vehicles, SB3's count) and wall time. It writes ``<name>.csv``, ``<name>.png`` and
``<name>.json`` (command, settings, library versions, machine, and for BenchMARL the
deterministic evaluation of the final policy on fresh seeds) to
``benchmarks/results/learning/``.

BenchMARL and RLlib need different venvs (``docs/marl_libraries.md``)::

    python -m benchmarks.marl_runs benchmarl --algorithm mappo --time-limit 900
    python -m benchmarks.marl_runs benchmarl --algorithm ippo --time-limit 900
    python -m benchmarks.marl_runs rllib --time-limit 900

``torchrl`` (``benchmarks/marl_torchrl.py``, the ``torchrl`` extra) trains MAPPO with plain
TorchRL on keep-v2 by default, on the interface of the scenario's SB3 recipe
(``baselines.learning.recipes.recipe_for``: for keep-v2 acceleration actions with
``accel_max=1``, delays drawn from 0-4 s per episode) and as a residual on the recipe's
scripted base (``--residual none``: plain MAPPO, with the plain recipes' ``accel_max=0.08``);
it evaluates the final policy beside the predictor on seeds 1000-1019 at each of ``--delays``::

    python -m benchmarks.marl_runs torchrl --time-limit 1200
    python -m benchmarks.marl_runs torchrl --residual none --time-limit 900

``benchmarl`` on a v2 scenario (or with ``--residual``) runs on the same interface, residual and
evaluation as ``torchrl``; the residual MAPPO starts from a zero mean action (the predictor)::

    python -m benchmarks.marl_runs benchmarl --scenario keep-v2 --time-limit 1020

``--quick`` runs two tiny iterations (short episodes, small batches) and writes
``<name>_quick.*``: a check that the pipeline works, not a measurement.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.curves import plot_error_curves
from baselines.learning.recipes import LEARNABLE_INTERFACE
from benchmarks.common import RESULTS, machine_info

__all__ = ["LEARNABLE", "CSV_KEYS", "write_curves", "ci95", "main"]

OUT = RESULTS / "learning"
#: The env interface of the v1 recipes.
LEARNABLE: dict[str, Any] = dict(LEARNABLE_INTERFACE)
#: Columns of the CSV, one row per iteration.
CSV_KEYS = ("iteration", "env_steps", "timesteps", "wall_time_s", "episodes",
            "formation_error_mean", "formation_error", "reward_mean")
#: Initial action standard deviation: SB3's ``log_std_init=-1.5`` of the recipes, exp(-1.5).
STD_INIT = round(math.exp(-1.5), 3)


def ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and 95 % CI half-width (the project's t-based convention,
    ``baselines.evaluation.stats.mean_ci95``; NaN for fewer than 2 values)."""
    from baselines.evaluation.stats import mean_ci95

    mean, half, _ = mean_ci95(values)
    return mean, half


def write_curves(rows: list[dict[str, float]], path: Path, title: str,
                 baseline: float | None = None) -> tuple[Path, Path]:
    """``path.csv`` (every row) and ``path.png`` (formation error vs timesteps and vs wall time,
    of the rows in which episodes ended)."""
    csv_path, png_path = path.with_suffix(".csv"), path.with_suffix(".png")
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_KEYS)
        for row in rows:
            w.writerow([row.get(k, "") for k in CSV_KEYS])
    ended = [r for r in rows if r.get("episodes", 1) > 0]  # the others have no error to plot
    plot_error_curves(ended, png_path, [("formation_error_mean", "episode mean", {}),
                                       ("formation_error", "episode end", dict(lw=0.8, alpha=0.7))],
                      baseline, title, ylabel="formation error of training episodes (m)",
                      timesteps_label="timesteps (env steps x vehicles)")
    return csv_path, png_path


def _versions(mods: Sequence[str]) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for mod in mods:
        try:
            out[mod] = __import__(mod).__version__
        except Exception:  # a library of the other venv
            out[mod] = None
    return out


def _consensus(scenario: str, seeds: Sequence[int]) -> float | None:
    """The scripted consensus controller's mean episode-mean error on ``seeds`` (None if the
    baselines cannot run in this venv)."""
    try:
        from baselines.learning.curves import consensus_level
        from uuv_env import make_config
    except ImportError:
        return None
    return consensus_level(make_config(scenario), seeds=seeds)


def _summary(rows: list[dict[str, float]], k: int = 5) -> dict[str, Any]:
    """Mean formation error of the first and last ``k`` iterations with ended episodes."""
    ended = [r for r in rows if r["episodes"] > 0]
    if not ended:
        return {}
    k = max(1, min(k, len(ended) // 2))
    first = float(np.mean([r["formation_error_mean"] for r in ended[:k]]))
    last = float(np.mean([r["formation_error_mean"] for r in ended[-k:]]))
    return {"iterations_averaged": k, "first_formation_error_mean": first,
            "last_formation_error_mean": last, "improved": last < first}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks.marl_runs", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("library", choices=("benchmarl", "rllib", "torchrl"))
    p.add_argument("--algorithm", default=None,
                   help="benchmarl: mappo (default) or ippo; rllib: ppo; torchrl: mappo")
    p.add_argument("--scenario", default=None, help="default keep-v1 (torchrl: keep-v2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--iterations", type=int, default=1000, help="at most this many iterations")
    p.add_argument("--time-limit", type=float, default=900.0,
                   help="stop at the first iteration that starts after this many seconds")
    p.add_argument("--envs", type=int, default=None, help="environments (benchmarl 20, rllib 1)")
    p.add_argument("--batch", type=int, default=None,
                   help="env steps per iteration (benchmarl 3600, rllib 2000)")
    p.add_argument("--minibatch", type=int, default=None,
                   help="env steps per minibatch (benchmarl 720, rllib 500)")
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--std-init", type=float, default=STD_INIT, help="initial action std")
    p.add_argument("--eval-seeds", type=int, nargs=2, default=None, metavar=("FIRST", "COUNT"),
                   help="deterministic evaluation of the final policy (benchmarl: default 10000 20; "
                        "torchrl: 1000 20); COUNT 0: none")
    p.add_argument("--residual", default=None, metavar="BASE",
                   help="torchrl, benchmarl: learn a residual on the scripted BASE, or 'none' (plain); "
                        "default: the scenario recipe's residual (benchmarl: on v2 scenarios)")
    p.add_argument("--delays", nargs="+", default=["none", "0.5", "1", "2", "4"],
                   help="torchrl, benchmarl on the recipe interface: delays (s, or none) of the evaluation")
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                   help="EnvConfig fields on top of the learnable interface")
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--name", default=None, help="file name stem (default: <library>_<algo>_<scenario>)")
    p.add_argument("--quick", action="store_true", help="two tiny iterations, <name>_quick.*")
    return p


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run, write CSV/PNG/JSON, print the summary; returns the JSON payload."""
    args = _parser().parse_args(argv)
    from baselines.learning.threads import set_torch_threads
    from uuv_env.integrations import parse_fields

    algo = args.algorithm or ("ppo" if args.library == "rllib" else "mappo")
    if args.library == "rllib" and algo != "ppo":
        raise SystemExit(f"--algorithm {algo}: rllib runs ppo only")
    if args.library == "torchrl" and algo != "mappo":
        raise SystemExit(f"--algorithm {algo}: torchrl runs mappo only")
    if args.library == "rllib" and args.residual is not None:
        raise SystemExit("--residual applies to torchrl and benchmarl only")
    args.scenario = args.scenario or ("keep-v2" if args.library == "torchrl" else "keep-v1")
    # torchrl, and benchmarl on a v2 scenario or with --residual: the scenario recipe's interface
    per_delay = args.library == "torchrl" or (args.library == "benchmarl" and (
        args.residual is not None or args.scenario.endswith("-v2")))
    args.eval_seeds = args.eval_seeds or ((1000, 20) if per_delay else (10000, 20))
    residual = None
    delays = [d if d == "none" else float(d) for d in args.delays]
    if per_delay:
        residual, interface = _recipe_interface(args.scenario, args.residual)
        overrides = {**interface, **parse_fields(args.set)}
    else:
        overrides = {**LEARNABLE, **parse_fields(args.set)}
    if args.quick:
        overrides["max_cycles"] = 50
        args.iterations, args.eval_seeds = 2, (args.eval_seeds[0], 2)
    threads = set_torch_threads(1)
    settings = dict(seed=args.seed, iterations=args.iterations, time_limit=args.time_limit,
                    envs=args.envs, batch=args.batch, minibatch=args.minibatch, epochs=args.epochs,
                    lr=args.lr, std_init=args.std_init, quick=args.quick)
    seeds = list(range(args.eval_seeds[0], args.eval_seeds[0] + args.eval_seeds[1]))
    if args.library == "benchmarl":
        from benchmarks.marl_benchmarl import run
        result = run(args.scenario, algo, overrides, seeds, residual=residual,
                     delays=delays if per_delay else None, **settings)
        libs = ("benchmarl", "torchrl", "tensordict", "torch")
    elif args.library == "torchrl":
        from benchmarks.marl_torchrl import run
        result = run(args.scenario, overrides, seeds, residual=residual, delays=delays, **settings)
        libs = ("torchrl", "tensordict", "torch")
    else:
        from benchmarks.marl_rllib import run
        result = run(args.scenario, overrides, **settings)
        libs = ("ray", "torch", "gymnasium")
    rows = result.pop("rows")
    kind = "" if not per_delay else ("_plain" if residual is None else f"_residual_{residual.base}")
    name = (args.name or f"{args.library}_{algo}_{args.scenario}{kind}".replace("-", "_")) + \
        ("_quick" if args.quick else "")
    args.out.mkdir(parents=True, exist_ok=True)
    baseline = None if args.quick or per_delay else \
        _consensus(args.scenario, seeds or range(10000, 10020))
    what = f"{algo.upper()} residual on {residual.base}" if residual is not None else algo.upper()
    title = f"{args.library} {what} on {args.scenario}, seed {args.seed}"
    write_curves(rows, args.out / name, title, baseline)
    payload = {"command": "python -m benchmarks.marl_runs " + " ".join(sys.argv[1:] if argv is None else argv),
               "library": args.library, "algorithm": algo, "scenario": args.scenario,
               "env_overrides": overrides, "settings": settings, "torch_threads": threads,
               "versions": _versions(libs), "machine": machine_info(),
               "consensus_formation_error_mean": baseline, "summary": _summary(rows), **result,
               "iterations": rows}
    (args.out / f"{name}.json").write_text(json.dumps(payload, indent=1, default=float) + "\n")
    last = rows[-1] if rows else {}
    evaluation = result.get("evaluation", {})
    print(f"{name}: {len(rows)} iterations, {last.get('timesteps', 0):,} timesteps, "
          f"{last.get('wall_time_s', 0.0):.0f} s; summary {payload['summary']}; "
          f"evaluation {evaluation.get('formation_error_mean')}", flush=True)
    for row in evaluation.get("rows", ()):
        print(f"  {row['policy']:<28} {row['delay']:<5} {row['formation_error_mean']:.3f} "
              f"+- {row['formation_error_mean_ci95']:.3f} m, formed {row['formed_count']}/"
              f"{row['episodes']}, collisions {row['collisions_total']:g}", flush=True)
    return payload


def _recipe_interface(scenario: str, base: str | None) -> tuple[Any, dict[str, Any]]:
    """The residual spec (None: plain) and env interface of a torchrl run (or a benchmarl run on
    the recipe interface) on ``scenario``: the SB3 recipe's overrides and residual; a plain run
    gets the plain recipes' ``accel_max``."""
    from baselines.learning.recipes import recipe_for
    from baselines.learning.residual import ResidualSpec

    recipe = recipe_for(scenario)
    interface = dict(recipe.overrides) if recipe else dict(LEARNABLE)
    spec = dict(recipe.residual) if recipe and recipe.residual else None
    if base is not None:
        spec = None if base == "none" else {**(spec or {"scale": 0.08}), "base": base}
    if spec is None:
        interface["accel_max"] = LEARNABLE["accel_max"]
    try:
        return ResidualSpec.from_dict(spec), interface
    except ValueError as e:
        raise SystemExit(f"--residual: {e}") from None


if __name__ == "__main__":
    main()
