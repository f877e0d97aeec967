"""Scenarios, reference paths, events and metrics bookkeeping."""

import numpy as np
import pytest

from uuv_env import list_scenarios, make_env
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.reference import Reference
from uuv_env.scenarios import OBSTACLE_V0_OBSTACLES, get_scenario, register_scenario


@pytest.mark.parametrize("scenario", list_scenarios())
def test_every_scenario_documents_itself(scenario):
    """Catches a scenario registered without the docstring users rely on."""
    sc = get_scenario(scenario)
    doc = sc.doc
    assert scenario in doc and "Episode" in doc


@pytest.mark.parametrize("scenario", list_scenarios())
@pytest.mark.parametrize("n", [4, 9, 12])
def test_scenarios_scale_with_num_vehicles(scenario, n):
    """Catches tasks that only work for the default N (slot count must equal N)."""
    e = make_env(scenario, num_vehicles=n, max_cycles=3)
    obs, _ = e.reset(seed=0)
    assert len(obs) == n
    assert e.core.task.num_slots == n


def test_reference_is_continuous_and_consistent():
    """Catches jumps at segment joints and velocity/acceleration inconsistent with position."""
    ref = Reference(speed=1.2, segments=((5.0, 0.0), (10.0, 0.05), (5.0, -0.1)))
    t = np.linspace(0, 30, 3001)
    s = ref(t)
    dt = t[1] - t[0]
    vel_fd = np.gradient(s.position, dt, axis=0)
    np.testing.assert_allclose(vel_fd[1:-1], s.velocity[1:-1], atol=2e-3)
    assert np.max(np.abs(np.diff(s.position, axis=0))) < 1.2 * dt * 1.01
    np.testing.assert_allclose(np.hypot(*s.velocity.T), 1.2)
    # slot kinematics: finite differences of slot positions match slot velocities
    delta = np.tile(np.array([[5.0, -3.0]]), (len(t), 1, 1))
    pos, vel, acc = s.slots(delta)
    np.testing.assert_allclose(np.gradient(pos[:, 0], dt, axis=0)[1:-1], vel[1:-1, 0], atol=2e-3)
    # accelerations match too, except at the few samples straddling a ramp joint (alpha jumps)
    bad = np.abs(np.gradient(vel[:, 0], dt, axis=0)[1:-1] - acc[1:-1, 0]) > 2e-3
    assert bad.any(axis=-1).sum() <= 2 * len(ref._tp)
    # slot velocities are continuous (ramped turn rates): no jump bigger than a smooth step
    assert np.abs(np.diff(vel[:, 0], axis=0)).max() < 5e-3
    # positions agree with a fine numerical integration of U (cos th, sin th)
    fine = np.linspace(0, 30, 300001)
    th = ref(fine).heading
    p = np.cumsum(np.stack([np.cos(th), np.sin(th)], -1) * 1.2 * (fine[1] - fine[0]), axis=0)
    np.testing.assert_allclose(ref(fine[-1:]).position[0], p[-1], atol=1e-3)


def test_obstacle_scenario_geometry():
    """Catches an obstacle layout that no longer matches its documentation (26 m gap)."""
    ob = OBSTACLE_V0_OBSTACLES
    gap = (ob[0, 1] - ob[0, 2]) - (ob[1, 1] + ob[1, 2])
    assert gap == pytest.approx(26.0)
    sc = get_scenario("obstacle-v0")
    assert sc.reform_times == (115.0,)
    far_side = ob[:2, 0].max() + ob[:2, 2].max()
    assert sc.reference(np.array([115.0])).position[0, 0] > far_side


def test_reform_trigger_replans_from_delayed_knowledge():
    """Catches a reform event that never fires, fires twice, or plans from the true state."""
    cfg = make_config("obstacle-v0", delay="constant", delay_time=1.0, max_cycles=1200)
    core = Core(cfg)
    core.reset(seeds=0)
    calls = []
    real_plan = core.planner.plan

    def spy(positions, task, rng):
        calls.append(positions.copy())
        return real_plan(positions, task, rng)

    core.planner.plan = spy
    steps_to_event = int(round(115.0 / cfg.control_period))
    for _ in range(steps_to_event + 5):
        core.step(np.tile([0.6, 0.0], (1, 9, 1)))
    assert len(calls) == 1
    assert core.state.metrics.trigger_time[0] == pytest.approx(115.0)
    # the leader's picture of the others is 1 s old: it differs from the truth
    true_f = core.scenario.reference(np.array([115.0])).to_formation_frame(
        core.state.phys[:2, 0].T[None])[0]
    assert np.abs(calls[0] - true_f).max() > 0.5


def test_reform_v0_plans_at_reset_and_allocates_groups():
    """Catches reform-v0 skipping the reset plan or leaving sub-formations unfilled."""
    e = make_env("reform-v0")
    e.reset(seed=3)
    group = e.core.state.group[0]
    assert sorted(np.bincount(group).tolist()) == [3, 6]
    slots = e.core.state.delta[0]
    assert len({tuple(np.round(s, 6)) for s in slots}) == 9


def test_formed_bookkeeping():
    """Catches reform_time / reform_path_length recorded when the formation never formed."""
    e = make_env("reform-v0", max_cycles=5)
    e.reset(seed=0)
    while e.agents:
        _, _, _, _, info = e.step({a: np.zeros(2) for a in e.agents})
    i = info["uuv_0"]
    assert i["formed"] is False and i["reform_time"] == -1.0 and i["reform_path_length"] == -1.0
    assert i["path_length_total"] > 0 and i["formation_error"] > e.config.formed_threshold


def test_register_scenario_validates_names():
    """Catches duplicate or unversioned scenario names in the registry."""
    with pytest.raises(ValueError, match="already registered"):
        register_scenario(get_scenario("keep-v0"))
    with pytest.raises(ValueError, match="-v"):
        register_scenario(type(get_scenario("keep-v0"))(name="keep"))


def test_scenario_registry_shares_the_registry_style():
    """Catches a scenario lookup that does not use the project's registry (no "did you mean",
    a different error)."""
    from uuv_env.registry import Registry
    from uuv_env.scenarios import SCENARIOS

    assert isinstance(SCENARIOS, Registry) and SCENARIOS.list() == list_scenarios()
    hint = "unknown scenario 'keep-v9' \\(did you mean 'keep-v.'\\?\\); registered: "
    with pytest.raises(ValueError, match=hint):
        get_scenario("keep-v9")


def test_collisions_counted_once_per_contact():
    """Catches collision counts that grow every step of one contact."""
    e = make_env("keep-v0", max_cycles=20)
    e.reset(seed=0)
    st = e.core.state
    st.phys[0, 0, 1] = st.phys[0, 0, 0] + 0.5  # put vehicle 1 on vehicle 0
    st.phys[1, 0, 1] = st.phys[1, 0, 0]
    st.phys[2:, 0, 1] = st.phys[2:, 0, 0]
    for _ in range(5):
        _, rew, _, _, info = e.step({a: np.zeros(2) for a in e.agents})
    assert info["uuv_0"]["collisions"] == 1
    assert info["uuv_0"]["min_separation_episode"] < 1.6


@pytest.mark.parametrize("scenario", list_scenarios())
def test_no_vehicle_starts_in_contact(scenario):
    """Catches initial states with vehicles already closer than the collision distance, which
    count as a collision at step 1 whatever the policy does."""
    e = make_env(scenario)
    for seed in range(30):
        e.reset(seed=seed)
        x, y = e.core.state.phys[0, 0], e.core.state.phys[1, 0]
        d = np.hypot(x[:, None] - x[None], y[:, None] - y[None]) + np.eye(len(x)) * 1e9
        assert d.min() > e.config.collision_distance, (seed, d.min())


def test_every_builtin_scenario_is_registered_in_one_place():
    """Catches a scenario that exists only through a side-effect import (registered when some
    module happens to be imported) or a family module that registers on its own."""
    import subprocess
    import sys

    from uuv_env.scenarios import BUILTIN, SCENARIOS

    assert [sc.name for sc in BUILTIN] == [name for name in SCENARIOS if name in {s.name for s in BUILTIN}]
    assert {sc.name for sc in BUILTIN} <= set(list_scenarios())
    code = ("import uuv_env, uuv_env.core, uuv_env.scenarios as S; "
            "assert sorted(S.list_scenarios()) == sorted(sc.name for sc in S.BUILTIN), S.list_scenarios()")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_scenario_base_is_abstract():
    """Catches a Scenario without a task that can be built and fails only at reset."""
    from uuv_env.scenarios import Scenario

    with pytest.raises(TypeError, match="abstract"):
        Scenario(name="bare-v0")
