"""BenchMARL part of ``benchmarks.marl_runs``: train MAPPO or IPPO, record, evaluate.

Run through ``python -m benchmarks.marl_runs benchmarl ...`` (in a venv with the ``benchmarl``
extra).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from benchmarl.experiment.callback import Callback
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from benchmarks.marl_runs import ci95
from uuv_env.integrations.batched import GROUP, UUVBatchedEnv
from uuv_env.integrations.benchmarl import episode_end_mean, make_experiment

__all__ = ["IterationLog", "run", "evaluate", "NUM_CELLS"]

#: Hidden layers of policy and critic: the SB3 recipes' [64, 64].
NUM_CELLS = [64, 64]


class _TimeUp(Exception):
    """Raised by :class:`IterationLog` to end the run at the wall-time limit."""


class IterationLog(Callback):
    """One row per collected batch (the policy after the previous iteration's update); raises
    :class:`_TimeUp` at the first batch collected after ``time_limit`` seconds (that row is kept,
    the batch is not trained on)."""

    def __init__(self, num_vehicles: int, time_limit: float | None = None) -> None:
        super().__init__()
        self.rows: list[dict[str, float]] = []
        self.n = num_vehicles
        self.time_limit = time_limit
        self.env_steps = 0
        self.start = time.perf_counter()

    def on_batch_collected(self, batch: TensorDictBase) -> None:
        self.env_steps += int(batch.numel())
        done = batch.get(("next", "done"))
        mean = episode_end_mean(batch, "formation_error_mean")
        final = episode_end_mean(batch, "formation_error")
        row = {"iteration": len(self.rows) + 1, "env_steps": self.env_steps,
               "timesteps": self.env_steps * self.n, "wall_time_s": round(time.perf_counter() - self.start, 2),
               "episodes": int(done.sum()),
               "formation_error_mean": float("nan") if mean is None else mean,
               "formation_error": float("nan") if final is None else final,
               "reward_mean": float(batch.get(("next", GROUP, "reward")).mean())}
        self.rows.append(row)
        print(f"iteration {row['iteration']}: {row['timesteps']:,} timesteps, {row['wall_time_s']:.0f} s, "
              f"{row['episodes']} episodes, episode-mean error {row['formation_error_mean']:.3f} m, "
              f"final {row['formation_error']:.3f} m, reward {row['reward_mean']:.4f}", flush=True)
        if self.time_limit is not None and row["wall_time_s"] > self.time_limit:
            raise _TimeUp


def evaluate(policy: Any, scenario: str, overrides: dict[str, Any], seeds: Sequence[int],
             max_steps: int) -> dict[str, Any]:
    """Deterministic actions of ``policy`` for one episode on each of ``seeds`` (consecutive)."""
    seeds = list(seeds)
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        raise ValueError(f"seeds={seeds}: expected consecutive seeds")
    env = UUVBatchedEnv(scenario, len(seeds), seed=seeds[0], scale_observations=True, **overrides)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(max_steps, policy=policy, break_when_any_done=False)
    last = td[:, -1]
    if not bool(last.get(("next", "done")).all()):
        raise RuntimeError(f"evaluation episodes did not end within {max_steps} steps")
    info = last.get(("next", GROUP, "info"))
    keys = ("formation_error_mean", "formation_error", "collisions")
    per_seed = {k: info.get(k)[:, 0].tolist() for k in keys}
    mean, half = ci95(per_seed["formation_error_mean"])
    return {"seeds": seeds, "deterministic": True, "formation_error_mean": mean, "ci95": half,
            "formation_error_final": float(np.mean(per_seed["formation_error"])),
            "collisions_total": float(np.sum(per_seed["collisions"])), "per_seed": per_seed}


def run(scenario: str, algorithm: str, overrides: dict[str, Any], eval_seeds: Sequence[int], *,
        seed: int, iterations: int, time_limit: float | None, envs: int | None, batch: int | None,
        minibatch: int | None, epochs: int, lr: float, std_init: float, quick: bool) -> dict[str, Any]:
    """Train ``algorithm`` until ``iterations`` or ``time_limit``; rows, settings, evaluation."""
    envs, batch, minibatch = envs or (4 if quick else 20), batch or (80 if quick else 3600), \
        minibatch or (40 if quick else 720)
    probe = UUVBatchedEnv(scenario, 1, **overrides)
    folder = tempfile.mkdtemp(prefix="benchmarl_")  # BenchMARL's experiment folder (no files kept)
    log = IterationLog(probe.num_vehicles, None if quick else time_limit)
    exp = make_experiment(scenario, algorithm, seed=seed, iterations=iterations, frames_per_batch=batch,
                          envs_per_worker=envs, lr=lr, minibatch_size=minibatch, epochs=epochs,
                          std_init=std_init, num_cells=NUM_CELLS, normalize_advantage=True,
                          save_folder=folder, callbacks=[log], **overrides)
    stopped = "iterations"
    try:
        exp.run()
    except _TimeUp:
        stopped = "time_limit"
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    out: dict[str, Any] = {"rows": log.rows, "stopped_by": stopped,
                           "library_settings": {"envs": envs, "frames_per_batch": batch,
                                                "minibatch_frames": minibatch, "epochs": epochs,
                                                "lr": lr, "scale_mapping": f"biased_softplus_{std_init}",
                                                "gamma": exp.config.gamma, "num_cells": NUM_CELLS,
                                                "normalize_advantage": True}}
    if eval_seeds:
        t = time.perf_counter()
        out["evaluation"] = evaluate(exp.policy, scenario, overrides, eval_seeds, exp.max_steps)
        out["evaluation"]["wall_time_s"] = round(time.perf_counter() - t, 2)
    return out
