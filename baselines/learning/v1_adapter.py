"""A v2 model on a v1 scenario: :func:`load_on_v1`, :class:`V1AdaptedPolicy` and
:class:`V1PlanView`.

A v2 model (``EnvConfig.plan_source="messages"``, the ``*-v2`` scenarios) reads 202 values per
vehicle; a v1 scenario gives 154, because each v2 neighbour block also carries the plan its
sender broadcast (``plan_heading`` (2), ``plan_speed``, ``plan_turn_rate``, ``plan_accel``,
``plan_valid``: :data:`uuv_env.observation_fields.PLAN`, :mod:`uuv_env.plan_view`).
:func:`baselines.learning.loaded.load_policy` therefore refuses a v2 model on a v1 config (the
observation size check of ``LoadedPolicy.bind``). This module runs it there anyway, by building
the v2 layout from the v1 observation:

- **Every v1 field is copied** to its place in the v2 layout (own block, the neighbour fields
  before ``plan_*``, obstacles), unchanged: the model sees v1's information.
- **The plan fields** of a neighbour block are what its sender would have broadcast in v2 at
  the held message's send time ``t - age``: for a pinned sender (a leader, which knows the
  reference) the reference's heading (cos, sin; in the body frame relative to the receiver's
  own heading, with ``obs_frame="body"``), speed, turn rate and tangential acceleration there
  and ``plan_valid = 1``; for any other sender (and padding blocks) zeros with
  ``plan_valid = 0``. The numbers come from :func:`uuv_env.plan_view.neighbour_plan`, the
  function the v2 observation builder uses, and are clipped to the v2 layout's bounds, as the
  builder clips them.
- **What is not in the observation**: the time ``t`` (the view counts control periods since
  each environment's reset, the vehicle's own clock) and the reference itself. v1 references
  are fixed per scenario (the same path every episode, no per-seed draw), so the view builds
  the scenario's reference (:func:`uuv_env.manoeuvres.make_references`) and evaluates it at
  ``t - age``; a scenario that draws its plan per episode is refused. The send step is
  ``t / dt - round(age / dt)``; an age at its bound (``obs_age_limit``, 60 s) would place it
  too late, which a link that keeps delivering never reaches.

**The residual's base.** The scripted base (the predictor of the v2 models) is built for the
v1 config and reads the raw v1 observation (``LoadedPolicy.act_batch``); only the learned part
reads the adapted one. With a zero learned action the policy is the predictor's own v1
behaviour on that config, bit for bit (``tests/test_v1_adapter.py``).

**What still differs from v2.** Only the observation's plan fields are added; v1's own
information stays: followers observe their slot's velocity and acceleration *now* and the
design rotated by today's heading (v2: as of the freshest leader message), and ranging gives
``p_j(t - tau) - p_i(t)`` (v2: the geometry at the send time, ``ranging_time="send"``). The
model thus runs on inputs it was not trained on; a score on v1 measures how it transfers, not
what it would learn there.

**The config.** :func:`load_on_v1` runs the model on the v1 scenario's defaults plus every
setting in which the model's own config differs from its v2 scenario's defaults, except the
v2 information fields (``plan_source``, ``ranging_time``): for the shipped residuals
``action_mode="accel"`` and the delay setting (and ``backend="numpy"`` for keep-v2); a residual
has no decision period and no shaping (``LoadedPolicy.config``). ``evaluate_policy`` replaces
the delay setting with each cell's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.env import make_config
from uuv_env.manoeuvres import FixedReferences, make_references
from uuv_env.observations import ObservationLayout
from uuv_env.plan_view import NEIGHBOUR_PLAN_FIELDS, neighbour_plan
from uuv_env.scenarios import get_scenario
from uuv_env.scenarios.information import V1_INFORMATION, V2_INFORMATION

from baselines.learning.loaded import LoadedPolicy, load_policy
from baselines.learning.residual import ResidualSpec
from baselines.scripted.base import SeedLike

__all__ = ["V2_ONLY_FIELDS", "V1PlanView", "V1AdaptedPolicy", "adapt_to_v1", "load_on_v1",
           "v1_config_for", "check_v1_config"]

#: EnvConfig fields of the v2 information structure that v1 does not have.
V2_ONLY_FIELDS: tuple[str, ...] = tuple(k for k, v in V2_INFORMATION.items()
                                        if V1_INFORMATION.get(k, None) != v)
_PLAN_WIDTH = sum(w for _, w in NEIGHBOUR_PLAN_FIELDS)


def check_v1_config(config: EnvConfig) -> None:
    """Raise ``ValueError`` unless ``config`` gives the v1 information structure the view
    needs: the plan of the current time (``plan_source="current"``), the reference withheld
    from followers with the design in the neighbour blocks (:data:`V1_INFORMATION`) and one
    fixed reference for every episode."""
    if config.plan_source != "current":
        raise ValueError(f"{config.scenario}: plan_source={config.plan_source!r}, expected "
                         "'current' (a v1 scenario; a v2 one runs the model with load_policy)")
    for field in ("reference_access", "pinned", "obs_slot_offset"):
        if getattr(config, field) != V1_INFORMATION[field]:
            raise ValueError(f"{config.scenario}: {field}={getattr(config, field)!r}, expected "
                             f"{V1_INFORMATION[field]!r} (the v1 information structure)")
    if get_scenario(config.scenario).manoeuvres is not None:
        raise ValueError(f"{config.scenario}: manoeuvres={get_scenario(config.scenario).manoeuvres!r}, "
                         "expected None (a per-episode plan cannot be derived from the scenario)")


class V1PlanView:
    """The v2 observation (the broadcast plan added) built from a v1 one (module docstring).

    ``view(obs)`` takes the (B, N, D1) observations of ``config`` at the current step of each
    environment and returns (B, N, D2) float32 in the layout ``target``; call it once per
    policy call (it advances each environment's clock by ``config.decision_steps`` control
    periods) and ``reset(mask)`` when episodes restart.
    """

    def __init__(self, config: EnvConfig) -> None:
        check_v1_config(config)
        self.config = config
        self.source = ObservationLayout.for_config(config)
        self.target = dataclasses.replace(self.source, plan=True)
        refs = make_references(get_scenario(config.scenario), config, 1)
        if not isinstance(refs, FixedReferences):  # check_v1_config refused manoeuvres
            raise AssertionError(f"{config.scenario}: expected one fixed reference")
        self.references = refs
        self.period, self.stride = float(config.control_period), int(config.decision_steps)
        leaders = np.zeros(config.num_vehicles, bool)
        leaders[list(config.pinned_indices)] = True
        self.leaders = leaders
        self._src, self._dst = self._copy_columns()
        low, high = self.target.bounds(config.obs_position_limit, config.obs_velocity_limit,
                                       config.obs_age_limit)
        self._plan_at = self.target.neighbour["plan_heading"].start  # within a block
        first = slice(self.target.neighbour_start + self._plan_at,
                      self.target.neighbour_start + self._plan_at + _PLAN_WIDTH)
        self._low, self._high = low[first], high[first]  # every neighbour block has the same
        self.steps: np.ndarray | None = None

    def _copy_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Source and target columns of every v1 entry."""
        src, dst = [], []
        s, t = self.source, self.target
        src += range(s.own_size)
        dst += range(t.own_size)
        for k in range(s.num_neighbours):
            for name, width in s.neighbour_fields:
                a, b = s.neighbour[name].start, t.neighbour[name].start
                src += range(s.neighbour_start + k * s.neighbour_size + a,
                             s.neighbour_start + k * s.neighbour_size + a + width)
                dst += range(t.neighbour_start + k * t.neighbour_size + b,
                             t.neighbour_start + k * t.neighbour_size + b + width)
        src += range(s.obstacle_start, s.size)
        dst += range(t.obstacle_start, t.size)
        return np.asarray(src), np.asarray(dst)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Episodes in ``mask`` (default all) restart: their clock is 0 at the next call."""
        if mask is None or self.steps is None:
            self.steps = None
        else:
            self.steps[np.asarray(mask, bool)] = 0

    def plan_fields(self, obs: np.ndarray, step: np.ndarray) -> np.ndarray:
        """The broadcast plan (B, N, k, 6) of every neighbour block of ``obs`` (B, N, D1) at
        control steps ``step`` (B,), in the observation frame and clipped to the v2 bounds."""
        s = self.source
        age = s.neighbours(obs, "age")[..., 0].astype(np.float64)
        held = np.maximum(step[:, None, None] - np.rint(age / self.period).astype(np.int64), 0)
        lead = self.leaders[s.neighbour_ids(obs)]
        if s.nearest:  # padding blocks stay all zero
            lead = lead & (s.neighbours(obs, "present")[..., 0] > 0.5)
        fields = neighbour_plan(self.references, held, lead, self.period)
        if self.config.obs_frame == "body":
            own = s.own_field(obs, "heading").astype(np.float64)
            turn = (own[..., 0] - 1j * own[..., 1])[..., None]
            hc = (fields[..., 0] + 1j * fields[..., 1]) * turn
            fields[..., 0], fields[..., 1] = hc.real, hc.imag
        return np.clip(fields, self._low, self._high)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.shape[-1] != self.source.size:
            raise ValueError(f"V1PlanView: observations of {obs.shape[-1]} values, expected "
                             f"{self.source.size} ({self.config.scenario})")
        b, n = obs.shape[:2]
        if self.steps is None or self.steps.shape[0] != b:
            self.steps = np.zeros(b, np.int64)
        t = self.target
        out = np.zeros((b, n, t.size), np.float32)
        out[..., self._dst] = obs[..., self._src]
        nb = out[..., t.neighbour_start:t.obstacle_start].reshape(b, n, t.num_neighbours,
                                                                   t.neighbour_size)
        nb[..., self._plan_at:self._plan_at + _PLAN_WIDTH] = self.plan_fields(obs, self.steps)
        self.steps += self.stride
        return out


class V1AdaptedPolicy(LoadedPolicy):
    """A v2 model (:class:`LoadedPolicy`) running on a v1 config through :class:`V1PlanView`:
    the learned part reads the adapted observation, a residual's scripted base the raw v1 one.
    Build it with :func:`load_on_v1` or :func:`adapt_to_v1`; ``config`` is required."""

    def __init__(self, model: Any, vecnormalize: Any, trained_config: EnvConfig,
                 residual: ResidualSpec | None = None, path: Path | None = None,
                 config: EnvConfig | None = None) -> None:
        name = path if path is not None else "model"
        if trained_config.plan_source != "messages":
            raise ValueError(f"{name}: plan_source={trained_config.plan_source!r} in its config, "
                             "expected 'messages' (a v2 model; a v1 model runs with load_policy)")
        if config is None:
            raise ValueError(f"{name}: pass the v1 config= to run on (see v1_config_for)")
        self.view: V1PlanView | None = None
        super().__init__(model, vecnormalize, trained_config, residual, path, config)
        self.label = f"{self.label} on v1"

    def model_layout(self, config: EnvConfig) -> ObservationLayout:
        """The v2 layout of ``config``: its v1 layout with the ``plan_*`` fields."""
        return dataclasses.replace(ObservationLayout.for_config(config), plan=True)

    def bind(self, config: EnvConfig) -> None:
        """Run on the v1 ``config`` (:func:`check_v1_config`; the observation frame must be the
        model's), then as :meth:`LoadedPolicy.bind`; the view is rebuilt for it."""
        check_v1_config(config)
        if config.obs_frame != self.trained_config.obs_frame:
            raise ValueError(f"{config.scenario}: obs_frame={config.obs_frame!r}, expected "
                             f"{self.trained_config.obs_frame!r} (the model's)")
        super().bind(config)
        if self.view is None or self.view.config != config:
            self.view = V1PlanView(config)

    def learned_observation(self, obs: np.ndarray) -> np.ndarray:
        return self.view(obs)

    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        super().reset(seed, mask)
        self.view.reset(mask)


def v1_config_for(model_config: EnvConfig, scenario: str) -> EnvConfig:
    """The config a v2 model runs on in the v1 ``scenario``: the scenario's defaults plus every
    field in which ``model_config`` differs from its own scenario's defaults, except the
    scenario and :data:`V2_ONLY_FIELDS`."""
    own = make_config(model_config.scenario)
    skip = {"scenario", *V2_ONLY_FIELDS}
    carried = {f.name: getattr(model_config, f.name) for f in dataclasses.fields(EnvConfig)
               if f.name not in skip and getattr(model_config, f.name) != getattr(own, f.name)}
    return make_config(scenario, **carried)


def _v1_name(scenario: str) -> str:
    if not scenario.endswith("-v2"):
        raise ValueError(f"scenario={scenario!r}: expected a '*-v2' scenario to take the v1 name "
                         "from; pass scenario=")
    return scenario[:-3] + "-v1"


def adapt_to_v1(policy: LoadedPolicy, scenario: str | None = None,
                config: EnvConfig | None = None) -> V1AdaptedPolicy:
    """``policy`` (a v2 model from ``load_policy``) on a v1 scenario.

    Args:
        policy: the loaded v2 model.
        scenario: the v1 scenario (default: the model's, ``-v2`` -> ``-v1``).
        config: run on this config instead of :func:`v1_config_for` of it.
    """
    if config is None:
        config = v1_config_for(policy.config, scenario or _v1_name(policy.trained_config.scenario))
    return V1AdaptedPolicy(policy.model, policy.vecnormalize, policy.trained_config, policy.residual,
                           policy.path, config)


def load_on_v1(path: str | Path, scenario: str | None = None,
               config: EnvConfig | None = None) -> V1AdaptedPolicy:
    """The v2 model folder at ``path`` (``load_policy``) as a :class:`V1AdaptedPolicy` on
    ``scenario`` (default: the model's scenario with ``-v1`` for ``-v2``), e.g.
    ``evaluate_policy(load_on_v1("models/keep-v2"), "keep-v1", delays=[None, 1.0])``."""
    return adapt_to_v1(load_policy(path), scenario, config)
