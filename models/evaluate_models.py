"""Evaluate the shipped models against the scripted consensus controller on identical episodes.

Usage: ``python -m models.evaluate_models [--seeds 20] [--first-seed 10000] [models/keep-v0 ...]``

For each model directory: the episode is the model's saved config with ``max_cycles`` of the
*scenario* (the full episode, even if training used shorter ones) and its own comm setting;
the learned policy (deterministic, VecNormalize observation statistics) and the tuned consensus
controller with avoidance (``baselines.scripted.registry.scripted_policy``) run on the same seeds
through ``baselines.scripted.base.run_batched``: ``consensus`` on the scenario's own default config
with the model's communication setting (the comparator; the same physics, delay and episodes),
``consensus_same_config`` on the model's config (its action parametrisation, e.g.
``accel_max``), for reference. A residual model ("PPO residual on consensus",
``baselines/learning/residual.py``) runs with its scripted baseline underneath. Prints the episode-mean
and final formation error (mean and 95 % CI over seeds), collisions and minimum separation.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from baselines.scripted.base import BatchPolicy, run_batched
from baselines.learning.train import load_trained
from uuv_env import make_config


#: EnvConfig fields of the communication setting: the comparator runs with the model's own
#: (a model trained at a long delay is compared with consensus at that delay).
COMM_KEYS = ("delay", "delay_time", "delay_jitter", "packet_loss")


class SB3Policy(BatchPolicy):
    """A model trained by baselines.learning.train as a BatchPolicy (shared policy over vehicles)."""

    def __init__(self, model, stats, num_vehicles: int) -> None:
        super().__init__(num_vehicles)
        self.model, self.stats = model, stats

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        b, n, d = obs.shape
        flat = obs.reshape(b * n, d).astype(np.float32)
        if self.stats is not None:
            flat = self.stats.normalize_obs(flat)
        act, _ = self.model.predict(flat, deterministic=True)
        return np.asarray(act, dtype=np.float64).reshape(b, n, 2)


def _ci(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, float)
    return float(x.mean()), float(1.96 * x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def evaluate(path: str, seeds: list[int], overrides: dict | None = None) -> dict:
    from baselines.learning.residual import LABEL, make_residual_core, residual_of
    from baselines.learning.train import _resolve_path

    model, config, stats = load_trained(path)  # no pickle: JSON + safetensors, manifest checked
    residual = residual_of(_resolve_path(path))
    scenario = config.scenario
    full = make_config(scenario).max_cycles
    config = config.with_overrides(max_cycles=full, **(overrides or {}))
    rows = {}
    from baselines.scripted.registry import scripted_policy
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the scenario's own config (thrust actions) with the model's communication setting
        default = make_config(scenario, **{k: getattr(config, k) for k in COMM_KEYS})
        learned_env = config if residual is None else make_residual_core(config, len(seeds), residual)
        policies = {"learned": (SB3Policy(model, stats, config.num_vehicles), learned_env),
                    "consensus": (scripted_policy(default), default),
                    "consensus_same_config": (scripted_policy(config), config)}
    for name, (pol, cfg) in policies.items():
        run = run_batched(pol, cfg, seeds)
        s = run.summary
        rows[name] = {
            "formation_error_mean": _ci(s["formation_error_mean"]),
            "formation_error_final": _ci(s["formation_error"]),
            "collisions": _ci(s["collisions"]),
            "min_separation": _ci(s["min_separation_episode"]),
            "terminated": int(run.terminated.sum()),
        }
    rows["ratio_mean_error"] = rows["learned"]["formation_error_mean"][0] / \
        rows["consensus"]["formation_error_mean"][0]
    extra = {} if residual is None else {"learned_label": LABEL, "residual": residual.to_dict()}
    return {"model": path, "scenario": scenario, **extra, "seeds": [seeds[0], seeds[-1]],
            "max_cycles": full, "delay": config.delay, "delay_time": config.delay_time, **rows}


def main(argv=None) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("models", nargs="*", default=["models/keep-v0", "models/reform-v0", "models/obstacle-v1",
                                                 "models/keep-v1-long-delay"])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=10_000)
    p.add_argument("--json", default=None, help="write the results here")
    a = p.parse_args(argv)
    import torch
    torch.set_num_threads(1)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    out = []
    for path in a.models:
        r = evaluate(path, seeds)
        out.append(r)
        print(f"{path} ({r['scenario']}, {len(seeds)} seeds {seeds[0]}..{seeds[-1]}, "
              f"{r['max_cycles']} steps, delay {r['delay']} {r['delay_time']} s)")
        for name in ("learned", "consensus", "consensus_same_config"):
            v = r[name]
            print(f"  {name:21s} error mean {v['formation_error_mean'][0]:.3f}"
                  f" +- {v['formation_error_mean'][1]:.3f}"
                  f"  final {v['formation_error_final'][0]:.3f} +- {v['formation_error_final'][1]:.3f}"
                  f"  collisions {v['collisions'][0]:.2f}  min sep {v['min_separation'][0]:.2f}"
                  f"  terminated {v['terminated']}")
        print(f"  learned / consensus (episode-mean error): {r['ratio_mean_error']:.2f}")
        sys.stdout.flush()
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
