"""Currents in the relative-velocity form: every velocity a vehicle measures or sends is over
ground, so rates are the time derivatives of the positions and errors they belong to."""

import numpy as np
import pytest

from uuv_env.core import Core
from uuv_env.dynamics import PRESETS, derivatives_relative, rk4
from uuv_env.env import make_config

CURRENT = dict(current=(0.2, -0.3), current_amplitude=0.15, current_period=40.0)


def _run(model, steps=120, **kw):
    cfg = make_config("keep-v0", obs_frame="world", current_model=model, delay="none", **CURRENT, **kw)
    core = Core(cfg, 2)
    obs = [core.reset([4, 5])]
    pos, msgs = [core.state.phys[:2].copy()], [core.known()[:, 0].copy()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs.append(core.step(rng.uniform(-0.3, 0.3, (2, 9, 2))).obs)
        pos.append(core.state.phys[:2].copy())
        msgs.append(core.known()[:, 0].copy())
    return core, np.array(obs), np.array(pos), np.array(msgs)


def test_observed_error_rate_is_the_derivative_of_the_observed_error():
    """Catches a rate that leaves the current out (v0 is off by exactly the current)."""
    core, obs, _, _ = _run("relative")
    lay, T = core.layout, core.config.control_period
    e = lay.own_field(obs, "slot_error").astype(float)
    de = lay.own_field(obs, "slot_error_rate").astype(float)
    central = (e[2:] - e[:-2]) / (2 * T)
    assert np.max(np.abs(central - de[1:-1])) < 0.03
    # the kinematic (v0) model reports the water-relative rate: off by about the current
    core0, obs0, _, _ = _run("kinematic")
    e0 = lay.own_field(obs0, "slot_error").astype(float)
    de0 = lay.own_field(obs0, "slot_error_rate").astype(float)
    gap = np.abs((e0[2:] - e0[:-2]) / (2 * T) - de0[1:-1])
    assert np.median(gap) > 0.15


def test_broadcast_velocity_is_the_ground_velocity():
    """Catches a message velocity that is not the finite difference of the positions."""
    core, _, pos, msgs = _run("relative")
    T = core.config.control_period
    vel = (pos[2:] - pos[:-2]) / (2 * T)  # (T, 2, B, N)
    sent = np.moveaxis(msgs[1:-1, ..., 2:4], -1, 1)  # receiver 0's copy, no delay: (T, 2, B, N)
    assert np.max(np.abs(vel - sent)[..., 1:]) < 0.03  # (its own entry is not a message)


@pytest.mark.parametrize("accel", [(0.0, 0.0), (0.01, -0.02)])
def test_rk4_relative_form_matches_the_reference_derivatives(accel):
    """Catches a wrong sign or frame of the current-acceleration term in the fast RK4."""
    p = PRESETS["default"]
    rng = np.random.default_rng(1)
    state = np.stack([rng.normal(0, 5, 4), rng.normal(0, 5, 4), rng.uniform(-3, 3, 4),
                      rng.uniform(0.5, 1.5, 4), rng.normal(0, 0.1, 4), rng.normal(0, 0.1, 4)])
    tau = np.stack([rng.uniform(0, 100, 4), rng.uniform(-10, 10, 4)])
    cur = np.tile(np.array([[0.2], [-0.1]]), (1, 4))
    acc = np.tile(np.array(accel)[:, None], (1, 4))
    fast = rk4(state, tau, 0.01, 10, p, cur, acc)
    ref = state.copy()
    h = 0.01
    for _ in range(10):  # textbook RK4 on the reference derivatives (current held constant)
        k1 = derivatives_relative(ref, tau, p, cur, acc)
        k2 = derivatives_relative(ref + 0.5 * h * k1, tau, p, cur, acc)
        k3 = derivatives_relative(ref + 0.5 * h * k2, tau, p, cur, acc)
        k4 = derivatives_relative(ref + h * k3, tau, p, cur, acc)
        ref = ref + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(fast, ref, atol=1e-9)


def test_scripted_baseline_holds_formation_in_a_current():
    """Catches the baseline's standing offset in a current (1.35-1.59 m with v0's rates)."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.base import run_batched

    cfg = make_config("keep-v1", current=(0.0, 0.3))
    run = run_batched(make_policy("consensus", cfg, warn=False), cfg, list(range(4)))
    assert np.all(run.summary["formation_error"] < 0.5)
