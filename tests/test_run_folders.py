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


def test_overwrite_never_deletes_what_is_not_a_run_file(tmp_path):
    """Catches --overwrite deleting a .git/ folder, a .notes file (dot-entries were left out of
    the check and deleted anyway) or a foreign file inside checkpoints/ or tb/: each must be
    refused, named, and left in place with the run."""
    out = tmp_path / "run"
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out)])
    step = next((out / "checkpoints").iterdir()).name
    for name in [".git/HEAD", ".notes", "checkpoints/notes.txt", f"checkpoints/{step}/mine.txt",
                 "tb/notes.txt", "tb/sac_1/notes.txt"]:
        planted = out / name
        planted.parent.mkdir(parents=True, exist_ok=True)
        planted.write_text("mine")
        with pytest.raises(RunFileError, match=name.split("/")[0] if name.startswith(".") else name):
            train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out), "--overwrite"])
        assert planted.read_text() == "mine" and (out / "manifest.json").is_file()
        planted.unlink()
        for parent in planted.parents:
            if parent == out or any(parent.iterdir()) or parent.name == "checkpoints" or parent.name == step:
                break
            parent.rmdir()
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out), "--overwrite", "--seed", "5"])
    assert json.loads((out / "train_info.json").read_text())["seed"] == 5


def test_a_second_run_into_a_locked_folder_fails_naming_the_holder(tmp_path):
    """Catches two trainings into one --out both exiting 0 (one run vanished): while another
    process holds the folder's lock, a new run, an --overwrite and a --resume each fail with
    the holder's pid and change nothing; once it exits, the folder is usable again."""
    out = tmp_path / "run"
    train_main([*SAC_TINY, "--timesteps", "100", "--out", str(out)])
    before = (out / "weights.safetensors").read_bytes()
    code = ("import sys, time; sys.path.insert(0, sys.argv[1]); "
            "from baselines.learning.run_files import RunLock; "
            "lock = RunLock(sys.argv[2]).acquire(); print('locked', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(REPO), str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        for args in (["--out", str(out), "--overwrite"], ["--out", str(out)]):
            with pytest.raises(RunFileError, match=f"in use by another run \\(pid {holder.pid}"):
                train_main([*SAC_TINY, "--timesteps", "100", *args])
        assert (out / "weights.safetensors").read_bytes() == before
        (out / "manifest.json").unlink()  # unfinished: resumable in place
        with pytest.raises(RunFileError, match=f"in use by another run \\(pid {holder.pid}"):
            train_main(["--resume", str(out), "--threads", "1", "--no-progress-bar"])
        assert (out / "weights.safetensors").read_bytes() == before
    finally:
        holder.kill()
        holder.wait()
    train_main(["--resume", str(out), "--threads", "1", "--no-progress-bar"])
    assert (out / "manifest.json").is_file()


def test_a_killed_runs_leftovers_are_cleaned_and_retention_keeps_the_newest(tmp_path):
    """Catches an incomplete checkpoint folder and the temporary files of a kill mid-write
    staying forever, and --checkpoint-every 1 keeping every checkpoint: the next start (a
    resume) deletes the leftovers, and only the newest --keep-checkpoints remain."""
    out = tmp_path / "run"
    train_main([*SAC_TINY, "--timesteps", "200", "--checkpoint-every", "1", "--keep-checkpoints", "2",
                "--out", str(out)])
    kept = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert len(kept) == 2 and json.loads((out / "run.json").read_text())["keep_checkpoints"] == 2
    (out / "manifest.json").unlink()  # unfinished again: resumable from its newest checkpoint
    half = out / "checkpoints" / "step_999999999999"
    (half).mkdir()
    (half / "model.json").write_text("{")
    (half / ".weights.safetensors.tmp-123-0badc0de").write_bytes(b"partial")
    (out / ".run.json.tmp-123-0badc0de").write_text("{")
    train_main(["--resume", str(out), "--threads", "1", "--no-progress-bar"])
    assert not half.exists() and not list(out.glob(".*.tmp-*")) and (out / "manifest.json").is_file()
    assert len(list((out / "checkpoints").iterdir())) <= 2


PPO_RESUME = ["--scenario", "keep-v0", "--algo", "ppo", "--num-envs", "2", "--n-steps", "16",
              "--batch-size", "96", "--n-epochs", "2", "--net-arch", "16", "--threads", "1",
              "--no-progress-bar", "--no-curves",
              "--set", "max_cycles=20", "--timesteps", "5000", "--checkpoint-every", "600", "--seed", "3"]
SAC_RESUME = ["--scenario", "keep-v0", "--algo", "sac", "--num-envs", "1", "--learning-starts", "100",
              "--buffer-size", "3000", "--gradient-steps", "1", "--batch-size", "32", "--net-arch", "16",
              "--threads", "1", "--no-progress-bar", "--no-curves", "--set", "max_cycles=20",
              "--timesteps", "1500", "--checkpoint-every", "300", "--seed", "3", "--save-replay-buffer"]


def _final(out: Path) -> tuple[int, int, dict[str, np.ndarray]]:
    from safetensors.numpy import load_file

    counters = json.loads((out / "model.json").read_text())["counters"]
    return counters["num_timesteps"], counters["n_updates"], load_file(str(out / "weights.safetensors"))


def _complete(out: Path) -> int:
    return len([p for p in (out / "checkpoints").glob("step_*") if (p / "manifest.json").is_file()]) \
        if (out / "checkpoints").is_dir() else 0


@pytest.mark.slow
@pytest.mark.parametrize("args,kills", [(PPO_RESUME, 3), (SAC_RESUME, 2)], ids=["ppo", "sac"])
def test_killed_and_resumed_training_repeats_the_uninterrupted_run_exactly(tmp_path, args, kills):
    """Catches inexact resumes: a training killed at random points (SIGKILL or SIGINT, each
    after a checkpoint and a random delay) and resumed in place each time must end on the
    timesteps, the update count and the bit-identical weights of the uninterrupted run (the
    checkpoints hold the generators and the environment mid-episode; stops fall on whole
    rollouts; the resumed segments keep writing checkpoints at the run's cadence)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    base = [sys.executable, "-m", "baselines.learning.train"]
    subprocess.run([*base, *args, "--out", str(tmp_path / "whole")], check=True, cwd=REPO, env=env,
                   capture_output=True)
    want = _final(tmp_path / "whole")
    out, rng = tmp_path / "cut", np.random.default_rng(len(args))
    proc = subprocess.Popen([*base, *args, "--out", str(out)], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    done = 0
    while done < kills:
        seen = _complete(out)
        _wait_for(lambda p=proc, n=seen: _complete(out) > n or p.poll() is not None, 120)
        time.sleep(rng.uniform(0.0, 1.0))
        if proc.poll() is not None:
            break
        sig = (signal.SIGKILL, signal.SIGINT)[done % 2]
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        # -2 (SIGINT's default action) only once the run is complete: a SIGINT that lands while
        # the interpreter is already exiting, after the final files (Python restores the default
        # action while it finalises), ends the process without a word
        finished = (out / "manifest.json").is_file()
        assert proc.returncode in (-9, 130, 0) or (proc.returncode == -2 and finished), \
            (proc.returncode, err.decode()[-2000:])
        done += 1
        if (out / "manifest.json").is_file():
            break
        resume = ["--resume", str(out), "--threads", "1", "--no-progress-bar", "--no-curves"]
        proc = subprocess.Popen([*base, *resume], cwd=REPO, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert done >= 1, "the training finished before the first kill: raise --timesteps"
    got = _final(out)
    assert got[:2] == want[:2]
    assert set(got[2]) == set(want[2]) and all(np.array_equal(got[2][k], want[2][k]) for k in want[2])
    resumes = json.loads((out / "run.json").read_text())["resumes"]
    assert resumes and all(r["exact"] for r in resumes)
