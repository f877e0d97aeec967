"""Config bounds from cost and real-numeric actions: every case that used to hang, blow up
memory, fail late or raise an unnamed error now raises a clean error naming the field, fast."""

from __future__ import annotations

import datetime
import time

import numpy as np
import pytest

from uuv_env import EnvConfig, make_env
from uuv_env.config import (DELAY_RING_LIMIT_BYTES, MAX_BATCH_BYTES, MAX_STEP_SUBSTEPS, MAX_SUBSTEPS,
                            MAX_VEHICLES, MIN_RENDER_SIZE)
from uuv_env.core import Core
from uuv_env.env import make_config

F32_MAX = float(np.finfo(np.float32).max)

#: (make_env kwargs, field the message must name); each was accepted, hung, or raised an
#: error without the field before the bounds existed
REJECTED = [
    (dict(dt=1e-7), "dt"),  # 10^6 RK4 substeps per step
    (dict(dt=3.5e-143), "dt"),  # never returned
    (dict(dt=5e-324), "dt"),  # OverflowError
    (dict(delay="acoustic", sound_speed=1.0, acoustic_max_range=1e6), "sound_speed"),  # 6.75 GiB
    (dict(delay="acoustic", sound_speed=1.0, acoustic_max_range=1e6), "acoustic_max_range"),
    (dict(delay_time=600.0, control_period=1e-4, dt=1e-4), "control_period"),
    (dict(num_vehicles=60000), "num_vehicles"),  # no answer in 10 s
    (dict(num_vehicles=MAX_VEHICLES + 1), "num_vehicles"),
    (dict(topology="given", num_vehicles=2, adjacency=((0.0, 1e39), (1.0, 0.0))), "adjacency"),
    (dict(topology="given", num_vehicles=2, adjacency=((0.0, 1.0), (1.0,))), "adjacency"),  # ragged
    (dict(topology="given", num_vehicles=2, adjacency=(("a", "b"), ("c", "d"))), "adjacency"),
    (dict(topology="given", num_vehicles=2, adjacency=5), "adjacency"),
    (dict(render_size=64), "render_size"),  # failed inside step() in human mode
    (dict(render_size=MIN_RENDER_SIZE - 1), "render_size"),
    (dict(pinned=2), "pinned"),
    (dict(pinned=(0, [1])), "pinned"),
    (dict(current=5), "current"),
    (dict(current=(1.0, (2.0, 3.0))), "current"),
    (dict(action_mode=["accel"]), "action_mode"),
    (dict(delay=np.array([1.0, 2.0])), "delay"),
    (dict(max_cycles=True), "max_cycles"),
    (dict(max_cycles=2**40), "max_cycles"),
    (dict(num_obstacles_obs=2.5), "num_obstacles_obs"),
    (dict(trail_length=-1), "trail_length"),
    (dict(planner=5), "planner"),
    (dict(render_mode=1), "render_mode"),
    (dict(obs_frame=None), "obs_frame"),
    (dict(cost=b"distance"), "cost"),
    (dict(decision_period=600.0), "decision_period"),  # one step = 6,000 control periods
    (dict(decision_period=0.5, dt=1e-4), "dt"),  # 5 control periods x 1000 substeps
]


@pytest.mark.parametrize("kwargs,field", REJECTED, ids=[f"{f}-{i}" for i, (_, f) in enumerate(REJECTED)])
def test_rejected_configs_name_the_field_fast(kwargs, field):
    """Catches each failing case of the robustness probe: a clean ValueError/TypeError naming
    the field, in well under a second (a hang or a huge allocation would not return)."""
    t0 = time.perf_counter()
    with pytest.raises((ValueError, TypeError), match=field):
        make_env("keep-v0", **kwargs)
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("call,field", [
    (lambda: make_env([]), "scenario"),
    (lambda: make_env(config=1), "config"),
    (lambda: make_env(config="keep-v0"), "config"),
    (lambda: make_config(3), "scenario"),
])
def test_wrong_argument_types_name_the_argument(call, field):
    """Catches `make_env([])` / `make_env(config=1)` failing with an unnamed error or an
    AttributeError."""
    with pytest.raises(TypeError, match=field):
        call()


def test_bounds_are_inclusive_where_documented():
    """Catches bounds that reject their own documented limit: MAX_SUBSTEPS substeps, the
    MAX_VEHICLES team, a 96 px frame and float32-max adjacency entries are all accepted."""
    assert make_config("keep-v0", dt=0.1 / MAX_SUBSTEPS).substeps == MAX_SUBSTEPS
    assert EnvConfig(num_vehicles=MAX_VEHICLES).num_vehicles == MAX_VEHICLES
    assert make_config("keep-v0", render_size=MIN_RENDER_SIZE).render_size == MIN_RENDER_SIZE
    adj = ((0.0, F32_MAX), (F32_MAX, 0.0))
    env = make_env("keep-v0", topology="given", num_vehicles=2, adjacency=adj)
    obs, _ = env.reset(seed=0)
    space = env.observation_space("uuv_0")
    assert np.all(np.isfinite(space.high)) and all(np.all(np.isfinite(o)) for o in obs.values())


@pytest.mark.parametrize("scenario, overrides", [
    ("keep-v0", {}), ("keep-v0", {"delay": "acoustic"}),
    ("keep-v0", {"delay": "acoustic", "sound_speed": 10.0, "num_vehicles": 4}),
    ("keep-v0", {"delay": "constant", "delay_time": 7.3, "control_period": 0.2, "dt": 0.1}),
    ("keep-v2", {}), ("keep-v2", {"delay": "constant", "delay_time": 4.0}),
])
def test_delay_ring_estimate_matches_the_core_allocation(scenario, overrides):
    """Catches the memory estimate drifting from what uuv_env.core allocates (the ring, the
    held-message copy and, with send-time ranging, the receivers' send-time positions), which
    would make the limit meaningless."""
    cfg = make_config(scenario, **overrides)
    core = Core(cfg, 1)
    core.reset([0])
    own = core.channel.stale_own
    assert (cfg.ranging_time == "send") == (own is not None)
    assert cfg.delay_ring_bytes() == (core.channel.history.nbytes + core.channel.stale.nbytes
                                      + (0 if own is None else own.nbytes))
    assert cfg.delay_ring_bytes() <= DELAY_RING_LIMIT_BYTES


def test_renderer_needs_exactly_min_render_size():
    """Catches MIN_RENDER_SIZE drifting from the renderer's own limit (human mode used to fail
    inside step() for 64-95 px)."""
    from uuv_env.render import Renderer

    Renderer(MIN_RENDER_SIZE, MIN_RENDER_SIZE)
    with pytest.raises(ValueError):
        Renderer(MIN_RENDER_SIZE - 1, MIN_RENDER_SIZE - 1)


NON_REAL = [True, np.array([True, False]), 1 + 2j, np.array([1 + 0j, 0j]), "0.5", ["0.1", "0.2"],
            b"0.5", [b"0", b"1"], np.datetime64("2020-01-01"), [datetime.datetime(2020, 1, 1)] * 2,
            np.array(["0.1", "0.2"]), [0.1, True], np.array([np.timedelta64(1, "s")] * 2)]


@pytest.mark.parametrize("bad", NON_REAL, ids=range(len(NON_REAL)))
def test_non_real_actions_raise_type_error_and_leave_the_state(bad):
    """Catches bools, complex numbers, strings, bytes and datetimes accepted as actions (numpy
    silently turns most of them into floats), in the PettingZoo env and the batched core."""
    env = make_env("keep-v0")
    env.reset(seed=0)
    before = env.core.state.phys.copy()
    acts = {a: np.zeros(2, np.float32) for a in env.agents}
    acts["uuv_3"] = bad
    with pytest.raises(TypeError, match="uuv_3"):
        env.step(acts)
    assert np.array_equal(env.core.state.phys, before)
    batch = [[bad if i == 3 else [0.0, 0.0] for i in range(env.core.n)]]
    with pytest.raises(TypeError, match="real numbers"):
        env.core.check_actions(batch)
    if isinstance(bad, np.ndarray) and bad.shape == (2,):
        with pytest.raises(TypeError, match="real numbers"):
            env.core.check_actions(np.broadcast_to(bad, (1, env.core.n, 2)).copy())


def test_real_actions_of_every_numeric_type_are_accepted():
    """Catches the real-number check rejecting legitimate payloads: Python ints and floats,
    numpy integer and float arrays and scalars."""
    env = make_env("keep-v0")
    env.reset(seed=0)
    payloads = [[0, 1], (0.5, -0.5), np.array([1, -1], np.int8), np.array([0.1, 0.2], np.float16),
                [np.float32(0.3), np.int64(0)], np.array([0.2, 0.1], np.uint8) * 0]
    for p in payloads:
        env.step({a: p for a in env.agents})
    env.core.check_actions(np.zeros((1, env.core.n, 2), np.float32))


def test_decision_cost_bound_is_inclusive():
    """Catches the step-cost bound rejecting its own limit: MAX_STEP_SUBSTEPS substeps per
    step, as control periods of a decision or as RK4 substeps of a control period."""
    assert make_config("keep-v0", decision_period=0.1 * MAX_STEP_SUBSTEPS).decision_steps == MAX_STEP_SUBSTEPS
    cfg = make_config("keep-v0", decision_period=0.5, dt=0.5 / MAX_STEP_SUBSTEPS)
    assert cfg.decision_steps * cfg.substeps == MAX_STEP_SUBSTEPS


@pytest.mark.parametrize("num_envs", [10**9, 2**62])
def test_num_envs_beyond_the_memory_bound_is_refused_fast(num_envs):
    """Catches a batch size with no bound (10**9 environments used to raise a raw MemoryError
    after trying to allocate): a ValueError naming num_envs and the largest accepted value,
    before anything is allocated."""
    from uuv_env.vector import UUVVecEnv

    t0 = time.perf_counter()
    for build in (lambda: Core(make_config("keep-v0"), num_envs),
                  lambda: UUVVecEnv("keep-v0", num_envs=num_envs)):
        with pytest.raises(ValueError, match="num_envs.*MAX_BATCH_BYTES"):
            build()
    assert time.perf_counter() - t0 < 1.0
    cfg = make_config("keep-large-v1")
    most = int((MAX_BATCH_BYTES - 2**20) // (cfg.batch_bytes(1) - 2**20))
    assert cfg.batch_bytes(most) <= MAX_BATCH_BYTES < cfg.batch_bytes(most + 1)
    with pytest.raises(ValueError, match=f"num_envs <= {most}"):
        Core(cfg, most + 1)
    with pytest.raises(ValueError, match="num_envs"):
        Core(cfg, True)


def test_batch_estimate_bounds_the_measured_peak():
    """Catches EnvConfig.batch_bytes falling below what a batch really takes (the bound would
    then let through batches that do not fit): traced peak of a reset and three steps."""
    import tracemalloc

    for name in ("keep-v0", "keep-large-v1", "obstacle-real-v1", "keep-v2", "obstacle-real-v2", "obstacle-v2"):
        cfg = make_config(name)
        warm = Core(cfg, 1)  # the kernels' first compile (backend "auto") is not batch memory
        warm.reset(0)
        warm.step(np.zeros((1, cfg.num_vehicles, 2)))
        tracemalloc.start()
        core = Core(cfg, 8)
        core.reset(0)
        for _ in range(3):
            core.step(np.zeros((8, cfg.num_vehicles, 2)))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= cfg.batch_bytes(8), (name, peak, cfg.batch_bytes(8))


def test_ring_limit_error_names_the_sound_speed():
    """Catches the delay-ring error of a TDMA scenario listing seven fields but not
    sound_speed, the one set to 1e-300 (the travel time is what made the ring huge)."""
    with pytest.raises(ValueError, match="sound_speed=1e-300"):
        make_config("obstacle-real-v1", sound_speed=1e-300)
    with pytest.raises(ValueError, match="sound_speed=1e-300"):
        make_config("keep-v0", delay="acoustic", sound_speed=1e-300)
