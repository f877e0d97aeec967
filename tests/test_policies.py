"""The Policy protocol, the random policy, observation decoding and the batched runner."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.scripted.consensus import ConsensusPolicy
from baselines.scripted.base import (BatchPolicy, Policy, RandomPolicy, agent_name, decode_world,
                                run_batched, to_obs_frame)
from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.env import make_config


def test_policies_satisfy_the_protocol():
    """Catches a baseline missing reset/act (the SB3-backed policy will rely on the protocol)."""
    cfg = make_config("keep-v0")
    for pol in (RandomPolicy(9, seed=0), ConsensusPolicy.tuned(cfg)):
        assert isinstance(pol, Policy)


def test_random_policy_is_seeded_and_in_bounds():
    """Catches use of the global RNG or unseeded draws: the same seed gives the same actions,
    another seed other actions; actions lie in the action space in both forms."""
    obs = np.zeros((3, 4, 10))
    a, b, c = RandomPolicy(4, seed=1), RandomPolicy(4, seed=1), RandomPolicy(4, seed=2)
    x, y, z = a.act(obs), b.act(obs), c.act(obs)
    assert x.shape == (3, 4, 2) and np.all(np.abs(x) <= 1.0)
    assert np.array_equal(x, y) and not np.array_equal(x, z)
    a.reset(7)
    b.reset([7, None])
    assert np.array_equal(a.act(obs), b.act(obs))
    env = make_env("keep-v0", max_cycles=5)
    obs_d, _ = env.reset(seed=0)
    acts = RandomPolicy(9, seed=0).act(obs_d)
    assert list(acts) == env.possible_agents
    assert all(env.action_space(k).contains(v) for k, v in acts.items())


def test_batch_policy_rejects_incomplete_or_misshaped_input():
    """Catches silent truncation: a dict missing an agent or an array of the wrong shape must
    raise ValueError; an empty dict (episode over) gives an empty dict."""
    pol = RandomPolicy(3, seed=0)
    with pytest.raises(ValueError, match="lack"):
        pol.act({agent_name(0): np.zeros(5), agent_name(1): np.zeros(5)})
    with pytest.raises(ValueError, match="shape"):
        pol.act(np.zeros((2, 4, 5)))
    assert pol.act({}) == {}
    assert pol.act(np.zeros((3, 5))).shape == (3, 2)


def test_decode_world_is_frame_independent():
    """Catches a wrong rotation (sign or transpose) between body and world frames: the same
    episode observed in either frame must decode to the same world quantities."""
    decoded = {}
    for frame in ("body", "world"):
        cfg = make_config("obstacle-v0", obs_frame=frame)
        core = Core(cfg, 2)
        obs = core.reset([1, 2])
        for _ in range(5):
            obs = core.step(np.full((2, 9, 2), 0.3)).obs
        decoded[frame] = decode_world(obs, core.layout, frame)
    for name in ("velocity", "error", "error_rate", "slot_velocity", "slot_acceleration",
                 "nb_position", "nb_velocity", "nb_error", "nb_error_rate", "ob_position"):
        assert np.allclose(getattr(decoded["body"], name), getattr(decoded["world"], name),
                           atol=2e-4), name


def test_decode_world_matches_the_true_state_without_delay():
    """Catches mis-decoded fields (wrong slice or sign): with no delay the decoded own error,
    world velocity and neighbour relative positions equal the simulator's true values."""
    cfg = make_config("keep-v0", delay="none")
    core = Core(cfg, 1)
    obs = core.reset([3])
    for _ in range(20):
        obs = core.step(np.full((1, 9, 2), [0.7, 0.1])).obs
    w = decode_world(obs, core.layout, cfg.obs_frame)
    x, y, psi, u, v, _ = core.state.phys[:, 0]
    p = np.stack([x, y], -1)
    assert np.allclose(w.error[0], p - core.slots_world()[0], atol=1e-4)
    vel = np.stack([u * np.cos(psi) - v * np.sin(psi), u * np.sin(psi) + v * np.cos(psi)], -1)
    assert np.allclose(w.velocity[0], vel, atol=1e-5)
    others = core.layout.neighbour_index(9)
    assert np.allclose(w.nb_position[0], p[others] - p[:, None, :], atol=1e-3)
    back = to_obs_frame(w.error, w.heading, "body")
    assert np.allclose(back, core.layout.own_field(obs, "slot_error"), atol=1e-4)


def test_run_batched_equals_separate_runs():
    """Catches cross-talk inside a batch (shared history, mixed seeds): a batch of seeds gives
    the same per-episode metrics as running each seed alone."""
    cfg = make_config("keep-v0", max_cycles=150)
    batch = run_batched(ConsensusPolicy.tuned(cfg), cfg, [3, 7])
    for i, seed in enumerate((3, 7)):
        one = run_batched(ConsensusPolicy.tuned(cfg), cfg, [seed])
        assert np.allclose(batch.formation_error[:, i], one.formation_error[:, 0], atol=1e-9)
        assert batch.summary["path_length_total"][i] == pytest.approx(
            one.summary["path_length_total"][0], rel=1e-9)
    assert batch.steps == 150 and batch.episodes_per_second > 0


def test_batch_policy_subclass_gets_both_forms():
    """Catches a BatchPolicy adapter that transposes agents: a policy returning each vehicle's
    index gets it back under the right agent name."""

    class Index(BatchPolicy):
        def act_batch(self, obs):
            return np.broadcast_to(np.arange(obs.shape[1])[None, :, None], obs.shape[:2] + (2,))

    acts = Index(4).act({agent_name(i): np.zeros(3) for i in (2, 0, 3, 1)})
    assert all(acts[agent_name(i)][0] == i for i in range(4))


def test_make_policy_builds_every_named_baseline_for_the_pettingzoo_env():
    """Catches a broken `uuv-env demo` entry point: make_policy(name, env) must return a
    Policy for every name that acts dict -> dict in the env's action space (accel mode, as the
    CLI sets it), the scripted ones with the avoidance and the named variant; an unknown name
    is a ValueError."""
    from baselines.scripted.registry import POLICY_NAMES, make_policy

    env = make_env("obstacle-v0", action_mode="accel", max_cycles=5)
    for name in POLICY_NAMES:
        pol = make_policy(name, env)
        assert isinstance(pol, Policy)
        pol.reset(0)
        obs, _ = env.reset(seed=0)
        while env.agents:
            acts = pol.act(obs)
            assert set(acts) == set(env.possible_agents)
            assert all(env.action_space(k).contains(v) for k, v in acts.items())
            obs, *_ = env.step(acts)
        if name != "random":
            assert pol.avoidance is not None
            current = ("consensus-current", "pinning", "predictor")
            assert pol.variant == ("current" if name in current else "delayed")
    a, b = make_policy("random", env), make_policy("random", env)
    a.reset(3)
    b.reset(3)
    assert np.array_equal(a.act(np.zeros((2, 9, 5))), b.act(np.zeros((2, 9, 5))))
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("greedy", env)
