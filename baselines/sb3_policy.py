"""Trained Stable-Baselines3 models as scripted-style policies, for evaluation.

``load_model(path)`` loads a run directory written by ``baselines.train`` (via ``load_trained``)
or a checkpoint ``.../checkpoints/model_K_steps.zip`` of a run still training; ``SB3Policy``
applies the saved observation normalisation and ``model.predict(deterministic=True)`` to the
(B*N, D) observation rows of the batched core. SB3 is imported lazily (the ``rl`` extra).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig

from .policies import BatchPolicy

__all__ = ["SB3Policy", "find_models", "load_model"]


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


_MODEL_CACHE: dict[Path, tuple[Any, EnvConfig, Any]] = {}


def load_model(path: Path) -> tuple[Any, EnvConfig, Any]:
    """``load_trained`` of a run directory, or a checkpoint ``.../checkpoints/model_K_steps.zip``
    of a run still training (config from the run's ``config.json``; the algorithm from
    ``train_info.json`` if present, else whichever of PPO / SAC loads)."""
    if path not in _MODEL_CACHE:
        if path.suffix != ".zip":
            from .train import load_trained

            _MODEL_CACHE[path] = load_trained(path)
            return _MODEL_CACHE[path]
        from stable_baselines3 import PPO, SAC
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        from uuv_env.vector import UUVVecEnv

        from .train import config_from_dict

        run = path.parent.parent
        config = config_from_dict(json.loads((run / "config.json").read_text())["config"])
        model = None
        for cls in (PPO, SAC):
            try:
                model = cls.load(path, device="cpu")
                break
            except Exception:  # wrong algorithm class for this checkpoint
                continue
        if model is None:
            raise ValueError(f"{path}: neither a PPO nor a SAC checkpoint")
        norm = path.with_name(path.name.replace("model_", "model_vecnormalize_")).with_suffix(".pkl")
        stats = None
        if norm.is_file():
            stats = VecNormalize.load(str(norm), VecMonitor(UUVVecEnv(config=config, num_envs=1)))
            stats.training, stats.norm_reward = False, False
        _MODEL_CACHE[path] = (model, config, stats)
    return _MODEL_CACHE[path]


def find_models(root: Path) -> list[Path]:
    """Run directories (holding ``model.zip`` and ``config.json``) at or under ``root``."""
    root = Path(root)
    if not root.exists():
        return []
    return sorted(p.parent for p in root.rglob("model.zip")
                  if (p.parent / "config.json").is_file() and "checkpoints" not in p.parts)


