"""The reference trajectory ``c(t)`` that a formation follows (the paper's ``f(t)`` integrated).

A reference sails at constant speed ``U`` along a heading whose turn rate is piecewise constant
with linear ramps between values (clothoid-like joints), so position, heading, turn rate and
every slot's velocity are continuous. Sampling is vectorised over a batch of times, because
environments in a batch run at different times after auto-reset.

Formation frame: origin ``c(t)``, x axis along the heading ``theta(t)``. A slot with offset
``delta`` (formation frame) sits at ``c + R(theta) delta``; its velocity and acceleration are
``c' + omega J R delta`` and ``c'' + alpha J R delta - omega^2 R delta`` (alpha = omega').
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
    alpha: np.ndarray  # (B,) rad/s^2, rate of change of the turn rate
    speed_rate: np.ndarray | None = None  # (B,) m/s^2, rate of change of the speed (None: constant)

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
        al = self.alpha[:, None]
        acc[..., 0] = self.acceleration[:, None, 0] - w2 * rx - al * ry
        acc[..., 1] = self.acceleration[:, None, 1] - w2 * ry + al * rx
        return pos, vel, acc

    def to_formation_frame(self, points: np.ndarray) -> np.ndarray:
        """World points (B, N, 2) -> formation frame (B, N, 2)."""
        c, s = np.cos(self.heading)[:, None], np.sin(self.heading)[:, None]
        dx = points[..., 0] - self.position[:, None, 0]
        dy = points[..., 1] - self.position[:, None, 1]
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


@dataclass(frozen=True)
class Reference:
    """Constant-speed path whose turn rate is piecewise constant with linear ramps.

    Attributes:
        start: initial position (m).
        heading: initial heading (rad).
        speed: constant speed U (m/s).
        segments: ``(duration s, turn rate rad/s)`` pairs; after the last one the turn rate
            returns to 0 and the path goes straight on.
        ramp: time (s) over which the turn rate changes linearly at the start of each segment
            (and after the last one). Without ramps the slots of a formation that turns with the
            reference would jump in velocity by ``omega x offset`` at every joint.

    Heading and turn rate are closed form (piecewise quadratic / linear). Positions come from a
    table integrated once at construction (Simpson's rule, 0.02 s) plus a trapezoid step inside
    the interval, accurate to ~1e-8 m; beyond the table the path is straight.
    """

    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2
    segments: tuple[tuple[float, float], ...] = ()
    ramp: float = 4.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"Reference.speed={self.speed!r}: expected a finite value >= 0")
        if not (math.isfinite(self.ramp) and self.ramp >= 0):
            raise ValueError(f"Reference.ramp={self.ramp!r}: expected a finite value >= 0")
        for k, (dur, rate) in enumerate(self.segments):
            if not (math.isfinite(dur) and dur > 0 and math.isfinite(rate)):
                raise ValueError(f"Reference.segments[{k}]=({dur}, {rate}): expected duration > 0 "
                                 "and a finite turn rate")
        # pieces: start time, heading, rate and rate slope (alpha) at the start of each piece
        t_p, th_p, w_p, a_p = [0.0], [self.heading], [0.0], [0.0]
        t, th, w = 0.0, self.heading, 0.0
        for dur, rate in list(self.segments) + [(math.inf, 0.0)]:
            r = min(self.ramp, dur)
            if r > 0 and rate != w:
                alpha = (rate - w) / r
                t_p.append(t), th_p.append(th), w_p.append(w), a_p.append(alpha)
                th += w * r + 0.5 * alpha * r * r
                t += r
                dur -= r
            w = rate
            t_p.append(t), th_p.append(th), w_p.append(w), a_p.append(0.0)
            if math.isfinite(dur):
                th += w * dur
                t += dur
        object.__setattr__(self, "_tp", np.array(t_p))
        object.__setattr__(self, "_thp", np.array(th_p))
        object.__setattr__(self, "_wp", np.array(w_p))
        object.__setattr__(self, "_ap", np.array(a_p))
        # position table up to the start of the final straight piece
        self_h = 0.02
        t_end = t_p[-1]
        n = int(math.ceil(t_end / self_h)) + 1
        grid = np.arange(n + 1) * self_h
        th_g, _, _ = self._angle(grid)
        th_m, _, _ = self._angle(grid[:-1] + 0.5 * self_h)
        u = self.speed
        inc = (u * self_h / 6.0) * np.stack([
            np.cos(th_g[:-1]) + 4 * np.cos(th_m) + np.cos(th_g[1:]),
            np.sin(th_g[:-1]) + 4 * np.sin(th_m) + np.sin(th_g[1:])], -1)
        table = np.concatenate([np.zeros((1, 2)), np.cumsum(inc, axis=0)]) + np.array(self.start, float)
        object.__setattr__(self, "_h", self_h)
        object.__setattr__(self, "_table", table)
        object.__setattr__(self, "_table_heading", th_g)

    def _angle(self, t: np.ndarray):
        k = np.searchsorted(self._tp, t, side="right") - 1
        tau = t - self._tp[k]
        w0, a = self._wp[k], self._ap[k]
        return self._thp[k] + w0 * tau + 0.5 * a * tau * tau, w0 + a * tau, a

    def __call__(self, t: np.ndarray) -> ReferenceSample:
        """Sample at times ``t`` (B,) in seconds (t < 0 is treated as 0)."""
        t = np.maximum(np.asarray(t, dtype=float), 0.0)
        th, w, alpha = self._angle(t)
        u = self.speed
        h, table = self._h, self._table
        k = np.minimum((t / h).astype(np.int64), len(table) - 1)
        th0 = self._table_heading[k]
        c1, s1 = np.cos(th), np.sin(th)
        # trapezoid inside one table interval (< 0.02 s): error ~ U h^3 omega^2 / 12 < 1e-8 m
        step = (0.5 * u * (t - k * h))[:, None] * np.stack([np.cos(th0) + c1, np.sin(th0) + s1], -1)
        pos = table[k] + step
        vel = u * np.stack([c1, s1], axis=-1)
        acc = (u * w)[:, None] * np.stack([-s1, c1], axis=-1)
        return ReferenceSample(pos, th, w, vel, acc, alpha)
