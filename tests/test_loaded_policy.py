"""load_policy (baselines/learning/loaded.py): every shipped model folder as one policy object."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import baselines.assignment  # noqa: F401  (registers the planners obstacle-v1 may use)
from baselines.learning.loaded import LoadedPolicy, load_policy
from baselines.learning.residual import make_residual_core, residual_of
from baselines.learning.sb3_policy import SB3Policy, find_models
from baselines.learning.train import REPO, load_trained
from baselines.scripted.base import run_batched
from baselines.scripted.registry import make_policy
from uuv_env.core import Core
from uuv_env.decision import DecisionCore, make_core
from uuv_env.env import UUVFormationEnv

SHIPPED = [p.name for p in find_models(REPO / "models")]
RESIDUALS = ["obstacle-v1", "keep-v1-long-delay", "keep-v2", "reform-v2", "obstacle-v2"]


@pytest.fixture(autouse=True)
def _one_thread():
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3's batch-size note, delays beyond the margin
        yield
    torch.set_num_threads(threads)


def _observations(config, count: int = 100) -> np.ndarray:
    """``count`` observation sets (count, N, D) from consensus episodes on ``config``."""
    cfg = config.with_overrides(decision_period=None, shaping="none")
    core, pol = Core(cfg, num_envs=4), make_policy("consensus", cfg)
    obs = core.reset([7, 8, 9, 10])
    pol.reset([7, 8, 9, 10])
    out = [obs]
    while sum(len(o) for o in out) < count:
        obs = core.step(pol.act_batch(obs)).obs
        out.append(obs)
    return np.concatenate(out)[:count]


def test_every_shipped_folder_is_found():
    assert set(RESIDUALS) <= set(SHIPPED) and {"keep-v0", "keep-v1", "keep-v1-sac"} <= set(SHIPPED)


def _trained_actions(name: str, config, obs: np.ndarray) -> np.ndarray:
    """What the model as ``load_trained`` gives it does on ``obs`` (B, N, D): its normalisation
    and ``predict(deterministic=True)``, clipped; for a residual on a fresh scripted base."""
    path = REPO / "models" / name
    model, saved, stats = load_trained(path)
    flat = obs.reshape(-1, obs.shape[-1]).astype(np.float32)
    if stats is not None:
        flat = stats.normalize_obs(flat)
    learned = model.predict(flat, deterministic=True)[0].reshape(obs.shape[:2] + (2,))
    learned = np.clip(learned.astype(np.float64), -1, 1)  # float64, as ResidualCore combines it
    spec = residual_of(path)
    if spec is None:
        return learned
    base = make_policy(spec.base, config)
    return np.clip(base.act_batch(obs) + spec.scale / saved.accel_max * learned, -1, 1)


@pytest.mark.parametrize("name", SHIPPED)
def test_actions_are_the_trained_models(name):
    """Catches a loaded policy that acts differently from the model as the existing loaders
    give it (normalisation, clipping, a lost residual base) on 100 observations."""
    policy = load_policy(f"models/{name}")
    saved = load_trained(REPO / "models" / name)[1]
    if policy.residual is None:
        assert policy.config == saved
    else:
        assert policy.config.decision_period is None and policy.decision_steps == saved.decision_steps
    obs = _observations(policy.config)
    policy.reset()
    np.testing.assert_array_equal(policy.act_batch(obs), _trained_actions(name, policy.config, obs))
    one = policy.with_overrides()  # fresh memory; the dict form of one observation set
    got = one.act({f"uuv_{i}": obs[0, i] for i in range(obs.shape[1])})
    np.testing.assert_array_equal(np.stack([got[f"uuv_{i}"] for i in range(obs.shape[1])]),
                                  _trained_actions(name, policy.config, obs[:1])[0].astype(np.float32))


@pytest.mark.parametrize("name", RESIDUALS)
def test_residual_trajectory_is_residual_cores_bit_for_bit(name):
    """Catches a residual policy that holds the base, recomputes the learned part at the wrong
    calls or combines them unlike ResidualCore: same seeds, same positions at every decision."""
    policy = load_policy(f"models/{name}")
    model, saved, stats = load_trained(REPO / "models" / name)
    seeds = [3, 4]
    got = run_batched(policy, policy.config.with_overrides(max_cycles=100), seeds, record_positions=True)
    core = make_residual_core(saved.with_overrides(max_cycles=100), 2, residual_of(REPO / "models" / name))
    ref = run_batched(SB3Policy(model, stats, saved.num_vehicles), core, seeds, record_positions=True)
    k = saved.decision_steps
    assert got.steps == 100 and ref.steps == 100 // k
    np.testing.assert_array_equal(got.positions[k - 1::k], ref.positions)
    np.testing.assert_array_equal(got.summary["formation_error_mean"], ref.summary["formation_error_mean"])


def test_residual_base_follows_the_config_run_batched_runs():
    """Catches the scripted base staying tuned to the saved delay when run_batched runs the
    policy on another one: it must match ResidualCore built on that config."""
    name = "keep-v1-long-delay"
    policy = load_policy(f"models/{name}")
    model, saved, stats = load_trained(REPO / "models" / name)
    over = dict(max_cycles=60, delay_time=1.2)
    got = run_batched(policy, policy.config.with_overrides(**over), [5], record_positions=True)
    assert policy.config.delay_time == 1.2
    core = make_residual_core(saved.with_overrides(**over), 1, residual_of(REPO / "models" / name))
    ref = run_batched(SB3Policy(model, stats, saved.num_vehicles), core, [5], record_positions=True)
    np.testing.assert_array_equal(got.positions[4::5], ref.positions)


def test_pettingzoo_env_from_policy_config_runs_the_residual():
    """Catches the PettingZoo path needing a special core: the env built from policy.config
    follows run_batched's trajectory (up to the float32 actions of the dict form)."""
    policy = load_policy("models/obstacle-v1")
    cfg = policy.config.with_overrides(max_cycles=80)
    ref = run_batched(policy, cfg, [5], record_positions=True)
    env = UUVFormationEnv(config=cfg)
    obs, _ = env.reset(seed=5)
    policy.reset(5)
    positions = []
    while env.agents:
        obs, *_ = env.step(policy.act(obs))
        positions.append(env.core.state.phys[:2, 0].T.copy())
    np.testing.assert_allclose(np.array(positions), ref.positions[:, 0], atol=1e-4)


def test_plain_model_keeps_its_decision_period():
    """Catches a plain model run every control period: its config keeps the 0.5 s decisions
    and run_batched (a DecisionCore) gives the trained model's trajectory."""
    policy = load_policy("models/keep-v1")
    model, saved, stats = load_trained(REPO / "models" / "keep-v1")
    assert policy.config.decision_period == 0.5 and policy.decision_steps == 1
    assert isinstance(make_core(policy.config, 1), DecisionCore)
    cfg = policy.config.with_overrides(max_cycles=50)
    got = run_batched(policy, cfg, [1, 2], record_positions=True)
    ref = run_batched(SB3Policy(model, stats, saved.num_vehicles), cfg, [1, 2], record_positions=True)
    assert got.steps == 10 and got.time[-1] == pytest.approx(5.0)
    np.testing.assert_array_equal(got.positions, ref.positions)


def test_residual_refuses_configs_it_cannot_run_on():
    policy = load_policy("models/obstacle-v1")
    with pytest.raises(ValueError, match="action_mode='accel'"):
        policy.with_overrides(action_mode="thrust")
    with pytest.raises(ValueError, match="decision_period=None"):
        run_batched(policy, policy.trained_config.with_overrides(max_cycles=10), [0])
    with pytest.raises(ValueError, match="observes"):
        policy.with_overrides(num_vehicles=5)


def test_obstacle_v1_residual_reproduces_the_published_order_of_magnitude():
    """Catches the residual run alone (about 110 m of error, never formed): through
    load_policy and run_batched it forms, with an error of a few metres (models/README:
    3.99 +- 0.70 m over seeds 10000-10019)."""
    policy = load_policy("models/obstacle-v1")
    assert isinstance(policy, LoadedPolicy) and policy.config.max_cycles == 2100
    run = run_batched(policy, policy.config, [10001, 10002])
    assert run.summary["formed"].all()
    assert np.all(run.summary["formation_error_mean"] < 8.0), run.summary["formation_error_mean"]
