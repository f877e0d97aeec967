"""The scripted baseline (consensus + avoidance, leaders-only information) in the v1 scenarios
with their default comms: it forms, collides with nothing, and in obstacle-v1 the re-formation
reassigns vehicles, with IACO planning exactly what the exact solver plans."""

import warnings

import numpy as np
import pytest

from baselines.scripted.registry import make_policy
from baselines.scripted.base import run_batched
from uuv_env.env import make_config

SEEDS = list(range(10))


@pytest.fixture(scope="module")
def runs():
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sc in ("keep-v1", "reform-v1", "obstacle-v1"):
            cfg = make_config(sc)
            out[sc] = run_batched(make_policy("consensus", cfg), cfg, SEEDS)
    return out


@pytest.mark.parametrize("scenario", ["keep-v1", "reform-v1", "obstacle-v1"])
def test_forms_without_collisions(runs, scenario):
    """Catches a baseline that cannot hold or re-form with leaders-only information."""
    s = runs[scenario].summary
    assert np.all(s["formed"]), s["formation_error"]
    assert np.all(s["collisions"] == 0), s["collisions"]


def test_obstacle_v1_reform_reassigns(runs):
    """Catches a re-formation that reassigns nobody (obstacle-v0: 0 of 30 episodes), and a
    trigger that fires before the vehicles have cleared the obstacles (x > 126 m)."""
    s = runs["obstacle-v1"].summary
    assert np.sum(s["reassigned"] > 0) >= 6, s["reassigned"]
    assert np.all(s["reform_trigger_time"] > 100.0)


def test_iaco_plans_equal_exact_in_obstacle_v1():
    """Catches IACO missing the optimum on the states the simulator produces: with the same
    seeds, IACO and exact give identical episodes (every plan equal)."""
    import baselines.assignment  # noqa: F401  (registers the iaco planner)
    from uuv_env.core import Core

    finals = {}
    for planner in ("exact", "iaco"):
        cfg = make_config("obstacle-v1", planner=planner)
        core = Core(cfg, 4)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run_batched(make_policy("consensus", cfg), core, [0, 2, 6, 8])
        finals[planner] = core.state.assignment.copy()
    np.testing.assert_array_equal(finals["exact"], finals["iaco"])
