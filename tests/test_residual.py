"""PPO residual on consensus (baselines/learning/residual.py) and the recipes and variants that use it."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import baselines.assignment  # noqa: F401  (registers the planners obstacle-v1 may use)
from baselines.scripted.registry import make_policy
from baselines.scripted.base import BatchPolicy, run_batched
from baselines.learning.residual import (ResidualCore, ResidualSpec, make_residual_core, residual_of,
                                zero_action_head)
from uuv_env import make_config

#: obstacle-v1 in the residual recipe's action space (the baseline keeps its authority)
BASE = dict(action_mode="accel", accel_max=1.0, max_cycles=120)
DECISION = dict(decision_period=0.5, shaping="predicted_error", shaping_horizon=2.0)


def _quiet_policy(name: str, config):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_policy(name, config)


class _PlusConstant(BatchPolicy):
    """The scripted baseline plus a constant normalised action, clipped (every control period)."""

    def __init__(self, config, extra: np.ndarray) -> None:
        super().__init__(config.num_vehicles)
        self.base, self.extra = _quiet_policy("consensus", config), extra

    def reset(self, seed=None, mask=None) -> None:
        self.base.reset(seed, mask)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.base.act_batch(obs) + self.extra, -1.0, 1.0)


@pytest.mark.parametrize("scenario", ["obstacle-v1", "keep-v1"])
def test_zero_residual_is_the_scripted_baseline_exactly(scenario):
    """Catches a residual core that does not recompute the baseline every control period (it
    would hold it for the 0.5 s decision), feeds it a stale observation, or loses its delayed
    own-state history: with a zero learned action the trajectory must be the baseline's, bit
    for bit, over a whole episode."""
    base_cfg = make_config(scenario, **BASE)
    seeds = [3, 4]
    ref = run_batched(_quiet_policy("consensus", base_cfg), base_cfg, seeds, record_positions=True)
    core = ResidualCore(base_cfg.with_overrides(**DECISION), num_envs=2)
    core.reset(seeds)
    for k in range(base_cfg.max_cycles // core.decision_steps):
        core.step(np.zeros((2, 9, 2)))
        got = core.state.phys[:2].transpose(1, 2, 0)
        np.testing.assert_array_equal(got, ref.positions[(k + 1) * core.decision_steps - 1])
    assert core.state.metrics.summary(0)["formation_error_mean"] == ref.summary["formation_error_mean"][0]


def test_residual_adds_scale_over_accel_max_to_the_scripted_action():
    """Catches a wrong residual gain (scale / accel_max), a missing clip or a residual applied
    only at the first control step of a decision: a constant residual must equal the baseline
    plus ``residual * scale / accel_max`` at every control period."""
    cfg = make_config("keep-v1", action_mode="accel", accel_max=0.5, max_cycles=60)
    spec = ResidualSpec(scale=0.1)
    residual = np.tile(np.array([0.7, -1.0]), (1, 9, 1))
    ref = run_batched(_PlusConstant(cfg, residual * 0.1 / 0.5), cfg, [7], record_positions=True)
    core = make_residual_core(cfg.with_overrides(decision_period=0.5), 1, spec.to_dict())
    core.reset([7])
    for _ in range(12):
        core.step(residual)
    np.testing.assert_array_equal(core.state.phys[:2].transpose(1, 2, 0), ref.positions[-1])
    assert core.last_base_action.shape == (1, 9, 2)


def test_bad_residual_input_is_refused_naming_the_field():
    """Catches silently accepted nonsense: a non-positive or non-finite scale, an unknown or
    random base, unknown keys, and a thrust-mode env."""
    for bad in (0.0, -0.1, float("nan"), "0.1"):
        with pytest.raises(ValueError, match="scale"):
            ResidualSpec(scale=bad)
    for base in ("pid", "random"):
        with pytest.raises(ValueError, match="base"):
            ResidualSpec(base=base)
    with pytest.raises(ValueError, match="unknown key"):
        ResidualSpec.from_dict({"base": "consensus", "gain": 1.0})
    with pytest.raises(ValueError, match="action_mode"):
        ResidualCore(make_config("keep-v1"), 1)
    assert ResidualSpec.from_dict(None) is None
    assert ResidualSpec.from_dict(ResidualSpec().to_dict()) == ResidualSpec()


def test_zero_action_head_gives_zero_mean_actions():
    """Catches a residual agent that does not start as its baseline (a random mean action)."""
    pytest.importorskip("stable_baselines3")
    from baselines.learning.algorithms import DEFAULTS, make_model
    from baselines.learning.residual import ResidualVecEnv

    cfg = make_config("keep-v1", **BASE, **DECISION)
    venv = ResidualVecEnv(cfg, 1, ResidualSpec())
    hp = {**DEFAULTS["ppo"], "net_arch": [8], "n_steps": 8, "batch_size": 72}
    model = make_model("ppo", venv, 0, hp, None, cfg)
    obs = venv.reset()
    before, _ = model.predict(obs, deterministic=True)
    assert np.abs(before).max() > 0
    zero_action_head(model)
    after, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(after, 0.0)


def test_obstacle_default_recipe_is_the_residual_and_variants_resolve():
    """Catches the residual recipe not being the obstacle-v1 default, a long-delay variant
    without the delay, and unknown variants accepted."""
    from baselines.learning.recipes import LONG_DELAY, recipe_for

    rec = recipe_for("obstacle-v1")
    assert rec.residual == {"base": "consensus", "scale": 0.08} and rec.overrides["accel_max"] == 1.0
    assert recipe_for("obstacle-v1", variant="plain").residual is None
    long = recipe_for("keep-v1", variant="long-delay")
    assert long.residual is not None and {k: long.overrides[k] for k in LONG_DELAY} == LONG_DELAY
    assert recipe_for("keep-v1").residual is None
    with pytest.raises(ValueError, match="variants"):
        recipe_for("keep-v1", variant="short-delay")
    with pytest.raises(ValueError, match="ppo recipe"):
        recipe_for("keep-v1", "sac", variant="long-delay")


def test_residual_training_run_records_and_reuses_the_residual(tmp_path):
    """Catches a residual run whose folder forgets the residual (its evaluation would drop the
    baseline underneath), a --variant that is not applied, and bad flags accepted."""
    pytest.importorskip("stable_baselines3")
    from baselines.evaluation.compare import compare_with_consensus
    from baselines.learning.train import main

    out = tmp_path / "run"
    main(["--scenario", "keep-v1", "--variant", "long-delay", "--timesteps", "300", "--out", str(out),
          "--set", "max_cycles=20", "--num-envs", "1", "--n-steps", "16", "--batch-size", "72",
          "--n-epochs", "1", "--net-arch", "8", "--threads", "1", "--no-progress-bar",
          "--residual-scale", "0.05"])
    saved = json.loads((out / "config.json").read_text())
    assert saved["residual"] == {"base": "consensus", "scale": 0.05}
    assert saved["config"]["delay"] == "constant" and saved["config"]["delay_time"] == 0.7446
    assert residual_of(out) == ResidualSpec(scale=0.05)
    info = json.loads((out / "train_info.json").read_text())
    assert info["policy_label"] == "PPO residual on consensus"
    cmp = compare_with_consensus(out, [1])
    assert cmp["learned_label"] == "PPO residual on consensus"
    assert np.isfinite(cmp["learned"]["formation_error_mean"]["mean"])
    from baselines.cli import demo_env_and_policy
    from baselines.learning.sb3_policy import sb3_label

    env, act = demo_env_and_policy(str(out), None, {})  # load_policy: the base runs in the policy
    assert act.__self__.residual == ResidualSpec(scale=0.05) and act.__self__.decision_steps == 5
    assert env.config == act.__self__.config and env.config.decision_period is None
    assert "residual on consensus" in sb3_label(out)[0]
    for argv in (["--variant", "nope"], ["--residual", "pid"], ["--variant", "plain", "--residual-scale", "1"]):
        with pytest.raises(SystemExit):
            main(["--scenario", "obstacle-v1", "--out", str(tmp_path / "x"), *argv])


def test_learning_record_copies_the_curve_and_keeps_the_essentials(tmp_path):
    """Catches a record that drops the command or the evaluation, copies the wrong files, or
    accepts a path as the name or a run without curves."""
    from baselines.learning.record import record

    run = tmp_path / "run"
    run.mkdir()
    (run / "train_info.json").write_text(json.dumps({"command": "c", "evaluation": {"m": 1},
                                                     "episode_metrics_history": [1, 2]}))
    (run / "learning_curve.csv").write_text("a,b\n1,2\n")
    (run / "learning_curve.png").write_bytes(b"png")
    kept = record(run, "x_s0", tmp_path / "out")
    assert kept == {"command": "c", "evaluation": {"m": 1}}
    assert (tmp_path / "out" / "x_s0.csv").read_text() == "a,b\n1,2\n"
    assert json.loads((tmp_path / "out" / "x_s0.json").read_text()) == kept
    with pytest.raises(ValueError, match="name"):
        record(run, "a/b", tmp_path / "out")
    (run / "learning_curve.png").unlink()
    with pytest.raises(FileNotFoundError, match="learning_curve.png"):
        record(run, "y", tmp_path / "out")


def test_consensus_level_uses_the_run_delay():
    """Catches a learning curve drawn against consensus at the default delay for a run trained
    at a long one (the level must follow the run's communication setting)."""
    from baselines.learning.curves import consensus_level

    cfg = make_config("keep-v1", max_cycles=100)
    long = cfg.with_overrides(delay="constant", delay_time=0.7446, action_mode="accel", accel_max=1.0)
    base = make_config("keep-v1", max_cycles=100, delay="constant", delay_time=0.7446)
    want = float(np.mean(run_batched(_quiet_policy("consensus", base), base, [0, 1]).summary[
        "formation_error_mean"]))
    assert consensus_level(long, [0, 1]) == want
    assert consensus_level(long, [0, 1]) != consensus_level(cfg, [0, 1])
