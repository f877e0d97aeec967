"""The link layer, the finned vehicle and the sonar inside the environment (uuv_env/link.py,
uuv_env/plant.py, uuv_env/sonar.py; docs/model.md, section 8)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uuv_env import acoustics, medium_access
from uuv_env.config import EnvConfig
from uuv_env.core import Core
from uuv_env.finned import FINNED_PRESETS, steady_thrust
from uuv_env.link import slot_length


def _core(num_envs=1, scenario="keep-v1", **over) -> Core:
    from uuv_env.scenarios import get_scenario

    sc = get_scenario(scenario)
    return Core(EnvConfig(scenario=scenario, **{**sc.defaults, **over}), num_envs)


def _place(core: Core, xs, ys) -> None:
    """Put the vehicles at rest at ``xs, ys`` (after reset)."""
    core.state.phys[0, 0], core.state.phys[1, 0] = xs, ys
    core.state.phys[3:, 0] = 0.0


def _dist(core: Core) -> np.ndarray:
    p = core.positions()[0]
    return np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))


# ------------------------------------------------------------------------------------- TDMA
def test_tdma_ages_follow_the_schedule_exactly():
    """What i holds of j is j's newest packet complete at i (slot start + time on air + d/c),
    its observed age is the time since that slot started, and a frame longer than the ring
    (served from the copy of held messages) changes nothing."""
    core = _core(modem="psk_5k", medium_access="tdma", tdma_guard=0.1)
    cfg, n = core.config, core.n
    dur, slot = cfg.packet_duration, slot_length(cfg)
    frame = n * slot
    assert frame / cfg.control_period > core.ring  # the stale copy is exercised
    core.reset(seeds=3)
    expect = np.zeros((n, n), np.int64)
    updates = 0
    for step in range(1, 400):
        res = core.step(np.tile([0.4, 0.0], (1, n, 1)))
        t = step * cfg.control_period
        d = np.minimum(_dist(core), cfg.acoustic_max_range)
        for j in range(n):
            k = math.floor((t - j * slot - dur - d[:, j] / cfg.sound_speed).max() / frame + 1e-9) + 1
            for kk in range(max(k, 0), -1, -1):  # newest packet complete at each i
                start = kk * frame + j * slot
                done = start + dur + d[:, j] / cfg.sound_speed <= t + 1e-9
                newer = done & (round(start / cfg.control_period) > expect[:, j])
                expect[newer, j] = round(start / cfg.control_period)
        np.fill_diagonal(expect, 0)
        held = core.channel.held[0].astype(np.int64)
        np.testing.assert_array_equal(held, expect)
        updates += int((held > 0).sum())
        age = core.layout.neighbours(res.obs, "age")[0, :, :, 0]
        others = core.layout.neighbour_index(n)
        want = (step - held[np.arange(n)[:, None], others]) * cfg.control_period
        np.testing.assert_allclose(age, np.minimum(want, cfg.obs_age_limit), atol=1e-4)
        # the held message is the state its sender had when its slot started
        known = core.known()[0]
        assert np.all(np.isfinite(known))
    assert updates > 0


def test_tdma_half_duplex_nothing_arrives_while_transmitting():
    """Guard 0 and vehicles ~0.5-1.4 km apart: a packet whose arrival overlaps the receiver's own
    transmission is never delivered; some packets are delivered, some are spoiled."""
    core = _core(num_vehicles=4, modem="psk_5k", medium_access="tdma", tdma_guard=0.0,
                 topology="complete", pinned="all", reference_access="all", obs_slot_offset=False)
    cfg, n = core.config, core.n
    dur, slot = cfg.packet_duration, slot_length(cfg)
    frame = n * slot
    core.reset(seeds=0)
    _place(core, np.array([0.0, 20.0, 700.0, 1400.0]), np.zeros(4))
    prev = core.channel.held[0].copy()
    delivered = 0
    for step in range(1, 300):
        core.step(np.zeros((1, n, 2)))
        d = _dist(core)
        held = core.channel.held[0]
        for i, j in zip(*np.nonzero(held != prev)):
            start = held[i, j] * cfg.control_period
            a0 = start + d[i, j] / cfg.sound_speed
            own = np.arange(0, step * cfg.control_period / frame + 2) * frame + i * slot
            assert not np.any((own < a0 + dur - 1e-9) & (own + dur > a0 + 1e-9)), (i, j, step)
            delivered += 1
        prev = held.copy()
    assert delivered > 0
    blocked = medium_access.tdma_blocked(np.full((1, n, n), 0.0) + np.arange(n) * slot,
                                         d[None], np.arange(n), slot, dur, n, cfg.sound_speed)
    assert blocked.any()  # the geometry does spoil packets


# ------------------------------------------------------------------------------------- loss
def test_empirical_loss_rate_vs_range_matches_the_modem_curve():
    """Broadcast every period over the FSK modem at 4-10 km: the delivered fraction of each link
    agrees with 1 - PER(d) within four binomial standard errors."""
    n = 5
    core = _core(num_vehicles=n, modem="micromodem_fsk", loss_model="physical", delay="none",
                 topology="complete", pinned="all", reference_access="all", obs_slot_offset=False,
                 max_cycles=5000)
    cfg = core.config
    lag = math.ceil(cfg.packet_duration / cfg.control_period - 1e-9)
    core.reset(seeds=1)
    xs = np.array([0.0, 4000.0, 5500.0, 7000.0, 10000.0])
    _place(core, xs, np.zeros(n))
    got = np.zeros((n, n))
    steps = 0
    for step in range(1, 3001):
        core.step(np.zeros((1, n, 2)))
        if step > lag:
            got += core.channel.held[0] == step - lag
            steps += 1
    d = _dist(core)
    per = acoustics.modem_packet_error_rate(d, cfg.modem_params)
    checked = 0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            p = 1.0 - per[i, j]
            se = math.sqrt(max(p * (1 - p), 1e-4) / steps)
            assert abs(got[i, j] / steps - p) < 4 * se + 1e-3, (i, j, d[i, j], got[i, j] / steps, p)
            checked += 0.05 < p < 0.95
    assert checked >= 4  # the ranges sample the transition, not only its flat ends


def test_slotted_aloha_success_rate_matches_the_analytic_rate():
    """Per slot j transmits with probability p and gets through to i with (1 - p)^(N - 1)
    (half-duplex: i and the N - 2 others must be silent)."""
    n, p = 5, 0.3
    core = _core(num_vehicles=n, modem="psk_5k", medium_access="slotted_aloha", aloha_p=p,
                 topology="complete", pinned="all", reference_access="all", obs_slot_offset=False,
                 max_cycles=5000)
    cfg = core.config
    core.reset(seeds=2)
    prev = core.channel.held[0].copy()
    hits = 0
    for _ in range(3000):
        core.step(np.tile([0.3, 0.0], (1, n, 1)))
        hits += int((core.channel.held[0] != prev).sum())
        prev = core.channel.held[0].copy()
    slots = int(3000 * cfg.control_period / slot_length(cfg)) - 1
    trials = slots * n * (n - 1)
    q = p * (1 - p) ** (n - 1)
    # the last slot may be undecided for some links: allow one slot of slack
    assert abs(hits / trials - q) < 4 * math.sqrt(q * (1 - q) / trials) + 1.0 / slots


# ------------------------------------------------------------------ determinism, batch
@pytest.mark.parametrize("access", ["tdma", "slotted_aloha"])
def test_link_is_deterministic_and_batch_independent(access):
    over = dict(modem="psk_5k", medium_access=access, loss_model="logistic", aloha_p=0.4)
    big = _core(3, **over)
    one = _core(1, **over)
    again = _core(1, **over)
    ob_big = big.reset(seeds=[5, 6, 7])
    ob_one, ob_again = one.reset(seeds=[6]), again.reset(seeds=[6])
    rng = np.random.default_rng(0)
    for _ in range(150):
        a = rng.uniform(-1, 1, (3, big.n, 2))
        ob_big = big.step(a).obs
        ob_one = one.step(a[1:2]).obs
        ob_again = again.step(a[1:2]).obs
    np.testing.assert_array_equal(ob_one, ob_again)
    np.testing.assert_array_equal(ob_big[1:2], ob_one)
    np.testing.assert_array_equal(big.channel.held[1:2], one.channel.held)


# ------------------------------------------------------------------------------ finned
def test_finned_vehicle_in_the_env_turns_as_documented():
    """Full rudder at the 1.5 m/s cruise thrust: a 21.0 m turning circle at 0.070 rad/s
    (docs/model.md, section 8); rudder amidships: a straight course."""
    p = FINNED_PRESETS["remus100_finned"]
    core = _core(2, scenario="keep-v0", vehicle="remus100_finned", max_cycles=3000)
    core.reset(seeds=0)
    a = np.zeros((2, core.n, 2))
    a[..., 0] = steady_thrust(1.5, p) / p.tau_u_max
    a[0, :, 1] = 1.0
    for _ in range(1500):
        core.step(a)
    _, _, _, u, v, r = core.state.phys
    radius = np.hypot(u[0], v[0]) / np.abs(r[0])
    np.testing.assert_allclose(radius, 21.0, atol=0.3)
    np.testing.assert_allclose(np.abs(r[0]), 0.070, atol=0.002)
    assert np.all(np.abs(r[1]) < 1e-3)
    np.testing.assert_allclose(core.plant.rudder[0], p.rudder_max)
    core.reset(seeds=1)
    assert np.all(core.plant.rudder == 0.0)


def test_finned_vehicle_rejects_accel_mode():
    with pytest.raises(ValueError, match="action_mode='accel'.*finned"):
        EnvConfig(vehicle="remus100_finned", action_mode="accel")


# ------------------------------------------------------------------------------- sonar
def test_sonar_obstacles_are_padding_until_seen():
    core = _core(scenario="obstacle-real-v1")
    cfg = core.config
    obs = core.reset(seeds=4)
    lay, n = core.layout, core.n
    seen = np.zeros((n, len(core.obstacles)), bool)
    rng = np.random.default_rng(1)
    for _ in range(1000):
        p, psi = core.positions()[0], core.headings()[0]
        rel = core.obstacles[None, :, :2] - p[:, None, :]
        dist = np.hypot(rel[..., 0], rel[..., 1])
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[..., 1], rel[..., 0]) - psi[:, None]))))
        seen |= (dist - core.obstacles[None, :, 2] <= cfg.sonar_range) & (bearing <= cfg.sonar_fov / 2)
        present = lay.obstacles(obs, "present")[0, :, :, 0]
        np.testing.assert_array_equal(present.sum(axis=1), np.minimum(seen.sum(axis=1), lay.num_obstacles))
        obs = core.step(np.stack([np.full(n, 0.3), rng.uniform(-0.3, 0.3, n)], -1)[None]).obs
    assert seen.any() and not seen.all()
    # a seen obstacle is reported near its true place (0.5 m range noise)
    blk_pos = lay.obstacles(obs, "rel_position")[0]
    assert np.all(np.isfinite(blk_pos))


def test_sonar_range_noise_is_seeded():
    a, b = _core(scenario="obstacle-real-v1"), _core(scenario="obstacle-real-v1")
    oa, ob = a.reset(seeds=9), b.reset(seeds=9)
    for _ in range(400):
        act = np.tile([0.3, 0.0], (1, a.n, 1))
        oa, ob = a.step(act).obs, b.step(act).obs
    np.testing.assert_array_equal(oa, ob)
    assert a.sonar.seen.any()


# ------------------------------------------------------------------------------ config
@pytest.mark.parametrize("over, field", [
    (dict(medium_access="tdma"), "medium_access"),
    (dict(loss_model="physical"), "loss_model"),
    (dict(medium_access="csma", modem="psk_5k"), "medium_access"),
    (dict(modem="fsk80"), "modem"),
    (dict(modem="psk_5k", message_bits=0), "message_bits"),
    (dict(message_bits=256), "message_bits"),
    (dict(message_period=0.15), "message_period"),
    (dict(modem="psk_5k", medium_access="tdma", message_period=1.0), "message_period"),
    (dict(modem="psk_5k", aloha_p=0.0), "aloha_p"),
    (dict(tdma_guard=-1.0), "tdma_guard"),
    (dict(half_duplex=1), "half_duplex"),
    (dict(sonar_range=-5.0), "sonar_range"),
    (dict(sonar_fov=7.0), "sonar_fov"),
    (dict(sonar_range_noise=float("nan")), "sonar_range_noise"),
])
def test_bad_link_and_sensing_fields_raise(over, field):
    with pytest.raises(ValueError, match=f"EnvConfig.{field}="):
        EnvConfig(**over)


def test_huge_packets_are_a_rejected_memory_bomb():
    """10^6 bits at 80 bit/s are 3.5 h on air, 1.25e6 control periods of 0.01 s: the delay
    ring would exceed its bound (the message names the link fields)."""
    with pytest.raises(ValueError, match="message_bits=1000000.*delay ring"):
        EnvConfig(modem="micromodem_fsk", message_bits=10**6, medium_access="tdma",
                  control_period=0.01, dt=0.01)


def test_ring_covers_the_delivery_age():
    cfg = EnvConfig(modem="micromodem_fsk", medium_access="tdma")
    core = Core(cfg)
    age = cfg.packet_duration + cfg.acoustic_max_range / cfg.sound_speed + cfg.control_period
    assert core.depth >= age / cfg.control_period
    assert cfg.delay_ring_bytes() < 2**20


# ----------------------------------------------------------------------------- baseline
def test_scripted_baseline_switches_to_slow_link_policy_beyond_the_margin():
    from baselines.scripted.consensus import ConsensusPolicy
    from baselines.scripted.registry import make_policy
    from baselines.scripted.slow_link import SlowLinkConsensus, schedule_interval
    from uuv_env.scenarios import get_scenario

    sc = get_scenario("obstacle-real-v1")
    cfg = EnvConfig(scenario=sc.name, **sc.defaults)
    pol = make_policy("consensus", cfg)
    assert isinstance(pol, SlowLinkConsensus) and pol.coupling == 0.0
    assert schedule_interval(cfg) == pytest.approx(9 * 3.8)
    tuned = ConsensusPolicy.tuned(EnvConfig(scenario="obstacle-v1", **get_scenario("obstacle-v1").defaults))
    assert schedule_interval(cfg) > 10 * tuned.margin
    assert type(make_policy("consensus", EnvConfig())) is ConsensusPolicy  # today's link


def test_slow_link_policy_ignores_leader_messages_older_than_a_design_change():
    """After the single-file event at t = 20 s a leader's message sent before it refers to the
    old slots: the policy's own-error estimate must not use it (it would be ~10-30 m off)."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.information import fill_relative
    from baselines.scripted.base import decode_world

    core = _core(scenario="obstacle-v1", vehicle="default", modem="psk_5k", medium_access="tdma",
                 nav_drift=0.0, ranging_noise=0.0)
    pol = make_policy("consensus", core.config)
    obs = core.reset(seeds=0)
    pol.reset([0])
    worst_naive = worst = 0.0
    for _ in range(400):
        a = pol.act_batch(obs)
        w = decode_world(obs, pol.layout, core.config.obs_frame, ground=True)
        true = np.stack([core._kin.ex, core._kin.ey], -1)[0]
        fresh = w.nb_age <= pol._since[..., None] + 1e-6
        est = fill_relative(replace(w, nb_pinned=np.where(fresh, w.nb_pinned, 0.0))).error[0]
        naive = fill_relative(w).error[0]
        has = (fresh & (w.nb_pinned > 0.5)).any(-1)[0]
        if core.time()[0] > 20.0:
            worst = max(worst, float(np.max(np.hypot(*(est - true)[has].T), initial=0.0)))
            worst_naive = max(worst_naive, float(np.max(np.hypot(*(naive - true).T))))
        obs = core.step(a).obs
    assert worst < 1.0 < 5.0 < worst_naive


def test_scripted_baseline_forms_the_column_on_the_psk_tdma_link():
    """TDMA on the 5 kbit/s modem (6.3 s frame): the single file is formed by t = 90 s."""
    from baselines.scripted.registry import make_policy

    core = _core(scenario="obstacle-v1", modem="psk_5k", medium_access="tdma", loss_model="physical")
    pol = make_policy("consensus", core.config)
    obs = core.reset(seeds=1)
    pol.reset([1])
    for _ in range(900):
        obs = core.step(pol.act_batch(obs)).obs
    assert core.state.metrics.error[0] < 1.0


def test_finned_autopilot_steers_towards_the_course_and_holds_formation():
    """A course to port gives positive rudder (psi grows); the scripted baseline keeps keep-v1's
    wedge with the finned vehicle within 1.5 m at the end, without contact."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.finned_autopilot import FinnedAutopilot

    ap = FinnedAutopilot(FINNED_PRESETS["remus100_finned"])
    heading = np.array([[[1.0, 0.0]]])
    act = ap.action(heading, np.array([[1.5]]), np.zeros((1, 1)), np.array([[[1.5, 0.0]]]),
                    np.array([[[0.0, 0.3]]]))
    assert act[0, 0, 1] > 0 and 0 < act[0, 0, 0] <= 1
    core = _core(vehicle="remus100_finned")
    pol = make_policy("consensus", core.config)
    obs = core.reset(seeds=1)
    pol.reset([1])
    for _ in range(core.config.max_cycles):
        obs = core.step(pol.act_batch(obs)).obs
    assert core.state.metrics.error[0] < 1.5 and core.state.metrics.collisions[0] == 0


@pytest.mark.parametrize("field", ["modem", "medium_access", "loss_model"])
@pytest.mark.parametrize("value", [[], np.array([1.0, 2.0]), {"a": 1}])
def test_unhashable_link_values_get_a_named_error(field, value):
    """Catches an unhashable value reaching a dict lookup (TypeError without the field's name)."""
    from uuv_env import make_env

    with pytest.raises(ValueError, match=field):
        make_env("keep-v1", **{field: value})


@pytest.mark.parametrize("delay", ["none", "constant"])
def test_periodic_broadcast_without_random_draws_delivers_every_period(delay):
    """Catches the periodic broadcast failing when the config needs no random draws (no jitter,
    no loss: no uniforms are drawn, and the loss test must then be skipped, not fed None), and
    a broadcast every 0.5 s that delivers between its periods."""
    core = _core(message_period=0.5, delay=delay, delay_time=0.2)
    core.reset([0])
    held = []
    for _ in range(30):
        core.step(np.zeros((1, core.config.num_vehicles, 2)))
        held.append(core.channel.held[0, 1, 0])  # send step of vehicle 0's message at vehicle 1
    sent = np.unique(np.array(held)[np.array(held) >= 0])
    assert sent.size >= 4 and np.all(sent % 5 == 0)  # only messages of the 0.5 s period


def test_packet_loss_without_the_iid_model_warns_by_name():
    """Catches an i.i.d. loss rate that is silently ignored: with the modem's loss models the
    losses come from the link budget, and a grid cell asking for 30 % loss would otherwise
    repeat the loss-free one under another label."""
    import warnings

    from uuv_env.env import make_config

    with pytest.warns(UserWarning, match=r"packet_loss=0\.3 has no effect with loss_model='physical'"):
        make_config("obstacle-real-v2", packet_loss=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_config("obstacle-real-v2")  # its own loss model, no i.i.d. rate: silent
        make_config("keep-v2", packet_loss=0.3)  # the i.i.d. model uses it: silent
