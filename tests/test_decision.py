"""The decision interface (uuv_env.decision): held actions, summed rewards, shaping."""

from __future__ import annotations

import numpy as np
import pytest

from tests.digests import V0_CASES, V0_INFO_KEYS, rollout_digest
from uuv_env import make_config, make_env
from uuv_env.core import Core
from uuv_env.decision import DecisionCore, make_core, predicted_error_potential


def _actions(rng: np.random.Generator, b: int, n: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(b, n, 2))


def test_one_control_period_is_the_plain_core_and_keeps_the_digest():
    """Catches the wrapper leaking into v0: at k = 1 without shaping the adapters must get
    the plain Core, and an explicit decision_period equal to the control period must give
    the plain keep-v0 trajectory bit for bit (both run here, so the digests are comparable on
    any CPU; tests/test_v0_digests.py pins the plain one)."""
    cfg = make_config("keep-v0", decision_period=0.1)
    assert type(make_core(cfg)) is Core
    assert type(make_core(make_config("keep-v0"))) is Core
    assert type(make_core(make_config("keep-v0", shaping="predicted_error"))) is DecisionCore
    sc, ov = V0_CASES["keep-v0/default"]
    assert rollout_digest(sc, {**ov, "decision_period": 0.1}, steps=200,
                          keys=V0_INFO_KEYS) == rollout_digest(sc, ov, steps=200, keys=V0_INFO_KEYS)


@pytest.mark.parametrize("scenario", ["keep-v0", "keep-v1"])
def test_action_is_held_and_rewards_are_summed_per_decision(scenario, rng):
    """Catches an action not held for k control periods (state differs from k plain steps),
    rewards or terms not summed and divided by k, or observations not taken at the end."""
    k, b = 5, 2
    plain = Core(make_config(scenario), num_envs=b)
    dec = DecisionCore(make_config(scenario, decision_period=0.5), num_envs=b)
    assert dec.decision_steps == k
    o1, o2 = plain.reset(seeds=[3, 4]), dec.reset(seeds=[3, 4])
    np.testing.assert_array_equal(o1, o2)
    for _ in range(3):
        a = _actions(rng, b, plain.n)
        rewards, terms = [], {}
        for _ in range(k):
            res = plain.step(a)
            rewards.append(res.reward)
            for name, v in res.terms.items():
                terms[name] = terms.get(name, 0.0) + v
        got = dec.step(a)
        np.testing.assert_array_equal(dec.state.phys, plain.state.phys)
        np.testing.assert_array_equal(got.obs, res.obs)
        np.testing.assert_allclose(got.reward, np.sum(rewards, axis=0) / k, rtol=1e-12, atol=1e-15)
        assert set(got.terms) == set(terms)
        for name in terms:
            np.testing.assert_allclose(got.terms[name], terms[name] / k, rtol=1e-12, atol=1e-15)
        assert dec.last_decision_length == k
    assert int(dec.state.step[0]) == 3 * k


def test_episode_end_inside_a_decision_ends_it():
    """Catches a decision that steps past the episode end (Core raises) or mislabels it:
    max_cycles = 7 with k = 5 gives a full decision and then one of 2 control steps that is
    truncated, its reward the sum of those 2 steps divided by k."""
    cfg = make_config("keep-v0", max_cycles=7, decision_period=0.5)
    plain, dec = Core(make_config("keep-v0", max_cycles=7)), DecisionCore(cfg)
    plain.reset(seeds=[1])
    dec.reset(seeds=[1])
    a = np.full((1, cfg.num_vehicles, 2), 0.3)
    first = dec.step(a)
    assert not first.truncated[0] and dec.last_decision_length == 5
    rewards = [plain.step(a).reward for _ in range(5)]
    second = dec.step(a)
    rewards_tail = [plain.step(a).reward for _ in range(2)]
    assert second.truncated[0] and dec.last_decision_length == 2
    assert int(dec.state.step[0]) == 7
    np.testing.assert_allclose(second.reward, np.sum(rewards_tail, axis=0) / 5, rtol=1e-12)
    np.testing.assert_allclose(first.reward, np.sum(rewards, axis=0) / 5, rtol=1e-12)


def test_decisions_are_deterministic(rng):
    """Catches hidden state or unseeded randomness in the wrapper (two cores, same seeds and
    actions, must agree bit for bit, shaping included)."""
    cfg = make_config("keep-v1", decision_period=0.3, shaping="predicted_error")
    a_seq = [_actions(rng, 2, cfg.num_vehicles) for _ in range(6)]
    outs = []
    for _ in range(2):
        core = make_core(cfg, num_envs=2)
        core.reset(seeds=[11, 12])
        outs.append([core.step(a) for a in a_seq])
    for r1, r2 in zip(*outs):
        np.testing.assert_array_equal(r1.obs, r2.obs)
        np.testing.assert_array_equal(r1.reward, r2.reward)
        np.testing.assert_array_equal(r1.terms["shaping"], r2.terms["shaping"])


def test_potential_is_the_predicted_true_slot_error():
    """Catches a potential computed from the wrong quantities: Phi must be
    -w |e + H de/dt| of the true slot error and its rate (rebuilt here from the state)."""
    cfg = make_config("keep-v0", shaping="predicted_error", shaping_weight=0.7, shaping_horizon=1.5)
    core = DecisionCore(cfg, num_envs=2)
    core.reset(seeds=[5, 6])
    core.step(np.full((2, cfg.num_vehicles, 2), 0.5))
    x, y, psi, u, v, _ = core.state.phys
    spos, svel, _ = core.scenario.reference(core.time()).slots(core.state.delta)
    vx, vy = u * np.cos(psi) - v * np.sin(psi), u * np.sin(psi) + v * np.cos(psi)
    px = x - spos[..., 0] + 1.5 * (vx - svel[..., 0])
    py = y - spos[..., 1] + 1.5 * (vy - svel[..., 1])
    np.testing.assert_allclose(predicted_error_potential(core, cfg), -0.7 * np.hypot(px, py), rtol=1e-9)


def test_shaping_telescopes_over_an_episode(rng):
    """Catches a shaping term that is not potential-based: over an episode the discounted sum
    of the ``shaping`` term must equal gamma^T Phi(s_T) - Phi(s_0) for every vehicle (with
    a reset in between, so a stale potential from the last episode would show)."""
    gamma = 0.95
    cfg = make_config("keep-v1", max_cycles=40, decision_period=0.5, shaping="predicted_error",
                      shaping_gamma=gamma)
    core = DecisionCore(cfg, num_envs=1)
    for seed in (0, 1):
        core.reset(seeds=[seed])
        phi0 = predicted_error_potential(core, cfg).copy()
        total, t = np.zeros_like(phi0), 0
        while True:
            res = core.step(_actions(rng, 1, cfg.num_vehicles) * 0.5)
            total += gamma ** t * res.terms["shaping"]
            t += 1
            if res.truncated[0] or res.terminated[0]:
                break
        assert t == 8
        phi_t = predicted_error_potential(core, cfg)
        np.testing.assert_allclose(total, gamma ** t * phi_t - phi0, rtol=1e-9, atol=1e-12)
        # the reward is the sum of its terms, shaping included
        np.testing.assert_allclose(res.reward, sum(res.terms.values()), rtol=1e-12, atol=1e-15)


def test_adapters_report_the_shaping_term_and_decision_steps():
    """Catches adapters that bypass the wrapper: the PettingZoo env must end after
    max_cycles / k decisions and report ``shaping`` among the reward terms."""
    env = make_env("keep-v1", max_cycles=20, decision_period=0.5, shaping="predicted_error")
    obs, _ = env.reset(seed=2)
    steps = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: np.zeros(2) for a in env.agents})
        steps += 1
    assert steps == 4
    assert "reward_shaping" in infos["uuv_0"] and "shaping" in env.last_reward_terms
    assert infos["uuv_0"]["time"] == pytest.approx(2.0)


def test_vec_env_steps_decisions():
    """Catches the SB3 adapter stepping control periods instead of decisions."""
    pytest.importorskip("stable_baselines3")
    from uuv_env.vector import UUVVecEnv

    venv = UUVVecEnv("keep-v0", num_envs=2, max_cycles=10, decision_period=0.5,
                     shaping="predicted_error")
    venv.seed(0)
    venv.reset()
    zeros = np.zeros((venv.num_envs, 2), np.float32)
    _, _, dones, _ = venv.step(zeros)
    assert not dones.any() and "shaping" in venv.last_reward_terms
    _, _, dones, infos = venv.step(zeros)
    assert dones.all() and infos[0]["TimeLimit.truncated"] and infos[0]["time"] == pytest.approx(1.0)


@pytest.mark.parametrize("field, value, expected", [
    ("decision_period", 0.15, "whole multiple of control_period"),
    ("decision_period", -0.5, "a value in"),
    ("decision_period", "0.5", "a finite number"),
    ("shaping", "potential", "one of"),
    ("shaping_horizon", -1.0, "a value in"),
    ("shaping_gamma", 1.5, "a value in"),
])
def test_bad_decision_fields_raise(field, value, expected):
    """Catches invalid decision/shaping settings accepted silently."""
    with pytest.raises(ValueError, match=f"EnvConfig.{field}=.*{expected}"):
        make_config("keep-v0", **{field: value})


def test_pettingzoo_api_with_decisions():
    """Catches a decision env that breaks the PettingZoo parallel API contract."""
    from pettingzoo.test import parallel_api_test

    parallel_api_test(make_env("keep-v1", max_cycles=30, decision_period=0.5,
                               shaping="predicted_error"), num_cycles=20)
