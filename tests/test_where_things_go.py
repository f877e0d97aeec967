"""The "where a new X goes" paragraphs of docs/design.md, each done once: a scenario built from
its predecessor, a reward term, a baseline policy in the registry."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.reward import DEFAULT_TERMS, RewardContext
from uuv_env.scenarios import SCENARIOS, get_scenario, register_scenario


def test_a_new_scenario_is_its_predecessor_replaced_and_registered():
    """Catches the documented recipe for a scenario no longer working."""
    name = "keep-slow-v2"
    if name not in SCENARIOS.list():
        base = get_scenario("keep-v2")
        register_scenario(replace(base, name=name, manoeuvres=replace(base.manoeuvres, speed=(0.8, 1.0)),
                                  description=f"{name}: keep-v2 at 0.8-1.0 m/s. Episode: 120 s."))
    env = make_env(name, max_cycles=20)
    env.reset(seed=0)
    speed = np.hypot(*env.core.references(np.array([60.0])).velocity[0])
    assert 0.8 - 1e-9 <= speed <= 1.2 + 1e-9  # the first 10 s sail at keep-v1's 1.2 m/s


@dataclass(frozen=True)
class _Upright:
    """A reward term: -w * |sway|, to discourage crabbing."""

    name: str = "upright"
    weight: float = 0.1

    def compute(self, context: RewardContext) -> np.ndarray:
        return -self.weight * np.abs(context.kinematics.v)


def test_a_new_reward_term_is_an_object_in_the_core_s_terms():
    """Catches reward terms that cannot be added without editing the core."""
    core = Core(make_config("keep-v2", max_cycles=10), 2, reward_terms=(*DEFAULT_TERMS, _Upright()))
    core.reset([0, 1])
    res = core.step(np.zeros((2, 9, 2)))
    assert "upright" in res.terms and res.terms["upright"].shape == (2, 9)
    np.testing.assert_allclose(res.reward, sum(res.terms.values()))


def test_a_new_baseline_policy_is_one_registry_entry():
    """Catches a policy registry that make_policy does not read."""
    from baselines import make_policy
    from baselines.scripted.base import BatchPolicy
    from baselines.scripted.registry import POLICIES

    class Drift(BatchPolicy):
        def act_batch(self, obs):
            return np.zeros(obs.shape[:-1] + (2,))

    POLICIES.register("drift-test", lambda config, seed, **kw: Drift(config.num_vehicles), replace=True)
    pol = make_policy("drift-test", make_config("keep-v2"))
    assert isinstance(pol, Drift)
