"""Helpers of benchmarks.marl_runs (no MARL library needed)."""

from __future__ import annotations

import csv
import math

import pytest

from benchmarks.marl_runs import CSV_KEYS, LEARNABLE, _summary, ci95, main, write_curves
from baselines.learning.recipes import RECIPES


def _row(i: int, err: float, episodes: int = 10) -> dict[str, float]:
    return {"iteration": i, "env_steps": 100 * i, "timesteps": 900 * i, "wall_time_s": 2.0 * i,
            "episodes": episodes, "formation_error_mean": err, "formation_error": 2 * err, "reward_mean": -err}


def test_learnable_interface_is_the_recipes():
    """Catches the MARL runs drifting from the env interface the SB3 recipes train on."""
    overrides = RECIPES["keep-v1"]["ppo"].overrides
    assert {k: overrides[k] for k in LEARNABLE} == LEARNABLE


def test_ci95_and_summary():
    mean, half = ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.302652729911275 / math.sqrt(3))  # t(0.975, 2)
    assert math.isnan(ci95([1.0])[1])
    rows = [_row(1, 9.0), _row(2, 8.0, episodes=0), _row(3, 7.0), _row(4, 3.0), _row(5, 2.0)]
    s = _summary(rows, k=2)  # the iteration without ended episodes is skipped
    assert s["first_formation_error_mean"] == 8.0 and s["last_formation_error_mean"] == 2.5 and s["improved"]
    assert _summary([_row(1, 1.0, episodes=0)]) == {}


def test_write_curves(tmp_path):
    csv_path, png_path = write_curves([_row(1, 5.0), _row(2, 4.0)], tmp_path / "run", "title", baseline=0.6)
    with csv_path.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_KEYS and len(rows) == 3 and png_path.stat().st_size > 1000


def test_bad_algorithm_for_rllib_exits():
    with pytest.raises(SystemExit, match="rllib runs ppo only"):
        main(["rllib", "--algorithm", "mappo"])


def test_residual_for_rllib_exits():
    with pytest.raises(SystemExit, match="torchrl and benchmarl only"):
        main(["rllib", "--residual", "predictor"])
