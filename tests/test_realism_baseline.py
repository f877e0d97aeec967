"""The scripted baseline in obstacle-real-v1 (TDMA on the 80 bit/s modem, finned vehicle, sonar)
and the pieces it rests on: the leader's reform picture carried to now under a scheduled link
(unheard vehicles at their slots), the saturated approach and the slot-side obstacle passage.

Delay against margin: the tuned gains' consensus margin (leaders pinned) is 0.34 s, the TDMA
frame 34.2 s and the env's effective delay (age at delivery 4.8 s plus half a period) 4.85 s;
the baseline therefore runs the pinning-only law of ``baselines/scripted/slow_link.py``."""

import warnings

import numpy as np
import pytest

from baselines.scripted.avoidance import ObstacleAvoidance
from baselines.scripted.consensus import effective_delay
from baselines.scripted.registry import make_policy
from baselines.experiments.link_measure import _margin
from baselines.scripted.base import run_batched
from baselines.scripted.slow_link import SlowLinkConsensus, schedule_interval
from uuv_env.config import EnvConfig
from uuv_env.core import Core
from uuv_env.scenarios import get_scenario
from tests.test_avoidance import _world

SEEDS = list(range(6))


def _cfg(**over) -> EnvConfig:
    sc = get_scenario("obstacle-real-v1")
    return EnvConfig(scenario=sc.name, **{**sc.defaults, **over})


@pytest.fixture(scope="module")
def real_run():
    cfg = _cfg()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_batched(make_policy("consensus", cfg), cfg, SEEDS)


def test_schedule_is_far_beyond_the_gains_margin():
    """Catches a policy choice that keeps the coupled consensus on a 34 s frame."""
    cfg = _cfg()
    pol = make_policy("consensus", cfg)
    assert isinstance(pol, SlowLinkConsensus)
    assert _margin(pol) == pytest.approx(0.342, abs=0.002)
    assert effective_delay(cfg) == pytest.approx(4.85)
    assert schedule_interval(cfg) == pytest.approx(34.2)
    assert effective_delay(cfg) > 10 * _margin(pol)


def test_obstacle_real_v1_forms(real_run):
    """Catches a baseline that does not re-form on the slow link or touches (0 of 3 formed, 15
    contacts before the saturated approach, slot-side passage and carried reform picture; 1
    contact here, seed 0, before the unheard vehicles were planned at their slots). Measured over
    seeds 0-19 and 10000-10019: 40/40 formed, no contact (``baselines/scripted/slow_link.py``)."""
    s = real_run.summary
    assert np.all(s["formed"]), s["formation_error"]
    assert np.all(s["formation_error"] < 0.5), s["formation_error"]
    assert s["collisions"].sum() == 0, s["collisions"]


def test_obstacle_real_v1_final_event_fires_when_the_column_is_past(real_run):
    """Catches the leader's picture read in today's formation frame: 34 s old positions put the
    column 40 m back and the state-based event fired at 159.7 s (obstacle-v1: 125-127 s)."""
    t = real_run.summary["reform_trigger_time"]
    assert np.all((t > 120.0) & (t < 135.0)), t


def test_leader_picture_is_carried_with_the_formation():
    """Catches the carried picture placing a vehicle that holds its formation place anywhere but
    where it is now: every vehicle is driven exactly along its (straight) slot."""
    cfg = _cfg(nav_drift=0.0)
    core = Core(cfg, 1)
    core.reset(seeds=[3])
    ev = core.reform_events
    # every vehicle at its slot; the messages then say where it was at its send time
    for _ in range(400):
        st = core.state
        st.step += 1
        slots = core.scenario.reference(core.time()).slots(st.delta)[0][0]
        st.phys[:2, 0] = slots.T
        st.phys[2, 0] = 0.0
        core._kin = core.kinematics()
        core.communicate(core._kin)
    now = core.slots_world()[0]
    ev._sent, ev._period = core.channel.held, cfg.control_period  # what fire_events passes
    age = (core.state.step[0] - core.channel.held[0, ev.leader]) * cfg.control_period
    assert age.max() > 5.0  # the messages really are old
    pic = ev._leader_picture(core.state, core.known, np.array([0]))[0]
    raw = core.known()[0, ev.leader, :, :2]
    assert np.abs(pic - now).max() < 0.05
    assert np.abs(raw - now).max() > 5.0


def test_approach_error_saturates_the_closing_speed(monkeypatch):
    """Catches an unsaturated pinning term (a 20 m error asks for 4 m/s), a round saturation
    where the ellipse (3 m along the slot's track, 2.5 m across) is asked for, and bad input."""
    from baselines.scripted.consensus import ConsensusPolicy

    cfg = _cfg()
    pol = SlowLinkConsensus(cfg, approach_error=2.5, approach_error_along=3.0, gamma=1.5,
                            pinning_gain=0.5)
    assert pol.approach_speed == pytest.approx(0.5 * 2.5 / (1.5 * 1.5))
    assert pol.approach_speed_along == pytest.approx(0.5 * 3.0 / (1.5 * 1.5))
    seen = []
    monkeypatch.setattr(ConsensusPolicy, "feedback", lambda self, w, eh, ehd: seen.append(eh) or eh)
    w = _world(error=(0.0, 0.0), slot_velocity=(0.0, 1.2))  # the track along +y
    for eh, want in (((0.0, -20.0), (0.0, -3.0)), ((20.0, 0.0), (2.5, 0.0)), ((1.0, -1.0), (1.0, -1.0))):
        pol.feedback(w, np.array([[eh]]), np.zeros((1, 1, 2)))
        np.testing.assert_allclose(seen[-1][0, 0], want)
    pol.feedback(w, np.array([[[30.0, 30.0]]]), np.zeros((1, 1, 2)))
    got = seen[-1][0, 0]
    assert got[0] == pytest.approx(got[1])  # direction kept
    assert (got[0] / 2.5) ** 2 + (got[1] / 3.0) ** 2 == pytest.approx(1.0)  # on the ellipse
    round_ = SlowLinkConsensus(cfg, approach_error=2.5, approach_error_along=None)
    round_.feedback(w, np.array([[[0.0, -20.0]]]), np.zeros((1, 1, 2)))
    np.testing.assert_allclose(seen[-1][0, 0], [0.0, -2.5])
    with pytest.raises(ValueError, match="approach_error"):
        SlowLinkConsensus(cfg, approach_error=0.0)
    with pytest.raises(ValueError, match="approach_error_along"):
        SlowLinkConsensus(cfg, approach_error_along=-1.0)


def test_slot_side_passage_aims_for_the_slot_side_before_the_obstacle():
    """Catches the target shift committing to the vehicle's side: the vehicle 8 m above an
    obstacle's centre line (radius 6 m), its slot 8 m below it, 30 m before it."""
    w = _world(error=(0.0, 16.0), slot_velocity=(1.2, 0.0), obstacles=[(30.0, -8.0, 6.0)])
    own, _, _ = ObstacleAvoidance(side="vehicle").target_shift(w)
    slot, _, _ = ObstacleAvoidance(side="slot").target_shift(w)
    assert own[0, 0, 1] > 5.0  # round the top: the target 9 m up, away from the slot
    assert -0.5 < slot[0, 0, 1] <= 0.0  # the slot is clear below the obstacle: kept there
    beside = _world(error=(0.0, 16.0), slot_velocity=(1.2, 0.0), obstacles=[(0.0, -8.0, 6.0)])
    a, _, _ = ObstacleAvoidance(side="vehicle").target_shift(beside)
    b, _, _ = ObstacleAvoidance(side="slot").target_shift(beside)
    np.testing.assert_allclose(a, b)  # once beside it, the vehicle's side
    with pytest.raises(ValueError, match="side"):
        ObstacleAvoidance(side="left")


def test_reform_events_need_the_period_with_send_steps():
    """Catches send steps silently converted with a guessed control period."""
    core = Core(_cfg(), 1)
    core.reset(seeds=[0])
    with pytest.raises(ValueError, match="control_period"):
        core.reform_events.apply(core.state, core.time(), core.known, core._planner_rngs,
                                 sent=core.channel.held)


def test_leader_picture_places_unheard_vehicles_at_their_slots():
    """Catches the leader planning from reset positions (3-5 m off the slots) for the vehicles it
    has not heard from yet: at 10 s into the first TDMA frame only vehicles 1 and 2 have been
    heard; the others must be placed at their slots now, the heard ones from their messages."""
    cfg = _cfg()
    core = Core(cfg, 1)
    core.reset(seeds=[0])
    for _ in range(100):
        core.step(np.zeros((1, cfg.num_vehicles, 2), np.float32))
    ev = core.reform_events
    ev._sent, ev._period = core.channel.held, cfg.control_period
    held = core.channel.held[0, ev.leader]
    unheard = np.flatnonzero(held == 0)
    unheard = unheard[unheard != ev.leader]
    assert 5 <= len(unheard) < cfg.num_vehicles - 1, held
    pic = ev._leader_picture(core.state, core.known, np.array([0]))[0]
    slots = core.slots_world()[0]
    np.testing.assert_allclose(pic[unheard], slots[unheard], atol=1e-9)
    heard = np.flatnonzero(held > 0)
    assert len(heard) >= 1
    assert np.abs(pic[heard] - slots[heard]).max() > 0.1  # from their messages, not the slots
    np.testing.assert_allclose(pic[ev.leader], core.state.phys[:2, 0, ev.leader])
