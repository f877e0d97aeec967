"""The kinematics record: what messages, metrics and observations read of one step.

``Kinematics.from_state`` is computed once per step from the physical state, the reference
sample and the target slots, and handed to the channel (the broadcast message), the metrics and
reward terms, and the observation builder. All arrays are (B, N) unless noted, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Kinematics"]


@dataclass(frozen=True)
class Kinematics:
    """Positions, velocities and slot errors of every vehicle at one instant.

    Attributes:
        x, y: position (m).
        u, v, r: body surge, sway (m/s) and yaw rate (rad/s).
        c, s: cos psi, sin psi of the heading.
        vx, vy: world velocity (m/s); over ground with the relative-velocity current model.
        ex, ey: slot error p_i - slot_i (m).
        evx, evy: slot error rate, velocity minus slot velocity (m/s).
        svel, sacc: slot velocity (m/s) and acceleration (m/s^2), (B, N, 2).
        reference: the reference sample (:class:`uuv_env.reference.ReferenceSample`) the slots
            were taken from.
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    c: np.ndarray
    s: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    evx: np.ndarray
    evy: np.ndarray
    svel: np.ndarray
    sacc: np.ndarray
    reference: Any = None

    @classmethod
    def from_state(cls, phys: np.ndarray, ref, delta: np.ndarray,
                   current: np.ndarray | None = None) -> Kinematics:
        """Kinematics of ``phys`` (6, B, N) = (x, y, psi, u, v, r) tracking the slots ``delta``
        (B, N, 2, formation frame) of the reference sample ``ref``
        (:class:`uuv_env.reference.ReferenceSample`).

        ``current`` (2, B, N): with the relative-velocity current model, the world velocity is
        over ground (the water-relative velocity rotated, plus the current).
        """
        x, y, psi, u, v, r = phys
        c, s = np.cos(psi), np.sin(psi)
        vx, vy = u * c - v * s, u * s + v * c
        if current is not None:
            vx, vy = vx + current[0], vy + current[1]
        spos, svel, sacc = ref.slots(delta)
        return cls(x=x, y=y, u=u, v=v, r=r, c=c, s=s, vx=vx, vy=vy, ex=x - spos[..., 0],
                   ey=y - spos[..., 1], evx=vx - svel[..., 0], evy=vy - svel[..., 1],
                   svel=svel, sacc=sacc, reference=ref)

    @property
    def num_envs(self) -> int:
        """B."""
        return self.x.shape[0]

    def slots(self, b: int | None = None) -> np.ndarray:
        """Target slot of every vehicle (B, N, 2), world frame: position minus slot error; of
        environment ``b`` alone (N, 2) when given (the same numbers as ``slots()[b]``)."""
        if b is None:
            return np.stack([self.x - self.ex, self.y - self.ey], -1)
        out = np.empty((self.x.shape[1], 2), np.result_type(self.x, self.ex))  # np.stack costs more at N
        np.subtract(self.x[b], self.ex[b], out=out[:, 0])
        np.subtract(self.y[b], self.ey[b], out=out[:, 1])
        return out

    def distances(self) -> np.ndarray:
        """Vehicle-vehicle distances (B, N, N)."""
        dx = self.x[:, :, None] - self.x[:, None, :]
        dy = self.y[:, :, None] - self.y[:, None, :]
        return np.sqrt(dx * dx + dy * dy)
