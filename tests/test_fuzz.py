"""Property-based fuzzing of configs and action payloads (hypothesis).

Every example either raises a clean ``ValueError`` / ``TypeError`` naming one of the fields it
set (configs: at construction; actions: before anything enters the state), or resets and steps
with finite observations inside the observation space. Each example is bounded in time (the
hypothesis deadline). CI runs a few hundred examples; ``python -m pytest tests/test_fuzz.py
--fuzz-long -s`` runs thousands and prints the counts (``--hypothesis-seed=S`` fixes the seed).
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import math
from typing import Any

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import baselines.assignment  # noqa: E402,F401  (registers the planners a config may name)
from uuv_env import EnvConfig, list_scenarios, make_env  # noqa: E402
from uuv_env.config import (ACTION_MODES, DELAY_MODELS, OBS_FRAMES, TOPOLOGIES,  # noqa: E402
                            MAX_VEHICLES)
from uuv_env.dynamics import PRESETS  # noqa: E402
from uuv_env.planning import list_planners  # noqa: E402

DEADLINE_MS = 5000  # per example: a hang or a huge allocation fails it
CI_EXAMPLES = {"config": 500, "actions": 400}
LONG_EXAMPLES = {"config": 5000, "actions": 4000}

JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4), st.binary(max_size=3), st.complex_numbers(max_magnitude=10),
    st.lists(st.floats(-5, 5), max_size=3), st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.just(np.array([1.0, 2.0])), st.just(np.float32(0.5)), st.just(np.int64(3)),
    st.just(datetime.datetime(2020, 1, 1)), st.just(object()),
)
FLOATS = st.one_of(st.floats(-1e3, 1e3), st.floats(1e-320, 1e-3), st.floats(1e3, 1e308),
                   st.sampled_from([0.0, -0.0, 1.0, 0.05, 0.1, 0.2]))
INTS = st.one_of(st.integers(-3, 20), st.integers(20, MAX_VEHICLES + 5), st.integers(-2**40, 2**40))


def _mix(valid: st.SearchStrategy, edge: st.SearchStrategy) -> st.SearchStrategy:
    """Mostly ``valid`` values (6 in 10), then edge cases (2 in 10), then junk of any type."""
    return st.integers(0, 9).flatmap(lambda k: valid if k < 6 else edge if k < 8 else JUNK)


def _f(lo: float, hi: float) -> st.SearchStrategy:
    return _mix(st.floats(lo, hi), FLOATS)


@st.composite
def _matrix(draw) -> Any:
    n = draw(st.integers(1, 4))
    rows = draw(st.lists(st.lists(st.floats(0, 5) | FLOATS, min_size=n, max_size=n), min_size=n, max_size=n))
    if n > 1 and draw(st.integers(0, 4)) == 0:
        rows[-1] = rows[-1][:-1]  # ragged
    return tuple(tuple(r) for r in rows)


#: a strategy per field; fields without one (added later) get one from their default's type
FIELD_STRATEGIES: dict[str, st.SearchStrategy] = {
    "num_vehicles": _mix(st.integers(2, 12), INTS),
    "max_cycles": _mix(st.integers(1, 50), INTS),
    "dt": _mix(st.sampled_from([0.1, 0.05, 0.025, 0.02, 0.01]), st.one_of(
        st.sampled_from([1e-4, 1e-7, 3.5e-143, 5e-324]), FLOATS)),
    "control_period": _mix(st.sampled_from([0.1, 0.2, 0.5, 1.0]), FLOATS),
    "action_mode": _mix(st.sampled_from(ACTION_MODES), st.text(max_size=3)),
    "accel_max": _f(0.01, 5.0), "hand_length": _f(0.1, 5.0),
    "delay": _mix(st.one_of(st.sampled_from(DELAY_MODELS), st.floats(0, 5)), FLOATS),
    "delay_time": _f(0.0, 5.0), "delay_jitter": _f(0.0, 5.0),
    "sound_speed": _mix(st.floats(10, 3000), st.one_of(st.just(1.0), FLOATS)),
    "acoustic_max_range": _mix(st.floats(1, 1e4), st.one_of(st.just(1e6), FLOATS)),
    "packet_loss": _f(0.0, 1.0),
    "topology": _mix(st.sampled_from(TOPOLOGIES), st.text(max_size=3)),
    "adjacency": _mix(_matrix(), st.just(((0.0, 1e39), (1.0, 0.0)))),
    "comm_range": _f(1.0, 1000.0),
    "pinned": _mix(st.one_of(st.just("all"), st.lists(st.integers(0, 1), max_size=2).map(tuple)),
                   st.lists(st.integers(-2, 300), max_size=4).map(tuple)),
    "current": _mix(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), st.tuples(FLOATS, FLOATS)),
    "current_amplitude": _f(0.0, 1.0), "current_period": _f(1.0, 500.0),
    "planner": _mix(st.sampled_from(list_planners()), st.text(max_size=3)),
    "cost": _mix(st.sampled_from(["distance", "squared"]), st.text(max_size=3)),
    "w_slot": _f(0, 100), "w_effort": _f(0, 100), "w_collision": _f(0, 100), "w_formed": _f(0, 100),
    "collision_distance": _f(0.0, 10.0), "formed_threshold": _f(0.1, 10.0),
    "obs_frame": _mix(st.sampled_from(OBS_FRAMES), st.text(max_size=3)),
    "num_obstacles_obs": _mix(st.integers(0, 8), st.integers(-3, 100)),
    "max_neighbours": _mix(st.one_of(st.none(), st.integers(1, 12)), st.one_of(st.integers(-3, 300),
                                                                       st.just(2.5), st.just(True))),
    "decision_period": _mix(st.one_of(st.none(), st.sampled_from([0.1, 0.2, 0.5])),
                            st.one_of(FLOATS, st.just("0.5"), st.just(True))),
    "obs_position_limit": _f(1.0, 1e4), "obs_velocity_limit": _f(0.1, 100.0), "obs_age_limit": _f(1.0, 600.0),
    "render_mode": _mix(st.sampled_from([None, None, None, "rgb_array"]), st.text(max_size=3)),
    "render_size": _mix(st.integers(96, 200), st.integers(-5, 95)),
    "trail_length": _mix(st.integers(0, 300), st.integers(-3, 0)),
    "vehicle": _mix(st.sampled_from(list(PRESETS) + ["remus100_finned"]), st.text(max_size=3)),
    "modem": _mix(st.sampled_from([None, "micromodem_fsk", "psk_5k"]), st.text(max_size=3)),
    "message_bits": _mix(st.one_of(st.none(), st.integers(1, 4096)), st.integers(-5, 10**7)),
    "medium_access": _mix(st.sampled_from(["broadcast", "tdma", "slotted_aloha"]), st.text(max_size=3)),
    "message_period": _mix(st.one_of(st.none(), st.sampled_from([0.1, 0.5, 1.0])), FLOATS),
    "sonar_range": _mix(st.one_of(st.none(), st.floats(1.0, 200.0)), FLOATS),
    "delay_range": _mix(st.one_of(st.none(), st.tuples(st.floats(0.0, 1.0), st.floats(1.0, 4.0))),
                        st.one_of(st.tuples(FLOATS, FLOATS), st.just((3.0, 1.0)), st.just((1.0,)))),
    "plan_source": _mix(st.sampled_from(["current", "messages"]), st.text(max_size=3)),
    "ranging_time": _mix(st.sampled_from(["receive", "send"]), st.text(max_size=3)),
}


def _strategy(name: str) -> st.SearchStrategy:
    if name in FIELD_STRATEGIES:
        return FIELD_STRATEGIES[name]
    default = next(f.default for f in dataclasses.fields(EnvConfig) if f.name == name)
    if isinstance(default, bool):
        return _mix(st.booleans(), st.integers(-1, 2))
    if isinstance(default, int):
        return _mix(st.integers(default, default + 3), INTS)
    if isinstance(default, float):
        return _mix(st.floats(0.5, 2.0).map(lambda x: default * x), FLOATS)
    if isinstance(default, str):
        return _mix(st.just(default), st.text(max_size=3))
    return _mix(st.just(default), JUNK)


FIELDS = [f for f in EnvConfig.field_names() if f != "scenario"]  # scenario: the positional argument


@st.composite
def _overrides(draw) -> dict[str, Any]:
    names = draw(st.lists(st.sampled_from(FIELDS), min_size=1, max_size=3, unique=True))
    out = {name: draw(_strategy(name)) for name in names}
    if "adjacency" in out and draw(st.booleans()):  # make a given adjacency fit sometimes
        out["topology"] = "given"
        if isinstance(out["adjacency"], tuple) and out["adjacency"]:
            out["num_vehicles"] = max(2, len(out["adjacency"]))
    return out


def _check_obs(env, obs: dict[str, np.ndarray]) -> None:
    for agent, o in obs.items():
        space = env.observation_space(agent)
        assert o.dtype == np.float32 and np.all(np.isfinite(o)), (agent, o)
        assert space.contains(o), (agent, o[(o < space.low) | (o > space.high)])


def _names_a_field(message: str, fields) -> bool:
    return any(f in message for f in fields)


def test_every_config_field_is_fuzzed():
    """Catches a config field the fuzz suite varies only with junk (a new field whose default
    is not a number, bool or str needs an explicit strategy) and strategies for fields that
    no longer exist."""
    assert set(FIELD_STRATEGIES) <= set(FIELDS), set(FIELD_STRATEGIES) - set(FIELDS)
    defaults = {f.name: f.default for f in dataclasses.fields(EnvConfig)}
    uncovered = [f for f in FIELDS if f not in FIELD_STRATEGIES
                 and not isinstance(defaults[f], (bool, int, float, str))]
    assert not uncovered, f"add a strategy to FIELD_STRATEGIES for {uncovered}"


def test_fuzz_configs(fuzz_long):
    """Catches a config that hangs, allocates without bound, fails with an unnamed error, or
    builds an env whose observations are non-finite or outside the space."""
    counts: collections.Counter = collections.Counter()

    @settings(max_examples=(LONG_EXAMPLES if fuzz_long else CI_EXAMPLES)["config"], deadline=DEADLINE_MS,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large], database=None)
    @given(scenario=_mix(st.sampled_from(list_scenarios()), st.text(max_size=3)), overrides=_overrides(),
           seed=st.integers(0, 2**31 - 1))
    def run(scenario, overrides, seed):
        counts["tried"] += 1
        try:
            env = make_env(scenario, **overrides)
        except (ValueError, TypeError) as e:
            assert _names_a_field(str(e), [*overrides, "scenario"]), f"{overrides}: {e}"
            counts["clean_error"] += 1
            return
        obs, _ = env.reset(seed=seed)
        _check_obs(env, obs)
        rng = np.random.default_rng(seed)
        for _ in range(3):
            if not env.agents:
                break
            obs, rew, term, trunc, info = env.step({a: rng.uniform(-1.5, 1.5, 2) for a in env.agents})
            _check_obs(env, obs)
            assert all(math.isfinite(r) for r in rew.values())
        if env.render_mode == "rgb_array":
            frame = env.render()
            assert frame.shape == (env.config.render_size, env.config.render_size, 3)
        env.close()
        counts["success"] += 1

    run()
    print(f"\nfuzz configs: {dict(counts)}")
    assert counts["success"] > 0 and counts["clean_error"] > 0


PAYLOAD = _mix(
    st.one_of(st.lists(st.floats(-2, 2), min_size=2, max_size=2),
              st.lists(st.floats(-2, 2), min_size=2, max_size=2).map(lambda x: np.array(x, np.float32)),
              st.tuples(st.integers(-3, 3), st.integers(-3, 3))),
    st.one_of(
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
        st.lists(st.one_of(st.floats(-1, 1), st.booleans(), st.text(max_size=2),
                           st.complex_numbers(max_magnitude=2), st.binary(max_size=2)), min_size=2, max_size=2),
        st.sampled_from([np.float32, np.float64, np.int8, np.uint16, np.bool_, np.complex64, "U3", "S3",
                         "datetime64[s]", "timedelta64[s]", object]).map(
            lambda dt: np.zeros(2, dtype=dt) if dt is not object else np.array([0.1, None], dtype=object))),
)


def test_fuzz_action_payloads(fuzz_long):
    """Catches a payload that corrupts the state (enters it and then raises, or makes a
    non-finite or out-of-space observation), or is rejected with an error that does not say
    which agent or what was expected."""
    counts: collections.Counter = collections.Counter()
    env = make_env("keep-v0", max_cycles=25)
    env.reset(seed=0)

    n = len(env.possible_agents)  # mostly real agent names, sometimes unknown ones
    agent = st.integers(0, n + 2).map(lambda k: env.possible_agents[k] if k < n else ["uuv_99", "x", ""][k - n])

    @settings(max_examples=(LONG_EXAMPLES if fuzz_long else CI_EXAMPLES)["actions"], deadline=DEADLINE_MS,
              suppress_health_check=[HealthCheck.too_slow], database=None)
    @given(payloads=st.dictionaries(agent, PAYLOAD, max_size=3),
           base=st.integers(0, 4).map(bool),
           whole=st.integers(0, 9).flatmap(lambda k: JUNK if k == 0 else st.none()))
    def run(payloads, base, whole):
        counts["tried"] += 1
        if not env.agents:
            env.reset(seed=counts["tried"])
        actions: Any = {a: np.zeros(2, np.float32) for a in env.agents} if base else {}
        actions.update(payloads)
        if whole is not None:
            actions = whole
        before = env.core.state.phys.copy()
        step_before = int(env.core.state.step[0])
        try:
            obs, *_ = env.step(actions)
        except (ValueError, TypeError) as e:
            assert np.array_equal(env.core.state.phys, before) and int(env.core.state.step[0]) == step_before
            assert "action" in str(e), str(e)
            counts["clean_error"] += 1
            return
        _check_obs(env, obs)
        counts["success"] += 1

    run()
    print(f"\nfuzz actions: {dict(counts)}")
    assert counts["success"] > 0 and counts["clean_error"] > 0
