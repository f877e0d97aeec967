"""MAPPO with plain TorchRL (benchmarks/marl_torchrl.py; extra ``torchrl``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="TorchRL is optional: pip install -e '.[torchrl]'")

from baselines.learning.residual import ResidualSpec
from benchmarks.marl_runs import main
from benchmarks.marl_torchrl import SharedActor, evaluate
from uuv_env import make_config
from uuv_env.observations import ObservationLayout


def test_quick_run_writes_curves_and_the_evaluation_beside_the_predictor(tmp_path):
    """Catches the pipeline breaking anywhere (env on the residual core, collector, GAE, loss,
    update, evaluation, files): two tiny iterations of the residual MAPPO on keep-v2."""
    payload = main(["torchrl", "--quick", "--out", str(tmp_path), "--delays", "none", "2"])
    name = "torchrl_mappo_keep_v2_residual_predictor_quick"
    for ext in ("csv", "png", "json"):
        assert (tmp_path / f"{name}.{ext}").stat().st_size > 0
    saved = json.loads((tmp_path / f"{name}.json").read_text())
    assert saved["residual"] == {"base": "predictor", "scale": 0.08} and saved["machine"]["cores"] >= 1
    assert saved["env_overrides"]["delay_range"] == [0.0, 4.0] and saved["env_overrides"]["accel_max"] == 1.0
    assert len(payload["iterations"]) == 2 and payload["iterations"][-1]["timesteps"] > 0
    rows = saved["evaluation"]["rows"]
    assert [(r["policy"], r["delay"]) for r in rows] == [
        ("MAPPO residual on predictor", "none"), ("predictor", "none"),
        ("MAPPO residual on predictor", "2s"), ("predictor", "2s")]
    assert all(r["episodes"] == 2 and np.isfinite(r["formation_error_mean"]) for r in rows)


def test_untrained_residual_policy_is_the_predictor_exactly():
    """Catches the evaluation policy holding the base for the decision, scaling the residual
    wrongly or feeding a stale observation: a zero-mean actor must give the predictor's
    episodes, seed for seed (to rounding: the predictor's row runs in the scenario's own thrust
    action mode, the residual in the accel mode, two floating-point paths to the same thrust)."""
    trained = make_config("keep-v2", action_mode="accel", accel_max=1.0, decision_period=0.5,
                          shaping="predicted_error", delay="constant", delay_range=(0.0, 4.0))
    net = SharedActor(ObservationLayout.for_config(trained).size, [8], 0.2, zero_mean=True)
    out = evaluate(net, trained, ResidualSpec("predictor"), [1000, 1001], [1.0], {"max_cycles": 40})
    mine, predictor = out["rows"]
    assert predictor["policy"] == "predictor"
    np.testing.assert_allclose(mine["per_seed_formation_error_mean"],
                               predictor["per_seed_formation_error_mean"], rtol=1e-7)
