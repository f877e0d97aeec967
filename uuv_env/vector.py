"""Stable-Baselines3 ``VecEnv`` adapter: the B x N view of the batched core.

``UUVVecEnv`` steps ``B`` environments of ``N`` vehicles at once through one
:class:`uuv_env.core.Core` and exposes them to SB3 as ``B * N`` *slots* that share one policy
(parameter sharing, as SuperSuit's ``pettingzoo_env_to_vec_env_v1`` does, without the Python
loop over environments and agents). Slot ``k`` is vehicle ``k % N`` of environment ``k // N``.

This is the only module of ``uuv_env`` that imports Stable-Baselines3 (the ``rl`` extra);
``uuv_env.make_vec_env`` imports it lazily, so ``import uuv_env`` works without SB3.

Contract (SB3 ``VecEnv``):

- ``reset()`` -> obs ``(B*N, D)`` float32 (a fresh array every call); ``reset_infos`` holds one
  dict per slot (the PettingZoo reset info of that vehicle).
- ``step(actions (B*N, 2))`` -> ``obs (B*N, D) float32, rewards (B*N,) float32,
  dones (B*N,) bool, infos`` (a list of ``B*N`` fresh, mutable dicts; empty while the episode
  runs). All vehicles of an environment end together. When environment b ends, its N slots
  are reset *in the same step* (``Core.reset`` with a mask): the returned observation is the
  first one of the next episode, and each slot's info holds ``terminal_observation`` (the last
  observation of the finished episode) and the PettingZoo env's info of that vehicle at the
  episode's last step (the flat keys of :mod:`uuv_env.infos`: team metrics, the vehicle's own
  ``slot_error``, ``path_length``, ``group`` and ``reward_<term>``, ``TimeLimit.truncated``
  (True when the episode hit ``max_cycles``, False when it terminated), ``reason`` (0, or the
  termination code), ``episode_end`` and ``formation_error_free``). ``VecMonitor`` adds
  ``episode``.
- The reward terms of the last step are ``last_reward_terms`` (name -> ``(B*N,)`` array).

Seeding (decided to match SB3's ``DummyVecEnv`` and SuperSuit's ``concat_vec_envs_v1``):
``seed(s)`` gives environment ``b`` the seed ``s + b`` (all N slots of an environment share it),
used at the next ``reset()`` only. Environment b then draws exactly what
``make_env(scenario, **overrides).reset(seed=s + b)`` draws (the core keeps independent,
counter-based streams per environment), so the trajectories are identical for identical
actions. ``reset()`` without a pending seed, and every auto-reset, continues each
environment's streams (like ``reset()`` without a seed in PettingZoo). ``seed(None)`` draws a
fresh base seed from OS entropy (never the global numpy RNG). ``PPO(..., seed=s)`` calls
``env.seed(s)`` before its first ``reset()``, which makes training reproducible.

Attributes and methods: the slots share one simulator, so ``get_attr(name)`` returns the
attribute of this object once per requested slot, ``env_method`` calls the method once and
returns its result per requested slot, and ``set_attr`` is allowed for all slots at once only.
``env_is_wrapped`` is False (no Gymnasium wrappers inside).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from .config import EnvConfig
from .core import Core, check_seed  # noqa: F401  (Core: re-exported for callers that type against it)
from .decision import make_core
from .env import make_config

__all__ = ["UUVVecEnv", "make_vec_env"]


class UUVVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` environments x N vehicles = ``num_envs * N`` slots.

    Args:
        scenario: scenario name (see ``uuv_env.list_scenarios()``); ignored if ``config`` is given.
        num_envs: B, the number of simulated environments (SB3's ``num_envs`` is ``B * N``).
        config: a full :class:`EnvConfig` (``overrides`` are applied on top of it).
        **overrides: :class:`EnvConfig` fields, as for ``make_env``.
    """

    def __init__(self, scenario: str = "keep-v1", num_envs: int = 8, config: EnvConfig | None = None,
                 **overrides: Any) -> None:
        self.config = config.with_overrides(**overrides) if config is not None \
            else make_config(scenario, **overrides)
        self.core = make_core(self.config, num_envs=num_envs)
        self.batch_size = self.core.num_envs
        self.num_vehicles = n = self.core.n
        self.layout = self.core.layout
        self.render_mode = self.config.render_mode
        self.slot_env = np.repeat(np.arange(self.batch_size), n)
        self.slot_vehicle = np.tile(np.arange(n), self.batch_size)
        obs_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._env_seeds: list[int | None] | None = None
        self._actions: np.ndarray | None = None
        self._renderer = None
        self.last_reward_terms: dict[str, np.ndarray] = {}
        super().__init__(self.batch_size * n, obs_space, act_space)

    # ------------------------------------------------------------------ seeding
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the next ``reset()``: environment b gets ``seed + b``.

        Returns the seed of every slot (``seed + k // N``), SB3's per-slot convention.
        """
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        check_seed(seed)
        seed = int(seed)
        self._env_seeds = [seed + b for b in range(self.batch_size)]
        self._seeds = [seed + int(b) for b in self.slot_env]
        return self._seeds

    # ------------------------------------------------------------------ reset / step
    def reset(self) -> np.ndarray:
        """Reset every environment (with the seeds of ``seed()`` if pending); obs ``(B*N, D)``."""
        seeds = self._env_seeds
        self._env_seeds = None
        self._reset_seeds()
        self._reset_options()
        obs = self.core.reset(seeds=seeds)
        self.reset_infos = [info for b in range(self.batch_size) for info in self.core.episode_info(b)]
        self.last_reward_terms = {}
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every environment; finished environments are reset in the same step."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async(actions)")
        if not self.core.started:
            raise RuntimeError("step() called before reset()")
        b_all, n = self.batch_size, self.num_vehicles
        actions = np.asarray(self._actions)
        self._actions = None
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions has shape {actions.shape}: expected ({self.num_envs}, 2) "
                             f"({b_all} environments x {n} vehicles, 2 actions each)")
        res = self.core.step(actions.reshape(b_all, n, 2))
        obs = res.obs.reshape(self.num_envs, -1)
        rewards = res.reward.reshape(-1).astype(np.float32)
        self.last_reward_terms = {k: v.reshape(-1) for k, v in res.terms.items()}
        done_env = res.terminated | res.truncated
        dones = np.repeat(done_env, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if res.terminated.any():
            # A blown-up environment keeps its last finite state, which can exceed the float32
            # range; Core's complex64 neighbour arithmetic then yields inf * 0 = NaN in its
            # observation. Never hand NaN to SB3: zero it and clip to the bounds.
            rows = np.repeat(res.terminated, n)
            obs[rows] = np.clip(np.nan_to_num(obs[rows], nan=0.0), self.observation_space.low,
                                self.observation_space.high)
        if done_env.any():
            finished = np.flatnonzero(done_env)
            for b in finished:
                final = self.core.episode_info(int(b), final=True, terms=res.terms,
                                               truncated=bool(res.truncated[b]), reason=res.reason[b])
                for i, info in enumerate(final):
                    k = int(b) * n + i
                    info["terminal_observation"] = obs[k].copy()
                    infos[k] = info
            fresh = self.core.reset(seeds=None, mask=done_env).reshape(self.num_envs, -1)
            obs[dones] = fresh[dones]
            for b in finished:
                for i, info in enumerate(self.core.episode_info(int(b))):
                    self.reset_infos[int(b) * n + i] = info
        return obs, rewards, dones, infos

    def _vehicle_infos(self, b: int, final: bool = False) -> list[dict[str, Any]]:
        """One fresh info dict per vehicle of environment b (``Core.episode_info``, what the
        PettingZoo env reports)."""
        return self.core.episode_info(b, final=final)

    def global_state(self) -> np.ndarray:
        """Centralised-critic state ``(B, 9N + 2)`` float32 (see ``Core.global_state``)."""
        return self.core.global_state()

    # ------------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the shared simulator, once per requested slot."""
        value = getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the shared simulator; only for all slots at once."""
        idx = sorted(set(int(i) for i in self._get_indices(indices)))
        if idx != list(range(self.num_envs)):
            raise ValueError(f"set_attr({attr_name!r}) for slots {idx}: the {self.num_envs} slots "
                             "share one simulator, so attributes can only be set for all of them")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        """Call a method of the shared simulator once; its result is repeated per requested slot."""
        idx = list(self._get_indices(indices))
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No Gymnasium wrapper is inside: False for every requested slot."""
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ rendering
    def render(self, mode: str | None = None) -> np.ndarray | None:
        """Environment 0: an (H, W, 3) uint8 frame in ``rgb_array`` mode; a window in ``human``."""
        mode = mode or self.render_mode
        if self.render_mode is None or mode != self.render_mode:
            warnings.warn(f"render(mode={mode!r}): this env was built with render_mode="
                          f"{self.render_mode!r}; pass render_mode='rgb_array' or 'human' instead")
            return None
        if not self.core.started:
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config.render_size, self.config.render_size)
        view = self.core.render_view(0)
        return self._renderer.rgb(view) if mode == "rgb_array" else self._renderer.human(view)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The frame of environment 0 (one image; the slots share one simulator)."""
        return [self.render("rgb_array")]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def make_vec_env(scenario: str = "keep-v1", num_envs: int = 8, seed: int | None = None,
                 **overrides: Any) -> UUVVecEnv:
    """``UUVVecEnv`` of ``num_envs`` environments of ``scenario`` (``num_envs * N`` SB3 slots).

    ``seed`` (optional) is passed to ``seed()``: environment b starts from ``seed + b`` at the
    first ``reset()``. ``overrides`` are :class:`EnvConfig` fields, as for ``make_env``.
    """
    venv = UUVVecEnv(scenario, num_envs=num_envs, **overrides)
    if seed is not None:
        venv.seed(seed)
    return venv
