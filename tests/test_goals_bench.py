"""Smoke test of ``benchmarks/goals.py``: a tiny run gives every measurement (no time asserted)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def test_goals_quick_run_reports_every_measurement() -> None:
    goals = pytest.importorskip("goals")
    payload = goals.main(["--quick", "--scenarios", "default", "--cold", "1"])
    (res,) = payload["results"].values()
    assert res["make_env_default"] is True
    for key in ("bare_rk4_over_core_B1", "limit_fraction_B2", "matmul_gflop_s", "memcpy_gb_s"):
        assert res[key]["median"] > 0.0
    assert payload["cold_start_s"]["import_make_env_reset"]["median_s"] > 0.0
