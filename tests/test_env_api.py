"""PettingZoo / Gymnasium contract of the env, for every scenario and comm setting.

The contract is docs/environment.md; what the stock checkers miss is docs/design.md, section
"Testing".
"""

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test
from pettingzoo.utils.conversions import parallel_to_aec

import uuv_env
from uuv_env import env as env_module
from uuv_env import list_scenarios, make_env

COMMS = {
    "no_delay": dict(delay="none"),
    "uniform_loss": dict(delay="uniform", delay_time=0.5, packet_loss=0.3),
    "acoustic": dict(delay="acoustic", delay_time=0.2, delay_jitter=0.2),
}
SCENARIOS = list_scenarios()


def test_registry_has_the_three_scenarios():
    """Catches a scenario missing from the registry (tests are parametrized over it)."""
    assert {"keep-v0", "reform-v0", "obstacle-v0"} <= set(SCENARIOS)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("comm", list(COMMS))
def test_pettingzoo_api(scenario, comm):
    """Catches violations of the parallel API and of the AEC play test (obs in space, dtype)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(make_env(scenario, max_cycles=25, **COMMS[comm]), num_cycles=30)
        api_test(parallel_to_aec(make_env(scenario, max_cycles=25, **COMMS[comm])), num_cycles=30)


def test_max_cycles():
    """Catches truncation off by one: the episode must end after exactly max_cycles steps."""
    max_cycles_test(env_module)


def test_render_modes():
    """Catches rendering that raises headless, or frames of the wrong type/shape."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        render_test(lambda render_mode=None: env_module.env(render_mode=render_mode, max_cycles=8))
    e = make_env("obstacle-v0", render_mode="rgb_array")
    e.reset(seed=0)
    frame = e.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    e.close()


def _rollout(e, seed, steps, act_seed):
    rng = np.random.default_rng(act_seed)
    out = [e.reset(seed=seed)]
    for _ in range(steps):
        if not e.agents:
            out.append(e.reset())
            continue
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in e.agents}
        out.append(e.step(acts))
    return out


def _equal(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return a == b


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("comm", ["no_delay", "uniform_loss"])
def test_multistep_determinism(scenario, comm):
    """Catches hidden global RNG or state leaking between envs: same seed -> identical returns
    for hundreds of steps, and again after reset() without a seed (streams continue)."""
    kw = dict(max_cycles=120, **COMMS[comm])
    a = _rollout(make_env(scenario, **kw), seed=7, steps=260, act_seed=3)
    b = _rollout(make_env(scenario, **kw), seed=7, steps=260, act_seed=3)
    assert _equal(a, b)
    c = _rollout(make_env(scenario, **kw), seed=8, steps=5, act_seed=3)
    assert not _equal(a[:6], c)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_observations_and_returns_types(scenario):
    """Catches obs outside the space, non-float32, NaN, reused buffers, numpy rewards/flags."""
    e = make_env(scenario, max_cycles=40, delay="uniform", packet_loss=0.2)
    obs, infos = e.reset(seed=1)
    prev = obs
    rng = np.random.default_rng(0)
    while e.agents:
        obs, rew, term, trunc, info = e.step({a: rng.uniform(-1, 1, 2) for a in e.agents})
        for a, o in obs.items():
            space = e.observation_space(a)
            assert o.dtype == np.float32 and np.all(np.isfinite(o)) and space.contains(o)
            assert not np.shares_memory(o, prev[a])
            assert type(rew[a]) is float and type(term[a]) is bool and type(trunc[a]) is bool
            assert isinstance(info[a], dict)
            terms = {k for k in info[a] if k.startswith("reward_")}
            assert terms == {"reward_slot", "reward_effort", "reward_collision", "reward_formed"}
            assert rew[a] == pytest.approx(sum(info[a][k] for k in terms))
        prev = obs
    assert all(info[a]["TimeLimit.truncated"] is True for a in info)
    assert info["uuv_0"]["formation_error_free"] >= 0.0
    assert e.observation_space("uuv_0") is e.observation_space("uuv_1")
    assert np.all(np.isfinite(e.observation_space("uuv_0").low))
    s = e.state()
    assert e.state_space.contains(s)


def test_pickle_round_trip():
    """Catches unpicklable members (SuperSuit / multiprocessing need a picklable env)."""
    e = make_env("obstacle-v0", packet_loss=0.2)
    e.reset(seed=3)
    e2 = pickle.loads(pickle.dumps(e))
    act = {a: np.array([0.5, -0.2]) for a in e.agents}
    assert _equal(e.step(act), e2.step(act))


def test_make_env_defaults_and_overrides():
    """Catches make_env ignoring overrides or accepting unknown keys silently."""
    e = make_env()
    assert e.config.scenario == "keep-v2" and len(e.possible_agents) == 9
    assert e.config.plan_source == "messages" and e.config.ranging_time == "send"
    assert e.config.reference_access == "pinned" and e.config.pinned_indices == (0, 3, 8)
    e = make_env("reform-v0", num_vehicles=6, delay=0.3, max_cycles=10)
    assert len(e.possible_agents) == 6 and e.config.delay_model == "constant"
    with pytest.raises(ValueError, match="known keys"):
        make_env(nonsense=1)
    with pytest.raises(ValueError, match="unknown scenario"):
        make_env("nope-v0")
    assert uuv_env.__version__


def test_layout_matches_space():
    """Catches a published layout that does not describe the vector learned agents get."""
    e = make_env()
    lay = e.layout
    assert lay.size == e.observation_space("uuv_0").shape[0]
    obs, _ = e.reset(seed=0)
    o = obs["uuv_0"]
    np.testing.assert_allclose(np.hypot(*lay.own_field(o, "heading")), 1.0, rtol=1e-6)
    assert lay.neighbours(o, "link").shape == (8, 1)


def test_body_and_world_frames_agree():
    """Catches a wrong body-frame rotation: rotating body obs back must give the world obs."""
    ob = make_env(obs_frame="body").reset(seed=2)[0]["uuv_3"]
    ow = make_env(obs_frame="world").reset(seed=2)[0]["uuv_3"]
    e = make_env()
    lay = e.layout
    c, s = lay.own_field(ow, "heading")
    eb = lay.own_field(ob, "slot_error")
    ew = lay.own_field(ow, "slot_error")
    np.testing.assert_allclose([c * eb[0] - s * eb[1], s * eb[0] + c * eb[1]], ew, atol=1e-4)


def test_accel_mode_tracks_requested_acceleration():
    """Catches a broken feedback linearisation in the env's accel action mode."""
    e = make_env(action_mode="accel", delay="none", max_cycles=50, obs_frame="world")
    e.reset(seed=0)
    for _ in range(30):
        obs, *_ = e.step({a: np.array([0.0, 0.0]) for a in e.agents})
    # zero hand-point acceleration: the hand point moves on a straight line at constant speed
    core = e.core
    L = e.config.hand_length

    def hand():
        x, y, psi = core.state.phys[0, 0], core.state.phys[1, 0], core.state.phys[2, 0]
        return np.stack([x + L * np.cos(psi), y + L * np.sin(psi)], -1)

    h0 = hand()
    e.step({a: np.zeros(2) for a in e.agents})
    h1 = hand()
    e.step({a: np.zeros(2) for a in e.agents})
    h2 = hand()
    np.testing.assert_allclose(h2 - h1, h1 - h0, atol=2e-3)
