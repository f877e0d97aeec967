"""The vectorised TorchRL env (uuv_env.integrations.batched; extra ``torchrl``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="TorchRL is optional: pip install -e '.[torchrl]'")

import torch
from torchrl.envs.utils import check_env_specs

from uuv_env import make_env
from uuv_env.integrations.arrays import BATCHED_INFO_KEYS, SCALE_CLIP, Scaler
from uuv_env.integrations.batched import UUVBatchedEnv


def test_batched_env_passes_check_env_specs():
    env = UUVBatchedEnv("keep-v0", 3, seed=0, max_cycles=6)
    check_env_specs(env)
    assert env.batch_size == torch.Size([3]) and list(env.group_map) == ["uuv"]
    assert set(env.observation_spec["uuv", "info"].keys()) == set(BATCHED_INFO_KEYS)


def test_batched_env_matches_one_env_per_seed_and_resets_at_the_end():
    """Catches environments of the batch seeded or stepped unlike the PettingZoo env with the
    same seed, infos lost on the way into tensors, and a missing reset after the time limit."""
    torch.manual_seed(0)
    env = UUVBatchedEnv("keep-v0", 2, seed=40, max_cycles=5)
    td = env.rollout(8, break_when_any_done=False)
    assert td.batch_size == torch.Size([2, 8])
    assert td["next", "done"][0, :, 0].nonzero().flatten().tolist() == [4]
    assert td["next", "uuv", "info", "formation_error"].shape == (2, 8, env.num_vehicles)
    actions = td["uuv", "action"].numpy()
    for b in range(2):
        ref = make_env("keep-v0", max_cycles=5)
        obs, _ = ref.reset(seed=40 + b)
        np.testing.assert_allclose(td["uuv", "observation"][b, 0].numpy(),
                                   np.stack([obs[a] for a in ref.possible_agents]), rtol=1e-6)
        for t in range(5):
            _, rew, _, _, infos = ref.step({a: actions[b, t, i] for i, a in enumerate(ref.possible_agents)})
            for key in BATCHED_INFO_KEYS:
                want = np.array([infos[a][key] for a in ref.possible_agents], np.float32)
                np.testing.assert_allclose(td["next", "uuv", "info", key][b, t].numpy(), want, rtol=1e-5,
                                           atol=1e-6, err_msg=key)
            want = np.array([rew[a] for a in ref.possible_agents], np.float32)
            np.testing.assert_allclose(td["next", "uuv", "reward"][b, t, :, 0].numpy(), want, rtol=1e-5)
    # after the reset at step 5 the time restarts: the error mean is of the new episode only
    assert float(td["next", "uuv", "info", "formation_error_mean"][0, 5, 0]) == pytest.approx(
        float(td["next", "uuv", "info", "formation_error"][0, 5, 0]), rel=1e-5)


def test_scaled_observations_are_the_recipe_scaling():
    raw = UUVBatchedEnv("keep-v1", 2, seed=1).reset()
    scaled_env = UUVBatchedEnv("keep-v1", 2, seed=1, scale_observations=True)
    scaled = scaled_env.reset()
    div = Scaler(scaled_env.core, True).obs_div
    want = np.clip(raw["uuv", "observation"].numpy() / div, -SCALE_CLIP, SCALE_CLIP)
    np.testing.assert_allclose(scaled["uuv", "observation"].numpy(), want, rtol=1e-6)
    assert float(scaled["state"].abs().max()) <= SCALE_CLIP


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="num_envs=0"):
        UUVBatchedEnv("keep-v0", 0)
    with pytest.raises(ValueError, match="no_such_field"):
        UUVBatchedEnv("keep-v0", 2, no_such_field=1)


#: keep-v2 in the residual interface of the SB3 keep-v2 recipe, shortened (8 decisions)
_RESIDUAL_V2 = dict(action_mode="accel", accel_max=1.0, max_cycles=40, delay="constant",
                    delay_range=(0.0, 4.0))
_DECISION = dict(decision_period=0.5, shaping="predicted_error", shaping_horizon=2.0)


def test_zero_residual_on_a_caller_core_is_the_predictor_trajectory():
    """Catches a ``core_factory`` core that the env ignores (it would build ``make_core``), and
    any step of the env that changes the residual core's trajectory: with zero actions the
    residual on the predictor must move every vehicle exactly as the predictor alone."""
    import warnings

    from baselines.learning.residual import ResidualCore, make_residual_core
    from baselines.scripted.base import run_batched
    from baselines.scripted.registry import make_policy
    from uuv_env import make_config

    seeds = [1000, 1001]
    spec = {"base": "predictor", "scale": 0.08}
    env = UUVBatchedEnv("keep-v2", 2, seed=seeds[0], **_RESIDUAL_V2, **_DECISION,
                        core_factory=lambda cfg, b: make_residual_core(cfg, b, spec))
    assert isinstance(env.core, ResidualCore) and env.core.spec.base == "predictor"
    check_env_specs(env)
    plain = make_config("keep-v2", **_RESIDUAL_V2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the delay margin the baseline warns
        ref = run_batched(make_policy("predictor", plain), plain, seeds, record_positions=True)
    env.set_seed(seeds[0])  # check_env_specs used up the first seed
    td = env.reset()
    k = env.core.decision_steps
    for step in range(plain.max_cycles // k):
        td.set(("uuv", "action"), torch.zeros(2, env.num_vehicles, 2))
        td = env.step(td)
        got = env.core.state.phys[:2].transpose(1, 2, 0)
        np.testing.assert_array_equal(got, ref.positions[(step + 1) * k - 1])
        td = td["next"]
    assert bool(td["done"].all())
    np.testing.assert_allclose(td["uuv", "info", "formation_error_mean"][:, 0].numpy(),
                               ref.summary["formation_error_mean"], rtol=1e-6)


def test_core_factory_is_checked():
    """Catches a factory whose core does not fit the env (batch size, config, type) accepted."""
    from uuv_env.decision import make_core

    with pytest.raises(ValueError, match="expected num_envs=2"):
        UUVBatchedEnv("keep-v0", 2, core_factory=lambda cfg, b: make_core(cfg, b + 1))
    with pytest.raises(ValueError, match="another EnvConfig"):
        UUVBatchedEnv("keep-v0", 2, core_factory=lambda cfg, b: make_core(cfg.with_overrides(max_cycles=7), b))
    with pytest.raises(TypeError, match="expected a uuv_env.core.Core"):
        UUVBatchedEnv("keep-v0", 2, core_factory=lambda cfg, b: object())
