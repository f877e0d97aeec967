"""The delayed consensus controller: its delay margin, the linear theory, and the real vehicles."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from baselines.scripted.consensus import (ConsensusPolicy, delay_margin, network_matrix,
                                 simulate_linear_network, tau_star)
from baselines.scripted.base import decode_world, run_batched
from uuv_env import comms, make_env
from uuv_env.core import Core
from uuv_env.dynamics import VehicleParams
from uuv_env.env import make_config
from uuv_env.reference import Reference
from uuv_env.scenarios import get_scenario


def _chain(n: int) -> np.ndarray:
    a = np.zeros((n, n))
    i = np.arange(n - 1)
    a[i, i + 1] = a[i + 1, i] = 1.0
    return a


GRAPHS = {
    "chain": _chain(6),
    "ring": comms.static_adjacency("ring", 6),
    "star": comms.static_adjacency("leader_follower", 6),
    "complete": comms.static_adjacency("complete", 5),
}


# ------------------------------------------------------------------ the bound itself
def test_tau_star_small_lambda_limit_is_pi_over_two_gamma():
    """Catches a bound that mishandles lambda -> 0 (division by lambda in the arctan)."""
    for gamma in (0.5, 1.0, 2.0):
        assert tau_star(0.0, gamma) == pytest.approx(math.pi / (2 * gamma), rel=1e-12)
        assert tau_star(1e-9, gamma) == pytest.approx(math.pi / (2 * gamma), rel=1e-6)


def test_tau_star_puts_a_root_on_the_imaginary_axis():
    """Catches the paper's '+-' sign inside omega: only '+' makes s = i omega a root of
    s^2 + exp(-s tau*) (gamma (1 + lambda) s + lambda) at tau = tau*."""
    for lam in (0.1, 1.0, 4.1149, 10.0):
        for gamma in (0.5, 1.0, 2.0):
            g2 = (1 + lam) ** 2 * gamma ** 2
            omega = math.sqrt((g2 + math.sqrt(g2 * g2 + 4 * lam ** 2)) / 2)
            tau = tau_star(lam, gamma)
            s = 1j * omega
            residual = s * s + np.exp(-s * tau) * (gamma * (1 + lam) * s + lam)
            assert abs(residual) < 1e-9 * max(1.0, omega ** 2)


def test_delay_margin_matches_model_md_ring_example():
    """Catches a wrong Laplacian/pinning matrix: docs/model.md quotes tau* = 0.274 s for a ring of 5
    with a pinned leader and gamma = 1; weights scale the eigenvalues."""
    a = comms.static_adjacency("ring", 5)
    b = comms.pinning_vector((0,), 5)
    assert delay_margin(a, b, 1.0) == pytest.approx(0.2737, abs=5e-4)
    lam = np.linalg.eigvalsh(network_matrix(a, b, coupling=0.3, pinning_gain=0.7))
    assert delay_margin(a, b, 1.0, 0.3, 0.7) == pytest.approx(min(tau_star(lam, 1.0)))
    with pytest.raises(ValueError, match="symmetric"):
        delay_margin(np.triu(np.ones((3, 3)), 1), np.ones(3), 1.0)


# ------------------------------------------------------------------ the linear network
def _peak_ratio(m: np.ndarray, gamma: float, tau: float, n_delays: float = 150.0) -> float:
    """Peak |e'| over the last tenth of the run / over the first tenth."""
    e0 = np.random.default_rng(1).normal(size=len(m))
    _, _, v = simulate_linear_network(m, gamma, tau, e0, np.zeros(len(m)), n_delays * tau, 16)
    k = len(v) // 10
    return float(np.abs(v[-k:]).max() / np.abs(v[:k]).max())


@pytest.mark.parametrize("graph", sorted(GRAPHS))
@pytest.mark.parametrize("pinned", ["leader", "none"])
@pytest.mark.parametrize("gamma", [0.5, 2.0])
def test_linear_delayed_network_converges_below_and_diverges_above_margin(graph, pinned, gamma):
    """Catches a delay margin that is wrong for some graph, pinning or gain: the linear DDE
    e'' = -M e(t - tau) - gamma (I + M) e'(t - tau), integrated with a fine step and a history
    buffer (not the env), must settle at 0.9 tau* and blow up at 1.1 tau*. Without pinning the
    rates are compared (the consensus mode keeps a constant common offset)."""
    a = GRAPHS[graph]
    b = np.zeros(len(a))
    if pinned == "leader":
        b[0] = 1.0
    m = network_matrix(a, b)
    tau = delay_margin(a, b, gamma)
    assert _peak_ratio(m, gamma, 0.9 * tau) < 0.05
    assert _peak_ratio(m, gamma, 1.1 * tau) > 20.0


def test_linear_margin_is_sharp_on_model_md_example():
    """Catches an approximate bound: docs/model.md's check (section 5) (ring of 5, pinned leader, gamma = 1)
    converges at 0.97 tau* and diverges at 1.03 tau*."""
    a, b = comms.static_adjacency("ring", 5), comms.pinning_vector((0,), 5)
    m, tau = network_matrix(a, b), delay_margin(a, b, 1.0)
    assert _peak_ratio(m, 1.0, 0.97 * tau, 400) < 0.2
    assert _peak_ratio(m, 1.0, 1.03 * tau, 400) > 5.0


# ------------------------------------------------------------------ the real vehicles
_WIDE = VehicleParams(u_max=50.0, r_max=50.0, reverse_thrust=1.0)  # actuators never saturate


def _straight_keep():
    """keep-v0 with a straight reference and small initial errors (0.3 m, 0.02 rad)."""
    return dataclasses.replace(get_scenario("keep-v0"), reference=Reference(speed=1.2),
                               init_spread=0.3, init_heading_spread=0.02)


def _vehicle_run(factor: float, seconds: float = 20.0):
    period = 0.01
    base = dict(num_vehicles=5, topology="ring", pinned=(0,), vehicle=_WIDE,
                control_period=period, dt=period, max_cycles=int(seconds / period))
    tau = ConsensusPolicy(make_config("keep-v0", **base), gamma=1.0, warn=False).margin
    cfg = make_config("keep-v0", delay="constant", delay_time=factor * tau, **base)
    pol = ConsensusPolicy(cfg, gamma=1.0, variant="delayed", warn=False)
    run = run_batched(pol, cfg, [3], scenario=_straight_keep())
    err = run.formation_error[:, 0]
    windows = err.reshape(10, -1).max(axis=1)  # peak error in each tenth of the run
    from baselines.scripted.consensus import effective_delay

    # at a 0.01 s control period the effective delay is within 0.015 s of the nominal one
    assert factor * tau <= effective_delay(cfg) <= factor * tau + 0.015
    return windows, run.terminated[0]


def test_vehicles_converge_at_0p8_tau_star():
    """Catches a controller that does not realise the linear law on the vehicles (wrong hand
    point, frame or delay bookkeeping): with the hand-point linearisation, unsaturated
    actuators and a 0.01 s control period, a constant delay of 0.8 tau* still converges."""
    windows, terminated = _vehicle_run(0.8)
    assert not terminated
    assert windows[-1] < 0.25 * windows[0]
    assert np.all(np.diff(windows[2:]) < 0)


def test_vehicles_formation_error_grows_at_1p25_tau_star():
    """Catches a controller whose own state is not delayed like the neighbour terms (that form
    has a different margin): at 1.25 tau* the formation error must grow."""
    windows, _ = _vehicle_run(1.25)
    assert windows[-1] > 3.0 * windows[0]


def test_keep_v0_steady_state_error_below_10cm_without_delay():
    """Catches feed-forward or hand-point bias: keep-v0 on its defaults with delay='none' must
    settle below 0.1 m RMS (last 10 s, straight), and below 0.05 m at the end of both arcs,
    which fails without the sideslip correction (the centre then sits L * beta = 0.08 m off)
    or when the hand point instead of the centre is put on the slot (1 m)."""
    cfg = make_config("keep-v0", delay="none")
    run = run_batched(ConsensusPolicy.tuned(cfg), cfg, [0, 1, 2])
    t, err = run.time, run.formation_error

    def rms(lo: float, hi: float) -> float:
        return float(np.sqrt(np.mean(err[(t > lo) & (t <= hi)] ** 2)))

    assert rms(t[-1] - 10.0, t[-1]) < 0.1
    assert np.all(run.summary["formation_error"] < 0.1)
    assert rms(30.0, 35.0) < 0.05 and rms(60.0, 65.0) < 0.05  # steady left and right turn


# ------------------------------------------------------------------ API behaviour
def test_warns_when_configured_delay_exceeds_margin():
    """Catches a silent controller: keep-v0's default uniform delay (0.3 s) exceeds the margin
    of the paper's unit gains (0.135 s) and must raise a UserWarning, not an error."""
    with pytest.warns(UserWarning, match="delay margin"):
        ConsensusPolicy(make_config("keep-v0"), gamma=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ConsensusPolicy.tuned(make_config("keep-v0"))  # 0.3 s < tau* = 0.50 s: no warning


def test_own_history_returns_the_state_one_message_age_ago():
    """Catches an off-by-one in the own-state history of the delayed variant: under a constant
    delay of d steps, the own error looked up at the neighbours' message age must be the one
    recorded d steps earlier."""
    cfg = make_config("keep-v0", delay="constant", delay_time=0.5)
    core, pol = Core(cfg, 2), ConsensusPolicy.tuned(cfg, warn=False)
    obs = core.reset([0, 1])
    pol.reset([0, 1])
    recorded = []
    for _ in range(12):
        w = decode_world(obs, pol.layout, cfg.obs_frame)
        recorded.append(np.concatenate(pol.hand_errors(w)[:2], axis=-1))
        obs = core.step(pol.act_batch(obs)).obs
    w = decode_world(obs, pol.layout, cfg.obs_frame)
    pol.desired_acceleration(w)
    age = w.nb_age[..., 0]
    assert np.allclose(age, 0.5, atol=1e-6)
    assert np.allclose(pol.own_at(age), recorded[12 - 5], atol=1e-12)


def test_thrust_mode_reproduces_the_envs_accel_mode():
    """Catches frame or normalisation mistakes in the policy's own thrust computation: with
    unsaturated actuators, computing thrust with hand_point_thrust (thrust mode) must fly the
    same trajectory as handing the acceleration to the env (accel mode)."""
    traj = {}
    for mode in ("thrust", "accel"):
        cfg = make_config("keep-v0", delay="none", vehicle=_WIDE, action_mode=mode,
                          accel_max=50.0, max_cycles=100)
        core, pol = Core(cfg, 1), ConsensusPolicy(cfg, gamma=1.0, coupling=0.2, warn=False)
        obs = core.reset([5])
        for _ in range(100):
            obs = core.step(pol.act_batch(obs)).obs
        traj[mode] = core.state.phys.copy()
    assert np.allclose(traj["thrust"], traj["accel"], atol=1e-4)


@pytest.mark.parametrize("variant", ["delayed", "current"])
def test_dict_and_batched_forms_agree(variant):
    """Catches a dict adapter that reorders agents or loses the history: the PettingZoo env
    driven through dicts must see the same actions as the array form on the same obs."""
    env = make_env("keep-v0", max_cycles=30)
    obs, _ = env.reset(seed=4)
    pol_dict = ConsensusPolicy.tuned(env.config, variant=variant)
    pol_arr = ConsensusPolicy.tuned(env.config, variant=variant)
    for _ in range(30):
        arr = np.stack([obs[a] for a in env.possible_agents])[None]
        acts = pol_dict.act(obs)
        ref = pol_arr.act(arr)[0]
        assert set(acts) == set(env.possible_agents)
        for i, agent in enumerate(env.possible_agents):
            assert acts[agent].dtype == np.float32 and acts[agent].shape == (2,)
            assert env.action_space(agent).contains(acts[agent])
            assert np.allclose(acts[agent], ref[i], atol=1e-6)
        obs, *_ = env.step(acts)


@pytest.mark.parametrize("frame", ["body", "world"])
def test_neighbour_hand_errors_equal_the_neighbours_own_delayed(frame):
    """Catches an inexact coupling (own hand point against the neighbours' centre errors, or a
    wrong frame/sign of the broadcast heading): the hand-point error and rate that vehicle i
    forms of j from the delayed message must equal what j computed of itself one message age
    earlier, in straight motion and in a steady turn (keep-v0, constant 0.5 s delay; the
    turn-rate ramps, where slot j's turn rate is approximated by the own, are excluded)."""
    cfg = make_config("keep-v0", delay="constant", delay_time=0.5, obs_frame=frame)
    core, pol = Core(cfg, 1), ConsensusPolicy.tuned(cfg, warn=False)
    obs = core.reset([2])
    pol.reset([2])
    own, worst, centre = [], 0.0, 0.0
    for k in range(340):
        w = decode_world(obs, pol.layout, frame)
        own.append(np.concatenate(pol.hand_errors(w)[:2], axis=-1)[0])
        t = k * cfg.control_period
        if 5.0 <= t < 15.0 or 24.0 <= t < 34.0:  # straight, then steady left turn
            truth = np.stack([own[k - 5][pol.others[i]] for i in range(cfg.num_vehicles)])
            got = np.concatenate(pol.neighbour_hand_errors(w), axis=-1)[0]
            worst = max(worst, float(np.abs(got - truth).max()))
            old = np.concatenate([w.nb_error, w.nb_error_rate], axis=-1)[0]
            centre = max(centre, float(np.abs(old - truth).max()))
        obs = core.step(pol.act_batch(obs)).obs
    assert worst < 2e-3
    assert centre > 0.05  # the centre errors really are a different quantity here


# ------------------------------------------------------------------ delay honesty
def test_effective_delay_rounds_up_and_adds_half_a_period():
    """Catches tables labelled by the nominal delay: the env rounds up to control periods and
    the zero-order hold adds about T/2 (0.8 tau* nominal runs at ~0.9 tau* when T = 0.1 s)."""
    from baselines.scripted.consensus import constant_delay_for, effective_delay

    cfg = make_config("keep-v0", delay="constant", delay_time=0.8 * 0.496)
    assert effective_delay(cfg) == pytest.approx(0.4 + 0.05)
    assert effective_delay(make_config("keep-v0", delay="none")) == pytest.approx(0.05)
    assert effective_delay(make_config("keep-v0", delay="uniform", delay_time=0.31)) \
        == pytest.approx(0.45)
    for eff in (0.25, 0.5, 0.75):
        tau = constant_delay_for(eff, 0.1)
        got = effective_delay(make_config("keep-v0", delay="constant", delay_time=tau))
        assert abs(got - eff) <= 0.05 + 1e-9
    with pytest.raises(ValueError, match="effective"):
        constant_delay_for(float("nan"), 0.1)


def test_saturated_baseline_stays_bounded_beyond_the_margin():
    """Catches a claim the docs make: the tuned (saturated) baseline keeps keep-v1 formed at an
    effective delay of 1.5 tau*, where the linear law is unstable (the unsaturated law's growth
    is checked above)."""
    from baselines.scripted.consensus import constant_delay_for, effective_delay

    base = make_config("keep-v1")
    tau = ConsensusPolicy.tuned(base, warn=False).margin
    cfg = make_config("keep-v1", delay="constant", delay_time=constant_delay_for(1.5 * tau, 0.1))
    assert effective_delay(cfg) > 1.4 * tau
    run = run_batched(ConsensusPolicy.tuned(cfg, warn=False, avoidance=None), cfg, [0, 1, 2])
    assert np.all(run.summary["formed"]) and np.all(run.summary["formation_error"] < 0.6)
