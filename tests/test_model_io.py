"""Models that cannot run code: the safetensors + JSON format, the trust gate on pickles, the
manifest, and the shipped models (baselines/learning/model_io.py, baselines/learning/run_files.py)."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

from baselines.learning.model_io import (UntrustedModelError, convert_legacy, load_model_folder,
                                predict_rows, sample_observations)
from baselines.learning.run_files import RunFileError, atomic_write_json, safe_dir
from baselines.learning.train import load_trained, main as train_main
from tests import numerics
from tests.model_actions import ACTION_ATOL, ACTIONS_FILE, MODELS, actions_sha256, shipped_actions

REPO = Path(__file__).resolve().parents[1]
TINY = ["--scenario", "keep-v0", "--num-envs", "1", "--n-steps", "16", "--batch-size", "72", "--n-epochs", "1",
        "--net-arch", "16", "--threads", "1", "--no-progress-bar", "--set", "max_cycles=20"]


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ppo") / "run"
    train_main(["--scenario", "keep-v0", "--algo", "ppo", "--timesteps", "300", "--seed", "1",
                "--out", str(out), *TINY])
    return out


class _Payload:
    """Unpickling this writes a marker file: a stand-in for arbitrary code."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('payload ran')",))


def _tampered_legacy_folder(folder: Path, marker: Path) -> Path:
    """A legacy run folder whose model.zip and vecnormalize.pkl carry the payload."""
    folder.mkdir(parents=True)
    shutil.copy(REPO / "models/keep-v0/config.json", folder / "config.json")
    (folder / "train_info.json").write_text(json.dumps({"algo": "sac", "normalize": True}))
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}}
    with zipfile.ZipFile(folder / "model.zip", "w") as z:
        z.writestr("data", json.dumps(data))
    (folder / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    return folder


def test_tampered_pickle_is_refused_without_trust_and_its_payload_does_not_run(tmp_path):
    """Catches a loader that unpickles untrusted files: a model.zip / vecnormalize.pkl with a
    payload must raise UntrustedModelError (saying why) from load_trained, the SB3 policy
    loader and evaluation, and the payload must not run; with trust it does run (the test's
    payload is real)."""
    from baselines.evaluation.evaluate import evaluate
    from baselines.learning.sb3_policy import load_model

    marker = tmp_path / "marker"
    folder = _tampered_legacy_folder(tmp_path / "evil", marker)
    for call in (lambda: load_trained(folder), lambda: load_trained(folder / "model.zip"),
                 lambda: load_model(folder / "model.zip")):
        with pytest.raises(UntrustedModelError, match="arbitrary code"):
            call()
    res = evaluate(["keep-v0"], ["random", str(folder)], [0], ["none"], overrides={"max_cycles": 5},
                   out=tmp_path / "eval", plots=False, progress=False)
    (bad,) = [r for r in res.rows if r["error"]]
    assert "UntrustedModelError" in bad["error"] and "--trust-pickle" in bad["error"]
    assert not marker.exists()
    with pytest.raises(Exception):  # noqa: B017  (the payload is not a model either)
        load_trained(folder, trust=True)
    assert marker.read_text() == "payload ran"


def test_new_format_round_trips_bit_exactly_and_never_unpickles(ppo_run, monkeypatch):
    """Catches a lossy or pickle-based format: the saved folder holds no .zip/.pkl, loading it
    with pickle disabled works, and the loaded model gives exactly the actions of a second
    load and of a fresh run of the saving process's statistics on 100 observations."""
    assert not [p for p in ppo_run.rglob("*") if p.suffix in (".zip", ".pkl")]

    def no_pickle(*args, **kwargs):
        raise AssertionError("pickle used while loading the safe format")

    import torch

    monkeypatch.setattr(pickle, "loads", no_pickle)
    monkeypatch.setattr(pickle, "load", no_pickle)
    monkeypatch.setattr(torch, "load", no_pickle)
    model, config, stats = load_trained(ppo_run)
    obs = sample_observations(config, 100)
    again = load_model_folder(ppo_run)
    assert np.array_equal(predict_rows(model, stats, obs), predict_rows(again[0], again[2], obs))
    vn = json.loads((ppo_run / "vecnormalize.json").read_text())
    assert np.array_equal(stats.obs_rms.mean, np.array(vn["obs_rms"]["mean"]))
    assert {"mean", "var", "count"} <= set(vn["obs_rms"]) and vn["clip_obs"] == 10.0


def _legacy_folder(tmp_path, run, model, stats=None):
    """A legacy SB3 run folder (pickles: model.zip, and vecnormalize.pkl if ``stats``) with
    ``run``'s config.json and train_info.json."""
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    for name in ("config.json", "train_info.json"):
        shutil.copy(run / name, legacy / name)
    model.save(legacy / "model.zip")
    if stats is not None:
        stats.save(str(legacy / "vecnormalize.pkl"))
    return legacy


def test_legacy_conversion_gives_identical_actions(tmp_path, ppo_run):
    """Catches a conversion that changes the policy: a legacy SB3 folder (model.zip +
    vecnormalize.pkl) converted with trust gives bit-identical actions on 100 observations,
    and its pickles are gone; without trust the conversion is refused."""
    model, config, stats = load_trained(ppo_run)
    legacy = _legacy_folder(tmp_path, ppo_run, model, stats)
    with pytest.raises(UntrustedModelError):
        convert_legacy(legacy, trust=False)
    summary = convert_legacy(legacy, trust=True)
    assert summary["rows_checked"] == 100 and summary["max_abs_diff"] == 0.0
    assert not (legacy / "model.zip").exists() and not (legacy / "vecnormalize.pkl").exists()
    obs = sample_observations(config, 100, seed=3)
    new_model, _, new_stats = load_trained(legacy)
    assert np.array_equal(predict_rows(model, stats, obs), predict_rows(new_model, new_stats, obs))


@pytest.mark.parametrize("name", MODELS)
def test_shipped_models_load_from_any_directory_with_their_original_actions(name, tmp_path, monkeypatch):
    """Catches shipped models that unpickle, depend on the working directory, or act
    differently from the pickled originals: their actions on 100 observations must stay within
    ACTION_ATOL of the rows recorded after conversion and of the first row of the original
    model.zip + vecnormalize.pkl, and equal the recorded SHA-256 where this machine computes
    observations and MLP like the recording one (tests/model_actions.py); where it does not
    (another MKL kernel, say), a warning says that only the tolerance was checked."""
    assert not [p for p in (REPO / "models" / name).iterdir() if p.suffix in (".zip", ".pkl")]
    monkeypatch.chdir(tmp_path)
    actions, called = shipped_actions(name)
    want = json.loads(ACTIONS_FILE.read_text())[name]
    assert called <= set(want["numerics"]), f"record again: python -m tests.model_actions ({called})"
    np.testing.assert_allclose(actions, want["actions"], rtol=0, atol=ACTION_ATOL)
    np.testing.assert_allclose(actions[0], want["actions_first_row"], rtol=0, atol=ACTION_ATOL)
    differ = numerics.differing(want["numerics"])
    if differ:
        warnings.warn(numerics.DigestNotComparable(
            f"{name}: {', '.join(differ)} give other bits here than on the recording machine; "
            "actions compared within ACTION_ATOL only"), stacklevel=1)
    else:
        assert actions_sha256(actions) == want["actions_sha256"]


@pytest.mark.parametrize("damage", ["change_weights", "drop_vecnormalize", "swap_config", "drop_manifest"])
def test_missing_or_changed_files_are_named(ppo_run, tmp_path, damage):
    """Catches silently wrong results from a damaged run folder: changed weights, missing
    normalisation (the model would see raw observations), a config.json from another run
    beside the model, or no manifest must each raise an error naming the file."""
    run = tmp_path / "run"
    shutil.copytree(ppo_run, run)
    if damage == "change_weights":
        data = bytearray((run / "weights.safetensors").read_bytes())
        data[-1] ^= 1
        (run / "weights.safetensors").write_bytes(bytes(data))
        name = "weights.safetensors"
    elif damage == "drop_vecnormalize":
        (run / "vecnormalize.json").unlink()
        name = "vecnormalize.json"
    elif damage == "swap_config":
        cfg = json.loads((run / "config.json").read_text())
        cfg["config"]["accel_max"] = 0.5
        (run / "config.json").write_text(json.dumps(cfg, indent=2) + "\n")
        name = "config.json"
    else:
        (run / "manifest.json").unlink()
        name = "manifest.json"
    with pytest.raises(RunFileError, match=name.replace(".", r"\.")):
        load_trained(run)


def test_legacy_folder_without_its_normalisation_is_an_error(tmp_path, ppo_run):
    """Catches a legacy model evaluated on raw observations because vecnormalize.pkl is
    missing although train_info.json says it was trained with normalisation."""
    model, _, _ = load_trained(ppo_run)
    legacy = _legacy_folder(tmp_path, ppo_run, model)
    with pytest.raises(RunFileError, match="vecnormalize.pkl"):
        load_trained(legacy, trust=True)


def test_atomic_writes_never_follow_symlinks(tmp_path):
    """Catches writes through a symlink planted in a run folder: the file is replaced, the
    symlink's target is untouched, and a symlinked directory is refused."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").symlink_to(victim)
    atomic_write_json(run / "config.json", {"a": 1})
    assert victim.read_text() == "keep me"
    assert not (run / "config.json").is_symlink() and json.loads((run / "config.json").read_text()) == {"a": 1}
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (run / "checkpoints").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(RunFileError, match="symlink"):
        safe_dir(run / "checkpoints" / "step_1")
    with pytest.raises(RunFileError, match="symlink"):
        atomic_write_json(run / "checkpoints" / "x.json", {})
    assert not list(elsewhere.iterdir()) and not [p for p in run.iterdir() if p.name.startswith(".")]


def test_resume_from_a_legacy_run_needs_trust_and_writes_the_new_format(tmp_path, ppo_run):
    """Catches --resume unpickling a legacy run without --trust-pickle, or the continued run
    still writing pickles."""
    model, _, stats = load_trained(ppo_run)
    legacy = _legacy_folder(tmp_path, ppo_run, model, stats)
    child = tmp_path / "child"
    args = ["--resume", str(legacy), "--out", str(child), "--timesteps", "100", "--threads", "1",
            "--no-progress-bar"]
    with pytest.raises(UntrustedModelError, match="--trust-pickle"):
        train_main(args)
    assert not child.exists()  # refused before anything was written
    train_main([*args, "--trust-pickle"])
    info = json.loads((child / "train_info.json").read_text())
    assert info["parent"]["timesteps"] == model.num_timesteps < info["total_timesteps"]
    assert not [p for p in child.rglob("*") if p.suffix in (".zip", ".pkl")]
    assert load_trained(child)[0].num_timesteps == info["total_timesteps"]
