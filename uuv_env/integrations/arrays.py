"""Numpy helpers of the vectorised adapters: scaled observations and states, batched infos.

``clip(obs / observation_scales(layout), -10, 10)`` is the treatment of the SB3 recipes
(``baselines/learning/sb3_scaling.py``); the centralised state (``Core.global_state``) is divided by the
same typical magnitudes (:data:`uuv_env.observations.TYPICAL_SCALES`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..observations import TYPICAL_SCALES, observation_scales

__all__ = ["SCALE_CLIP", "BATCHED_INFO_KEYS", "state_scales", "batched_infos", "Scaler"]

#: Bound of the scaled observation and state entries.
SCALE_CLIP = 10.0

#: Info keys of the vectorised adapters (each (B, N)), meaning as in :mod:`uuv_env.infos`.
BATCHED_INFO_KEYS: tuple[str, ...] = ("formation_error", "formation_error_mean", "slot_error",
                                      "min_separation", "collisions")


def batched_infos(core: Any) -> dict[str, np.ndarray]:
    """The :data:`BATCHED_INFO_KEYS` of every vehicle of ``core`` now, each (B, N) float64
    (team figures repeated per vehicle; NaN of a blown-up environment -> 0)."""
    m, n = core.state.metrics, core.n
    team = {"formation_error": m.error, "formation_error_mean": m.error_sum / np.maximum(m.steps, 1),
            "min_separation": m.min_sep, "collisions": m.collisions}
    out = {k: np.repeat(np.asarray(v, np.float64)[:, None], n, 1) for k, v in team.items()}
    err = np.moveaxis(core.state.phys[:2], 0, -1) - core.slots_world()
    out["slot_error"] = np.hypot(err[..., 0], err[..., 1])
    return {k: np.nan_to_num(out[k], nan=0.0) for k in BATCHED_INFO_KEYS}


def state_scales(n: int) -> np.ndarray:
    """Divisors of the ``9N + 2`` state entries: slot error (2), velocity (2), cos/sin, u, v, r
    per vehicle, then the reference velocity (2)."""
    t = TYPICAL_SCALES
    per = [t["slot_error"]] * 2 + [t["slot_velocity"]] * 2 + [t["heading"]] * 2 \
        + [t["body_velocity"]] * 2 + [t["yaw_rate"]]
    return np.asarray(per * n + [t["slot_velocity"]] * 2, np.float32)


class Scaler:
    """Finite, clipped observations and states of a core, optionally scaled to O(1).

    Args:
        core: a :class:`uuv_env.core.Core` (its layout, bounds and vehicle count are read).
        scale: divide by the typical magnitudes and clip to +-:data:`SCALE_CLIP`.
    """

    def __init__(self, core, scale: bool) -> None:
        self.scale = bool(scale)
        self.low, self.high = core.obs_low, core.obs_high
        self.obs_div = observation_scales(core.layout)
        self.state_div = state_scales(core.n)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        """``(..., D)`` float32: NaN (a blown-up environment) -> 0, clipped to the bounds."""
        out = np.clip(np.nan_to_num(np.asarray(obs, np.float32), nan=0.0), self.low, self.high)
        return np.clip(out / self.obs_div, -SCALE_CLIP, SCALE_CLIP) if self.scale else out

    def state(self, state: np.ndarray) -> np.ndarray:
        """``(B, 9N + 2)`` float32, non-finite entries -> 0."""
        out = np.nan_to_num(np.asarray(state, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(out / self.state_div, -SCALE_CLIP, SCALE_CLIP) if self.scale else out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-entry (low, high) of :meth:`observation`."""
        if self.scale:
            return (np.full_like(self.obs_div, -SCALE_CLIP), np.full_like(self.obs_div, SCALE_CLIP))
        return np.asarray(self.low, np.float32), np.asarray(self.high, np.float32)
