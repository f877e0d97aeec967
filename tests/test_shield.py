"""The separation shield (baselines/scripted/shield.py): a safety layer on any accel policy."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from baselines.scripted.base import BatchPolicy, run_batched
from baselines.scripted.registry import make_policy
from baselines.scripted.shield import Shield
from uuv_env import make_config
from uuv_env.core import Core
from uuv_env.scenarios import get_scenario

_KEEP = get_scenario("keep-v1")


class _HeadOn(type(_KEEP)):
    """keep-v1 with two vehicles 40 m apart sailing at each other at 1 m/s, 0.8 m off line."""

    def initial_state(self, rng, config, nominal_world):
        return np.array([[-20.0, 20.0], [0.4, -0.4], [0.0, np.pi], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]])


HEAD_ON = _HeadOn(**{f.name: getattr(_KEEP, f.name) for f in dataclasses.fields(_KEEP)})


class Hold(BatchPolicy):
    """Zero hand-point acceleration: each vehicle holds its course and speed."""

    def __init__(self, config) -> None:
        super().__init__(config.num_vehicles)
        self.config = config

    def act_batch(self, obs):
        return np.zeros(obs.shape[:2] + (2,))


class Spy(BatchPolicy):
    """Passes a policy through and keeps every action it returned."""

    def __init__(self, inner) -> None:
        super().__init__(inner.num_vehicles)
        self.inner, self.config, self.seen = inner, inner.config, []

    def reset(self, seed=None, mask=None):
        self.inner.reset(seed, mask)

    def act_batch(self, obs):
        a = self.inner.act_batch(obs)
        self.seen.append(np.array(a))
        return a


def _consensus(config):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_policy("consensus", config)


def test_unchanged_bit_for_bit_where_no_vehicle_is_near():
    """Catches a shield that touches (re-clips, re-types, nudges) an action of a vehicle with
    no neighbour inside its radius: those rows are the wrapped policy's exactly."""
    cfg = make_config("obstacle-v1", action_mode="accel", max_cycles=150)
    spy = Spy(_consensus(cfg))
    shield = Shield(spy, radius=7.0)
    outs, nears = [], []
    original = shield.act_batch

    def record(obs):
        out = original(obs)
        outs.append(np.array(out))
        nears.append(shield.last_near.copy())
        return out

    shield.act_batch = record
    run_batched(shield, cfg, [1000, 1001])
    near = np.array(nears)
    assert near.any() and not near.all()  # both cases occur
    for inner, out, m in zip(spy.seen, outs, near):
        np.testing.assert_array_equal(out[~m], inner[~m])
        assert np.all(out[m] != inner[m])


def test_a_shield_that_never_triggers_is_the_policy_exactly():
    cfg = make_config("keep-v1", action_mode="accel", max_cycles=100)
    ref = run_batched(_consensus(cfg), cfg, [3, 4], record_positions=True)
    got = run_batched(Shield(_consensus(cfg), radius=0.5), cfg, [3, 4], record_positions=True)
    np.testing.assert_array_equal(got.positions, ref.positions)
    obs = Core(cfg, 1).reset([0])
    policy = Hold(cfg)
    fixed = np.full((1, 9, 2), 3.0)
    policy.act_batch = lambda o: fixed  # out of range: not even clipped
    assert Shield(policy, radius=0.5).act_batch(obs) is policy.act_batch(obs)


@pytest.mark.parametrize("comm", [{}, {"delay": "constant", "delay_time": 1.0},
                                  {"delay": "constant", "delay_time": 1.0, "ranging_time": "send"}])
def test_it_separates_two_vehicles_on_a_collision_course(comm):
    """Catches a shield that cannot stop a head-on approach: holding course they collide; the
    shield keeps them apart, also with a 1 s delay and send-time ranging."""
    cfg = make_config("keep-v1", num_vehicles=2, action_mode="accel", max_cycles=300, **comm)
    bare = run_batched(Hold(cfg), cfg, [0], scenario=HEAD_ON)
    shielded = run_batched(Shield(Hold(cfg), radius=6.0), cfg, [0], scenario=HEAD_ON)
    assert bare.summary["collisions"][0] >= 1
    assert bare.summary["min_separation_episode"][0] < cfg.collision_distance
    assert shielded.summary["collisions"][0] == 0
    assert shielded.summary["min_separation_episode"][0] > 2.0 * cfg.collision_distance


def test_send_time_geometry_is_carried_to_now():
    """Catches the send-time rel_position used as if it were the receive-time one: carried
    with the relative velocity over the age it is within centimetres of the true offset, while
    adding only the neighbour's motion is off by the own motion over the age (about 1 m)."""
    cfg = make_config("keep-v1", num_vehicles=2, action_mode="accel", delay="constant", delay_time=1.0,
                      ranging_time="send", ranging_noise=0.0, nav_drift=0.0)
    core = Core(cfg, 1, scenario=HEAD_ON)
    obs = core.reset([0])
    for _ in range(30):
        obs = core.step(np.zeros((1, 2, 2))).obs
    shield = Shield(Hold(cfg))
    rel, w = shield.neighbours_now(obs)
    pos = core.state.phys[:2, 0].T
    truth = np.array([pos[1] - pos[0], pos[0] - pos[1]])
    assert np.abs(rel[0, :, 0] - truth).max() < 0.1
    receive_rule = w.nb_position + w.nb_velocity * w.nb_age[..., None]
    assert np.abs(receive_rule[0, :, 0] - truth).max() > 0.5


def test_label_and_refusals():
    cfg = make_config("keep-v1", action_mode="accel")
    assert Shield(_consensus(cfg)).label == "ConsensusPolicy + shield"
    assert Shield(Hold(cfg), label="mine").label == "mine"
    with pytest.raises(ValueError, match="action_mode='accel'"):
        Shield(_consensus(make_config("keep-v1")))
    with pytest.raises(ValueError, match="config="):
        Shield(type("Bare", (BatchPolicy,), {"act_batch": lambda self, o: o})(9))
    with pytest.raises(ValueError, match="radius"):
        Shield(Hold(cfg), radius=0.0)
