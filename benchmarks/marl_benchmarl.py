"""BenchMARL part of ``benchmarks.marl_runs``: train MAPPO or IPPO, record, evaluate.

Run through ``python -m benchmarks.marl_runs benchmarl ...`` (in a venv with the ``benchmarl``
extra).

With a residual spec the task's environments run on the residual core of
``baselines/learning/residual.py`` (as ``benchmarks/marl_torchrl.py`` does) and the last layer of
the actor's MLP is zeroed once the experiment is built (:func:`zero_actor_output`): the mean
action starts at 0 and BenchMARL's ``biased_softplus_<std_init>`` scale at ``std_init``, so the
untrained agent is the scripted base. With ``delays`` the final policy
(:class:`DeterministicAction` inside ``benchmarks.marl_torchrl.TorchRLPolicy``) is evaluated
beside the predictor at each delay (``benchmarks.marl_torchrl.evaluate``).
"""

from __future__ import annotations

import functools
import shutil
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from benchmarl.experiment.callback import Callback
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MultiAgentMLP

from baselines.learning.residual import ResidualSpec, make_residual_core
from benchmarks.marl_runs import ci95
from benchmarks.marl_torchrl import evaluate as evaluate_per_delay
from uuv_env.integrations.batched import GROUP, UUVBatchedEnv
from uuv_env.integrations.benchmarl import episode_end_mean, make_experiment

__all__ = ["IterationLog", "DeterministicAction", "zero_actor_output", "run", "evaluate", "NUM_CELLS"]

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


def zero_actor_output(exp: Any) -> None:
    """Zero weights and bias of the last linear layer of every group's actor MLP (in place: the
    loss and the optimiser hold the same tensors), so the mean action is 0 and the scale is
    BenchMARL's ``scale_mapping`` of 0 (``biased_softplus_<s>``: s) for every observation."""
    for group, policy in exp.group_policies.items():
        mlps = [m for m in policy.modules() if isinstance(m, MultiAgentMLP)]
        if len(mlps) != 1:
            raise TypeError(f"group {group!r}: expected one MultiAgentMLP in the actor, found {len(mlps)}")
        params = mlps[0].params  # layer index -> weight, bias (stacked over agents if not shared)
        last = max(params.keys(), key=int)
        with torch.no_grad():
            for tensor in params[last].values():
                tensor.zero_()


class DeterministicAction(torch.nn.Module):
    """A BenchMARL policy as the ``net`` of ``benchmarks.marl_torchrl.TorchRLPolicy``: scaled
    observations (B, N, D) -> ``(action,)``, the deterministic action (B, N, 2) of group ``uuv``."""

    def __init__(self, policy: Any) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor]:
        b, n = obs.shape[:2]
        td = TensorDict({GROUP: TensorDict({"observation": obs.float()}, batch_size=[b, n])}, batch_size=[b])
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return (self.policy(td).get((GROUP, "action")),)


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
        minibatch: int | None, epochs: int, lr: float, std_init: float, quick: bool,
        residual: ResidualSpec | None = None, delays: Sequence[Any] | None = None) -> dict[str, Any]:
    """Train ``algorithm`` until ``iterations`` or ``time_limit``; rows, settings, evaluation.

    ``residual``: train a residual on its scripted base, from a zero mean action (module
    docstring); ``delays``: evaluate beside the predictor at each delay (None: the policy alone
    on the training interface, :func:`evaluate`).
    """
    envs, batch, minibatch = envs or (4 if quick else 20), batch or (80 if quick else 3600), \
        minibatch or (40 if quick else 720)
    probe = UUVBatchedEnv(scenario, 1, **overrides)
    # BenchMARL pickles the task: a partial, not a lambda
    factory = None if residual is None else functools.partial(make_residual_core, spec=residual)
    folder = tempfile.mkdtemp(prefix="benchmarl_")  # BenchMARL's experiment folder (no files kept)
    log = IterationLog(probe.num_vehicles, None if quick else time_limit)
    exp = make_experiment(scenario, algorithm, seed=seed, iterations=iterations, frames_per_batch=batch,
                          envs_per_worker=envs, lr=lr, minibatch_size=minibatch, epochs=epochs,
                          std_init=std_init, num_cells=NUM_CELLS, normalize_advantage=True,
                          save_folder=folder, callbacks=[log], core_factory=factory, **overrides)
    if probe.config.shaping != "none" and abs(probe.config.shaping_gamma - exp.config.gamma) > 1e-12:
        raise ValueError(f"BenchMARL's gamma={exp.config.gamma} differs from the shaping's "
                         f"shaping_gamma={probe.config.shaping_gamma}")
    if residual is not None:
        zero_actor_output(exp)
    stopped = "iterations"
    try:
        exp.run()
    except _TimeUp:
        stopped = "time_limit"
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    out: dict[str, Any] = {"rows": log.rows, "stopped_by": stopped,
                           "train_wall_time_s": round(time.perf_counter() - log.start, 2),
                           "residual": None if residual is None else residual.to_dict(),
                           "library_settings": {"envs": envs, "frames_per_batch": batch,
                                                "minibatch_frames": minibatch, "epochs": epochs,
                                                "lr": lr, "scale_mapping": f"biased_softplus_{std_init}",
                                                "gamma": exp.config.gamma, "num_cells": NUM_CELLS,
                                                "normalize_advantage": True}}
    if eval_seeds:
        t = time.perf_counter()
        if delays is None:
            out["evaluation"] = evaluate(exp.policy, scenario, overrides, eval_seeds, exp.max_steps)
        else:
            short = {"max_cycles": overrides["max_cycles"]} if "max_cycles" in overrides else None
            out["evaluation"] = evaluate_per_delay(DeterministicAction(exp.policy), probe.config, residual,
                                                   eval_seeds, delays, short, algorithm.upper())
        out["evaluation"]["wall_time_s"] = round(time.perf_counter() - t, 2)
    return out
