"""The v2 information structure: the plan through the leaders' messages, per-episode manoeuvres,
send-time ranging, and the predictor baseline."""

from __future__ import annotations

import numpy as np
import pytest

from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.kernels import available as numba_available
from uuv_env.plan_view import freshest_leader_steps

V2 = ("keep-v2", "reform-v2", "obstacle-v2", "obstacle-real-v2")


def _core(scenario="keep-v2", b=2, seeds=(3, 4), **over):
    core = Core(make_config(scenario, **over), b)
    return core, core.reset(list(seeds))


def _run(core, steps, action=None):
    act = np.zeros((core.num_envs, core.n, 2)) if action is None else action
    res = None
    for _ in range(steps):
        res = core.step(act)
    return res


def _world(core, obs, field):
    """Own 2-D field of the observation, rotated back to the world frame (obs_frame="body")."""
    v = core.layout.own_field(obs, field).astype(np.float64)
    c, s = np.cos(core.state.phys[2]), np.sin(core.state.phys[2])
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


@pytest.mark.parametrize("scenario", V2)
def test_v2_scenarios_use_the_v2_information_structure(scenario):
    """Catches a v2 scenario registered without the plan through messages or send-time ranging."""
    cfg = make_config(scenario)
    assert cfg.plan_source == "messages" and cfg.ranging_time == "send"
    assert cfg.reference_access == "pinned"


def test_follower_slot_velocity_is_the_plan_at_its_freshest_leader_message():
    """Catches a follower that sees today's plan (the leak that let pinning ignore the delay)."""
    core, _ = _core(delay="constant", delay_time=2.0)
    res = _run(core, 300)
    st = core.state
    known = freshest_leader_steps(core.channel.held, core.pinning > 0, core.access, st.step)
    then = core.references.at(np.repeat(np.arange(2), core.n), known.reshape(-1) * 0.1)
    _, vel_then, _ = then.slots(st.delta.reshape(-1, 1, 2))
    vel_then = vel_then.reshape(2, core.n, 2)
    seen = _world(core, res.obs, "slot_velocity")
    followers = core.access == 0
    assert np.all(known[:, followers] < st.step[:, None])  # the plan is old
    np.testing.assert_allclose(seen[:, followers], vel_then[:, followers], atol=2e-5)
    now = core.last_kinematics.svel
    assert np.abs(seen[:, followers] - now[:, followers]).max() > 1e-3  # and it is not today's
    np.testing.assert_allclose(seen[:, ~followers], now[:, ~followers], atol=2e-5)  # leaders: now


def test_without_delay_the_follower_sees_the_current_plan_but_one_step():
    """Catches the plan view reading something else than the freshest message: with no delay the
    freshest leader message is this step's."""
    core, _ = _core(delay="none")
    res = _run(core, 200)
    np.testing.assert_allclose(_world(core, res.obs, "slot_velocity"), core.last_kinematics.svel, atol=2e-5)


def test_leader_blocks_carry_the_broadcast_reference_state():
    """Catches plan fields that are missing, on followers' blocks, or not as of the send time."""
    core, _ = _core(delay="constant", delay_time=1.0)
    res = _run(core, 250)
    lay = core.layout
    ids = lay.neighbour_ids(res.obs)
    valid = lay.neighbours(res.obs, "plan_valid")[..., 0]
    leaders = (core.pinning > 0)[ids]
    np.testing.assert_array_equal(valid, leaders.astype(np.float32))
    held = np.take_along_axis(core.channel.held, ids, -1)
    b, n, k = held.shape
    sample = core.references.at(np.repeat(np.arange(b), n * k), held.reshape(-1) * 0.1)
    speed = lay.neighbours(res.obs, "plan_speed")[..., 0]
    np.testing.assert_allclose(speed[leaders], np.hypot(*sample.velocity.T).reshape(b, n, k)[leaders],
                               atol=1e-5)
    rate = lay.neighbours(res.obs, "plan_turn_rate")[..., 0]
    np.testing.assert_allclose(rate[leaders], sample.omega.reshape(b, n, k)[leaders], atol=1e-6)
    assert np.all(speed[~leaders] == 0) and np.all(rate[~leaders] == 0)


def test_rel_position_is_the_send_time_geometry():
    """Catches rel_position still containing the receiver's position now (v1's p_j(t-tau) - p_i(t))."""
    core, _ = _core(delay="constant", delay_time=2.0, ranging_noise=0.0, obs_frame="world")
    positions = []
    res = None
    for _ in range(120):
        res = core.step(np.zeros((2, core.n, 2)))
        positions.append(core.positions())
    lay = core.layout
    rel = lay.neighbours(res.obs, "rel_position").astype(np.float64)
    held = np.take_along_axis(core.channel.held, lay.neighbour_ids(res.obs), -1)
    track = np.stack(positions)  # (T, B, N, 2), after steps 1..T
    ids = lay.neighbour_ids(res.obs)
    for b in range(2):
        for i in range(core.n):
            for k in range(core.n - 1):
                s = held[b, i, k] - 1
                want = track[s, b, ids[b, i, k]] - track[s, b, i]
                np.testing.assert_allclose(rel[b, i, k], want, atol=2e-4)


def test_per_environment_references_do_not_depend_on_the_batch():
    """Catches a manoeuvre draw taken from a shared stream: env 1 of a batch must equal the same
    seed run alone."""
    pair, _ = _core(seeds=(10, 11))
    alone, _ = _core(b=1, seeds=(11,))
    a = _run(pair, 150)
    c = _run(alone, 150)
    np.testing.assert_array_equal(a.obs[1], c.obs[0])
    t = np.arange(0, 1200) * 0.1
    np.testing.assert_array_equal(pair.references.at(np.ones(1200, int), t).position,
                                  alone.references.at(np.zeros(1200, int), t).position)
    other, _ = _core(b=1, seeds=(12,))
    assert not np.array_equal(other.references.table[0], alone.references.table[0])


def test_same_seed_same_manoeuvre_and_reset_without_seed_draws_a_new_one():
    """Catches plans that are not reproducible, or the same plan every episode."""
    a, _ = _core(b=1, seeds=(5,))
    b, _ = _core(b=1, seeds=(5,))
    np.testing.assert_array_equal(a.references.table, b.references.table)
    first = a.references.table.copy()
    a.reset(None)
    assert not np.array_equal(first, a.references.table)


def test_v0_and_v1_references_stay_the_fixed_path():
    """Catches the bank replacing the fixed reference of the v0/v1 scenarios."""
    from uuv_env.manoeuvres import FixedReferences

    for name in ("keep-v0", "keep-v1", "obstacle-v1"):
        core = Core(make_config(name), 1)
        assert isinstance(core.references, FixedReferences)


@pytest.mark.skipif(not numba_available(), reason="numba not installed")
def test_v2_is_bit_identical_on_both_backends():
    """Catches the numba core drifting from the numpy reference on v2 (the v2 observation and
    channel stages run on numpy under backend='numba'; the other stages on the kernels)."""
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(60, 2, 9, 2))
    out = []
    for backend in ("numpy", "numba"):
        core, obs = _core(backend=backend, delay="uniform")
        seq = [obs]
        for a in acts:
            seq.append(core.step(a).obs)
        out.append(np.stack(seq))
    np.testing.assert_array_equal(out[0], out[1])


def test_pinning_keeps_leader_messages_through_a_turn():
    """Catches the design-change detector that compared world-frame offset vectors: a rotating
    formation moves them every step, which discarded every leader message in turns."""
    from baselines.scripted.base import decode_world
    from baselines.scripted.registry import pinning_policy

    cfg = make_config("keep-v1", delay="constant", delay_time=0.3)
    core = Core(cfg, 1)
    obs = core.reset([0])
    pol = pinning_policy(cfg)
    pol.reset([0])
    kept = []
    for k in range(400):  # keep-v1 turns between 15 s and 35 s
        w = decode_world(obs, pol.layout, cfg.obs_frame, ground=True)
        if 200 <= k < 350:
            kept.append(pol._fresh_leaders(w).sum() == w.nb_pinned.sum())
        obs = core.step(pol.act_batch(obs)).obs
    assert all(kept)


@pytest.mark.slow
def test_predictor_beats_pinning_at_a_two_second_delay_on_keep_v2():
    """Catches a predictor that does not compensate the delay (the reason it exists)."""
    from baselines import make_policy, run_batched

    cfg = make_config("keep-v2", delay="constant", delay_time=2.0, max_cycles=600)
    seeds = [4000, 4001, 4002]
    pin = run_batched(make_policy("pinning", cfg), cfg, seeds).summary["formation_error_mean"]
    pred = run_batched(make_policy("predictor", cfg), cfg, seeds).summary["formation_error_mean"]
    assert pred.mean() < 0.6 * pin.mean(), (pred, pin)
