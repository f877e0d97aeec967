"""Per-episode manoeuvring references: one reference path per environment of a batch.

The v2 scenarios do not sail one fixed path: at every reset each environment draws its own
manoeuvre plan from its seeded ``"manoeuvres"`` stream (:data:`uuv_env.rng.STREAMS`), so the
plan is a function of the environment's seed alone, never of the other environments in the
batch. A plan (:class:`Manoeuvres`) starts with ``straight`` seconds at the scenario's speed
and heading, then runs segments of a duration drawn from ``segment``, each with a turn rate
``{-1, 0, +1} x U(turn_scale) x turn_rate`` and a speed ``U(speed)``; both change linearly
over ``ramp`` seconds at the start of a segment, so position, heading, speed and every slot's
velocity stay continuous. Segment durations are whole control periods, so every joint falls
on a step and the speed and turn rate are linear inside each control period.

:class:`ReferenceBank` tabulates each environment's plan on the control-period grid (heading
by the exact trapezoid rule of a linear turn rate, position by Simpson's rule on four
sub-steps of each period) and samples it: ``bank(t)`` gives every environment at its own time
(the interface of :class:`uuv_env.reference.Reference`), ``bank.at(envs, t)`` any list of
(environment, time) pairs, which is how a follower's view of the plan at a message's send time
is read. :class:`FixedReferences` gives the same interface over one shared
:class:`~uuv_env.reference.Reference` (the v0 and v1 scenarios), with the very same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .reference import Reference, ReferenceSample

__all__ = ["Manoeuvres", "ReferenceBank", "FixedReferences", "draw_knots", "make_references"]


@dataclass(frozen=True)
class Manoeuvres:
    """How a manoeuvre plan is drawn (module docstring). Times in s, rates in rad/s, m/s.

    Attributes:
        straight: first straight leg at the scenario's reference speed.
        segment: (low, high) duration of each later segment, drawn uniformly and rounded to
            whole control periods.
        turn_rate: the turn-rate unit; a segment turns at ``sign x U(turn_scale) x turn_rate``
            with the sign drawn from {-1, 0, +1}; 0 disables turns.
        turn_scale: (low, high) of the uniform factor of the turn rate.
        speed: (low, high) of each segment's speed.
        ramp: duration of the linear change of speed and turn rate at a segment's start.
        turns_until: turns only in segments that start before this time (None: always);
            later segments change speed only (the obstacle scenarios keep their route).
    """

    straight: float = 10.0
    segment: tuple[float, float] = (6.0, 16.0)
    turn_rate: float = 0.02
    turn_scale: tuple[float, float] = (0.5, 1.0)
    speed: tuple[float, float] = (1.0, 1.4)
    ramp: float = 4.0
    turns_until: float | None = None

    def __post_init__(self) -> None:
        for name in ("straight", "turn_rate", "ramp"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"Manoeuvres.{name}={value!r}: expected a finite number >= 0")
        for name in ("segment", "turn_scale", "speed"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(f"Manoeuvres.{name}={(lo, hi)!r}: expected 0 <= low <= high, finite")
        if self.segment[0] <= 0:
            raise ValueError(f"Manoeuvres.segment={self.segment!r}: expected a positive low end")
        if self.speed[1] <= 0:
            raise ValueError(f"Manoeuvres.speed={self.speed!r}: expected a positive high end")


def draw_knots(rng: np.random.Generator, spec: Manoeuvres, base_speed: float, horizon: float,
               period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment starts (in steps), speeds and turn rates of one plan, drawn from ``rng``.

    The first entry is the straight leg at ``base_speed`` from step 0; segments follow until
    ``horizon`` seconds. Each segment draws, in this order, its duration, the turn sign, the
    turn factor and the speed (four draws, whether or not it turns), so a plan is the same
    sequence of numbers for a given seed.
    """
    starts, speeds, rates = [0], [float(base_speed)], [0.0]
    step = int(round(spec.straight / period))
    while step * period < horizon:
        dur = max(1, int(round(rng.uniform(*spec.segment) / period)))
        sign = int(rng.integers(-1, 2))
        factor = rng.uniform(*spec.turn_scale)
        speed = rng.uniform(*spec.speed)
        turning = spec.turns_until is None or step * period < spec.turns_until
        starts.append(step)
        speeds.append(float(speed))
        rates.append(float(sign * factor * spec.turn_rate) if turning else 0.0)
        step += dur
    return np.array(starts, np.int64), np.array(speeds), np.array(rates)


def _profile(starts: np.ndarray, values: np.ndarray, ramp_steps: int, steps: int) -> np.ndarray:
    """Values (steps + 1,) on the step grid: each knot's value reached linearly over
    ``ramp_steps`` steps from the value before it (a ramp cut short by the next knot)."""
    out = np.full(steps + 1, float(values[0]))
    r = max(ramp_steps, 1)
    s_prev, start_prev, v_prev = 0, float(values[0]), float(values[0])
    for k in range(1, len(starts)):
        s0 = int(starts[k])
        if s0 > steps:
            break
        before = start_prev + (v_prev - start_prev) * min((s0 - s_prev) / r, 1.0)
        end = int(starts[k + 1]) if k + 1 < len(starts) else steps + 1
        idx = np.arange(s0, min(end, steps + 1))
        out[idx] = before + (values[k] - before) * np.minimum((idx - s0) / r, 1.0)
        s_prev, start_prev, v_prev = s0, before, float(values[k])
    return out


class ReferenceBank:
    """Tabulated manoeuvre plans of B environments (module docstring).

    Args:
        num_envs: B.
        base: the scenario's :class:`~uuv_env.reference.Reference` (start, heading, speed).
        spec: how plans are drawn.
        period: control period (s), the grid step.
        steps: table length in steps (the episode length; later times continue straight).
    """

    _SUB = 4  # Simpson sub-steps per control period (even)

    def __init__(self, num_envs: int, base: Reference, spec: Manoeuvres, period: float,
                 steps: int) -> None:
        self.num_envs, self.base, self.spec = int(num_envs), base, spec
        self.period, self.steps = float(period), int(steps)
        # columns: x, y, heading, turn rate, speed; rows: environment, step 0..steps
        self.table = np.zeros((self.num_envs, self.steps + 2, 5))
        for b in range(self.num_envs):
            self._fill(b, np.array([0]), np.array([base.speed]), np.array([0.0]))

    def redraw(self, b: int, rng: np.random.Generator) -> None:
        """Draw environment ``b``'s plan for a new episode from ``rng``."""
        knots = draw_knots(rng, self.spec, self.base.speed, self.steps * self.period, self.period)
        self._fill(b, *knots)

    def _fill(self, b: int, starts: np.ndarray, speeds: np.ndarray, rates: np.ndarray) -> None:
        n = self.steps + 1  # grid points 0..steps+1
        ramp = int(round(self.spec.ramp / self.period))
        w = _profile(starts, rates, ramp, n)
        u = _profile(starts, speeds, ramp, n)
        h = self.period
        th = np.empty(n + 1)
        th[0] = self.base.heading
        th[1:] = self.base.heading + np.cumsum(0.5 * h * (w[:-1] + w[1:]))
        # Simpson on _SUB sub-steps: speed and turn rate are linear inside a period.
        m = self._SUB
        f = np.arange(m + 1) / m  # fractions of the period
        wk, dw = w[:-1, None], (w[1:] - w[:-1])[:, None]
        uk, du = u[:-1, None], (u[1:] - u[:-1])[:, None]
        ang = th[:-1, None] + h * (wk * f + 0.5 * dw * f * f)
        spd = uk + du * f
        weights = np.ones(m + 1)
        weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
        scale = h / (3.0 * m)
        dx = scale * np.sum(weights * spd * np.cos(ang), axis=1)
        dy = scale * np.sum(weights * spd * np.sin(ang), axis=1)
        tab = self.table[b]
        tab[0, 0], tab[0, 1] = self.base.start
        tab[1:, 0] = self.base.start[0] + np.cumsum(dx)
        tab[1:, 1] = self.base.start[1] + np.cumsum(dy)
        tab[:, 2], tab[:, 3], tab[:, 4] = th, w, u

    def at(self, envs: np.ndarray, t: np.ndarray) -> ReferenceSample:
        """Samples of environment ``envs[m]`` at time ``t[m]`` (M,) (t < 0 read as 0; t past
        the table continues along the last heading at the last speed)."""
        envs = np.asarray(envs, np.int64).reshape(-1)
        t = np.maximum(np.asarray(t, float).reshape(-1), 0.0)
        x = t / self.period
        k = np.minimum(np.floor(x + 1e-9).astype(np.int64), self.steps)
        frac = np.maximum(x - k, 0.0)
        row0 = self.table[envs, k]
        row1 = self.table[envs, k + 1]
        w0, w1 = row0[:, 3], row1[:, 3]
        u0, u1 = row0[:, 4], row1[:, 4]
        alpha = (w1 - w0) / self.period
        du = (u1 - u0) / self.period
        beyond = x > self.steps
        alpha, du = np.where(beyond, 0.0, alpha), np.where(beyond, 0.0, du)
        fr = np.where(beyond, 0.0, frac)
        w = w0 + alpha * fr * self.period
        u = u0 + du * fr * self.period
        th = row0[:, 2] + self.period * fr * (w0 + 0.5 * alpha * fr * self.period)
        th = np.where(beyond, row0[:, 2] + w0 * (t - k * self.period), th)
        # inside a period: linear between the table points (exact at every step)
        px = row0[:, 0] + fr * (row1[:, 0] - row0[:, 0])
        py = row0[:, 1] + fr * (row1[:, 1] - row0[:, 1])
        extra = np.where(beyond, t - k * self.period, 0.0) * u0
        px = px + extra * np.cos(row0[:, 2])
        py = py + extra * np.sin(row0[:, 2])
        c, s = np.cos(th), np.sin(th)
        vel = np.stack([u * c, u * s], axis=-1)
        acc = np.stack([du * c - u * w * s, du * s + u * w * c], axis=-1)
        return ReferenceSample(np.stack([px, py], axis=-1), th, w, vel, acc, alpha, speed_rate=du)

    def __call__(self, t: np.ndarray) -> ReferenceSample:
        """Every environment at its own time ``t`` (B,)."""
        return self.at(np.arange(self.num_envs), t)


class FixedReferences:
    """One shared :class:`~uuv_env.reference.Reference` behind the :class:`ReferenceBank`
    interface (the same numbers as calling the reference itself)."""

    def __init__(self, reference: Reference) -> None:
        self.base = reference

    def redraw(self, b: int, rng: np.random.Generator) -> None:
        """Nothing to draw: every episode sails the same path."""

    def at(self, envs: np.ndarray, t: np.ndarray) -> ReferenceSample:
        return self.base(np.asarray(t, float).reshape(-1))

    def __call__(self, t: np.ndarray) -> ReferenceSample:
        return self.base(t)


def make_references(scenario, config, num_envs: int) -> ReferenceBank | FixedReferences:
    """The references of a core: a bank of drawn plans when the scenario manoeuvres, else the
    scenario's fixed reference."""
    spec = getattr(scenario, "manoeuvres", None)
    if spec is None:
        return FixedReferences(scenario.reference)
    return ReferenceBank(num_envs, scenario.reference, spec, config.control_period, config.max_cycles)
