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

from .avoidance import pinning_policy, scripted_policy
from .policies import BatchPolicy, RandomPolicy

__all__ = ["POLICIES", "POLICY_NAMES", "make_policy"]

PolicyFactory = Callable[..., BatchPolicy]

POLICIES: Registry[PolicyFactory] = Registry("policy")
"""Policy name -> factory ``(config, seed, **kwargs) -> BatchPolicy``."""

POLICIES.register("random", lambda config, seed, **kw: RandomPolicy(config.num_vehicles, seed=seed, **kw))
for _name, _variant in (("consensus", "delayed"), ("consensus-delayed", "delayed"),
                        ("consensus-current", "current")):
    POLICIES.register(_name, lambda config, seed, _v=_variant, **kw: scripted_policy(config, variant=_v, **kw))

POLICIES.register("pinning", lambda config, seed, **kw: pinning_policy(config, **kw))

#: Names of the built-in baselines accepted by :func:`make_policy`.
POLICY_NAMES: tuple[str, ...] = tuple(POLICIES.list())


def make_policy(name: str, env: Any, seed: int | None = 0, **kwargs: Any) -> BatchPolicy:
    """A baseline by name for ``env`` (a PettingZoo env, a ``Core`` or an ``EnvConfig``).

    - ``"consensus"``: the scripted baseline of the paper, tuned consensus (own state delayed,
      ``baselines.consensus.ConsensusPolicy.TUNED``) plus ``baselines.avoidance``;
    - ``"consensus-delayed"`` / ``"consensus-current"``: the same scripted policy with the
      given variant (``"consensus-delayed"`` is ``"consensus"``);
    - ``"random"``: :class:`baselines.policies.RandomPolicy` seeded with ``seed``.

    ``kwargs`` go to ``scripted_policy`` (consensus gains or ``avoidance=``). The result has
    ``reset(seed)`` and ``act(obs)`` in both forms (dict or arrays); the scripted ones work in
    either action mode (``action_mode="accel"`` uses the env's hand-point linearisation). An
    unknown name raises ``ValueError`` listing the registered ones.
    """
    config = env if isinstance(env, EnvConfig) else env.config
    return POLICIES.get(name)(config, seed, **kwargs)
