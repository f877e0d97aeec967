"""The numba observe and communicate stages on the v2 information structure, against numpy.

The v2 scenarios read the plan through the leaders' messages (``plan_source="messages"``), range
at the send time (``ranging_time="send"``) and draw a reference per episode; ``delay_range``
draws a delay per episode. Each v2 scenario is rolled out on both backends from the same seeds
with the predictor baseline acting on the observations (and random actions on top of it, so that
the formation is also off its slots), with no delay, a constant 2 s delay and per-episode delays;
observations, rewards, reward terms, the physical state, the held send steps, the receivers' own
send-time positions and the episode metrics must agree bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines import make_policy
from uuv_env import kernels
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.metrics import Metrics

needs_numba = pytest.mark.skipif(not kernels.available(),
                                 reason="numba does not import (a dependency: pip install 'numba>=0.60')")

V2 = ("keep-v2", "reform-v2", "obstacle-v2", "obstacle-real-v2")
#: delay options of the sweep: none, a constant 2 s, and a delay drawn per episode
DELAYS = {"none": dict(delay="none"), "constant-2s": dict(delay="constant", delay_time=2.0),
          "delay_range": dict(delay="constant", delay_range=(0.5, 3.0))}


def _rollout(name: str, backend: str, steps: int, b: int = 2, scripted: bool = True,
             **overrides) -> tuple[list, Core, bool]:
    """The record of a rollout, its core, and whether a neighbour block read a message older
    than the ring (the stale copies). ``scripted``: the predictor baseline plus small random
    actions; else random actions only."""
    core = Core(make_config(name, backend=backend, **overrides), num_envs=b)
    obs = core.reset(seeds=[7, 8][:b])
    policy = make_policy("predictor", core) if scripted else None
    if policy is not None:
        policy.reset(0)
    rng = np.random.default_rng(3)
    record, stale = [obs], False
    for _ in range(steps):
        act = rng.uniform(-1.2, 1.2, (b, core.n, 2)) if policy is None else \
            np.asarray(policy.act_batch(obs), np.float64) + rng.uniform(-0.3, 0.3, (b, core.n, 2))
        r = core.step(np.clip(act, -1.0, 1.0))
        obs = r.obs
        own = core.channel.stale_own
        record += [r.obs, r.reward, *r.terms.values(), r.terminated, r.truncated,
                   core.state.phys.copy(), core.channel.held.copy(),
                   *(() if own is None else (own.copy(),)),
                   *(np.array(getattr(core.state.metrics, f.name)) for f in dataclasses.fields(Metrics))]
        stale |= bool((core.channel.held <= core.state.step[:, None, None] - core.ring).any())
        if r.terminated.any() or r.truncated.any():
            break
    return record, core, stale


def _assert_same(name: str, steps: int, scripted: bool = True, **overrides) -> tuple[Core, bool]:
    want, _, _ = _rollout(name, "numpy", steps, scripted=scripted, **overrides)
    got, core, stale = _rollout(name, "numba", steps, scripted=scripted, **overrides)
    assert len(want) == len(got)
    for k, (a, c) in enumerate(zip(want, got)):
        assert a.dtype == c.dtype and a.shape == c.shape, k
        assert np.array_equal(np.ascontiguousarray(a).view(np.uint8),
                              np.ascontiguousarray(c).view(np.uint8)), f"{name} {overrides}: entry {k}"
    return core, stale


@needs_numba
@pytest.mark.parametrize("delay", list(DELAYS))
@pytest.mark.parametrize("name", V2)
def test_v2_rollouts_are_bit_identical(name, delay):
    core, _ = _assert_same(name, steps=60, **DELAYS[delay])
    assert core.stage_backends["observe"] == core.stage_backends["communicate"] == "numba"


@needs_numba
def test_keep_v2_runs_observe_and_communicate_on_numba():
    """The default configuration (``make_config()`` is keep-v2) runs every stage on the kernels."""
    cfg = make_config(backend="numba")
    assert cfg.scenario == "keep-v2"
    assert set(kernels.plan(cfg).values()) == {"numba"}
    assert set(Core(make_config()).stage_backends.values()) == {"numba"}


@needs_numba
def test_messages_older_than_the_ring_are_read_the_same():
    """Heavy loss and a long delay: held messages outlive the ring, so the neighbour blocks and
    the send-time ranging read the stale copies (``stale`` and ``stale_own``)."""
    _, stale = _assert_same("keep-v2", steps=120, delay="constant", delay_time=1.0, packet_loss=0.7)
    assert stale


#: v2 options beyond the scenarios, with random actions: each run on keep-v2 (or keep-v1 for
#: send-time ranging alone)
OPTIONS = [("keep-v2", dict(obs_frame="world")), ("keep-v2", dict(obs_slot_offset=False)),
           ("keep-v2", dict(ranging_noise=0.0, nav_drift=0.0)),
           ("keep-v2", dict(topology="range", comm_range=12.0)),
           ("keep-v1", dict(ranging_time="send", max_neighbours=4)),
           ("keep-v1", dict(ranging_time="send", obs_frame="world", delay="constant", delay_range=(0.2, 2.0))),
           # the plan through messages from a fixed reference (no bank): numpy evaluates it
           ("keep-v1", dict(plan_source="messages", ranging_time="send")),
           # the plan through messages with max_neighbours keeps the numpy observe stage
           ("keep-v2", dict(max_neighbours=4))]


def _case_id(case: tuple[str, dict]) -> str:
    return ",".join([case[0], *(f"{k}={v}" for k, v in case[1].items())])


@needs_numba
@pytest.mark.parametrize("case", OPTIONS, ids=_case_id)
def test_v2_option_sweep_is_bit_identical(case):
    name, options = case
    core, _ = _assert_same(name, steps=40, scripted=False, **options)
    nearest_plan = core.config.plan_source == "messages" and core.config.max_neighbours is not None
    assert core.stage_backends["observe"] == ("numpy" if nearest_plan else "numba")
    assert core.stage_backends["communicate"] == "numba"


@needs_numba
def test_the_bank_read_in_the_kernels_is_the_numpy_plan_view():
    """Catches a kernel evaluation of the reference bank that differs from numpy's in a bit,
    at send steps inside the table and past its end (the path goes straight on there)."""
    from uuv_env.kernels.plan_bank import broadcast_at, known_plan
    from uuv_env.plan_view import freshest_leader_steps, neighbour_plan, own_plan

    core = Core(make_config("keep-v2", backend="numpy"), num_envs=5)
    core.reset(seeds=list(range(5)))
    refs, period, n = core.references, core.config.control_period, core.n
    rng = np.random.default_rng(1)
    held = rng.integers(0, refs.steps + 50, (5, n, n)).astype(np.int32)
    step = held.max(axis=(1, 2)).astype(np.int32)
    leaders, access = core.pinning > 0, core.access.astype(np.float64)
    delta = rng.normal(0.0, 8.0, (5, n, 2))
    now = rng.normal(size=(4, 5, n, 2))
    vx, vy = rng.normal(size=(5, n)), rng.normal(size=(5, n))
    out = [np.empty((5, n, 2)), np.empty((5, n, 2)), np.empty((5, n)), np.empty((5, n)), np.empty((5, n))]
    known_plan(held, core.pinning.astype(np.float64), access, step, refs.table, period, refs.steps,
               delta, now[0], now[1], vx, vy, *out)
    svel, sacc, heading = own_plan(refs, freshest_leader_steps(held, leaders, access, step), delta, period)
    with_ref = access[None, :, None] > 0
    svel, sacc = np.where(with_ref, now[0], svel), np.where(with_ref, now[1], sacc)
    for got, want in zip(out, (svel, sacc, vx - svel[..., 0], vy - svel[..., 1], heading)):
        assert np.array_equal(got.view(np.uint8), want.view(np.uint8))
    fields = neighbour_plan(refs, held, np.ones(held.shape, bool), period)
    pf = np.empty(6)
    for b, i, j in zip(*(rng.integers(0, s, 200) for s in held.shape)):
        broadcast_at(refs.table, b, held[b, i, j], period, refs.steps, pf)
        assert np.array_equal(pf.view(np.uint8), fields[b, i, j].view(np.uint8)), (b, i, j)


@needs_numba
def test_the_plan_fields_offset_is_the_layouts():
    from uuv_env.kernels.observe import kernel_offsets
    from uuv_env.observations import ObservationLayout

    lay = ObservationLayout(9, 0, slot_offset=True, plan=True)
    assert kernel_offsets(lay).plan == lay.neighbour["plan_heading"].start
    assert kernel_offsets(ObservationLayout(9, 0)).plan == -1


@needs_numba
@pytest.mark.parametrize("draws", [True, False])
def test_the_ranging_noise_is_the_same_drawn_in_the_kernel_or_by_numpy(monkeypatch, draws):
    """Both ways of the ranging noise (the kernel's own draws where numpy's ``log1p`` is the C
    library's, else the numpy function's) give the numpy path's observations."""
    from uuv_env.kernels import probe

    if draws and not probe.log1p_matches():
        pytest.skip("numpy's log1p is not the C library's on this machine")
    monkeypatch.setattr(probe, "log1p_matches", lambda: draws)
    core, _ = _assert_same("keep-v2", steps=30, scripted=False, ranging_noise=0.5, max_neighbours=None)
    assert core.observations._flags.draw == draws
    core, _ = _assert_same("keep-v1", steps=30, scripted=False, ranging_noise=0.5, max_neighbours=3)
    assert core.observations._flags.draw == draws


@needs_numba
def test_the_kept_ranging_draws_follow_the_episodes():
    """The observation kernel keeps its ranging draws between steps and reads a draw back while
    the held message is unchanged (uuv_env/kernels/observe.py); over episodes that end at
    different steps, a reset of one environment mid-episode and a reset reseeded to the seeds
    of the start, the observations stay bit-identical to numpy's."""
    from uuv_env.kernels import probe

    if not probe.log1p_matches():
        pytest.skip("on this machine the kernel adds numpy's draws (the C library's log1p differs)")
    records = {}
    for backend in ("numpy", "numba"):
        core = Core(make_config("keep-v2", backend=backend, max_cycles=12, packet_loss=0.4), num_envs=3)
        rec = [core.reset(seeds=[7, 8, 9])]
        rng = np.random.default_rng(3)
        kept = 0
        for t in range(40):
            before = core.channel.held.copy()
            r = core.step(rng.uniform(-1, 1, (3, core.n, 2)))
            kept += int((core.channel.held == before).sum())
            rec.append(r.obs)
            done = r.terminated | r.truncated
            if t == 5:
                done = done | np.array([False, True, False])
            if done.any():
                rec.append(core.reset(mask=done))
            if t == 30:
                rec.append(core.reset(seeds=[7, 8, 9]))
        records[backend] = rec
        assert kept > 0
    assert core.observations._flags.draw
    for k, (a, c) in enumerate(zip(*records.values(), strict=True)):
        assert np.array_equal(a.view(np.uint8), c.view(np.uint8)), k


@needs_numba
def test_the_drift_kernel_is_the_numpy_drift():
    """uuv_env/kernels/noise.py's drift step equals uuv_env/navigation.py's bit for bit (keys,
    episodes and steps across their range, pinned vehicles included), and the dynamics stage on
    numba uses it where numpy's log1p is the C library's."""
    from uuv_env import navigation
    from uuv_env.kernels import noise, probe

    rng = np.random.default_rng(5)
    b, n = 64, 9
    key = rng.integers(0, 2 ** 63, b, dtype=np.uint64) * np.uint64(2) + np.uint64(1)
    episode = rng.integers(0, 2 ** 31, b).astype(np.int64)
    step = rng.integers(0, 2 ** 31 - 1, b).astype(np.int32)
    free = (rng.uniform(size=n) > 0.3).astype(np.float64)
    want, got = rng.normal(0, 5, (b, n, 2)), None
    got = want.copy()
    navigation.drift_step(want, key, episode, step, 0.07, 0.1, free)
    noise.drift_step(got, key, episode, step, 0.07, 0.1, free)
    assert np.array_equal(want.view(np.uint64), got.view(np.uint64))
    core = Core(make_config("keep-v2", backend="numba"), num_envs=1)
    expected = noise.drift_step if probe.log1p_matches() else navigation.drift_step
    assert core._drift_step is expected


@needs_numba
def test_the_bank_evaluated_in_one_loop_is_the_numpy_bank():
    """uuv_env/kernels/plan_bank.py's ``bank_now`` equals ``ReferenceBank.__call__`` bit for
    bit, inside the table, at its points and past its end."""
    from uuv_env.kernels.plan_bank import bank_now

    core = Core(make_config("keep-v2"), num_envs=6)
    core.reset(seeds=4)
    refs = core.references
    end = refs.steps * refs.period
    for t in (np.zeros(6), np.array([0.05, 0.1, 3.33, 17.0, end - 1e-3, end]),
              np.array([end + 0.04, end + 5.0, 2 * end, 0.3, 1e-12, 59.95])):
        want, got = refs(t), bank_now(refs, t)
        for f in ("position", "heading", "omega", "velocity", "acceleration", "alpha", "speed_rate"):
            a, c = getattr(want, f), getattr(got, f)
            assert a.shape == c.shape and np.array_equal(a.view(np.uint64), c.view(np.uint64)), f
    if core.stage_backends["kinematics"] == "numba":
        assert core._references_now is bank_now


@needs_numba
def test_the_shared_broadcast_plans_and_the_drawn_blocks_are_the_single_evaluations():
    """uuv_env/kernels/plan_bank.py's ``broadcast_kept`` gives ``broadcast_at``'s plan for send
    steps that share a slot of its table (steps a ring length apart) and repeat, and
    uuv_env/kernels/noise.py's ``ranging_draws`` gives ``ranging_draw``'s value of each block,
    read back from the kept draws where the held message is the one drawn for; a prefetch
    changes nothing it points at."""
    import numba

    from uuv_env.kernels._jit import prefetch
    from uuv_env.kernels.noise import ranging_draw, ranging_draws
    from uuv_env.kernels.plan_bank import broadcast_at, broadcast_kept

    core = Core(make_config("keep-v2", backend="numpy"), num_envs=3)
    core.reset(seeds=[1, 2, 3])
    refs, period = core.references, core.config.control_period
    kept_h, kept = np.full(16, -(2 ** 62), np.int64), np.zeros((16, 6))
    got, want = np.empty(6), np.empty(6)
    for h in (0, 16, 0, 5, refs.steps + 40, 5, 21, 21, refs.steps + 40):
        broadcast_kept(refs.table, 1, np.int64(h), period, refs.steps, kept_h, kept, got)
        broadcast_at(refs.table, 1, np.int64(h), period, refs.steps, want)
        assert np.array_equal(got.view(np.uint8), want.view(np.uint8)), h
    rng = np.random.default_rng(2)
    n = 9
    held = rng.integers(0, 50, (3, n, n)).astype(np.int32)
    key = rng.integers(1, 2 ** 62, 3, dtype=np.uint64)
    episode = np.array([0, 4, 9], np.int64)
    cache_h, cache_v = np.full((3, n, n - 1), -(2 ** 62), np.int64), np.zeros((3, n, n - 1, 2), np.float32)
    senders = np.array([0, 1, 2, 3, 5, 6, 7, 8], np.int64)
    out = np.empty((8, 2), np.float32)
    for use_cache in (True, True, False):  # drawn, read back, drawn again without the cache
        ranging_draws(2, 4, 8, senders, held, key, episode, 0.3, cache_h, cache_v, use_cache, out)
        for q, j in enumerate(senders):
            blk = j if j < 4 else j - 1
            want2 = ranging_draw(key[2], episode[2], np.int64(held[2, 4, j]), 4 * (n - 1) + blk, 0.3)
            assert np.array_equal(out[q].view(np.uint32), np.array(want2, np.float32).view(np.uint32))
    assert (cache_h[2, 4] == held[2, 4, senders]).all()

    @numba.njit
    def touched(a):
        for i in range(a.shape[0]):
            prefetch(a, (min(i + 2, a.shape[0] - 1), 0))
        return a.sum()
    a = np.arange(12.0).reshape(4, 3)[:, ::-1]  # a strided view
    assert touched(a) == a.sum() and np.array_equal(a, np.arange(12.0).reshape(4, 3)[:, ::-1])
