"""Trained Stable-Baselines3 models as scripted-style policies, for evaluation.

``load_model(path)`` loads a model folder written by ``baselines.learning.train`` (a run or one of its
``checkpoints/step_K``, via ``load_trained``) or, only with ``trust=True`` (they are pickles),
a legacy run folder or any SB3 ``.zip``; ``SB3Policy``
applies the saved observation normalisation and ``model.predict(deterministic=True)`` to the
(B*N, D) observation rows of the batched core. SB3 is imported lazily (the ``rl`` extra).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig

from baselines.scripted.base import BatchPolicy

__all__ = ["SB3Policy", "find_models", "learning_budget", "load_model", "sb3_label"]


class SB3Policy(BatchPolicy):
    """A Stable-Baselines3 model as a :class:`BatchPolicy`: one shared policy, (B*N, D) rows.

    ``vecnormalize`` (or None) supplies the saved observation normalisation (``normalize_obs``).
    """

    def __init__(self, model: Any, vecnormalize: Any, num_vehicles: int) -> None:
        super().__init__(num_vehicles)
        self.model, self.vecnormalize = model, vecnormalize

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        b, n, d = obs.shape
        flat = np.asarray(obs, np.float32).reshape(b * n, d)
        if self.vecnormalize is not None:
            flat = self.vecnormalize.normalize_obs(flat)
        action, _ = self.model.predict(flat, deterministic=True)
        return np.clip(np.asarray(action, np.float64).reshape(b, n, 2), -1.0, 1.0)


_MODEL_CACHE: dict[tuple[Path, bool], tuple[Any, EnvConfig | None, Any]] = {}


def _legacy_zip(path: Path, trust: bool) -> tuple[Any, EnvConfig | None, Any]:
    """Any SB3 ``.zip`` (trusted only): its config from ``config.json`` beside it or two levels
    up (a ``checkpoints/model_K_steps.zip`` of a legacy run), else None (the caller's config);
    normalisation from ``vecnormalize.pkl`` / ``model_vecnormalize_K_steps.pkl`` beside it."""
    from baselines.learning.model_io import load_legacy, untrusted
    from baselines.learning.run_config import config_from_dict

    if not trust:
        raise untrusted(path)
    config = None
    for run in (path.parent, path.parent.parent):
        if (run / "config.json").is_file():
            config = config_from_dict(json.loads((run / "config.json").read_text())["config"])
            break
    norm = path.with_name("vecnormalize.pkl") if path.name == "model.zip" else \
        path.with_name(path.name.replace("model_", "model_vecnormalize_")).with_suffix(".pkl")
    model, stats = load_legacy(path, config, norm if norm.is_file() and config is not None else None, True)
    return model, config, stats


def load_model(path: Path, trust: bool = False) -> tuple[Any, EnvConfig | None, Any]:
    """``(model, config, vecnormalize)`` of a model folder (a run of ``baselines.learning.train`` or one
    of its ``checkpoints/step_K``; see ``load_trained``) or, with ``trust``, of a legacy run
    folder or any SB3 ``.zip`` (config None if no ``config.json`` goes with it)."""
    key = (Path(path), bool(trust))
    if key not in _MODEL_CACHE:
        if Path(path).suffix == ".zip":
            _MODEL_CACHE[key] = _legacy_zip(Path(path), trust)
        else:
            from baselines.learning.train import load_trained

            _MODEL_CACHE[key] = load_trained(path, trust=trust)
    return _MODEL_CACHE[key]


def find_models(root: Path) -> list[Path]:
    """Model folders (``model.json`` or a legacy ``model.zip``, with ``config.json``) at or
    under ``root``, checkpoints excluded."""
    root = Path(root)
    if not root.exists():
        return []
    found = {p.parent for name in ("model.json", "model.zip") for p in root.rglob(name)
             if (p.parent / "config.json").is_file() and "checkpoints" not in p.relative_to(root).parts}
    return sorted(found)


def _read_json(path: Path) -> dict[str, Any]:
    """The JSON object at ``path``, or {} if it is missing or unreadable (the model's load
    then reports the problem as the row's error)."""
    try:
        data = json.loads(path.read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def sb3_label(path: Path) -> tuple[str, str | None]:
    """``(label, scenario)`` of a model folder, a checkpoint (``checkpoints/step_K`` or a
    legacy ``model_K_steps.zip``: labelled ``@K``) or any SB3 ``.zip``. The scenario is the one
    in the model's ``config.json``; None (no config found) means every scenario of a grid."""
    run, step = path, None
    if path.parent.name == "checkpoints":
        run = path.parent.parent
        step = str(int(path.stem.removeprefix("step_").removeprefix("model_").removesuffix("_steps")))
    elif path.suffix == ".zip":
        run = path.parent
    own = path if path.is_dir() else path.parent
    saved = _read_json(own / "config.json") or _read_json(run / "config.json")
    algo = _read_json(own / "model.json").get("algo") or _read_json(run / "train_info.json").get("algo", "sb3")
    if isinstance(saved.get("residual"), dict):  # baselines/learning/residual.py
        algo += f" residual on {saved['residual'].get('base', '?')}"
    try:
        shown = run.resolve().relative_to(Path.cwd()).as_posix()
    except ValueError:
        shown = run.as_posix()
    if step is not None:
        shown += "@" + step
    elif path.suffix == ".zip" and path.name != "model.zip":
        shown = path.as_posix()
    return f"{algo}:{shown}", saved.get("scenario", saved.get("config", {}).get("scenario"))


def learning_budget(path: Path) -> str:
    """The training budget of a model folder (or of the run holding a checkpoint or ``.zip``)
    from its ``train_info.json``: algorithm, timesteps, wall time and torch threads, e.g.
    ``"ppo 5.00 M steps, 12.0 min, 1 thread"``; ``""`` when the file is missing."""
    own = path if path.is_dir() else path.parent
    run = own.parent.parent if own.parent.name == "checkpoints" else own
    info = _read_json(own / "train_info.json") or _read_json(run / "train_info.json")
    steps = info.get("total_timesteps", info.get("timesteps"))
    wall = info.get("total_wall_time_s", info.get("wall_time_s"))
    if steps is None or wall is None:
        return ""
    threads = info.get("torch_threads")
    text = f"{info.get('algo', 'sb3')} {steps / 1e6:.2f} M steps, {wall / 60:.1f} min"
    return text + (f", {threads} thread{'s' if threads != 1 else ''}" if threads else "")
