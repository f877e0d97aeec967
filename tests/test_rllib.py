"""RLlib multi-agent PPO on uuv_env (uuv_env.integrations.rllib; extra ``rllib``)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("ray.rllib", reason="RLlib is optional: pip install -e '.[rllib]' (Ray pins "
                    "gymnasium 1.2.2, so give it its own venv)")

import numpy as np
import ray

from uuv_env import make_env
from uuv_env.integrations.rllib import (
    SHARED_POLICY,
    env_creator,
    formation_error_of,
    ppo_config,
    set_initial_std,
)


def test_env_creator_builds_the_parallel_env():
    """Catches a creator that ignores its config or hides bad keys until a remote runner."""
    env = env_creator({"scenario": "keep-v0", "num_vehicles": 4, "max_cycles": 3})
    obs, infos = env.reset(seed=0)
    assert sorted(obs) == [f"uuv_{i}" for i in range(4)] and set(infos) == set(obs)
    obs, rew, term, trunc, infos = env.step({a: np.zeros(2, np.float32) for a in obs})
    assert term["__all__"] is False and trunc["__all__"] is False
    with pytest.raises(ValueError, match="no_such_field"):
        env_creator({"scenario": "keep-v0", "no_such_field": 1})
    with pytest.raises(ValueError, match="num_env_runners"):
        ppo_config("keep-v0", num_env_runners=-1)


def test_batched_env_is_one_env_per_seed_and_ends_together():
    """Catches environments of the batched env stepped or seeded unlike the PettingZoo env,
    and an episode end that RLlib would not see."""
    env = env_creator({"scenario": "keep-v0", "num_envs": 2, "max_cycles": 3})
    n = 9
    assert len(env.possible_agents) == 2 * n and env.possible_agents[n] == "uuv_1_0"
    obs, infos = env.reset(seed=7)
    ref = make_env("keep-v0", max_cycles=3)
    ref_obs, _ = ref.reset(seed=8)  # environment 1 gets seed + 1
    np.testing.assert_allclose(obs["uuv_1_4"], ref_obs["uuv_4"], rtol=1e-6)
    rng = np.random.default_rng(0)
    for t in range(3):
        act = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}
        obs, rew, term, trunc, infos = env.step(act)
        _, ref_rew, _, _, ref_infos = ref.step({f"uuv_{i}": act[f"uuv_1_{i}"] for i in range(n)})
        assert rew["uuv_1_2"] == pytest.approx(ref_rew["uuv_2"], rel=1e-6)
        assert infos["uuv_1_2"]["slot_error"] == pytest.approx(ref_infos["uuv_2"]["slot_error"], rel=1e-6)
        assert trunc["__all__"] is (t == 2) and term["__all__"] is False
    assert all(trunc[a] for a in env.possible_agents)


def test_bad_env_options_are_named():
    with pytest.raises(ValueError, match="num_envs=0"):
        env_creator({"num_envs": 0})
    with pytest.raises(ValueError, match="scale_observations=True needs num_envs"):
        env_creator({"scale_observations": True})
    with pytest.raises(ValueError, match="hidden"):
        ppo_config("keep-v0", hidden=[])


def test_every_vehicle_maps_to_the_shared_policy():
    cfg = ppo_config("keep-v0", num_env_runners=0, max_cycles=10)
    assert cfg.policy_mapping_fn("uuv_3", None) == SHARED_POLICY
    assert set(cfg.policies) == {SHARED_POLICY}


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.slow
def test_tiny_ppo_with_two_env_runners(local_ray):
    """Catches a config RLlib cannot train with remote env runners, and the formation error
    not reaching the results."""
    cfg = ppo_config("keep-v0", num_env_runners=2, train_batch_size=200, minibatch_size=100,
                     num_epochs=1, max_cycles=20)
    algo = cfg.build_algo()
    try:
        mean, final = formation_error_of(algo.train())
    finally:
        algo.stop()
    assert mean is not None and final is not None
    assert math.isfinite(mean) and mean > 0.0 and final > 0.0


@pytest.mark.slow
def test_initial_std_reaches_the_sampling_module(local_ray):
    """Catches set_initial_std changing the learner but not the module that samples."""
    cfg = ppo_config("keep-v0", num_env_runners=0, train_batch_size=20, minibatch_size=10, num_epochs=1,
                     free_log_std=True, hidden=[8], num_envs=2, scale_observations=True, max_cycles=10)
    algo = cfg.build_algo()
    try:
        set_initial_std(algo, 0.25)
        log_std = algo.env_runner.module[SHARED_POLICY].pi.log_std.detach().numpy()
        np.testing.assert_allclose(log_std, np.log(0.25), rtol=1e-6)
        mean, _ = formation_error_of(algo.train())
        assert mean is not None and mean > 0.0
    finally:
        algo.stop()
    with pytest.raises(ValueError, match="std=0"):
        set_initial_std(None, 0)
