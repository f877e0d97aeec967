"""PettingZoo ParallelEnv adapter: the B = 1 view of the batched core.

Module-level ``parallel_env(**overrides)`` and ``env(**overrides)`` factories follow the
PettingZoo convention (``env`` is the AEC version via ``parallel_to_aec``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from .config import EnvConfig
from .decision import make_core
from .numeric import all_real, describe, is_real_numeric
from .scenarios import DEFAULT_SCENARIO, get_scenario, list_scenarios

__all__ = ["UUVFormationEnv", "make_config", "parallel_env", "env"]


def make_config(scenario: str = DEFAULT_SCENARIO, **overrides: Any) -> EnvConfig:
    """Config of ``scenario`` with its defaults, then ``overrides`` (unknown keys raise)."""
    if not isinstance(scenario, str):
        raise TypeError(f"scenario={scenario!r}: expected a scenario name (str), one of "
                        f"{list_scenarios()}")
    sc = get_scenario(scenario)
    base = EnvConfig(scenario=scenario)
    merged = dict(sc.defaults)
    merged.update(overrides)
    return base.with_overrides(**merged)


class UUVFormationEnv(ParallelEnv):
    """Formation control of N underactuated UUVs that see each other through delayed acoustic links.

    **Description.** Each agent is one 3-DOF underactuated vehicle (surge, sway, yaw; no sway
    actuator; docs/model.md, section 1). The team must hold the target formation of the scenario
    (shape-theory slots moving with a reference path, possibly reassigned by a planner at reset
    and at reform events) while the only information about the other vehicles is what came
    over delayed, lossy acoustic links (docs/model.md, section 2).

    **Agents.** ``uuv_0 ... uuv_{N-1}``, fixed: all end together; none is ever removed early.

    **Observation.** ``Box(low, high, (D,), float32)`` with finite bounds, identical for all
    agents: the own block (14 values), one block per other vehicle (14, or 16 with
    ``obs_slot_offset``) and one per observed obstacle (4), so
    ``D = 14 + (N - 1) * (14 + 2 * obs_slot_offset) + 4 * num_obstacles_obs``. The table of
    every field, with units, is in :mod:`uuv_env.observations`; ``env.layout`` gives the named
    slices (``env.layout.own["slot_error"]``, ``env.layout.neighbours(obs, "age")``).

    Vectors are in the vehicle's body frame by default (``obs_frame="world"`` for world).

    **Action.** ``Box(-1, 1, (2,), float32)``. ``action_mode="thrust"``: surge thrust
    (``+1`` = ``tau_u_max``, ``-1`` = the reverse limit) and yaw torque (``+-tau_r_max``).
    ``action_mode="accel"``: the desired acceleration of the hand point ``L`` ahead of the
    centre, times ``accel_max`` (m/s^2, in the observation frame); the env applies the exact
    feedback linearisation (docs/model.md, section 5) and the actuator limits. Finite values outside
    [-1, 1] are clipped; NaN/inf raise ``ValueError``.

    **Reward.** Sum of named terms, each reported in ``info[agent]["reward_<term>"]`` (and as
    arrays in ``env.last_reward_terms``): ``slot`` (-w_slot x own slot error), ``effort``
    (-w_effort x |action|^2), ``collision`` (-w_collision per new contact), ``formed``
    (+w_formed while the formation is formed); the terms are objects of :mod:`uuv_env.reward`
    that a scenario may replace or extend.

    **Decisions.** With ``decision_period`` longer than ``control_period`` one ``step`` holds the
    actions for ``decision_period / control_period`` control periods, each reward term is their
    sum divided by that number, and ``shaping="predicted_error"`` adds the potential-based term
    ``shaping`` (``uuv_env.decision``, ``docs/environment.md``).

    **Episode end.** Truncation after exactly ``max_cycles`` control periods
    (``TimeLimit.truncated`` is then True in every agent's info); termination of all agents if
    the physics produces a non-finite state (``info[agent]["reason"]`` is then the index of
    ``"non_finite_state"`` or ``"state_out_of_bounds"`` in ``uuv_env.infos.REASONS``).

    **Info.** Per agent the same flat numeric keys at reset and at every step, never NaN
    (:mod:`uuv_env.infos` lists them): the team metrics of :mod:`uuv_env.metrics`
    (``formation_error``, ``min_separation``, ``collisions``, ``formed``, ``reform_time``,
    ``reform_path_length``, ...; the reform figures are -1.0 while not formed), the agent's
    ``slot_error``, ``path_length``, ``group``, its ``reward_<term>`` values,
    ``TimeLimit.truncated``, ``reason``, ``episode_end`` and ``formation_error_free`` (pose-
    and permutation-free, m; computed on the last step, -1.0 before).

    **Arguments.** ``scenario`` (see ``list_scenarios()``) and any :class:`EnvConfig` field.

    **Version history.** v0: initial release (every vehicle observes its slot error). v1
    scenarios: only pinned vehicles observe the reference position; a ``slot_offset``
    neighbour field carries the formation design; velocities are over ground in a current;
    navigation drift and ranging noise; scenario events that switch formations and fire on the
    state (obstacle-v1); ``reassigned`` and ``reform_trigger_time`` infos. v2 scenarios (the
    default, ``make_env()`` builds keep-v2; ``uuv_env/scenarios/information.py``): the plan reaches
    followers only through the leaders' delayed messages (``plan_*`` neighbour fields),
    per-episode manoeuvres, send-time ranging. The v0 and v1 scenarios are unchanged (pinned
    trajectory digests).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "uuv_formation_v0",
                "is_parallelizable": True, "render_fps": 10}

    def __init__(self, scenario: str = DEFAULT_SCENARIO, config: EnvConfig | None = None, **overrides: Any):
        if config is not None and not isinstance(config, EnvConfig):
            raise TypeError(f"config={config!r}: expected an EnvConfig (or None)")
        self.config = config.with_overrides(**overrides) if config is not None \
            else make_config(scenario, **overrides)
        self.core = make_core(self.config, num_envs=1)
        self.render_mode = self.config.render_mode
        n = self.config.num_vehicles
        self.possible_agents = [f"uuv_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.layout = self.core.layout
        self._obs_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        lim = self.config.obs_position_limit
        self.state_space = spaces.Box(-lim, lim, shape=(9 * n + 2,), dtype=np.float32)
        self._renderer = None
        self._trail: list[np.ndarray] = []
        self._needs_reset = True
        #: Reward terms of the last step: name -> (N,) array in agent order ({} after reset).
        self.last_reward_terms: dict[str, np.ndarray] = {}

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    @property
    def num_agents(self) -> int:
        return len(self.agents)

    @property
    def max_num_agents(self) -> int:
        return len(self.possible_agents)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``seed`` reseeds every stream; None continues them. ``options``
        is accepted and ignored (no option keys are defined yet)."""
        obs = self.core.reset(seeds=[seed])
        self.last_reward_terms = {}
        self.agents = list(self.possible_agents)
        self._needs_reset = False
        self._trail = [self.core.positions()[0]]
        return self._obs_dict(obs[0]), self._infos()

    def step(self, actions: dict[str, Any]):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset()")
        a = self._action_array(actions)
        res = self.core.step(a[None])
        agents = self.agents
        terminated, truncated = bool(res.terminated[0]), bool(res.truncated[0])
        obs = self._obs_dict(res.obs[0])
        rewards = {ag: float(res.reward[0, i]) for i, ag in enumerate(agents)}
        terms = {ag: terminated for ag in agents}
        truncs = {ag: truncated for ag in agents}
        done = terminated or truncated
        infos = self._infos(res.terms, truncated, res.reason[0], final=done)
        self.last_reward_terms = {k: v[0].copy() for k, v in res.terms.items()}
        if done:
            self.agents = []
            self._needs_reset = True
        if self.render_mode is not None and self.config.trail_length:
            self._trail.append(self.core.positions()[0])
            del self._trail[:-self.config.trail_length]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def _action_array(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise TypeError(f"actions: expected a dict agent -> array of shape (2,), got "
                            f"{type(actions).__name__}")
        unknown = [k for k in actions if k not in self._index]
        if unknown:
            raise ValueError(f"actions has unknown agent(s) {unknown}; agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions is missing agent(s) {missing}: every live agent must act")
        items = [actions[a] for a in self.possible_agents]
        fast = False
        if all_real(items):
            try:
                out = np.array(items, dtype=np.float64)
                fast = out.shape == (len(self.possible_agents), 2) and bool(np.isfinite(out).all())
            except (TypeError, ValueError):
                pass
        if fast:
            return out
        # Slow path: find the offending agent and say what was expected.
        out = np.zeros((len(self.possible_agents), 2))
        for name, act in actions.items():
            if act is None:
                raise TypeError(f"action of {name}: expected 2 numbers, got None")
            if not is_real_numeric(act):
                raise TypeError(f"action of {name}: expected 2 real numbers (int or float; not bool, "
                                f"complex, str, bytes or datetime), got {describe(act)}: {act!r}")
            try:
                arr = np.asarray(act, dtype=np.float64)
            except (TypeError, ValueError):
                raise TypeError(f"action of {name}: expected 2 numbers, got {act!r}") from None
            if arr.shape != (2,):
                raise ValueError(f"action of {name} has shape {arr.shape}: expected (2,)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"action of {name} = {arr.tolist()}: expected finite values in "
                                 "[-1, 1]; NaN/inf are rejected and nothing entered the state")
            out[self._index[name]] = arr
        return out

    def _obs_dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[i].copy() for i, a in enumerate(self.possible_agents)}

    def _infos(self, terms: dict[str, np.ndarray] | None = None, truncated: bool = False,
               reason: str = "", final: bool = False) -> dict[str, dict[str, Any]]:
        """A fresh, mutable info dict per agent (``Core.episode_info``, the contract of
        :mod:`uuv_env.infos`)."""
        rows = self.core.episode_info(0, final=final, terms=terms, truncated=truncated, reason=reason)
        return dict(zip(self.possible_agents, rows))

    def state(self) -> np.ndarray:
        """Global state for centralised critics (see ``Core.global_state``)."""
        if not self.core.started:
            raise RuntimeError("state() called before reset()")
        return self.core.global_state()[0]

    # ------------------------------------------------------------------ rendering
    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 frame; ``human``: a window, or nothing if headless."""
        if self.render_mode is None or not self.core.started:
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config.render_size, self.config.render_size)
        view = self.core.render_view(0, trails=np.array(self._trail) if self._trail else None)
        if self.render_mode == "rgb_array":
            return self._renderer.rgb(view)
        return self._renderer.human(view)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d


def parallel_env(**overrides: Any) -> UUVFormationEnv:
    """PettingZoo-style factory: the parallel env (``scenario=`` and config fields)."""
    return UUVFormationEnv(**overrides)


def env(**overrides: Any):
    """PettingZoo-style factory: the AEC version of ``parallel_env``."""
    return parallel_to_aec(parallel_env(**overrides))
