"""Any saved model folder as one policy object: :func:`load_policy`.

``load_policy(path)`` turns a model folder written by ``baselines.learning.train`` (PPO or SAC,
any decision period, a legacy run converted to the folder format, or a residual on a scripted
baseline) into a :class:`LoadedPolicy`: a :class:`baselines.scripted.base.BatchPolicy` with
``reset(seed, mask)``, ``act`` in the dict and array forms and ``act_batch``, and with
``config``, the :class:`uuv_env.config.EnvConfig` it runs on. Nothing else is needed to run
it: ``run_batched(policy, policy.config, seeds)`` and ``UUVFormationEnv(config=policy.config)``
both give the model's behaviour, the residual's base law included.

**Plain models.** ``config`` is the saved training config, decision period included; the
environment holds each action for the decision (``run_batched`` and the PettingZoo env build a
``DecisionCore`` from it), exactly as in training.

**Residual models** (``baselines/learning/residual.py``). The policy itself acts every control
period, so its ``config`` has no decision period (and no reward shaping, whose discount is per
decision). Each call it recomputes the scripted base from the observation; every
``decision_steps``-th call of an environment (the first after a reset included) it recomputes
the learned action and holds it in between; it returns
``clip(base + learned * scale / accel_max, -1, 1)``, what ``ResidualCore`` feeds the plant.
The trajectories equal those of ``ResidualCore`` bit for bit. The one case where they can
differ: an episode that ends *inside* a decision (an early termination) cuts that decision
short for the whole batch in ``ResidualCore``, while this policy keeps each environment's own
decision phase.

**Another config.** The scripted base is tuned to the config it runs on (its delay, its graph).
``run_batched`` tells a policy its config through ``bind`` and this policy rebuilds the base
for it, so ``run_batched(policy, policy.config.with_overrides(delay_time=1.0), seeds)`` is
right; for the PettingZoo env use ``policy = policy.with_overrides(...)`` and build the env from
``policy.config``. A config whose observation size is not the model's is refused (a v2 model on
a v1 scenario: 202 values against 154); ``baselines/learning/v1_adapter.py`` runs a v2 model
on v1 through the hooks :meth:`LoadedPolicy.model_layout` and
:meth:`LoadedPolicy.learned_observation` (the learned part reads an adapted observation, the
scripted base the config's own).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.observations import ObservationLayout

from baselines.scripted.base import BatchPolicy, SeedLike
from baselines.learning.residual import ResidualSpec, residual_of
from baselines.learning.sb3_policy import SB3Policy, load_model

__all__ = ["LoadedPolicy", "load_policy", "DecisionHold", "residual_base"]


def residual_base(residual: ResidualSpec, config: EnvConfig) -> tuple[BatchPolicy, float]:
    """The scripted base of ``residual`` built for ``config`` and the gain that turns the learned
    action into normalised acceleration (``scale / accel_max``)."""
    from baselines.scripted.registry import make_policy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the delay margin the baseline warns
        base = make_policy(residual.base, config)
    return base, residual.scale / config.accel_max


class DecisionHold:
    """The learned action held between decisions, per environment: every ``steps``-th call of an
    environment (the first after its reset included) is a decision.

    ``due(b, n)`` gives the (B,) environments deciding at this call (allocating for a new batch
    size), ``held`` (B, N, 2) is then written for them, and ``advance()`` ends the call."""

    def __init__(self, steps: int) -> None:
        self.steps = int(steps)
        self.calls: np.ndarray | None = None
        self.held: np.ndarray | None = None

    def reset(self, mask: np.ndarray | None = None) -> None:
        """New episodes in ``mask`` (default all): their next call is a decision."""
        if mask is None or self.calls is None:
            self.calls = self.held = None
        else:
            self.calls[np.asarray(mask, bool)] = 0

    def due(self, b: int, n: int) -> np.ndarray:
        if self.calls is None or self.calls.shape[0] != b:
            self.calls, self.held = np.zeros(b, np.int64), np.zeros((b, n, 2))
        return self.calls % self.steps == 0

    def advance(self) -> None:
        self.calls += 1


class LoadedPolicy(BatchPolicy):
    """A trained model (and, for a residual, its scripted base) as a :class:`BatchPolicy`.

    Build it with :func:`load_policy`. Attributes:

    - ``config``: the EnvConfig it runs on (module docstring);
    - ``trained_config``: the config saved with the model (training's decision period);
    - ``residual``: the :class:`ResidualSpec`, or None for a plain model;
    - ``decision_steps``: control periods the policy itself holds a learned action (1 for a
      plain model: there the environment holds it);
    - ``model``, ``vecnormalize``: the SB3 model and its observation normalisation (or None);
    - ``label``: how tables name it, e.g. ``"PPO residual on consensus (obstacle-v1)"``;
    - ``path``: the folder it came from.
    """

    def __init__(self, model: Any, vecnormalize: Any, trained_config: EnvConfig,
                 residual: ResidualSpec | None = None, path: Path | None = None,
                 config: EnvConfig | None = None) -> None:
        super().__init__(trained_config.num_vehicles)
        self.model, self.vecnormalize = model, vecnormalize
        self.trained_config, self.residual = trained_config, residual
        self.path = path
        self.learned = SB3Policy(model, vecnormalize, trained_config.num_vehicles)
        if residual is None:
            self.decision_steps = 1
            default = trained_config
        else:
            self.decision_steps = trained_config.decision_steps
            default = trained_config.with_overrides(decision_period=None, shaping="none")
        name = path.name if path is not None else "model"
        algo = type(model).__name__
        self.label = f"{residual.label} ({name})" if residual is not None else f"{algo} ({name})"
        self.config: EnvConfig = default
        self.base: BatchPolicy | None = None
        self.gain = 0.0
        self.hold = DecisionHold(self.decision_steps)
        self.bind(config if config is not None else default)

    # ------------------------------------------------------------------ configuration
    def bind(self, config: EnvConfig) -> None:
        """Run on ``config`` from now on: checks that the model fits it (observation size;
        a residual needs ``action_mode="accel"`` and no decision period) and rebuilds the
        residual's scripted base for it. ``run_batched`` calls this with its core's config."""
        size = self.model_layout(config).size
        shape = getattr(self.model.observation_space, "shape", None)
        if shape is not None and tuple(shape) != (size,):
            hint = "; a v2 model on a v1 scenario runs with baselines.learning.v1_adapter.load_on_v1" \
                if self.trained_config.plan_source == "messages" != config.plan_source else ""
            raise ValueError(f"{self.label}: the model observes {tuple(shape)} values, the config "
                             f"gives ({size},): run it on policy.config (or overrides of it){hint}")
        if self.residual is not None:
            if config.action_mode != "accel":
                raise ValueError(f"{self.label}: action_mode={config.action_mode!r}; a residual "
                                 "needs action_mode='accel' (the residual is an acceleration)")
            if config.decision_steps != 1:
                raise ValueError(f"{self.label}: decision_period={config.decision_period!r}; a "
                                 "residual policy acts every control period and holds its learned "
                                 "part itself: run it on policy.config (decision_period=None)")
            if self.base is None or config != self.config:
                self.base, self.gain = residual_base(self.residual, config)
        self.config = config

    def model_layout(self, config: EnvConfig) -> ObservationLayout:
        """The layout of the observations the model reads on ``config``: the config's own (an
        adapter such as :class:`baselines.learning.v1_adapter.V1AdaptedPolicy` gives another)."""
        return ObservationLayout.for_config(config)

    def learned_observation(self, obs: np.ndarray) -> np.ndarray:
        """What the model reads of observations ``obs`` (B, N, D) of the bound config: ``obs``
        itself (an adapter builds another layout from it). Called once per ``act_batch``."""
        return obs

    def with_overrides(self, **overrides: Any) -> LoadedPolicy:
        """A copy running on ``config.with_overrides(**overrides)`` (the model is shared)."""
        return type(self)(self.model, self.vecnormalize, self.trained_config, self.residual,
                          self.path, self.config.with_overrides(**overrides))

    # ------------------------------------------------------------------ acting
    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        """New episodes in ``mask`` (default all): the base forgets them and their next call
        starts a new decision."""
        if self.base is not None:
            self.base.reset(seed, mask)
        self.hold.reset(mask)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        seen = self.learned_observation(obs)
        if self.residual is None:
            return self.learned.act_batch(seen)
        b, n = obs.shape[:2]
        hold = self.hold
        due = hold.due(b, n)
        base = self.base.act_batch(obs)  # the scripted base reads the config's own observation
        if due.any():  # the whole batch, as ResidualCore's learner sees it
            hold.held[due] = self.learned.act_batch(seen)[due]
        hold.advance()
        return np.clip(base + self.gain * hold.held, -1.0, 1.0)

    def __repr__(self) -> str:
        return f"LoadedPolicy({self.label!r}, decision_steps={self.decision_steps})"


def load_policy(path: str | Path, config: EnvConfig | None = None, trust: bool = False) -> LoadedPolicy:
    """The model folder at ``path`` as a :class:`LoadedPolicy` (module docstring).

    Args:
        path: a model folder of ``baselines.learning.train`` (or a ``checkpoints/step_K`` of a
            run); a relative path that does not exist here is looked up in the repository
            (``load_policy("models/keep-v1")`` works from any folder). With ``trust``, also a
            legacy run folder or an SB3 ``.zip``.
        config: run on this config instead of the default one (``policy.config``); it must
            give the observations the model was trained on.
        trust: allow pickle-based legacy files (loading one can run arbitrary code).

    Raises:
        ValueError: a ``.zip`` without a ``config.json`` and no ``config`` given, or a config
            the model does not fit.
    """
    from baselines.learning.train import _resolve_path

    resolved = _resolve_path(path)
    model, saved, stats = load_model(resolved, trust)
    if saved is None:
        if config is None:
            raise ValueError(f"{path}: no config.json goes with this model; pass config=")
        saved = config
    folder = resolved.parent if resolved.suffix == ".zip" else resolved
    residual = residual_of(folder)
    if residual is None and folder.parent.name == "checkpoints":  # checkpoints/step_K of a run
        residual = residual_of(folder.parent.parent)
    return LoadedPolicy(model, stats, saved, residual, folder, config)
