"""Several uuv_env environments as one RLlib ``MultiAgentEnv`` (extra ``rllib``).

RLlib's ``ParallelPettingZooEnv`` steps one environment at a time; on keep-v1 with a 0.5 s
decision an env runner then sampled well under 100 decisions per second on a shared core.
:class:`UUVBatchedMultiAgentEnv` steps ``num_envs`` environments together through the
vectorised simulator (:func:`uuv_env.decision.make_core`) and presents their vehicles as one
multi-agent env with agents ``uuv_<b>_<i>`` (environment b, vehicle i); all of them map to the
shared policy. The environments run in lock step, so one RLlib episode is one episode of each
of them; when any environment terminates (a blow-up), that episode ends for all (its vehicles
``terminated``, the others ``truncated``).

Each agent's info holds its environment's :data:`uuv_env.integrations.arrays.BATCHED_INFO_KEYS`;
with ``scale_observations`` the observations are divided by their typical magnitudes and
clipped to +-10 (:class:`uuv_env.integrations.arrays.Scaler`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..decision import make_core
from ..env import make_config
from . import missing_extra
from .arrays import Scaler, batched_infos

try:
    import gymnasium as gym
    from ray.rllib.env.multi_agent_env import MultiAgentEnv
except ImportError as err:
    raise missing_extra("rllib", err) from err

__all__ = ["UUVBatchedMultiAgentEnv"]


class UUVBatchedMultiAgentEnv(MultiAgentEnv):
    """``num_envs`` environments of ``scenario`` as one multi-agent env (module docstring).

    Args:
        scenario: scenario name.
        num_envs: environments stepped together (an integer >= 1).
        scale_observations: observations scaled to O(1) (see the module docstring).
        **fields: :class:`uuv_env.EnvConfig` fields.
    """

    def __init__(self, scenario: str = "keep-v1", num_envs: int = 8, scale_observations: bool = False,
                 **fields: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid; expected an integer >= 1")
        super().__init__()
        self.config = make_config(scenario, **fields)
        self.core = make_core(self.config, num_envs=num_envs)
        self.num_envs, self.num_vehicles = num_envs, self.core.n
        self.scaler = Scaler(self.core, scale_observations)
        low, high = self.scaler.bounds()
        self.possible_agents = [f"uuv_{b}_{i}" for b in range(num_envs) for i in range(self.core.n)]
        self.agents = list(self.possible_agents)
        obs_space = gym.spaces.Box(low, high, dtype=np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}

    def _split(self, obs: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, dict[str, float]]]:
        flat = self.scaler.observation(obs).reshape(len(self.possible_agents), -1)
        infos = {k: v.reshape(-1) for k, v in batched_infos(self.core).items()}
        return ({a: flat[k] for k, a in enumerate(self.possible_agents)},
                {a: {key: float(v[k]) for key, v in infos.items()} for k, a in enumerate(self.possible_agents)})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every environment (environment b gets ``seed + b``); ``(obs, infos)``."""
        self.agents = list(self.possible_agents)
        return self._split(self.core.reset(seeds=seed))

    def step(self, action_dict: dict[str, Any]):
        """One decision of every environment; RLlib's five dicts (with ``"__all__"``)."""
        actions = np.zeros((len(self.possible_agents), 2))
        for k, a in enumerate(self.possible_agents):
            if a not in action_dict:
                raise KeyError(f"action_dict has no action for agent {a!r}")
            actions[k] = np.clip(np.asarray(action_dict[a], np.float64), -1.0, 1.0)
        res = self.core.step(actions.reshape(self.num_envs, self.num_vehicles, 2))
        obs, infos = self._split(res.obs)
        rewards = {a: float(r) for a, r in zip(self.possible_agents, res.reward.reshape(-1))}
        end = bool(res.terminated.any() or res.truncated.any())
        term_env = np.repeat(res.terminated, self.num_vehicles)
        terminateds = {a: bool(t) for a, t in zip(self.possible_agents, term_env)}
        truncateds = {a: end and not bool(t) for a, t in zip(self.possible_agents, term_env)}
        terminateds["__all__"] = bool(res.terminated.all())
        truncateds["__all__"] = end and not terminateds["__all__"]
        if end:
            self.agents = []
        return obs, rewards, terminateds, truncateds, infos
