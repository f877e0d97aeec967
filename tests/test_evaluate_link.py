"""The link-layer evaluation script: its grid, statistics and output files."""

import json
import math

import numpy as np
import pytest

from baselines.experiments.evaluate_link import GRID, REAL_GRID, evaluate, summarise, write_outputs
from baselines.scripted.slow_link import schedule_interval
from uuv_env import make_config


def test_grid_intervals_are_the_schedules_it_names():
    """Catches overrides that do not give the stated schedule (frames of 9 slots of packet
    duration + guard rounded up to 0.1 s)."""
    got = [schedule_interval(make_config("keep-v1", **over)) for _, _, over in GRID]
    want = [0.1, 0.5, 1, 2, 5, 10, 6.3, 12.6, 19.8, 34.2, 6.3, 14.4, 32.4]
    np.testing.assert_allclose(got, want, atol=1e-9)
    real = [schedule_interval(make_config("obstacle-real-v1", **over)) for _, over in REAL_GRID]
    np.testing.assert_allclose(real, [0.1, 12.6, 19.8, 34.2], atol=1e-9)


def test_summarise_gives_mean_and_95_percent_half_width_of_finite_values():
    """Catches a CI with the wrong formula or NaN (unformed re-form times) leaking in."""
    s = summarise([1.0, 2.0, 3.0, math.nan])
    assert s["mean"] == pytest.approx(2.0) and s["finite"] == 3
    assert s["ci95"] == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3))  # t(0.975, 2)
    empty = summarise([math.nan])
    assert math.isnan(empty["mean"]) and empty["finite"] == 0


def test_outputs_are_written(tmp_path):
    """Catches a script that does not write its JSON, table and plot, or drops the learned
    agent where its observation layout allows it."""
    rows = evaluate([0, 1], max_cycles=20, scenarios=("keep-v1",), real=False, grid=GRID[:1] + GRID[6:7])
    assert {r["policy"] for r in rows} == {"ConsensusPolicy", "SlowLinkConsensus", "PPO models/keep-v1"}
    paths = write_outputs(rows, [{"link": "x", "batch": 1, "ms_per_step": 1.0, "ratio": 1.0}], [0, 1], tmp_path)
    data = json.loads(paths[0].read_text())
    assert len(data["rows"]) == 4 and data["step_cost"][0]["ratio"] == 1.0
    assert paths[1].read_text().count("| keep-v1 |") == 4
    assert paths[2].stat().st_size > 10_000
