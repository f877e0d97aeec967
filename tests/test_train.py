"""baselines.learning.train end to end (tiny budgets) and the config round trip load_trained relies on."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.learning.train import config_from_dict, config_to_dict, load_trained, main, parse_overrides
from uuv_env import make_config
from uuv_env.dynamics import VehicleParams

TINY = ["--num-envs", "2", "--n-steps", "16", "--batch-size", "144", "--n-epochs", "1",
        "--net-arch", "16", "--threads", "1"]


def test_config_round_trip_through_json():
    """Catches config fields lost or changed by the JSON round trip (tuples, nested
    VehicleParams, numeric delay, pinned indices, given adjacency)."""
    adj = tuple(tuple(float(i != j) for j in range(3)) for i in range(3))
    cfg = make_config("keep-v0", num_vehicles=3, vehicle=VehicleParams(m1=100.0), delay=0.4,
                      pinned=(0, 2), topology="given", adjacency=adj, current=(0.1, -0.2))
    data = json.loads(json.dumps(config_to_dict(cfg)))
    assert config_from_dict(data) == cfg
    assert config_from_dict(json.loads(json.dumps(config_to_dict(make_config("reform-v0"))))) \
        == make_config("reform-v0")
    assert parse_overrides(["delay_time=0.5", "pinned=[0, 1]", "delay=uniform"]) == \
        {"delay_time": 0.5, "pinned": (0, 1), "delay": "uniform"}
    with pytest.raises(ValueError, match="unknown"):
        config_from_dict({**data, "no_such_field": 1})


def test_train_ppo_end_to_end_and_load_trained(tmp_path):
    """Catches a broken training entry point: missing artefacts (model, config.json,
    normalisation, train_info.json, manifest, checkpoints), a pickle written anywhere, a config
    that load_trained does not rebuild exactly, or normalisation statistics that cannot be
    applied for prediction."""
    out = tmp_path / "run"
    main(["--scenario", "keep-v0", "--algo", "ppo", "--timesteps", "600", "--seed", "3",
          "--out", str(out), "--set", "delay_time=0.5", "--set", "max_cycles=20",
          "--checkpoint-every", "300", *TINY])
    for name in ("model.json", "weights.safetensors", "config.json", "vecnormalize.json",
                 "train_info.json", "run.json", "manifest.json"):
        assert (out / name).is_file(), name
    ckpts = sorted((out / "checkpoints").glob("step_*"))
    assert ckpts and all((c / "manifest.json").is_file() and (c / "vecnormalize.json").is_file()
                         for c in ckpts)
    assert not [p for p in out.rglob("*") if p.suffix in (".zip", ".pkl")]
    info = json.loads((out / "train_info.json").read_text())
    assert info["seed"] == 3 and info["timesteps"] >= 600 and info["wall_time_s"] > 0
    assert "--seed 3" in info["command"] and info["versions"]["stable_baselines3"]
    model, config, stats = load_trained(out)
    assert config == make_config("keep-v0", action_mode="accel", delay_time=0.5, max_cycles=20)
    assert stats is not None and not stats.training
    raw = stats.reset()  # the VecNormalize wraps a fresh env of the trained config
    action, _ = model.predict(raw, deterministic=True)
    assert action.shape == (config.num_vehicles, 2) and np.all(np.abs(action) <= 1)
    assert stats.normalize_obs(raw).shape == raw.shape


def test_train_sac_without_normalisation(tmp_path):
    """Catches the off-policy option being broken (SAC on the Box(-1, 1) action space) and a
    spurious vecnormalize.json (or a crash in load_trained) when normalisation is off."""
    out = tmp_path / "sac"
    main(["--algo", "sac", "--timesteps", "400", "--out", str(out), "--no-normalize",
          "--learning-starts", "100", "--buffer-size", "2000", "--gradient-steps", "1",
          "--no-progress-bar", "--set", "max_cycles=20", "--action-mode", "thrust",
          "--num-envs", "1", "--net-arch", "16", "--threads", "1"])
    assert not (out / "vecnormalize.json").exists()
    model, config, stats = load_trained(out)
    assert stats is None and config.action_mode == "thrust"
    assert type(model).__name__ == "SAC"


def test_resume_continues_the_parent_run(tmp_path):
    """Catches a broken --resume: the model, normalisation statistics and replay buffer not
    carried over, the timestep counter restarting, the config changing, or train_info.json
    missing the parent run and the totals over both runs."""
    parent, child = tmp_path / "parent", tmp_path / "child"
    common = ["--scenario", "keep-v0", "--algo", "sac", "--timesteps", "300", "--learning-starts", "100",
              "--buffer-size", "2000", "--gradient-steps", "1", "--no-progress-bar",
              "--set", "max_cycles=20", "--set", "accel_max=0.08", "--num-envs", "1", "--net-arch", "16",
              "--threads", "1"]
    main([*common, "--out", str(parent), "--save-replay-buffer"])
    assert (parent / "replay_buffer.safetensors").is_file()
    first = json.loads((parent / "train_info.json").read_text())
    main(["--algo", "sac", "--timesteps", "200", "--out", str(child), "--resume", str(parent),
          "--seed", "5", "--no-progress-bar", "--threads", "1"])
    info = json.loads((child / "train_info.json").read_text())
    assert info["parent"]["dir"] == str(parent) and info["parent"]["timesteps"] == first["timesteps"]
    assert info["timesteps_this_run"] >= 200 and info["replay_buffer_loaded"]
    assert info["total_timesteps"] == info["timesteps"] == first["timesteps"] + info["timesteps_this_run"]
    assert info["total_wall_time_s"] == pytest.approx(first["wall_time_s"] + info["wall_time_s"], abs=0.02)
    assert info["hyperparams"]["buffer_size"] == 2000 and info["seed"] == 5
    assert (child / "config.json").read_text() == (parent / "config.json").read_text()
    model, config, stats = load_trained(child)
    assert config.accel_max == 0.08 and config.max_cycles == 20 and stats is not None
    assert model.num_timesteps == info["total_timesteps"]
    with pytest.raises(ValueError, match="new --out"):
        main(["--algo", "sac", "--timesteps", "10", "--out", str(parent), "--resume", str(parent)])
