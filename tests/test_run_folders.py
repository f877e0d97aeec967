"""Run folders that cannot lie: --out refusal, interruption and resumption, evaluation outputs
(baselines/learning/train.py, baselines/learning/checkpoints.py, baselines/evaluation/evaluate.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

from baselines.learning.checkpoints import StopOnSignal, latest_checkpoint
from baselines.evaluation.evaluate import evaluate, main as eval_main
from baselines.learning.run_files import RunFileError
from baselines.learning.train import load_trained, main as train_main

REPO = Path(__file__).resolve().parents[1]
SAC_TINY = ["--scenario", "keep-v0", "--algo", "sac", "--learning-starts", "50", "--buffer-size", "5000",
            "--gradient-steps", "1", "--num-envs", "1", "--net-arch", "16", "--threads", "1",
            "--no-progress-bar", "--set", "max_cycles=20"]


def test_out_with_a_run_is_refused_unless_overwrite(tmp_path):
    """Catches a finished run silently overwritten by a new `train --out` (or mixed with the
    new run's files), and --overwrite deleting files that are not run files."""
    out = tmp_path / "run"
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out)])
    before = (out / "weights.safetensors").read_bytes()
    with pytest.raises(RunFileError, match="not empty.*--overwrite"):
        train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out), "--seed", "4"])
    assert (out / "weights.safetensors").read_bytes() == before
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out), "--seed", "4", "--overwrite"])
    assert json.loads((out / "train_info.json").read_text())["seed"] == 4
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RunFileError, match="notes.txt"):
        train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out), "--overwrite"])
    assert (out / "notes.txt").read_text() == "mine" and (out / "manifest.json").is_file()
    with pytest.raises(ValueError, match="new --out"):  # a finished run is not resumed in place
        train_main(["--resume", str(out), "--timesteps", "10"])
    other = tmp_path / "other"
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(other)])
    with pytest.raises(RunFileError, match="not empty"):  # nor resumed over another finished run
        train_main(["--resume", str(out), "--out", str(other), "--timesteps", "10"])


def test_stop_on_signal_turns_sigterm_into_a_flag():
    """Catches SIGTERM killing the process instead of letting the run save a checkpoint, and
    the previous handler not restored afterwards."""
    before = signal.getsignal(signal.SIGTERM)
    with StopOnSignal() as stop:
        signal.raise_signal(signal.SIGTERM)
        assert stop.signal_name == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) == before


def _wait_for(predicate, timeout: float) -> None:
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.1)


@pytest.mark.slow
def test_sigint_mid_run_saves_a_checkpoint_and_resume_reaches_the_same_total(tmp_path):
    """Catches a killed training being lost: SIGINT must save a resumable checkpoint (model,
    normalisation, replay buffer, counters) and exit 130; `--resume OUT` must continue in
    place from it with the same config to the requested total timesteps (what an
    uninterrupted run reaches: 9 slots per step), and leave a complete, loadable run."""
    out = tmp_path / "run"
    target = 6000
    cmd = [sys.executable, "-m", "baselines.learning.train", *SAC_TINY, "--timesteps", str(target),
           "--checkpoint-every", "100000", "--save-replay-buffer", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for(lambda: (out / "run.json").is_file() or proc.poll() is not None, 60)
    time.sleep(1.5)
    assert proc.poll() is None, "training finished before the signal: raise the target"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()[-2000:]
    assert not (out / "manifest.json").exists()  # unfinished: no final manifest
    ckpt = latest_checkpoint(out)
    assert ckpt is not None and json.loads((ckpt / "progress.json").read_text())["reason"] == "SIGINT"
    assert (ckpt / "replay_buffer.safetensors").is_file() and (ckpt / "vecnormalize.json").is_file()
    stopped_at = json.loads((ckpt / "model.json").read_text())["counters"]["num_timesteps"]
    assert 0 < stopped_at < target
    config_before = (out / "config.json").read_text()
    train_main(["--resume", str(out), "--threads", "1", "--no-progress-bar"])
    info = json.loads((out / "train_info.json").read_text())
    assert info["timesteps"] == int(np.ceil(target / 9)) * 9 == info["total_timesteps"]
    assert info["timesteps_this_run"] == info["timesteps"] - stopped_at
    assert info["replay_buffer_loaded"] and info["resumed_in_place_from"][0]["timesteps"] == stopped_at
    assert (out / "config.json").read_text() == config_before
    model, config, stats = load_trained(out)
    assert model.num_timesteps == info["timesteps"] and stats is not None and config.max_cycles == 20


def test_a_broken_model_becomes_an_error_row_and_the_others_complete(tmp_path):
    """Catches one corrupt model aborting the whole evaluation grid with no output: it must
    become a row with the error (in results.csv too), while the other policies' rows finish."""
    broken = tmp_path / "models" / "keep-v0" / "broken"
    broken.mkdir(parents=True)
    (broken / "config.json").write_text(json.dumps({"scenario": "keep-v0", "config": {}}))
    (broken / "model.json").write_text("{not json")
    out = tmp_path / "eval"
    res = evaluate(["keep-v0"], ["random", "models"], [0, 1], ["none"], overrides={"max_cycles": 5},
                   out=out, plots=False, progress=False, models_dir=tmp_path / "models")
    rows = {r["policy"].split(":")[0]: r for r in res.rows}
    assert rows["random"]["error"] == "" and np.isfinite(rows["random"]["formation_error_mean_mean"])
    assert "model.json" in rows["sb3"]["error"] and rows["sb3"]["episodes"] == 0
    assert "model.json" in (out / "results.csv").read_text()


def test_planner_mode_writes_only_under_out(tmp_path):
    """Catches `evaluate --planners` rewriting the tracked benchmarks/results/eval_planners.*
    whatever --out says."""
    tracked = [REPO / "benchmarks/results/eval_planners.json", REPO / "benchmarks/results/eval_planners.md"]
    stamps = [(p.stat().st_mtime_ns, p.read_bytes()) if p.exists() else None for p in tracked]
    out = tmp_path / "out"
    eval_main(["--planners", "exact", "--scenarios", "reform-v0", "--seeds", "1", "--set",
               "max_cycles=10", "--out", str(out), "--no-plots", "--no-progress"])
    assert (out / "eval_planners.json").is_file() and (out / "eval_planners.md").is_file()
    assert [(p.stat().st_mtime_ns, p.read_bytes()) if p.exists() else None for p in tracked] == stamps


def test_any_sb3_zip_is_evaluated_only_with_trust(tmp_path):
    """Catches evaluation refusing a plain SB3 .zip (no run folder around it) when trusted, or
    loading it without --trust-pickle."""
    from stable_baselines3 import PPO

    from uuv_env.vector import UUVVecEnv

    model = PPO("MlpPolicy", UUVVecEnv("keep-v0", num_envs=1), n_steps=16, batch_size=16,
                policy_kwargs={"net_arch": [8]}, device="cpu")
    path = tmp_path / "plain.zip"
    model.save(path)
    kwargs = dict(scenarios=["keep-v0"], seeds=[0], delays=["none"], overrides={"max_cycles": 5},
                  out=None, plots=False, progress=False)
    (row,) = evaluate(policies=[str(path)], **kwargs).rows
    assert "UntrustedModelError" in row["error"]
    (row,) = evaluate(policies=[str(path)], trust_pickle=True, **kwargs).rows
    assert row["error"] == "" and row["episodes"] == 1
