"""Every row of the bad-input table in docs/design.md (section "Bad input")."""

import numpy as np
import pytest

from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.infos import REASONS


def _ready(**kw):
    e = make_env(**kw)
    e.reset(seed=0)
    return e


def _zeros(e):
    return {a: np.zeros(2) for a in e.agents}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_action_raises_and_leaves_state(bad):
    """Catches NaN/inf reaching the dynamics (np.clip lets NaN through)."""
    e = _ready()
    before = e.core.state.phys.copy()
    step_before = e.core.state.step.copy()
    acts = _zeros(e)
    acts["uuv_4"] = np.array([0.1, bad])
    with pytest.raises(ValueError, match="uuv_4"):
        e.step(acts)
    np.testing.assert_array_equal(e.core.state.phys, before)
    np.testing.assert_array_equal(e.core.state.step, step_before)
    e.step(_zeros(e))  # still usable


def test_out_of_range_action_is_clipped():
    """Catches finite out-of-range actions that are rejected or not saturated."""
    a, b = _ready(), _ready()
    big = {k: np.array([5.0, -7.0]) for k in a.agents}
    sat = {k: np.array([1.0, -1.0]) for k in b.agents}
    oa, ob = a.step(big)[0], b.step(sat)[0]
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])


@pytest.mark.parametrize("act,err", [
    (np.zeros(3), ValueError), (np.zeros((2, 1)), ValueError), ("go", TypeError),
    (None, TypeError),
])
def test_wrong_action_shape_or_type(act, err):
    """Catches silently broadcast or coerced malformed actions."""
    e = _ready()
    acts = _zeros(e)
    acts["uuv_0"] = act
    with pytest.raises(err, match="uuv_0"):
        e.step(acts)


def test_unknown_and_missing_agents():
    """Catches actions for agents that do not exist, or missing actions, passing silently."""
    e = _ready()
    acts = _zeros(e)
    acts["uuv_99"] = np.zeros(2)
    with pytest.raises(ValueError, match="uuv_99"):
        e.step(acts)
    acts = _zeros(e)
    del acts["uuv_2"]
    with pytest.raises(ValueError, match="uuv_2"):
        e.step(acts)
    with pytest.raises(TypeError):
        e.step([np.zeros(2)] * 9)


def test_step_before_reset_and_after_end():
    """Catches IndexError/garbage when stepping a fresh or finished env."""
    e = make_env(max_cycles=2)
    with pytest.raises(RuntimeError, match="reset"):
        e.step({a: np.zeros(2) for a in e.possible_agents})
    e.reset(seed=0)
    e.step(_zeros(e))
    e.step(_zeros(e))
    assert e.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        e.step({a: np.zeros(2) for a in e.possible_agents})
    core = Core(make_config("keep-v0"))
    with pytest.raises(RuntimeError, match="reset"):
        core.step(np.zeros((1, 9, 2)))


@pytest.mark.parametrize("seed,err", [(-1, ValueError), (-(2**40), ValueError), (1.5, TypeError),
                                      ("0", TypeError), (True, TypeError)])
def test_bad_seed_is_refused_by_name_and_leaves_the_env(seed, err):
    """Catches `reset(seed=-1)` failing with numpy's SeedSequence message that does not say
    which argument was wrong, a float or bool seed silently accepted, and a refused reset that
    has already changed the episode."""
    e = _ready()
    e.step(_zeros(e))
    before, step_before = e.core.state.phys.copy(), e.core.state.step.copy()
    with pytest.raises(err, match="seed"):
        e.reset(seed=seed)
    np.testing.assert_array_equal(e.core.state.phys, before)
    np.testing.assert_array_equal(e.core.state.step, step_before)
    with pytest.raises(err, match="seed"):
        Core(make_config("keep-v0"), 2).reset([0, seed])


def test_reset_accepts_unknown_options():
    """Catches reset rejecting options (the PettingZoo API test passes {'options': 1})."""
    e = make_env()
    obs, infos = e.reset(seed=0, options={"options": 1})
    assert len(obs) == 9


@pytest.mark.parametrize("field,value", [
    ("num_vehicles", 1), ("num_vehicles", 2.5), ("delay", -0.1), ("delay", float("nan")),
    ("delay", "telepathy"), ("delay_time", -1.0), ("packet_loss", 1.5), ("packet_loss", -0.1),
    ("dt", 0.0), ("dt", -0.01), ("control_period", 0.125), ("max_cycles", 0),
    ("topology", "mesh"), ("action_mode", "warp"), ("obs_frame", "polar"), ("render_mode", "vr"),
    ("pinned", (0, 42)), ("sound_speed", 0.0), ("current", (1.0,)), ("vehicle", "submarine"),
    ("planner", "psychic"),
])
def test_invalid_config_raises_naming_field(field, value):
    """Catches invalid configuration accepted at construction (or errors that hide the field)."""
    with pytest.raises(ValueError, match=field if field != "planner" else "planner|psychic"):
        make_env(**{field: value})


def test_invalid_vehicle_and_shape_params():
    """Catches non-positive masses, a_min > a_max and overlapping slots being accepted."""
    from uuv_env.dynamics import VehicleParams
    from uuv_env.planning import SubFormation
    with pytest.raises(ValueError, match="m2"):
        make_env(vehicle=VehicleParams(m2=-1.0))
    with pytest.raises(ValueError, match="a_max"):
        SubFormation(np.array([[0.0, 0.0], [1.0, 0.0]]), a_min=2.0, a_max=1.0)
    with pytest.raises(ValueError):
        SubFormation(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))


def test_given_adjacency_validated():
    """Catches a wrongly sized or negative given adjacency."""
    with pytest.raises(ValueError, match="adjacency"):
        make_env(topology="given", adjacency=((0, 1), (1, 0)))
    ok = make_env(topology="given", num_vehicles=2,
                  adjacency=((0, 1), (1, 0)))
    ok.reset(seed=0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the injected state overflows float32
@pytest.mark.parametrize("rows,value", [([5], 1e308), ([3, 5], 1e200), ([3], 1e7)])
def test_physics_blowup_ends_episode_with_reason(rows, value):
    """Catches NaN observations after a physics blow-up: the episode must end for all
    vehicles with the reason in info, and no observation may be NaN (even when the last
    finite state overflows float32)."""
    e = _ready()
    for row in rows:
        e.core.state.phys[row, 0, 3] = value
    obs, rew, term, trunc, info = e.step(_zeros(e))
    assert all(term.values())
    assert REASONS[info["uuv_0"]["reason"]] in ("non_finite_state", "state_out_of_bounds")
    assert all(np.all(np.isfinite(o)) for o in obs.values())
    assert all(e.observation_space(a).contains(o) for a, o in obs.items())
    assert e.agents == []
