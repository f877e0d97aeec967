"""The shipped v2 models scored on v1, beside leaders-only pinning and the predictor.

Usage::

    python -m benchmarks.v2_models_on_v1 [--models keep reform obstacle] [--delays none 0.5 1 2 4]
        [--seeds 20] [--first-seed 1000] [--out benchmarks/results/learning/v2_models_on_v1]

Each model ``models/<name>-v2`` runs on ``<name>-v1`` through the adapter of
``baselines/learning/v1_adapter.py`` (the broadcast plan added to each v1 neighbour block, the
predictor base on the raw v1 observation), with ``evaluate_policy``
(``baselines/evaluation/policy_eval.py``) on the same episodes as

- ``pinning`` and ``predictor``: the scripted laws on the v1 scenario's defaults (thrust
  actions), as in every table of ``docs/results.md``;
- ``predictor, model config``: the predictor on the model's own config (``action_mode="accel"``,
  ``accel_max=1``): the residual's base alone, i.e. the model with a zero learned action.

Each delay is constant, packet loss 0. Writes ``<out>.json`` (per-seed records,
``policy_eval.to_json``) and ``<out>.md`` (mean and Student-t 95 % half-width per cell).
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path
from typing import Any

from baselines.evaluation.policy_eval import evaluate_policy, format_table, to_json
from baselines.evaluation.stats import mean_ci95
from baselines.learning.v1_adapter import load_on_v1
from baselines.scripted.registry import make_policy

__all__ = ["score", "main"]

OUT = Path("benchmarks/results/learning/v2_models_on_v1")


def _delay(text: str) -> Any:
    return None if text == "none" else float(text)


def score(name: str, seeds: list[int], delays: list[Any]) -> tuple[list[dict[str, Any]], float]:
    """Rows of ``models/<name>-v2`` on ``<name>-v1`` and its comparators; and the seconds taken."""
    t0 = time.perf_counter()
    policy = load_on_v1(f"models/{name}-v2")
    scenario = policy.config.scenario
    rows = evaluate_policy(policy, scenario, seeds=seeds, delays=delays,
                           baselines=("pinning", "predictor"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the delay margin the baseline warns
        base = make_policy("predictor", policy.config)
    rows += evaluate_policy(base, scenario, seeds=seeds, delays=delays, baselines=(),
                            label="predictor, model config")
    return rows, time.perf_counter() - t0


def _cell(values: list[float], digits: int) -> str:
    mean, half, _ = mean_ci95(values)
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def summary(rows: list[dict[str, Any]]) -> str:
    """One markdown row per (scenario, delay): the episode-mean formation error of the model,
    pinning and the predictor, the model's paired difference to each over the same seeds, and
    (re-forming scenarios) the reform paths; mean and Student-t 95 % half-width."""
    out = ["| scenario | delay | model error (m) | pinning (m) | predictor (m) | model - pinning, "
           "paired (m) | model - predictor, paired (m) | formed (model / pinning / predictor) | "
           "collisions, all episodes (model / pinning / predictor) | "
           "reform path, world (m): model / pinning / predictor |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    cells: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
    for r in rows:
        if not r.get("error"):
            key = "model" if r["policy"].endswith(" on v1") else r["policy"]
            cells.setdefault((r["scenario"], r["comm"]), {})[key] = r
    for (scenario, comm), c in cells.items():
        m, pin, pre = c["model"]["per_seed"], c["pinning"]["per_seed"], c["predictor"]["per_seed"]
        err = "formation_error_mean"
        diff = [[a - b for a, b in zip(m[err], other[err])] for other in (pin, pre)]
        hits = " / ".join(f"{sum(x['collisions']):.0f}" for x in (m, pin, pre))
        formed = " / ".join(f"{sum(x['formed']):.0f}/{len(x['formed'])}" for x in (m, pin, pre))
        path = " / ".join(_cell(x["reform_path_length"], 1) for x in (m, pin, pre)) \
            if "reform_path_length" in m else ""
        out.append(f"| {scenario} | {comm} | {_cell(m[err], 3)} | {_cell(pin[err], 3)} | "
                   f"{_cell(pre[err], 3)} | {_cell(diff[0], 3)} | {_cell(diff[1], 3)} | {formed} | "
                   f"{hits} | {path} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", default=["keep", "reform", "obstacle"])
    p.add_argument("--delays", nargs="+", default=["none", "0.5", "1", "2", "4"])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    delays = [_delay(d) for d in a.delays]
    rows: list[dict[str, Any]] = []
    text = []
    for name in a.models:
        got, seconds = score(name, seeds, delays)
        rows += got
        got.sort(key=lambda r: r["max_delay_s"])
        text.append(f"## models/{name}-v2 on {name}-v1\n\n{format_table(got)}\n\n"
                    f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]}), {seconds:.0f} s.\n")
        print(text[-1], flush=True)
    to_json(rows, a.out.with_suffix(".json"))
    head = ("# The v2 models on v1\n\nWritten by `python -m benchmarks.v2_models_on_v1` "
            "(`benchmarks/v2_models_on_v1.py`); per-seed records in the `.json` beside it. "
            "Mean and Student-t 95 % half-width over the seeds (`baselines/evaluation/stats.py`).\n\n")
    a.out.with_suffix(".md").write_text(head + "## Summary\n\n" + summary(rows) + "\n"
                                        + "\n".join(text))


if __name__ == "__main__":
    main()
