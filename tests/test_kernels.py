"""The numba backend (uuv_env/kernels) against the numpy stages: bit-identical rollouts.

Every registered scenario and a sweep of options run on both backends from the same seeds and
actions; observations, rewards and reward terms, the physical state, the held send steps and the
episode ends must agree bit for bit (the kernels perform the numpy path's floating-point
operations in the same order, with numpy's complex-multiply rounding). The tests that need numba
skip without it; numba is a dependency, so they run wherever it imports (docs/design.md,
"Backends").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uuv_env import kernels
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.metrics import Metrics
from uuv_env.scenarios import list_scenarios

needs_numba = pytest.mark.skipif(not kernels.available(),
                                 reason="numba does not import (a dependency: pip install 'numba>=0.60')")

#: options of the sweep, each run on keep-v0 with both backends
OPTIONS = [
    dict(delay="uniform", delay_time=0.5, packet_loss=0.1),
    dict(action_mode="accel"), dict(action_mode="accel", obs_frame="world"), dict(obs_frame="world"),
    dict(topology="ring"), dict(topology="leader_follower"), dict(topology="range", comm_range=15.0),
    dict(topology="given", adjacency=tuple(tuple(float((i + j) % 3 != 0 and i != j) for j in range(9))
                                          for i in range(9))),
    dict(delay="none"), dict(delay=0.35), dict(delay="acoustic"), dict(delay="acoustic", delay_jitter=0.2),
    dict(current=(0.3, -0.2), current_amplitude=0.2),
    dict(current=(0.3, -0.2), current_amplitude=0.2, current_model="relative"),
    dict(nav_drift=0.05, pinned=(0,)), dict(reference_access="pinned", pinned=(0, 3)),
    dict(max_neighbours=3), dict(max_neighbours=8), dict(max_neighbours=3, topology="range", comm_range=12.0),
    dict(obs_slot_offset=True), dict(obs_slot_offset=True, max_neighbours=4, obs_frame="world"),
    dict(dt=0.05), dict(vehicle="remus100"), dict(num_obstacles_obs=0),
    dict(ranging_noise=0.5), dict(ranging_noise=0.5, max_neighbours=3, obs_frame="world"),
    dict(vehicle="remus100_finned"), dict(vehicle="remus100_finned", dt=0.05, num_vehicles=6),
    dict(vehicle="remus100_finned", current=(0.3, -0.2), current_amplitude=0.2, current_model="relative"),
    dict(vehicle="remus100_finned", current=(0.3, -0.2), current_amplitude=0.2), dict(sonar_range=30.0),
    dict(medium_access="tdma", modem="psk_5k"), dict(medium_access="tdma", modem="micromodem_fsk"),
    # a guard shorter than the spread of delays: packets collide at the receivers
    dict(medium_access="tdma", modem="psk_5k", tdma_guard=0.0, message_bits=450),
    dict(medium_access="tdma", modem="psk_5k", tdma_guard=0.0, message_bits=480, half_duplex=False),
    dict(medium_access="tdma", modem="psk_5k", loss_model="physical", topology="range", comm_range=12.0),
    dict(medium_access="tdma", modem="psk_5k", loss_model="logistic"),
    dict(medium_access="tdma", modem="psk_5k", packet_loss=0.3),
    # configurations that keep a numpy stage: the results must agree all the same
    dict(modem="micromodem_fsk"), dict(medium_access="slotted_aloha", modem="psk_5k"),
    dict(modem="psk_5k", message_period=0.3),
]


def _rollout(name: str, backend: str, steps: int, b: int = 2, **overrides) -> tuple[list, Core]:
    core = Core(make_config(name, backend=backend, **overrides), num_envs=b)
    record = [core.reset(seeds=11)]
    rng = np.random.default_rng(5)
    for _ in range(steps):
        r = core.step(rng.uniform(-1.2, 1.2, (b, core.n, 2)))
        record += [r.obs, r.reward, *r.terms.values(), r.terminated, r.truncated,
                   core.state.phys.copy(), core.channel.held.copy(),
                   *(np.array(getattr(core.state.metrics, f.name)) for f in dataclasses.fields(Metrics))]
        if r.terminated.any() or r.truncated.any():
            break
    return record, core


def _assert_same(name: str, steps: int = 20, **overrides) -> Core:
    want, _ = _rollout(name, "numpy", steps, **overrides)
    got, core = _rollout(name, "numba", steps, **overrides)
    assert len(want) == len(got)
    for k, (a, c) in enumerate(zip(want, got)):
        assert a.dtype == c.dtype and a.shape == c.shape, k
        assert np.array_equal(np.ascontiguousarray(a).view(np.uint8),
                              np.ascontiguousarray(c).view(np.uint8)), f"{name} {overrides}: entry {k}"
    return core


@needs_numba
@pytest.mark.parametrize("name", list_scenarios())
def test_every_scenario_is_bit_identical(name):
    _assert_same(name)


@needs_numba
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items())[:60])
def test_option_sweep_is_bit_identical(options):
    _assert_same("keep-v0", steps=150 if "modem" in options else 30, **options)


@needs_numba
def test_obstacles_and_reform_with_world_frame_and_drift():
    _assert_same("obstacle-v0", steps=40, obs_frame="world", nav_drift=0.05, pinned=(0,))
    _assert_same("reform-v0", steps=40, max_neighbours=4, obs_slot_offset=True)


@needs_numba
def test_limits_that_round_to_zero_agree_in_value_though_not_in_the_sign_of_zero():
    """Why the sweep leaves out observation limits below float32's range: the bounds are then
    -0.0 and +0.0, and the clip ends on ties of zeros of opposite signs. numpy's fmin/fmax
    settle such a tie by position (the bound in their vector lanes, the value in the loop's
    scalar tail, so which entries get -0.0 depends on the vector width and the array length);
    the kernel always keeps the value. The signs could only be made to agree by changing the
    numpy path's zeros (normal observations hold many -0.0), which the pinned digests fix.
    Everything else must still agree: every entry in value (+0.0 == -0.0), and the bits
    wherever the entry is not a zero."""
    limits = dict(obs_position_limit=1e-300, obs_velocity_limit=1e-300, obs_age_limit=1e-300)
    want, _ = _rollout("keep-v0", "numpy", 5, **limits)
    got, _ = _rollout("keep-v0", "numba", 5, **limits)
    assert len(want) == len(got)
    for k, (a, c) in enumerate(zip(want, got)):
        assert a.dtype == c.dtype and np.array_equal(a, c, equal_nan=a.dtype.kind == "f"), k
        if a.dtype.kind == "f":
            bits = np.ascontiguousarray(a).view(np.uint8).reshape(*a.shape, -1)
            other = (bits != np.ascontiguousarray(c).view(np.uint8).reshape(*c.shape, -1)).any(-1)
            assert not (other & ~(a == 0)).any(), k


#: sonar options of the sweep, each run on obstacle-v0 with both backends
#: (ranges that reach the obstacles from the start, so that some are seen and some are not)
SONAR = [dict(sonar_range=100.0), dict(sonar_range=100.0, obs_frame="world"),
         dict(sonar_range=90.0, sonar_range_noise=0.5, nav_drift=0.05, pinned=(0,)),
         dict(sonar_range=100.0, num_obstacles_obs=1),
         dict(sonar_range=95.0, sonar_fov=1.0, num_obstacles_obs=5)]


@needs_numba
@pytest.mark.parametrize("options", SONAR, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items())[:60])
def test_sonar_sweep_is_bit_identical(options):
    core = _assert_same("obstacle-v0", steps=60, **options)
    assert core.stage_backends["observe"] == "numba"
    seen = core.sonar.seen
    assert seen.any() and not seen.all(), "the rollout must see some obstacles and miss others"


@needs_numba
@pytest.mark.parametrize("n", [2, 7, 8, 9, 16, 17, 129, 130, 255, 256, 300, 512])
def test_row_sum_is_numpys_sum(n):
    from uuv_env.kernels.metrics import row_sum

    rows = np.random.default_rng(n).exponential(size=(50, n)) ** 3
    want = rows.sum(axis=1)
    assert np.array_equal([row_sum(r, n) for r in rows], want)


@needs_numba
@pytest.mark.parametrize("shape", [(1, 1), (3, 4), (5, 7), (2, 13)])
def test_finned_kernel_is_finned_rk4(shape):
    """Several substeps, every vehicle count modulo 4 (the BLAS product's blocks), yaw rates
    beyond the Taylor range, the rudder slewing both ways, with and without a varying current."""
    from uuv_env import finned
    from uuv_env.kernels.finned import FinnedKernel

    p = finned.FINNED_PRESETS["remus100_finned"]
    rng = np.random.default_rng(shape[1])
    state = np.stack([rng.normal(0, 20, shape), rng.normal(0, 20, shape), rng.uniform(-4, 4, shape),
                      rng.uniform(-1, 3, shape), rng.normal(0, 0.5, shape), rng.normal(0, 2.0, shape)])
    inputs = np.stack([rng.uniform(p.tau_u_min, p.tau_u_max, shape), rng.uniform(-0.5, 0.5, shape)])
    rudder = rng.uniform(-p.rudder_max, p.rudder_max, shape)
    kernel = FinnedKernel(p)
    for cur in (None, (rng.normal(0, 0.3, (2, *shape)), rng.normal(0, 0.05, (2, *shape)))):
        args = (state, inputs, 0.1, 3, p, rudder) + (() if cur is None else cur)
        want, got = finned.rk4(*args), kernel(*args)
        for a, c in zip(want, got):
            assert np.array_equal(a.view(np.uint64), c.view(np.uint64))
    with pytest.raises(ValueError, match="other parameters"):
        kernel(state, inputs, 0.1, 1, finned.FinnedParams(t_yaw=2.0), rudder)


@needs_numba
def test_obstacle_real_runs_every_stage_on_numba():
    """Finned vehicle, sonar and TDMA on the 80 bit/s modem: all on the kernels, bit-identical
    over several TDMA frames, with sonar fixes and delivered packets along the way."""
    core = _assert_same("obstacle-real-v1", steps=150)
    assert set(core.stage_backends.values()) == {"numba"}
    assert core.sonar.seen.any() and (core.channel.held > 0).any()


@needs_numba
def test_a_blow_up_ends_the_same_way():
    """A state beyond STATE_LIMIT: same reason and the same kept state on both backends."""
    out = []
    for backend in ("numpy", "numba"):
        core = Core(make_config("keep-v0", backend=backend), num_envs=2)
        core.reset(seeds=3)
        core.state.phys[3, 1] = 2e6  # surge far beyond any physical value in environment 1
        r = core.step(np.zeros((2, core.n, 2)))
        out.append((r.reason, r.terminated, core.state.phys.copy()))
    assert out[0][0] == out[1][0] == ["", "state_out_of_bounds"]
    assert np.array_equal(out[0][1], out[1][1]) and np.array_equal(out[0][2], out[1][2])


@needs_numba
def test_stage_backends_name_the_numpy_fallbacks():
    full = Core(make_config("keep-v0", backend="numba")).stage_backends
    assert set(full) == {"dynamics", "kinematics", "communicate", "score", "observe"}
    assert set(full.values()) == {"numba"}
    for option in (dict(vehicle="remus100_finned"), dict(sonar_range=30.0),
                   dict(medium_access="tdma", modem="micromodem_fsk")):
        assert Core(make_config("obstacle-v0", backend="numba", **option)).stage_backends == full, option
    backends = Core(make_config("obstacle-v0", backend="numba", modem="micromodem_fsk")).stage_backends
    assert backends["communicate"] == "numpy" and list(backends.values()).count("numpy") == 1
    assert Core(make_config("keep-v0", backend="auto")).backend == "numba"


@needs_numba
def test_the_complex_rounding_of_this_numpy_is_known():
    from uuv_env.kernels.probe import complex_rounding

    assert complex_rounding() in ("fused", "plain")


@needs_numba
def test_pettingzoo_env_runs_on_numba():
    from uuv_env import make_env

    env = make_env("keep-v0", backend="numba")
    obs, _ = env.reset(seed=0)
    ref = make_env("keep-v0", backend="numpy")
    want, _ = ref.reset(seed=0)
    acts = {a: np.full(2, 0.3, np.float32) for a in env.possible_agents}
    for _ in range(5):
        obs = env.step(acts)[0]
        want = ref.step(acts)[0]
    assert all(np.array_equal(obs[a], want[a]) for a in env.possible_agents)


def test_default_backend_is_auto_and_bad_values_are_named():
    """Catches the default falling back to the slow path where numba imports, or a bad value
    accepted."""
    assert make_config("keep-v0").backend == "auto"
    want = "numba" if kernels.available() else "numpy"
    assert Core(make_config("keep-v0")).stage_backends == kernels.plan(make_config("keep-v0", backend=want))
    assert set(Core(make_config("keep-v0", backend="numpy")).stage_backends.values()) == {"numpy"}
    with pytest.raises(ValueError, match="backend"):
        make_config("keep-v0", backend="fortran")


def test_numba_without_numba_raises_a_clear_error(monkeypatch):
    monkeypatch.setattr(kernels, "available", lambda: False)
    with pytest.raises(ImportError, match="numba does not import"):
        Core(make_config("keep-v0", backend="numba"))
    assert Core(make_config("keep-v0", backend="auto")).backend == "numpy"
    assert Core(make_config("keep-v0")).backend == "numpy"


def test_the_cache_directory_is_a_user_directory_the_variables_move(monkeypatch, tmp_path):
    """Catches the machine code cached next to the installed package (read-only site-packages)
    or the documented variables not moving it."""
    for var in ("UUV_ENV_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert kernels.cache_dir() == str(tmp_path / ".cache" / "uuv-env" / "numba")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert kernels.cache_dir() == str(tmp_path / "xdg" / "uuv-env" / "numba")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nb"))
    assert kernels.cache_dir() == str(tmp_path / "nb")
    monkeypatch.setenv("UUV_ENV_CACHE_DIR", str(tmp_path / "uuv"))
    assert kernels.cache_dir() == str(tmp_path / "uuv")


@needs_numba
def test_the_first_compile_says_so_once_and_a_second_process_loads_the_cache(tmp_path):
    """Catches a silent minute-long first compile, a notice on every kernel, or a cache that a
    second process does not find (two small kernels compiled through uuv_env/kernels/_jit.py)."""
    import os
    import subprocess
    import sys

    (tmp_path / "tiny_kernels.py").write_text(
        "from uuv_env.kernels._jit import jit\n"
        "@jit\ndef one(x):\n    return x + 1.0\n"
        "@jit\ndef two(x):\n    return x * 2.0\n"
        "print(one(1.0) + two(2.0), one.stats.cache_hits[one.signatures[0]] if one.signatures else -1)\n")
    env = {**os.environ, "UUV_ENV_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", "import tiny_kernels"], env=env, cwd=tmp_path,
                           capture_output=True, text=True, check=True) for _ in range(2)]
    first, second = runs
    notice = [line for line in first.stderr.splitlines() if line.startswith("uuv-env: compiling")]
    assert len(notice) == 1 and "once" in notice[0] and str(tmp_path / "cache") in notice[0], first.stderr
    assert first.stdout.split() == ["6.0", "0"] and second.stdout.split() == ["6.0", "1"]
    assert "compiling" not in second.stderr, second.stderr
    assert any((tmp_path / "cache").rglob("*.nbi"))


def test_build_stages_follows_the_plan():
    """Catches a stage built on another backend than ``kernels.plan`` says (the core takes its
    stage objects from ``kernels.build_stages`` and names no stage class itself)."""
    from uuv_env.channel import AcousticChannel
    from uuv_env.observations import ObservationBuilder
    from uuv_env.plant import Plant

    for backend in ("numpy", "numba") if kernels.available() else ("numpy",):
        cfg = make_config("obstacle-v0", backend=backend, modem="micromodem_fsk")
        stages = kernels.build_stages(cfg, 2, np.zeros((0, 3)))
        assert stages.backends == kernels.plan(cfg)
        for stage, obj, base in (("dynamics", stages.plant, Plant),
                                 ("communicate", stages.channel, AcousticChannel),
                                 ("observe", stages.observations, ObservationBuilder)):
            assert isinstance(obj, base)
            assert (type(obj) is base) == (stages.backends[stage] == "numpy"), (backend, stage)
        core = Core(cfg, num_envs=2)
        assert core.stage_backends == stages.backends and type(core.channel) is type(stages.channel)


@needs_numba
def test_the_cache_key_follows_the_constants_and_helpers_a_kernel_reads(monkeypatch):
    """Catches stale machine code loaded from the cache after an offset of the numpy modules or
    a jitted helper in another file changed (numba's own key covers only the kernel's file)."""
    from uuv_env.kernels import _complex, observe
    from uuv_env.kernels._jit import fingerprint

    base = fingerprint(observe._build.py_func)
    assert fingerprint(observe._build.py_func) == base
    monkeypatch.setattr(observe, "_AGE", observe._AGE + 1)  # read by _build itself
    assert fingerprint(observe._build.py_func) != base
    monkeypatch.undo()
    monkeypatch.setattr(observe, "_HEADING", observe._HEADING + 2)  # read by the inlined _own
    assert fingerprint(observe._build.py_func) != base
    monkeypatch.undo()
    monkeypatch.setattr(_complex.cmul, "py_func", lambda ar, ai, br, bi, fused: (ar, ai))  # a helper
    assert fingerprint(observe._build.py_func) != base


@needs_numba
def test_the_observation_kernel_takes_its_offsets_from_the_layout():
    """Catches offsets the kernel would write that are not the layout's (every optional field)."""
    from uuv_env.kernels.observe import kernel_offsets
    from uuv_env.observations import ObservationLayout

    lay = ObservationLayout(9, 3, slot_offset=True, max_neighbours=4)
    off = kernel_offsets(lay)
    assert (off.nb_start, off.nb_size, off.ob_start) == (lay.neighbour_start, lay.neighbour_size,
                                                         lay.obstacle_start)
    assert (off.slot_offset, off.vehicle_id, off.present) == tuple(
        lay.neighbour[f].start for f in ("slot_offset", "vehicle_id", "present"))
    assert kernel_offsets(ObservationLayout(9, 0)).slot_offset == -1


@needs_numba
@pytest.mark.parametrize("copy", ["pickle", "deepcopy"])
def test_a_copied_numba_env_stays_bit_identical(copy):
    """Catches a kernel stage whose arrays stop sharing memory when the environment is copied
    (SuperSuit pickles every environment it vectorises): the channel's ring and its numpy view
    came apart, and the kernels wrote one while the numpy methods read the other."""
    import copy as copying
    import pickle

    from uuv_env import make_env

    kw = dict(delay="uniform", delay_time=0.5, packet_loss=0.2, max_cycles=20)
    envs = [make_env("keep-v0", backend=b, **kw) for b in ("numpy", "numba")]
    envs[1] = pickle.loads(pickle.dumps(envs[1])) if copy == "pickle" else copying.deepcopy(envs[1])
    assert envs[1].core.stage_backends["communicate"] == "numba"
    obs = [e.reset(seed=3)[0] for e in envs]
    rng = np.random.default_rng(0)
    for _ in range(15):
        assert all(np.array_equal(obs[0][a], obs[1][a]) for a in envs[0].agents)
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in envs[0].agents}
        obs = [e.step(acts)[0] for e in envs]
