"""Continuing a run (``--resume``) and loading a finished one (:func:`load_trained`).

An in-place resume from a checkpoint with a train state (:mod:`baselines.learning.train_state`)
continues exactly where the interrupted run was: weights, optimisers, counters, random
generators and the environment mid-episode, so it ends on the same timesteps, update count and
weights as a run that was never stopped. A continuation into a new ``--out`` (from a finished
run, or a checkpoint without a train state) reseeds the environments and generators instead.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from uuv_env.config import EnvConfig

from baselines.learning.checkpoints import ResumePoint, latest_checkpoint
from baselines.learning.model_io import (is_legacy_folder, is_model_folder, load_legacy, load_model_folder,
                                         untrusted)
from baselines.learning.residual import ResidualSpec, ResidualVecEnv
from baselines.learning.run_config import config_from_dict
from baselines.learning.run_files import RunFileError, read_json, verify_manifest

__all__ = ["settings_of", "resume_model", "load_trained", "resolve_path", "REPO"]

REPO = Path(__file__).resolve().parents[2]


def settings_of(point: ResumePoint) -> dict[str, Any]:
    """algo, num_envs, normalize and hyper-parameters of the run ``point`` resumes."""
    src = point.source / "model.json" if not point.legacy else point.source / "train_info.json"
    meta = read_json(src)
    if not point.legacy:
        from baselines.learning.algorithms import DEFAULTS
        from baselines.learning.model_schema import check_model_json

        check_model_json(meta, src, DEFAULTS)
    try:
        return {"algo": meta["algo"], "num_envs": int(meta["num_envs"]), "normalize": bool(meta["normalize"]),
                "hyperparams": dict(meta["hyperparams"])}
    except (KeyError, TypeError, ValueError) as e:
        raise RunFileError(f"{src}: no {e} (algo, num_envs, normalize and hyperparams are needed)") from None


def resume_model(point: ResumePoint, algo: str, config: EnvConfig, num_envs: int, normalize: bool,
                  tensorboard: str | None, trust: bool, residual: ResidualSpec | None = None):
    """The model and (normalising) vector env to continue from ``point``; replay-buffer flag."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecMonitor(ResidualVecEnv(config, num_envs, residual))
    if not point.legacy:
        model, _, stats = load_model_folder(point.source, venv=venv, training=True,
                                            load_replay_buffer=True, tensorboard_log=tensorboard)
        loaded = algo == "sac" and (point.source / "replay_buffer.safetensors").is_file()
        return model, stats if stats is not None else venv, loaded
    if not trust:
        raise untrusted(point.source / "model.zip")
    pkl = point.source / "vecnormalize.pkl"
    if normalize:
        if not pkl.is_file():
            raise RunFileError(f"{pkl} is missing, and the run was trained with normalisation")
        venv = VecNormalize.load(str(pkl), venv)
        venv.training = True  # keep updating the statistics, as in the parent run
    model, _ = load_legacy(point.source / "model.zip", config, None, True, algo, env=venv,
                           tensorboard_log=tensorboard)
    loaded = False
    if algo == "sac" and (point.source / "replay_buffer.pkl").exists():
        model.load_replay_buffer(point.source / "replay_buffer.pkl")
        loaded = True
    return model, venv, loaded


def resolve_path(path: str | Path) -> Path:
    """``path`` as given if it exists, else relative to the repository (``models/keep-v0``
    works from any working directory)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    return REPO / p if (REPO / p).exists() else p


def load_trained(path: str | Path, num_envs: int = 1, trust: bool = False):
    """Load a run saved by :func:`train` (or one of its ``checkpoints/step_K`` folders).

    Args:
        path: the run folder; a relative path that does not exist in the working directory is
            looked up in the repository (``load_trained("models/keep-v0")`` works anywhere).
            A legacy folder (``model.zip``, ``vecnormalize.pkl``) or a ``.zip`` needs ``trust``.
        num_envs: environments of the vector env the normalisation statistics are bound to.
        trust: allow unpickling legacy SB3 files (they can run arbitrary code).

    Returns:
        ``(model, config, vecnormalize)``: the SB3 model (CPU), the exact :class:`EnvConfig` it
        was trained on, and a ``VecNormalize`` (``training=False``, ``norm_reward=False``)
        wrapping ``VecMonitor(UUVVecEnv)`` of that config (the training stack), or None if
        trained without normalisation. ``vecnormalize.normalize_obs(obs)`` normalises raw
        observations for ``model.predict``; the object also works as an evaluation env.

    Raises:
        RunFileError: a file is missing or changed (manifest), naming it.
        UntrustedModelError: a pickle-based model without ``trust``.
    """
    run = resolve_path(path)
    if run.suffix == ".zip":
        if not trust:
            raise untrusted(run)
        run = run.parent
    if is_model_folder(run):
        return load_model_folder(run, num_envs=num_envs)
    if not is_legacy_folder(run):
        ckpt = latest_checkpoint(run)
        hint = f" (an unfinished run: its latest checkpoint is {ckpt})" if ckpt else ""
        raise RunFileError(f"{run}: no model (model.json + config.json){hint}")
    if not trust:
        raise untrusted(run / "model.zip")
    if (run / "manifest.json").is_file():
        verify_manifest(run)
    config = config_from_dict(json.loads((run / "config.json").read_text())["config"])
    info = json.loads((run / "train_info.json").read_text()) if (run / "train_info.json").is_file() else {}
    pkl = run / "vecnormalize.pkl"
    if info.get("normalize") and not pkl.is_file():
        raise RunFileError(f"{pkl} is missing, and {run / 'train_info.json'} says the model was "
                           "trained with normalisation (its observations would be raw)")
    model, stats = load_legacy(run / "model.zip", config, pkl if pkl.is_file() else None, True,
                               info.get("algo"), num_envs=num_envs)
    return model, config, stats
