"""The reference trajectory ``c(t)`` that a formation follows (the paper's ``f(t)`` integrated).

A reference sails at constant speed ``U`` along a heading that turns at a piecewise-constant
rate: straight legs and circular arcs, joined without a jump in position, heading or speed
(the acceleration jumps at the joints, as on any line-arc path). Everything is closed form and
vectorised over a batch of times, because environments in a batch run at different times
after auto-reset.

Formation frame: origin ``c(t)``, x axis along the heading ``theta(t)``. A slot with offset
``delta`` (formation frame) sits at ``c + R(theta) delta``; its velocity and acceleration are
``c' + omega J R delta`` and ``c'' - omega^2 R delta`` (omega constant within a segment).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Reference", "ReferenceSample"]


@dataclass(frozen=True)
class ReferenceSample:
    """Reference values at a batch of times: arrays with leading dimension B."""

    position: np.ndarray  # (B, 2) m
    heading: np.ndarray  # (B,) rad
    omega: np.ndarray  # (B,) rad/s
    velocity: np.ndarray  # (B, 2) m/s  (the paper's f(t))
    acceleration: np.ndarray  # (B, 2) m/s^2  (f'(t))

    def slots(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World position, velocity and acceleration (B, N, 2) of slots ``delta`` (B, N, 2)."""
        c, s = np.cos(self.heading)[:, None], np.sin(self.heading)[:, None]
        rx = c * delta[..., 0] - s * delta[..., 1]
        ry = s * delta[..., 0] + c * delta[..., 1]
        w = self.omega[:, None]
        shape = rx.shape + (2,)
        pos, vel, acc = np.empty(shape), np.empty(shape), np.empty(shape)
        pos[..., 0] = self.position[:, None, 0] + rx
        pos[..., 1] = self.position[:, None, 1] + ry
        vel[..., 0] = self.velocity[:, None, 0] - w * ry
        vel[..., 1] = self.velocity[:, None, 1] + w * rx
        w2 = w * w
        acc[..., 0] = self.acceleration[:, None, 0] - w2 * rx
        acc[..., 1] = self.acceleration[:, None, 1] - w2 * ry
        return pos, vel, acc

    def to_formation_frame(self, points: np.ndarray) -> np.ndarray:
        """World points (B, N, 2) -> formation frame (B, N, 2)."""
        c, s = np.cos(self.heading)[:, None], np.sin(self.heading)[:, None]
        dx = points[..., 0] - self.position[:, None, 0]
        dy = points[..., 1] - self.position[:, None, 1]
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


@dataclass(frozen=True)
class Reference:
    """Constant-speed line-arc path.

    Attributes:
        start: initial position (m).
        heading: initial heading (rad).
        speed: constant speed U (m/s).
        segments: ``(duration s, turn rate rad/s)`` pairs; after the last one the path goes
            straight on.
    """

    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2
    segments: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"Reference.speed={self.speed!r}: expected a finite value >= 0")
        for k, (dur, rate) in enumerate(self.segments):
            if not (math.isfinite(dur) and dur > 0 and math.isfinite(rate)):
                raise ValueError(f"Reference.segments[{k}]=({dur}, {rate}): expected duration > 0 "
                                 "and a finite turn rate")
        t0, th0, p0 = [0.0], [self.heading], [np.array(self.start, dtype=float)]
        for dur, rate in self.segments:
            p, th = self._advance(p0[-1], th0[-1], rate, dur)
            t0.append(t0[-1] + dur)
            th0.append(th)
            p0.append(p)
        rates = [r for _, r in self.segments] + [0.0]
        object.__setattr__(self, "_t0", np.array(t0))
        object.__setattr__(self, "_th0", np.array(th0))
        object.__setattr__(self, "_p0", np.array(p0))
        object.__setattr__(self, "_rate", np.array(rates))

    def _advance(self, p, th, rate, dt):
        u = self.speed
        if abs(rate) < 1e-12:
            return p + u * dt * np.array([math.cos(th), math.sin(th)]), th
        th1 = th + rate * dt
        return p + (u / rate) * np.array([math.sin(th1) - math.sin(th), math.cos(th) - math.cos(th1)]), th1

    def __call__(self, t: np.ndarray) -> ReferenceSample:
        """Sample at times ``t`` (B,) in seconds (t < 0 is treated as 0)."""
        t = np.maximum(np.asarray(t, dtype=float), 0.0)
        k = np.searchsorted(self._t0, t, side="right") - 1
        tau = t - self._t0[k]
        w = self._rate[k]
        th = self._th0[k] + w * tau
        u = self.speed
        straight = np.abs(w) < 1e-12
        safe_w = np.where(straight, 1.0, w)
        s0, c0 = np.sin(self._th0[k]), np.cos(self._th0[k])
        s1, c1 = np.sin(th), np.cos(th)
        dx = np.where(straight, u * tau * c0, (u / safe_w) * (s1 - s0))
        dy = np.where(straight, u * tau * s0, (u / safe_w) * (c0 - c1))
        pos = self._p0[k] + np.stack([dx, dy], axis=-1)
        vel = u * np.stack([c1, s1], axis=-1)
        acc = (u * w)[:, None] * np.stack([-s1, c1], axis=-1)
        return ReferenceSample(pos, th, w, vel, acc)
