"""An SB3 features extractor that scales observations to O(1) inside the policy.

``ScaledObservation`` divides each observation entry by its typical magnitude
(``uuv_env.observations.observation_scales``) and clips to ``+-clip``. The scaling lives in the
policy, so a saved model predicts from raw env observations and needs no ``VecNormalize``
statistics. Imports torch and Stable-Baselines3 (the ``rl`` extra).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

__all__ = ["ScaledObservation"]


class ScaledObservation(BaseFeaturesExtractor):
    """``clip(obs / scales, -clip, clip)``, flattened; no trainable parameters.

    Args:
        observation_space: the env's Box.
        scales: one positive divisor per observation entry.
        clip: bound of the scaled entries (large errors of a scattered start saturate).
    """

    def __init__(self, observation_space, scales: list[float], clip: float = 10.0) -> None:
        super().__init__(observation_space, features_dim=int(np.prod(observation_space.shape)))
        s = np.asarray(scales, np.float32)
        if s.shape != (self.features_dim,) or not np.all(s > 0):
            raise ValueError(f"ScaledObservation: scales have shape {s.shape}: expected "
                             f"({self.features_dim},) positive entries")
        self.register_buffer("inv_scale", torch.as_tensor(1.0 / s))
        self.clip = float(clip)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        x = torch.flatten(observations, start_dim=1) * self.inv_scale
        return torch.clamp(x, -self.clip, self.clip)
