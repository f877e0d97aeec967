"""Leaders-only information (reference_access="pinned"), the slot_offset field, navigation
drift and ranging noise: what a vehicle may know, and how information travels."""

import numpy as np
import pytest

from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.env import make_config


def _rollout_obs(env, steps, rng):
    out = []
    obs, _ = env.reset(seed=3)
    out.append(obs)
    for _ in range(steps):
        acts = {a: rng.uniform(-0.3, 0.3, 2).astype(np.float32) for a in env.agents}
        obs, *_ = env.step(acts)
        out.append(obs)
    return out


@pytest.mark.parametrize("scenario", ["keep-v1", "reform-v1", "obstacle-v1"])
def test_unpinned_vehicles_see_and_send_no_slot_error(scenario):
    """Catches a leak of the reference position to a follower: its own slot error, or the
    error / error_rate fields of an unpinned sender, must be exactly zero."""
    env = make_env(scenario)
    lay, pinned = env.layout, set(env.config.pinned_indices)
    assert pinned == {0, 3, 8}
    rng = np.random.default_rng(0)
    for obs in _rollout_obs(env, 60, rng):
        for i in range(env.config.num_vehicles):
            o = obs[f"uuv_{i}"]
            own = lay.own_field(o, "slot_error")
            if i not in pinned:
                assert np.all(own == 0.0)
            others = [j for j in range(env.config.num_vehicles) if j != i]
            err, rate = lay.neighbours(o, "error"), lay.neighbours(o, "error_rate")
            for k, j in enumerate(others):
                if j not in pinned:
                    assert np.all(err[k] == 0.0) and np.all(rate[k] == 0.0)
    # ...while the pinned vehicles do see a non-zero slot error (the field is not just dead)
    assert np.any(lay.own_field(obs["uuv_0"], "slot_error") != 0.0)


def test_slot_offset_is_the_design_difference():
    """Catches a wrong sign, frame or index in slot_offset: rel_position - slot_offset must be
    the relative formation error (p_j - p_i) - (slot_j - slot_i), here without delay/noise."""
    env = make_env("keep-v1", delay="none", ranging_noise=0.0, nav_drift=0.0, obs_frame="world")
    obs, _ = env.reset(seed=1)
    for _ in range(5):
        obs, *_ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    core = env.core
    p = core.state.phys[:2, 0].T
    slots = core.slots_world()[0]
    lay = env.layout
    for i in range(9):
        others = [j for j in range(9) if j != i]
        rel = lay.neighbours(obs[f"uuv_{i}"], "rel_position")
        off = lay.neighbours(obs[f"uuv_{i}"], "slot_offset")
        want = (p[others] - p[i]) - (slots[others] - slots[i])
        np.testing.assert_allclose(rel - off, want, atol=2e-4)


def test_v0_layout_has_no_slot_offset():
    """Catches the v1 field leaking into the v0 observation size."""
    assert "slot_offset" not in make_env("keep-v0").layout.neighbour
    assert make_env("keep-v1").layout.size == make_env("keep-v0").layout.size + 2 * 8


def _chain(n):
    a = np.zeros((n, n))
    for i in range(n - 1):
        a[i, i + 1] = a[i + 1, i] = 1.0
    return tuple(map(tuple, a))


def test_pinned_information_travels_no_faster_than_the_links():
    """Catches information reaching a follower by a path other than the links: on a chain
    with one pinned vehicle and a constant delay of D steps, a change in the leader's action at
    step k0 may show in the observation of the vehicle at graph distance d no earlier than
    k0 + d * D steps (it does arrive, later, through the followers' reactions)."""
    from baselines.scripted.registry import make_policy

    n, d_steps, k0 = 6, 5, 40
    cfg = make_config("keep-v1", num_vehicles=n, topology="given", adjacency=_chain(n),
                      pinned=(0,), delay="constant", delay_time=0.5)

    def run(kick):
        core = Core(cfg, 1)
        pol = make_policy("consensus", cfg, warn=False)
        obs = core.reset([5])
        pol.reset([5])
        seen = []
        for k in range(k0 + 6 * n * d_steps):
            act = pol.act_batch(obs)
            if kick and k == k0:
                act[0, 0] = [1.0, 1.0]
            obs = core.step(act).obs
            seen.append(obs[0].copy())
        return np.array(seen)

    base, kicked = run(False), run(True)
    for dist in range(1, n):
        diff = np.flatnonzero(np.any(base[:, dist] != kicked[:, dist], axis=-1))
        assert diff.size, f"the kick never reached vehicle {dist}"
        # obs index k is the observation after step k; the kick acts in step k0
        assert diff[0] >= k0 + dist * d_steps, (dist, diff[0])


def test_ranging_noise_is_fixed_per_message_and_seeded():
    """Catches noise redrawn at every step for the same held message (it would average out)
    and noise that depends on the global RNG."""
    env = make_env("keep-v1", delay="constant", delay_time=1.0, packet_loss=0.0, nav_drift=0.0)
    lay = env.layout
    obs, _ = env.reset(seed=2)
    zero = {a: np.zeros(2, np.float32) for a in env.agents}
    ob1, *_ = env.step(zero)
    # the same seed again gives the same noisy observation
    env2 = make_env("keep-v1", delay="constant", delay_time=1.0, packet_loss=0.0, nav_drift=0.0)
    env2.reset(seed=2)
    np.random.seed(123)
    ob2, *_ = env2.step(zero)
    np.testing.assert_array_equal(ob1["uuv_1"], ob2["uuv_1"])
    # noise present: rel_position differs from the noise-free env by about the configured std
    env3 = make_env("keep-v1", delay="constant", delay_time=1.0, packet_loss=0.0, nav_drift=0.0,
                    ranging_noise=0.0)
    env3.reset(seed=2)
    ob3, *_ = env3.step(zero)
    dev = np.concatenate([lay.neighbours(ob1[a], "rel_position") - lay.neighbours(ob3[a], "rel_position")
                          for a in ob1]).ravel()
    assert 0.1 < dev.std() < 0.35


def test_navigation_drift_grows_without_links_and_stays_bounded_with_them():
    """Catches a drift that does not enter what a vehicle believes (or that enters the truth).
    Without links, what a follower knows of its slot comes from its own fix: the slot error it
    observes is off the true one by a random walk whose spread grows like sigma sqrt(t) (the
    distance a vehicle steering by that fix would end off its slot), while pinned vehicles
    stay exact. With the leaders' links, the leaders-only consensus baseline finds its slot
    through acoustic ranging and stays near it under the same drift."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.base import run_batched

    sigma, steps, envs = 0.3, 400, 64
    cfg = make_config("keep-v0", nav_drift=sigma, pinned=(0,), obs_frame="world",
                      topology="given", adjacency=tuple((0.0,) * 9 for _ in range(9)))
    core = Core(cfg, envs)
    obs = core.reset(list(range(envs)))
    for _ in range(steps):
        obs = core.step(np.zeros((envs, 9, 2))).obs
    seen = core.layout.own_field(obs, "slot_error").astype(float)
    true = core.state.phys[:2].transpose(1, 2, 0) - core.slots_world()
    off = seen - true
    assert np.all(np.abs(off[:, 0]) < 1e-4)  # the pinned vehicle has an accurate fix
    spread = off[:, 1:].std()
    expect = sigma * np.sqrt(steps * cfg.control_period)  # per axis
    assert 0.85 * expect < spread < 1.15 * expect, (spread, expect)
    cfg = make_config("keep-v1", nav_drift=sigma)
    run = run_batched(make_policy("consensus", cfg, warn=False), cfg, list(range(6)))
    assert np.all(run.summary["formation_error"] < 0.5 * expect), run.summary["formation_error"]
