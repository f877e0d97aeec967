"""PPO residual on consensus: a learned correction added to the scripted baseline's action.

A *residual* agent acts through a wrapped environment in which every control period the
scripted baseline (``baselines.scripted.registry.make_policy(spec.base)``, by default ``"consensus"``:
tuned consensus + avoidance from the vehicle's own observation) computes its hand-point
acceleration command, and the learner's action ``a`` in ``[-1, 1]^2`` adds
``a * spec.scale`` m/s^2 to it::

    env action = clip(scripted(obs_t) + a * scale / accel_max, -1, 1)       (accel mode)

The learner decides once per decision period (``uuv_env.decision``: ``a`` is held for
``decision_steps`` control periods) while the scripted part is recomputed from the newest
observation at every control period, as the baseline runs on its own. Both parts use only the
vehicle's own observation (the scripted part its history of own observations too), so the
agent stays decentralised; it is labelled "PPO residual on consensus" wherever it appears. The
assigned slot reaches both parts only through the observation (``slot_offset`` and the leaders'
slot errors refer to the slots the planner assigned). This is residual reinforcement learning
in the sense of Johannink et al., "Residual Reinforcement Learning for Robot Control" (ICRA
2019) and Silver et al., "Residual Policy Learning" (2018).

With a zero learned action the wrapped environment is the scripted baseline exactly (same
actions, same trajectories); :func:`zero_action_head` makes a fresh PPO / SAC policy output
zero, so training starts from the baseline.

A run folder of ``baselines.learning.train`` with a residual records it in ``config.json`` under
``"residual"`` (:meth:`ResidualSpec.to_dict`); :func:`residual_of` reads it back and
:func:`make_residual_core` / :class:`ResidualVecEnv` rebuild the wrapped environment for
evaluation and training.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.core import Core, StepResult
from uuv_env.decision import DecisionCore

__all__ = ["ResidualSpec", "ResidualCore", "ResidualVecEnv", "make_residual_core", "residual_of",
           "zero_action_head", "LABEL"]

#: How a residual agent on the default base is named in tables, figures and notes
#: (:attr:`ResidualSpec.label` for any base).
LABEL = "PPO residual on consensus"


@dataclass(frozen=True)
class ResidualSpec:
    """What the learned action is added to.

    Attributes:
        base: a baseline name of ``baselines.scripted.registry.POLICIES`` (default ``"consensus"``).
        scale: hand-point acceleration (m/s^2) of a learned action of magnitude 1 per axis.
    """

    base: str = "consensus"
    scale: float = 0.08

    def __post_init__(self) -> None:
        from baselines.scripted.registry import POLICY_NAMES

        if self.base not in POLICY_NAMES or self.base == "random":
            raise ValueError(f"residual base={self.base!r}: expected a scripted baseline of "
                             f"{[p for p in POLICY_NAMES if p != 'random']}")
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"residual scale={self.scale!r}: expected a finite number > 0 (m/s^2)")

    @property
    def label(self) -> str:
        """How the agent is named in tables and figures, e.g. "PPO residual on predictor"."""
        return f"PPO residual on {self.base}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form (``config.json`` key ``"residual"``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> ResidualSpec | None:
        """Inverse of :meth:`to_dict`; None stays None; unknown keys raise."""
        if data is None:
            return None
        unknown = sorted(set(data) - {"base", "scale"})
        if unknown:
            raise ValueError(f"residual has unknown key(s) {unknown}: expected base, scale")
        return cls(**data)


class _ResidualControl(Core):
    """The control period of a residual core: ``Core.step`` with the scripted action added.

    Sits between :class:`uuv_env.decision.DecisionCore` and :class:`uuv_env.core.Core` in the
    method resolution order of :class:`ResidualCore`, so every control step that
    ``DecisionCore.step`` takes goes through :meth:`step` here.
    """

    def reset(self, seeds=None, mask: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`Core.reset`; the baseline forgets the environments reset."""
        obs = super().reset(seeds=seeds, mask=mask)
        if mask is None or self._obs is None:
            self.base_policy.reset(None)
            self._obs = np.array(obs, np.float64)
        else:
            m = np.asarray(mask, bool)
            self.base_policy.reset(None, mask=m)
            self._obs[m] = obs[m]
        return obs

    def step(self, actions) -> StepResult:
        """One control period: the scripted action on the newest observation plus the residual."""
        base = self.base_policy.act_batch(self._obs)
        self.last_base_action = base
        res = super().step(np.clip(base + self.residual_gain * np.asarray(actions, np.float64), -1.0, 1.0))
        self._obs = np.array(res.obs, np.float64)
        return res


class ResidualCore(DecisionCore, _ResidualControl):
    """A :class:`uuv_env.decision.DecisionCore` whose actions are residuals on a scripted baseline.

    Every control step inside a decision the scripted baseline acts on the newest observation
    and the held residual is added (module docstring). Rewards, shaping, observations and
    metrics are those of the wrapped core.

    Args:
        config: an EnvConfig with ``action_mode="accel"`` (the residual is an acceleration).
        num_envs: batch size B.
        spec: the residual (base policy and scale; default :class:`ResidualSpec`).
        scenario: optional unregistered Scenario, as for ``Core``.
    """

    def __init__(self, config: EnvConfig, num_envs: int = 1, spec: ResidualSpec | None = None,
                 scenario=None) -> None:
        if config.action_mode != "accel":
            raise ValueError(f"action_mode={config.action_mode!r}: a residual policy needs "
                             "action_mode='accel' (the residual is a hand-point acceleration)")
        from baselines.scripted.registry import make_policy

        self.spec = spec or ResidualSpec()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # beyond the delay margin the baseline warns
            self.base_policy = make_policy(self.spec.base, config)
        self.residual_gain = self.spec.scale / config.accel_max
        self._obs: np.ndarray | None = None
        #: the scripted part (B, N, 2) of the last control step's action
        self.last_base_action: np.ndarray | None = None
        super().__init__(config, num_envs=num_envs, scenario=scenario)


def make_residual_core(config: EnvConfig, num_envs: int, spec: ResidualSpec | dict | None) -> ResidualCore:
    """A :class:`ResidualCore` of ``num_envs`` environments (``spec`` a spec or its dict)."""
    if isinstance(spec, dict):
        spec = ResidualSpec.from_dict(spec)
    return ResidualCore(config, num_envs=num_envs, spec=spec)


def residual_of(run: str | Path) -> ResidualSpec | None:
    """The residual recorded in ``run/config.json`` (None: a plain learned policy)."""
    path = Path(run) / "config.json"
    if not path.is_file():
        return None
    return ResidualSpec.from_dict(json.loads(path.read_text()).get("residual"))


def ResidualVecEnv(config: EnvConfig, num_envs: int, spec: ResidualSpec | None):
    """A :class:`uuv_env.vector.UUVVecEnv` whose core is a :class:`ResidualCore` (SB3 slots,
    seeding and auto-reset unchanged); with ``spec`` None the plain ``UUVVecEnv``."""
    from uuv_env.vector import UUVVecEnv

    venv = UUVVecEnv(config=config, num_envs=num_envs)
    if spec is not None:
        venv.core = ResidualCore(venv.config, num_envs=num_envs, spec=spec)
    return venv


def zero_action_head(model: Any) -> None:
    """Make the mean action of a fresh SB3 PPO / SAC policy exactly zero (the last layer of the
    mean head gets zero weights and bias), so that a residual agent starts as its baseline."""
    import torch

    policy = model.policy
    head = getattr(policy, "action_net", None)
    if head is None:  # SAC: the actor's mean layer
        head = policy.actor.mu
    with torch.no_grad():
        head.weight.zero_()
        head.bias.zero_()
