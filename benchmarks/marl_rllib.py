"""RLlib part of ``benchmarks.marl_runs``: shared-policy PPO, one row per iteration.

Run through ``python -m benchmarks.marl_runs rllib ...`` (in a venv with the ``rllib`` extra).
Sampling happens in the driver (no remote env runners) from one
:class:`uuv_env.integrations.rllib_batched.UUVBatchedMultiAgentEnv` of ``envs`` environments.
"""

from __future__ import annotations

import math
import time
from typing import Any

from uuv_env import make_config
from uuv_env.integrations.rllib import formation_error_of, ppo_config, set_initial_std

__all__ = ["run", "HIDDEN", "LAMBDA"]

#: Hidden layers of policy and value networks: the SB3 recipes' [64, 64].
HIDDEN = [64, 64]
#: GAE lambda of the SB3 recipes (RLlib's default is 1.0).
LAMBDA = 0.95


def _row(result: dict[str, Any], i: int, n: int, envs: int, start: float) -> dict[str, float]:
    runners = result.get("env_runners", {})
    calls = int(runners.get("num_env_steps_sampled_lifetime", 0))
    mean, final = formation_error_of(result)
    ret = runners.get("episode_return_mean")
    length = runners.get("episode_len_mean")
    reward = float(ret) / (float(length) * n * envs) if ret is not None and length else float("nan")
    return {"iteration": i, "env_steps": calls * envs, "timesteps": calls * envs * n,
            "wall_time_s": round(time.perf_counter() - start, 2),
            "episodes": int(runners.get("num_episodes", 0)) * envs,
            "formation_error_mean": float("nan") if mean is None else float(mean),
            "formation_error": float("nan") if final is None else float(final),
            "reward_mean": reward}


def run(scenario: str, overrides: dict[str, Any], *, seed: int, iterations: int, time_limit: float | None,
        envs: int | None, batch: int | None, minibatch: int | None, epochs: int, lr: float,
        std_init: float, quick: bool) -> dict[str, Any]:
    """Train until ``iterations`` or the first iteration that ends after ``time_limit``."""
    import ray

    envs = envs or (2 if quick else 10)
    batch = batch or (20 if quick else 360)  # multi-agent env steps: each steps all environments
    n = make_config(scenario, **overrides).num_vehicles
    minibatch = minibatch or (4 if quick else 72)  # same unit as the batch
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    cfg = ppo_config(scenario, num_env_runners=0, train_batch_size=batch, minibatch_size=minibatch,
                     num_epochs=epochs, lr=lr, lambda_=LAMBDA, hidden=HIDDEN, free_log_std=True, seed=seed,
                     num_envs=envs, scale_observations=True, **overrides)
    algo = cfg.build_algo()
    rows: list[dict[str, float]] = []
    stopped = "iterations"
    start = time.perf_counter()
    try:
        set_initial_std(algo, std_init)
        for i in range(1, iterations + 1):
            result = algo.train()
            row = _row(result, i, n, envs, start)
            learner = result.get("learners", {}).get("shared", {})
            row["module_steps_trained"] = float(learner.get("num_module_steps_trained", float("nan")))
            rows.append(row)
            print(f"iteration {i}: {row['timesteps']:,} timesteps, {row['wall_time_s']:.0f} s, "
                  f"episode-mean error {row['formation_error_mean']:.3f} m, "
                  f"final {row['formation_error']:.3f} m, "
                  f"reward {row['reward_mean']:.4f}", flush=True)
            if not quick and time_limit is not None and row["wall_time_s"] > time_limit:
                stopped = "time_limit"
                break
    finally:
        algo.stop()
        ray.shutdown()
    settings = {"envs": envs, "train_batch_size_env_steps": batch, "minibatch_env_steps": minibatch,
                "epochs": epochs, "lr": lr, "lambda": LAMBDA, "gamma": 0.99, "hidden": HIDDEN,
                "initial_log_std": math.log(std_init), "env_runners": 0}
    return {"rows": rows, "stopped_by": stopped, "library_settings": settings}
