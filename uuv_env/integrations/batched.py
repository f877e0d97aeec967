"""A batched TorchRL env on the vectorised simulator (extra ``torchrl`` or ``benchmarl``).

``PettingZooWrapper`` (:mod:`uuv_env.integrations.torchrl`) steps one environment at a time
and turns every agent's full info dict into tensors; on keep-v1 with a 0.5 s decision that
gave about 130 decisions per second on one core. :class:`UUVBatchedEnv` steps ``num_envs``
environments at once through :func:`uuv_env.decision.make_core` (the same simulator the SB3
``VecEnv`` uses) and reports a few info keys as arrays, about ten times faster at ten
environments. It is a TorchRL ``EnvBase`` with ``batch_size == (num_envs,)``, the layout
BenchMARL reads from vectorised tasks:

- ``("uuv", "observation")`` (B, N, D) float32, ``("uuv", "action")`` (B, N, 2) in [-1, 1],
  ``("uuv", "reward")`` (B, N, 1);
- ``("uuv", "info", key)`` (B, N) float32 for the keys of :data:`BATCHED_INFO_KEYS` (the same
  meaning as in :mod:`uuv_env.infos`; team figures repeated for every vehicle);
- ``"state"`` (B, 9N + 2), ``env.state()`` of every environment;
- ``"done"``, ``"terminated"``, ``"truncated"`` (B, 1): the vehicles of one environment end
  together.

**The core.** By default the environments run on ``make_core(config, num_envs)``. A caller
may pass ``core_factory(config, num_envs) -> Core`` instead, any :class:`uuv_env.core.Core`
with ``reset(seeds, mask)`` and ``step(actions)`` built from that config, e.g. the residual
core of ``baselines/learning/residual.py`` (``make_residual_core``), whose actions are
corrections added to a scripted baseline's. The env then reports that core's observations,
rewards and infos; ``uuv_env`` itself never imports the code that builds it.

With ``scale_observations`` the observation is divided by
:func:`uuv_env.observations.observation_scales` and the state by the same typical magnitudes,
both clipped to +-10: the treatment of the SB3 recipes (``baselines/learning/sb3_scaling.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..config import EnvConfig
from ..core import Core
from ..decision import make_core
from ..env import make_config
from . import missing_extra, split_env_config
from .arrays import BATCHED_INFO_KEYS, Scaler, batched_infos

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as err:
    raise missing_extra("torchrl", err) from err

__all__ = ["UUVBatchedEnv", "BATCHED_INFO_KEYS", "GROUP", "CoreFactory", "build_core", "batched_infos"]

#: Name of the one agent group (as ``PettingZooWrapper`` names it).
GROUP = "uuv"

#: ``core_factory(config, num_envs)``: the core of ``num_envs`` environments of ``config``.
CoreFactory = Callable[[EnvConfig, int], Core]


def build_core(config: EnvConfig, num_envs: int, core_factory: CoreFactory | None) -> Core:
    """``core_factory(config, num_envs)`` (default :func:`uuv_env.decision.make_core`), checked:
    it must be a ``Core`` of ``num_envs`` environments running on ``config``."""
    if core_factory is None:
        return make_core(config, num_envs=num_envs)
    if not callable(core_factory):
        raise TypeError(f"core_factory={core_factory!r} is not callable; expected "
                        "core_factory(config, num_envs) -> Core")
    core = core_factory(config, num_envs)
    if not isinstance(core, Core):
        raise TypeError(f"core_factory returned {type(core).__name__}; expected a uuv_env.core.Core")
    if core.num_envs != num_envs:
        raise ValueError(f"core_factory returned a core of {core.num_envs} environments; "
                         f"expected num_envs={num_envs}")
    if core.config != config:
        raise ValueError("core_factory returned a core on another EnvConfig than the one it was "
                         "given; build the core from the config argument")
    return core


class UUVBatchedEnv(EnvBase):
    """``num_envs`` environments of ``scenario`` in one TorchRL env (see the module docstring).

    Args:
        scenario: scenario name.
        num_envs: B, environments stepped together (an integer >= 1).
        seed: seed of the first reset (environment b gets ``seed + b``); None: fresh entropy.
        device: torch device of the tensors.
        scale_observations: divide observation and state by their typical magnitudes.
        core_factory: ``core_factory(config, num_envs) -> Core`` builds the simulator (module
            docstring); None: :func:`uuv_env.decision.make_core`.
        **overrides: :class:`uuv_env.EnvConfig` fields.
    """

    def __init__(self, scenario: str = "keep-v1", num_envs: int = 10, *, seed: int | None = None,
                 device: Any = "cpu", scale_observations: bool = False,
                 core_factory: CoreFactory | None = None, **overrides: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid; expected an integer >= 1")
        scenario, fields = split_env_config({"scenario": scenario, **overrides}, scenario)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.config = make_config(scenario, **fields)
        self.core = build_core(self.config, num_envs, core_factory)
        self.num_vehicles = n = self.core.n
        self.group_map = {GROUP: [f"{GROUP}_{i}" for i in range(n)]}
        self.scale_observations = bool(scale_observations)
        self._scaler = Scaler(self.core, self.scale_observations)
        self._pending_seed = seed
        self._make_specs(num_envs, n, int(self.core.layout.size))

    def _make_specs(self, b: int, n: int, d: int) -> None:
        info = Composite({k: Unbounded(shape=(b, n)) for k in BATCHED_INFO_KEYS}, shape=(b, n))
        self.observation_spec = Composite(
            {GROUP: Composite({"observation": Unbounded(shape=(b, n, d)), "info": info}, shape=(b, n)),
             "state": Unbounded(shape=(b, 9 * n + 2))}, shape=(b,))
        self.action_spec = Composite(
            {GROUP: Composite({"action": Bounded(-1.0, 1.0, shape=(b, n, 2))}, shape=(b, n))},
            shape=(b,))
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded(shape=(b, n, 1))}, shape=(b, n))}, shape=(b,))
        self.done_spec = Composite(
            {k: Categorical(2, shape=(b, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")},
            shape=(b,))

    # ------------------------------------------------------------------ helpers
    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.ascontiguousarray(x, np.float32), device=self.device)

    def _observation(self, obs: np.ndarray) -> TensorDictBase:
        """The observation part (obs, infos, state) of a reset or step result."""
        obs = self._scaler.observation(obs)
        state = self._scaler.state(self.core.global_state())
        b, n = self.batch_size[0], self.num_vehicles
        infos = {k: self._tensor(v) for k, v in batched_infos(self.core).items()}
        return TensorDict({GROUP: TensorDict({"observation": self._tensor(obs),
                                              "info": TensorDict(infos, batch_size=(b, n))},
                                             batch_size=(b, n)),
                           "state": self._tensor(state)}, batch_size=(b,), device=self.device)

    # ------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy().astype(bool)
        if self.core.state is None or mask is None:
            mask = np.ones(self.batch_size[0], bool)
        seed, self._pending_seed = self._pending_seed, None
        obs = self.core.reset(seeds=seed, mask=mask)
        out = self._observation(obs)
        done = torch.as_tensor(self.core.state.done.copy(), device=self.device).reshape(-1, 1)
        out.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy().astype(np.float64)
        res = self.core.step(np.clip(action, -1.0, 1.0))
        out = self._observation(res.obs)
        b, n = self.batch_size[0], self.num_vehicles
        out.set((GROUP, "reward"), self._tensor(res.reward).reshape(b, n, 1))
        term = torch.as_tensor(res.terminated.copy(), device=self.device).reshape(-1, 1)
        trunc = torch.as_tensor(res.truncated.copy(), device=self.device).reshape(-1, 1)
        out.update({"done": term | trunc, "terminated": term, "truncated": trunc})
        return out

    def _set_seed(self, seed: int | None) -> None:
        """The next reset uses ``seed`` (environment b: ``seed + b``)."""
        self._pending_seed = None if seed is None else int(seed)
