"""Training recipes (baselines/learning/recipes.py), scaled observations in the policy and learning curves."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.learning.recipes import RECIPES
from baselines.learning.train import load_trained, main

TINY = ["--num-envs", "2", "--n-steps", "16", "--batch-size", "144", "--n-epochs", "1",
        "--net-arch", "16", "--threads", "1", "--no-progress-bar"]


def test_recipe_training_smoke(tmp_path):
    """Catches a recipe that is not applied (decision period, shaping with the learner's gamma,
    scaled observations without VecNormalize), missing learning curves or a final model that
    cannot predict from raw observations. Tiny budget: a few seconds."""
    out = tmp_path / "run"
    main(["--scenario", "keep-v1", "--timesteps", "600", "--seed", "1", "--out", str(out),
          "--set", "max_cycles=20", "--gamma", "0.97", *TINY])
    saved = json.loads((out / "config.json").read_text())["config"]
    recipe = RECIPES["keep-v1"]["ppo"]
    for key, value in recipe.overrides.items():
        assert saved[key] == value, key
    assert saved["shaping_gamma"] == 0.97 and saved["max_cycles"] == 20
    assert not (out / "vecnormalize.json").exists()
    info = json.loads((out / "train_info.json").read_text())
    assert info["hyperparams"]["obs_scale"] is True
    assert info["hyperparams"]["log_std_init"] == recipe.hyperparams["log_std_init"]
    assert info["consensus_formation_error_mean"] > 0
    ev = info["evaluation"]["mean"]["formation_error_mean"]
    assert np.isfinite(ev) and len(info["evaluation"]["per_seed"]["formation_error_mean"]) == 8
    rows = list(csv.DictReader((out / "learning_curve.csv").open()))
    assert rows and float(rows[-1]["timesteps"]) <= info["timesteps"]
    assert float(rows[0]["wall_time_s"]) >= 0 and float(rows[0]["consensus_formation_error_mean"]) > 0
    assert (out / "learning_curve.png").stat().st_size > 1000
    model, config, stats = load_trained(out)
    assert stats is None and config.decision_steps == 5
    from baselines.learning.sb3_scaling import ScaledObservation

    assert isinstance(model.policy.features_extractor, ScaledObservation)
    from uuv_env.decision import make_core

    core = make_core(config, num_envs=1)
    obs = core.reset(seeds=[0]).reshape(config.num_vehicles, -1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (config.num_vehicles, 2)
    from baselines.evaluation.compare import compare_with_consensus
    from baselines.learning.curves import evaluate_deterministic

    cmp = compare_with_consensus(out, [5, 6], {"packet_loss": 0.3})
    again = evaluate_deterministic(model, config.with_overrides(packet_loss=0.3), [5, 6])
    assert cmp["learned"]["formation_error_mean"]["mean"] == pytest.approx(
        again["mean"]["formation_error_mean"])
    assert cmp["consensus"]["formation_error_mean"]["finite"] == 2


def test_sac_recipe_is_used_with_algo_sac(tmp_path):
    """Catches ``--algo sac`` falling back to the generic defaults (no decision period)."""
    out = tmp_path / "run"
    main(["--scenario", "keep-v1", "--algo", "sac", "--timesteps", "200", "--out", str(out),
          "--set", "max_cycles=10", "--no-curves", "--buffer-size", "2000", "--learning-starts",
          "100", "--num-envs", "1", "--threads", "1", "--no-progress-bar"])
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["decision_period"] == 0.5 and saved["shaping"] == "predicted_error"
    info = json.loads((out / "train_info.json").read_text())
    assert info["algo"] == "sac" and info["hyperparams"]["buffer_size"] == 2000


def test_no_recipe_keeps_the_generic_defaults(tmp_path):
    """Catches the recipe leaking into --no-recipe runs (v0 behaviour of the trainer)."""
    out = tmp_path / "run"
    main(["--scenario", "keep-v1", "--no-recipe", "--timesteps", "300", "--out", str(out),
          "--set", "max_cycles=10", "--no-curves", *TINY])
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["decision_period"] is None and saved["shaping"] == "none"
    assert saved["action_mode"] == "accel" and (out / "vecnormalize.json").exists()
    assert not (out / "learning_curve.csv").exists()


def test_scaled_observation_divides_and_clips():
    """Catches an extractor that does not divide by the scales or clip."""
    import torch
    from gymnasium import spaces

    from baselines.learning.sb3_scaling import ScaledObservation

    ext = ScaledObservation(spaces.Box(-1e3, 1e3, (3,), np.float32), scales=[2.0, 4.0, 0.5], clip=5.0)
    x = ext(torch.tensor([[2.0, -8.0, 100.0]]))
    np.testing.assert_allclose(x.numpy(), [[1.0, -2.0, 5.0]])
    with pytest.raises(ValueError, match="scales"):
        ScaledObservation(spaces.Box(-1, 1, (3,), np.float32), scales=[1.0, 0.0, 1.0])
