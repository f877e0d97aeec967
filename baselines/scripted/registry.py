"""Baselines by name: the policy registry and :func:`make_policy`.

This module sits above ``policies``, ``consensus`` and ``avoidance`` (it imports them; none of
them imports it), which keeps the baselines package free of import circles. A new baseline is
one :meth:`uuv_env.registry.Registry.register` call on :data:`POLICIES` with a factory
``(config, seed, **kwargs) -> BatchPolicy``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from uuv_env.config import EnvConfig
from uuv_env.registry import Registry

from baselines.scripted.avoidance import ObstacleAvoidance
from baselines.scripted.base import BatchPolicy, RandomPolicy

__all__ = ["POLICIES", "POLICY_NAMES", "make_policy", "scripted_policy", "pinning_policy", "predictor_policy"]

def scripted_policy(config, avoidance: ObstacleAvoidance | None = None, **kwargs):
    """The scripted formation policy: tuned consensus (``ConsensusPolicy.tuned``) + avoidance.

    Under the link layer (TDMA, ALOHA, a broadcast ``message_period`` or a modem's time on air)
    whose interval between two messages of a sender (``baselines.scripted.slow_link.schedule_interval``)
    or effective delay (``baselines.scripted.consensus.effective_delay``) exceeds the tuned gains' delay
    margin, the consensus cannot be stable and the policy is
    :class:`baselines.scripted.slow_link.SlowLinkConsensus` (leaders-only pinning with dead reckoning)
    with the same gains, whose default avoidance passes obstacles on the side of the slot
    (``ObstacleAvoidance(side="slot")``; elsewhere on the vehicle's side)."""
    from uuv_env import comms
    from uuv_env.link import active

    from baselines.scripted.consensus import ConsensusPolicy, delay_margin, effective_delay
    from baselines.scripted.slow_link import SlowLinkConsensus, schedule_interval

    if active(config):
        gains = {**ConsensusPolicy.tuned_gains(config), **kwargs}
        n = config.num_vehicles
        margin = delay_margin(comms.static_adjacency(config.topology, n, config.adjacency),
                              comms.pinning_vector(config.pinned_indices, n), gains.get("gamma", 1.0),
                              gains.get("coupling", 1.0), gains.get("pinning_gain", 1.0))
        if max(schedule_interval(config), effective_delay(config)) > margin:
            slot_side = avoidance or ObstacleAvoidance(side="slot")
            return SlowLinkConsensus(config, **{**gains, "avoidance": slot_side})
    avoidance = avoidance or ObstacleAvoidance()
    kwargs.pop("separation_age", None)  # SlowLinkConsensus only
    kwargs.pop("approach_error", None)
    kwargs.pop("approach_error_along", None)
    return ConsensusPolicy.tuned(config, avoidance=avoidance, **kwargs)


def pinning_policy(config, **kwargs):
    """Leaders-only pinning as a baseline in its own right, on any link: the tuned gains of the
    config's information structure (``ConsensusPolicy.TUNED_PINNED`` with pinned reference
    access, else ``TUNED``), no follower-follower coupling, every vehicle tracking its own slot
    error (measured, or estimated from the pinned vehicles' messages), the saturated approach
    and the slot-side obstacle passage of :class:`baselines.scripted.slow_link.SlowLinkConsensus`.
    ``make_policy("pinning")`` and ``baselines.evaluation.evaluate --policies pinning[:PLANNER]`` build it;
    ``kwargs`` override the gains or the ``SlowLinkConsensus`` options.

    On the ordinary 0.1 s broadcast of the v1 scenarios it is a stronger controller than the
    coupled consensus law, because it does not wait for the slow common mode of the leaders to
    spread through the follower-follower links (``benchmarks/results/comparison_v1``)."""
    from baselines.scripted.slow_link import SlowLinkConsensus

    return _leaders_only(SlowLinkConsensus, config, kwargs)


def _leaders_only(cls, config, kwargs):
    """``cls`` (a leaders-only pinning law) with the tuned gains and slot-side avoidance of
    :func:`pinning_policy`, ``kwargs`` on top."""
    from baselines.scripted.consensus import ConsensusPolicy

    return cls(config, **{**ConsensusPolicy.tuned_gains(config), "avoidance": ObstacleAvoidance(side="slot"),
                          **kwargs})


def predictor_policy(config, **kwargs):
    """Predictor-based delay compensation (:class:`baselines.scripted.predictor.PredictorPinning`):
    leaders-only pinning on the present reconstructed from the delayed messages, with the gains
    and options of :func:`pinning_policy`. ``make_policy("predictor")`` builds it."""
    from baselines.scripted.predictor import PredictorPinning

    return _leaders_only(PredictorPinning, config, kwargs)


PolicyFactory = Callable[..., BatchPolicy]

POLICIES: Registry[PolicyFactory] = Registry("policy")
"""Policy name -> factory ``(config, seed, **kwargs) -> BatchPolicy``."""

POLICIES.register("random", lambda config, seed, **kw: RandomPolicy(config.num_vehicles, seed=seed, **kw))
for _name, _variant in (("consensus", "delayed"), ("consensus-delayed", "delayed"),
                        ("consensus-current", "current")):
    POLICIES.register(_name, lambda config, seed, _v=_variant, **kw: scripted_policy(config, variant=_v, **kw))

POLICIES.register("pinning", lambda config, seed, **kw: pinning_policy(config, **kw))
POLICIES.register("predictor", lambda config, seed, **kw: predictor_policy(config, **kw))

#: Names of the built-in baselines accepted by :func:`make_policy`.
POLICY_NAMES: tuple[str, ...] = tuple(POLICIES.list())


def make_policy(name: str, env: Any, seed: int | None = 0, **kwargs: Any) -> BatchPolicy:
    """A baseline by name for ``env`` (a PettingZoo env, a ``Core`` or an ``EnvConfig``).

    - ``"consensus"``: the scripted baseline of the paper, tuned consensus (own state delayed,
      ``baselines.scripted.consensus.ConsensusPolicy.TUNED``) plus ``baselines.scripted.avoidance``;
    - ``"consensus-delayed"`` / ``"consensus-current"``: the same scripted policy with the
      given variant (``"consensus-delayed"`` is ``"consensus"``);
    - ``"random"``: :class:`baselines.scripted.base.RandomPolicy` seeded with ``seed``.

    ``kwargs`` go to ``scripted_policy`` (consensus gains or ``avoidance=``). The result has
    ``reset(seed)`` and ``act(obs)`` in both forms (dict or arrays); the scripted ones work in
    either action mode (``action_mode="accel"`` uses the env's hand-point linearisation). An
    unknown name raises ``ValueError`` listing the registered ones.
    """
    config = env if isinstance(env, EnvConfig) else env.config
    return POLICIES.get(name)(config, seed, **kwargs)
