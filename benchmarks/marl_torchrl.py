"""TorchRL part of ``benchmarks.marl_runs``: MAPPO with plain TorchRL on ``UUVBatchedEnv``.

Run through ``python -m benchmarks.marl_runs torchrl ...`` (in a venv with the ``torchrl``
extra and the baselines' dependencies). The pattern of TorchRL's multi-agent PPO tutorial:

- one policy shared by every vehicle (a per-vehicle MLP on the vehicle's own scaled observation)
  giving the mean of a Gaussian with a state-independent standard deviation (SB3's
  ``log_std_init``), a ``ProbabilisticActor`` over ``IndependentNormal``; the env clips the
  sampled action to the +-1 box, as SB3 does;
- a centralised critic (``ValueOperator``) on the global state ``"state"`` (B, 9N + 2) with
  one value per vehicle;
- GAE and ``ClipPPOLoss`` with advantages standardised per minibatch, a
  single-process collector (``Collector``; ``SyncDataCollector`` before TorchRL 0.15) over one
  :class:`uuv_env.integrations.batched.UUVBatchedEnv`.

**Residual** (``residual`` a spec of ``baselines/learning/residual.py``): the env runs on
``make_residual_core`` through ``core_factory``, so every 0.1 s control period the scripted base
gives its acceleration and the learned action (held for the decision) adds at most ``scale``
m/s^2 per axis; the last layer of the policy mean starts at zero, so the untrained policy's mean
action is the base exactly. Without a residual the policy acts alone (plain MAPPO).

**Evaluation.** :class:`TorchRLPolicy` turns the trained actor into a
``baselines.scripted.base.BatchPolicy`` (deterministic mean action held for the decision, the
scripted base recomputed every control period, as ``baselines/learning/loaded.py`` does for SB3
residual models), and ``baselines.evaluation.policy_eval.evaluate_policy`` runs it beside the
predictor on the same seeds and delays.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
try:
    from torchrl.collectors import Collector  # TorchRL >= 0.15
except ImportError:  # earlier TorchRL names the single-process collector SyncDataCollector
    from torchrl.collectors import SyncDataCollector as Collector
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from baselines.evaluation.policy_eval import evaluate_policy
from baselines.learning.loaded import DecisionHold, residual_base
from baselines.learning.residual import ResidualSpec, make_residual_core
from baselines.scripted.base import BatchPolicy
from uuv_env.config import EnvConfig
from uuv_env.core import Core
from uuv_env.integrations.arrays import Scaler
from uuv_env.integrations.batched import GROUP, UUVBatchedEnv

__all__ = ["SharedActor", "CentralCritic", "TorchRLPolicy", "make_modules", "actor_net", "run",
           "evaluate", "NUM_CELLS", "EVAL_KEYS"]

#: Hidden layers of policy and critic: the SB3 recipes' [64, 64].
NUM_CELLS = [64, 64]
#: Metrics of the evaluation rows kept in the JSON (keys of ``evaluate_policy`` rows).
EVAL_KEYS = ("formation_error_mean", "formation_error_final", "formed", "collisions")


def _mlp(inputs: int, outputs: int, cells: Sequence[int]) -> nn.Sequential:
    """Tanh MLP (SB3's PPO default activation)."""
    layers: list[nn.Module] = []
    for width in cells:
        layers += [nn.Linear(inputs, width), nn.Tanh()]
        inputs = width
    layers.append(nn.Linear(inputs, outputs))
    return nn.Sequential(*layers)


class SharedActor(nn.Module):
    """Per-vehicle mean action (an MLP shared by all vehicles) and a state-independent std.

    Args:
        obs_dim: D, the observation size of one vehicle.
        cells: hidden layer sizes.
        std_init: initial standard deviation of every action entry.
        zero_mean: zero weights and bias of the last layer (the mean action starts at 0).
    """

    def __init__(self, obs_dim: int, cells: Sequence[int], std_init: float, zero_mean: bool) -> None:
        super().__init__()
        self.mlp = _mlp(obs_dim, 2, cells)
        self.log_std = nn.Parameter(torch.full((2,), math.log(std_init)))
        last = self.mlp[-1]
        with torch.no_grad():
            if zero_mean:
                last.weight.zero_()
            else:  # SB3's small initial actions (orthogonal init, gain 0.01)
                nn.init.orthogonal_(last.weight, gain=0.01)
            last.bias.zero_()

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``obs`` (..., N, D) -> mean and std, each (..., N, 2)."""
        loc = self.mlp(obs)
        return loc, self.log_std.exp().expand_as(loc)


class CentralCritic(nn.Module):
    """One value per vehicle from the global state: (..., 9N + 2) -> (..., N, 1)."""

    def __init__(self, state_dim: int, n: int, cells: Sequence[int]) -> None:
        super().__init__()
        self.mlp = _mlp(state_dim, n, cells)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.mlp(state).unsqueeze(-1)


def actor_net(actor: ProbabilisticActor) -> SharedActor:
    """The :class:`SharedActor` inside an actor of :func:`make_modules`."""
    return actor.module[0].module


def make_modules(env: UUVBatchedEnv, std_init: float, zero_mean: bool,
                 cells: Sequence[int] = NUM_CELLS) -> tuple[ProbabilisticActor, ValueOperator]:
    """The shared stochastic actor and the centralised critic for ``env``."""
    n, d = env.num_vehicles, int(env.core.layout.size)
    net = SharedActor(d, cells, std_init, zero_mean)
    module = TensorDictModule(net, in_keys=[(GROUP, "observation")],
                              out_keys=[(GROUP, "loc"), (GROUP, "scale")])
    actor = ProbabilisticActor(module, in_keys=[(GROUP, "loc"), (GROUP, "scale")], out_keys=[(GROUP, "action")],
                               distribution_class=IndependentNormal, return_log_prob=True,
                               log_prob_key=(GROUP, "action_log_prob"))
    critic = ValueOperator(CentralCritic(9 * n + 2, n, cells), in_keys=["state"],
                           out_keys=[(GROUP, "state_value")])
    return actor, critic


class TorchRLPolicy(BatchPolicy):
    """The trained actor as a BatchPolicy acting every control period (module docstring).

    Every ``decision_steps``-th call of an environment (the first after a reset included) the
    deterministic mean action of the scaled observation is recomputed and then held; with a
    residual the scripted base is recomputed every call and ``clip(base + held * scale /
    accel_max, -1, 1)`` returned, what the residual core feeds the plant.

    Args:
        net: the trained :class:`SharedActor`, or any module mapping the scaled observations
            (B, N, D) to a tuple whose first entry is the deterministic action (B, N, 2).
        trained: the training EnvConfig (its ``decision_steps`` are the hold).
        residual: the residual spec, or None (plain policy).
        label: the name in the evaluation rows.
    """

    def __init__(self, net: SharedActor, trained: EnvConfig, residual: ResidualSpec | None, label: str) -> None:
        super().__init__(trained.num_vehicles)
        self.net, self.residual, self.label = net, residual, label
        self.decision_steps = trained.decision_steps
        self.config = trained.with_overrides(decision_period=None, shaping="none")
        self.base: BatchPolicy | None = None
        self.gain = 0.0
        self.hold = DecisionHold(self.decision_steps)
        self.bind(self.config)

    def bind(self, config: EnvConfig) -> None:
        """Run on ``config``: the observation scaling of its layout, the base tuned to it."""
        if config.decision_steps != 1:
            raise ValueError("TorchRLPolicy holds its action itself: run it on a config without "
                             f"a decision period (got decision_period={config.decision_period!r})")
        self.scaler = Scaler(Core(config, num_envs=1), True)
        if self.residual is not None:
            self.base, self.gain = residual_base(self.residual, config)
        self.config = config

    def reset(self, seed: Any = None, mask: np.ndarray | None = None) -> None:
        if self.base is not None:
            self.base.reset(seed, mask)
        self.hold.reset(mask)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        hold = self.hold
        due = hold.due(*obs.shape[:2])
        if due.any():
            x = torch.as_tensor(self.scaler.observation(obs))
            with torch.no_grad():
                mean = self.net(x)[0].numpy().astype(np.float64)
            hold.held[due] = np.clip(mean, -1.0, 1.0)[due]
        hold.advance()
        if self.base is None:
            return hold.held.copy()
        return np.clip(self.base.act_batch(obs) + self.gain * hold.held, -1.0, 1.0)


def _ended(batch: TensorDictBase, key: str) -> tuple[float, int]:
    """Mean of info ``key`` (team figure) over the episodes that ended in ``batch``, and their count."""
    done = batch.get(("next", "done"))[..., 0]
    value = batch.get(("next", GROUP, "info", key))[..., 0]
    count = int(done.sum())
    return (float(value[done].mean()) if count else math.nan), count


def evaluate(net: SharedActor, trained: EnvConfig, residual: ResidualSpec | None, seeds: Sequence[int],
             delays: Sequence[Any], overrides: dict[str, Any] | None = None,
             algorithm: str = "MAPPO") -> dict[str, Any]:
    """The actor (deterministic) and the predictor on ``seeds`` at each of ``delays``; ``net`` as
    in :class:`TorchRLPolicy`, ``algorithm`` the name of its rows."""
    label = f"{algorithm} residual on {residual.base}" if residual is not None else algorithm
    policy = TorchRLPolicy(net, trained, residual, label)
    rows = evaluate_policy(policy, trained.scenario, seeds=seeds, delays=delays, baselines=("predictor",),
                           overrides=overrides)
    out = []
    for r in rows:
        row = {"policy": r["policy"], "delay": r["comm"], "episodes": r["episodes"],
               "terminated": r["terminated"]}
        for key in EVAL_KEYS:
            row[key], row[f"{key}_ci95"] = r[f"{key}_mean"], r[f"{key}_ci95"]
        row["formed_count"] = int(round(sum(r["per_seed"]["formed"])))
        row["collisions_total"] = float(sum(r["per_seed"]["collisions"]))
        row["per_seed_formation_error_mean"] = r["per_seed"]["formation_error_mean"]
        out.append(row)
    return {"seeds": list(seeds), "deterministic": True, "rows": out}


def run(scenario: str, overrides: dict[str, Any], eval_seeds: Sequence[int], *, seed: int, iterations: int,
        time_limit: float | None, envs: int | None, batch: int | None, minibatch: int | None, epochs: int,
        lr: float, std_init: float, quick: bool, residual: ResidualSpec | None = None,
        delays: Sequence[Any] = ("none", 0.5, 1, 2, 4), gamma: float = 0.99, lmbda: float = 0.95,
        clip: float = 0.2, max_grad_norm: float = 0.5) -> dict[str, Any]:
    """Train MAPPO until ``iterations`` or ``time_limit`` (checked before each update); rows,
    settings, evaluation. ``batch`` and ``minibatch`` count env steps (each of all N vehicles)."""
    torch.manual_seed(seed)
    envs, batch, minibatch = envs or (2 if quick else 8), batch or (20 if quick else 1024), \
        minibatch or (10 if quick else 256)
    factory = None if residual is None else (lambda cfg, b: make_residual_core(cfg, b, residual))
    env = UUVBatchedEnv(scenario, envs, seed=seed, scale_observations=True, core_factory=factory, **overrides)
    if abs(env.config.shaping_gamma - gamma) > 1e-12 and env.config.shaping != "none":
        raise ValueError(f"gamma={gamma} differs from the shaping's shaping_gamma={env.config.shaping_gamma}")
    n = env.num_vehicles
    actor, critic = make_modules(env, std_init, zero_mean=residual is not None)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=clip, entropy_bonus=False, critic_coeff=0.5,
                       loss_critic_type="l2", normalize_advantage=True)
    loss.set_keys(reward=(GROUP, "reward"), action=(GROUP, "action"), value=(GROUP, "state_value"),
                  sample_log_prob=(GROUP, "action_log_prob"), done=(GROUP, "done"),
                  terminated=(GROUP, "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=gamma, lmbda=lmbda)
    optim = torch.optim.Adam(loss.parameters(), lr=lr, eps=1e-5)
    frames = envs * max(1, batch // envs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # the env needs no InitTracker (no RNN)
        collector = Collector(env, actor, frames_per_batch=frames, total_frames=frames * iterations)
    # SB3 standardises the advantages over all (step, vehicle) samples of a minibatch, as this loss does
    warnings.filterwarnings("ignore", message="You requested advantage normalization")
    rows: list[dict[str, float]] = []
    start, env_steps, stopped = time.perf_counter(), 0, "iterations"
    for data in collector:
        env_steps += int(data.numel())
        mean, episodes = _ended(data, "formation_error_mean")
        final, _ = _ended(data, "formation_error")
        rows.append({"iteration": len(rows) + 1, "env_steps": env_steps, "timesteps": env_steps * n,
                     "wall_time_s": round(time.perf_counter() - start, 2), "episodes": episodes,
                     "formation_error_mean": mean, "formation_error": final,
                     "reward_mean": float(data.get(("next", GROUP, "reward")).mean())})
        r = rows[-1]
        print(f"iteration {r['iteration']}: {r['timesteps']:,} timesteps, {r['wall_time_s']:.0f} s, "
              f"{episodes} episodes, episode-mean error {mean:.3f} m, final {final:.3f} m, "
              f"reward {r['reward_mean']:.4f}, std {actor_net(actor).log_std.exp().tolist()}",
              flush=True)
        if time_limit is not None and not quick and r["wall_time_s"] > time_limit:
            stopped = "time_limit"
            break
        shape = data.get(("next", GROUP, "reward")).shape
        for key in ("done", "terminated"):
            data.set(("next", GROUP, key), data.get(("next", key)).unsqueeze(-1).expand(shape))
        with torch.no_grad():
            loss.value_estimator(data, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)
        flat = data.reshape(-1)
        for _ in range(epochs):
            for idx in torch.randperm(flat.shape[0]).split(minibatch):
                parts = loss(flat[idx])
                total = parts["loss_objective"] + parts["loss_critic"]
                optim.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), max_grad_norm)
                optim.step()
        collector.update_policy_weights_()
    collector.shutdown()
    train_wall = time.perf_counter() - start
    out: dict[str, Any] = {
        "rows": rows, "stopped_by": stopped, "train_wall_time_s": round(train_wall, 2),
        "residual": None if residual is None else residual.to_dict(),
        "library_settings": {"envs": envs, "frames_per_batch": frames, "minibatch_frames": minibatch,
                             "epochs": epochs, "lr": lr, "gamma": gamma, "gae_lambda": lmbda,
                             "clip_epsilon": clip, "max_grad_norm": max_grad_norm, "num_cells": NUM_CELLS,
                             "std_init": std_init, "final_std": actor_net(actor).log_std.exp().tolist(),
                             "normalize_advantage": True,
                             "critic": "centralised on state, one value per vehicle",
                             "distribution": "IndependentNormal, clipped to the box by the env"}}
    if eval_seeds:
        t = time.perf_counter()
        short = {"max_cycles": overrides["max_cycles"]} if "max_cycles" in overrides else None
        out["evaluation"] = evaluate(actor_net(actor), env.config, residual, eval_seeds, delays, short)
        out["evaluation"]["wall_time_s"] = round(time.perf_counter() - t, 2)
    return out
