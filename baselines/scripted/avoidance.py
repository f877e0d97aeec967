"""Obstacle and vehicle-vehicle avoidance for the scripted formation policy.

The paper does not name its avoidance method (docs/model.md, section 6). This one is a guided
target shift plus two safety fields, all computed from the observation only (obstacle block:
centre relative to the vehicle, radius; neighbour block: delayed relative position, velocity
and message age; own slot error and slot velocity):

1. **Target shift** (the main term; a reference modification rather than a force). For every
   observed obstacle, the vehicle's slot is expressed in the obstacle's frame along the
   direction of travel ``t`` (the unit slot velocity): ``x`` along, ``y`` across. While the
   slot is inside the smooth clearance profile around the inflated obstacle
   (radius ``R = radius + clearance``, ``u = x / (reach R)``)::

        c(x) = R (1 - u^2)^2  for |u| < 1,  else 0     (>= sqrt(R^2 - x^2) on |x| < R)

   on the vehicle's side ``s = sign(y_vehicle)``, i.e. ``s y < c(x)``, the tracked target is
   moved across the track by ``s * soft_positive(c(x) - s y)`` (a smooth ``max(0, .)``). The
   target also falls back along the track by ``stagger`` times that amount: slots squeezed
   into one lane (e.g. two of the same row) queue in the order of their depth. The
   shift's rate and acceleration follow from ``x' = |slot velocity|`` and ``c'(x), c''(x)``
   and enter the consensus law as feed-forward, so the vehicle slides along
   a smooth curve around the obstacle and comes back onto its slot behind it. The side is the
   one the vehicle is on, which is also where its shifted target is: a self-consistent choice
   that never flips while the vehicle passes. Shifts of several obstacles add up, which
   squeezes the vehicles into a gap between two obstacles.
2. **Obstacle safety field**: if the hull comes within ``safety`` metres of an obstacle's
   surface, a repulsion ``k_obstacle (1/d - 1/safety)`` plus braking of the approach speed.
3. **Separation field** between vehicles, on the neighbour's position predicted to now
   (``p_j(t - tau) + v_j(t - tau) tau``): ``k_separation (1/d - 1/separation)`` away from it
   plus damping of the closing speed. It keeps the vehicles apart where the shifted targets
   crowd (in the gap) and while the formation re-forms.

Both fields are saturated at ``max_accel`` (m/s^2): the default vehicle's yaw authority is
small and it is directionally unstable (docs/model.md, section 1 parameters), so the avoidance has
to act early and gently rather than hard and late.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baselines.scripted.base import WorldObservation, perp

__all__ = ["ObstacleAvoidance", "clearance_profile"]


def clearance_profile(x: np.ndarray, radius: np.ndarray,
                      reach: float = 3.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``c(x) = R (1 - u^2)^2``, ``u = x / (reach R)`` on ``|u| < 1`` (m), with dc/dx, d2c/dx2.

    For ``reach >= 2`` it covers the circle: ``c(x) >= sqrt(R^2 - x^2)`` on ``|x| < R``.
    """
    u = x / (reach * radius)
    inside = np.abs(u) < 1.0
    one = 1.0 - u * u
    c = np.where(inside, radius * one * one, 0.0)
    dc = np.where(inside, -4.0 * u * one / reach, 0.0)
    ddc = np.where(inside, -4.0 * (1.0 - 3.0 * u * u) / (reach * reach * radius), 0.0)
    return c, dc, ddc


def soft_positive(z: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth ``max(0, z)``: ``(z + sqrt(z^2 + width^2)) / 2``, with first and second derivative."""
    root = np.sqrt(z * z + width * width)
    return 0.5 * (z + root), 0.5 * (1.0 + z / root), 0.5 * width * width / root ** 3


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _clip_norm(vec: np.ndarray, limit: float) -> np.ndarray:
    norm = np.linalg.norm(vec, axis=-1, keepdims=True)
    return vec * np.minimum(1.0, limit / np.maximum(norm, 1e-12))


@dataclass
class ObstacleAvoidance:
    """Target shift around obstacles plus obstacle and separation safety fields.

    Attributes:
        clearance: added to each obstacle radius for the target shift (m); covers the half
            hull length, the tracking lag and a margin.
        reach: the shift profile extends ``reach * (radius + clearance)`` before and after
            the obstacle centre along the track (>= 2; larger = gentler).
        smoothing: width (m) of the smooth onset of the shift.
        stagger: the target also falls back along the track by ``stagger`` times its shift
            across it, so that slots squeezed into the same lane queue one behind another.
        safety: surface distance (m) below which the obstacle repulsion acts.
        k_obstacle: obstacle repulsion gain (m^2/s^2).
        separation: vehicle distance (m) below which the separation field acts.
        k_separation: separation gain (m^2/s^2).
        damping: gain (1/s) on the approach speed towards an obstacle or a vehicle.
        max_accel: saturation of each safety field (m/s^2).
        hull_radius: half the hull length (m), subtracted from obstacle distances.
        side: which side of an obstacle the target passes on: ``"vehicle"`` the side the
            vehicle is on (self-consistent while it passes); ``"slot"`` the side its slot is on,
            until the vehicle has come within ``radius + clearance`` of the obstacle along the
            track, then the vehicle's side. A vehicle far from its slot when the sonar first
            shows the obstacle (a slow link: the re-ordering is still under way) otherwise
            commits to the far side and sails round the outside.
    """

    clearance: float = 3.0
    reach: float = 4.0
    smoothing: float = 2.0
    stagger: float = 0.5
    safety: float = 4.0
    k_obstacle: float = 0.3
    separation: float = 5.0
    k_separation: float = 0.6
    damping: float = 0.3
    max_accel: float = 0.25
    hull_radius: float = 0.8
    side: str = "vehicle"

    def __post_init__(self) -> None:
        if self.side not in ("vehicle", "slot"):
            raise ValueError(f"side={self.side!r}: expected 'vehicle' or 'slot'")

    def target_shift(self, w: WorldObservation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shift of the tracked target (B, N, 2) m, its rate (m/s) and acceleration (m/s^2)."""
        zero = np.zeros_like(w.error)
        if w.ob_position.shape[-2] == 0:
            return zero, zero, zero
        sv = w.slot_velocity
        speed = np.linalg.norm(sv, axis=-1)
        t_hat = np.where(speed[..., None] > 1e-6, sv / np.maximum(speed, 1e-6)[..., None],
                         w.heading)
        n_hat = perp(t_hat)
        q = -w.error[..., None, :] - w.ob_position  # slot relative to each obstacle centre
        th, nh = t_hat[..., None, :], n_hat[..., None, :]
        x, y = _dot(q, th), _dot(q, nh)
        y_vehicle = -_dot(w.ob_position, nh)
        side = np.where(y_vehicle >= 0.0, 1.0, -1.0)
        radius = w.ob_radius + self.clearance
        if self.side == "slot":
            x_vehicle = -_dot(w.ob_position, th)
            before = x_vehicle < -radius
            side = np.where(before, np.where(y >= 0.0, 1.0, -1.0), side)
        c, dc, ddc = clearance_profile(x, np.maximum(radius, 1e-6), self.reach)
        # deficit z = c - s y; the shift is a smooth max(0, z) so that it starts without a kink
        z = c - side * y
        sp, dsp, ddsp = soft_positive(z, self.smoothing)
        active = (w.ob_present > 0.5) & (np.abs(x) < self.reach * radius)
        v = speed[..., None]
        zd = dc * v  # dz/dt: the slot moves along t at |slot velocity|; y is constant
        mag = np.where(active, sp, 0.0)
        mag_rate = np.where(active, dsp * zd, 0.0)
        mag_acc = np.where(active, ddsp * zd * zd + dsp * ddc * v * v, 0.0)
        # across the track to the vehicle's side, and back along it by `stagger` times as much
        direction = side[..., None] * nh - self.stagger * th
        shift = np.sum(mag[..., None] * direction, axis=-2)
        rate = np.sum(mag_rate[..., None] * direction, axis=-2)
        acc = np.sum(mag_acc[..., None] * direction, axis=-2)
        return shift, rate, acc

    def acceleration(self, w: WorldObservation) -> np.ndarray:
        """Obstacle repulsion + vehicle separation (B, N, 2), m/s^2, world frame."""
        return _clip_norm(self._obstacle_field(w), self.max_accel) \
            + _clip_norm(self._separation_field(w), self.max_accel)

    def _obstacle_field(self, w: WorldObservation) -> np.ndarray:
        if w.ob_position.shape[-2] == 0:
            return np.zeros_like(w.error)
        dist = np.linalg.norm(w.ob_position, axis=-1)
        away = -w.ob_position / np.maximum(dist, 1e-9)[..., None]
        surface = np.maximum(dist - w.ob_radius - self.hull_radius, 0.05)
        near = (w.ob_present > 0.5) & (surface < self.safety)
        push = np.where(near, self.k_obstacle * (1.0 / surface - 1.0 / self.safety), 0.0)
        approach = np.maximum(-_dot(w.velocity[..., None, :], away), 0.0)
        brake = np.where(near, self.damping * approach, 0.0)
        return np.sum((push + brake)[..., None] * away, axis=-2)

    def _separation_field(self, w: WorldObservation) -> np.ndarray:
        rel = w.nb_position + w.nb_velocity * w.nb_age[..., None]  # p_j(t) - p_i(t), predicted
        dist = np.linalg.norm(rel, axis=-1)
        away = -rel / np.maximum(dist, 1e-9)[..., None]
        d = np.maximum(dist, 0.3)
        near = d < self.separation
        push = np.where(near, self.k_separation * (1.0 / d - 1.0 / self.separation), 0.0)
        closing = np.maximum(_dot(w.nb_velocity - w.velocity[..., None, :], away), 0.0)
        brake = np.where(near, self.damping * closing, 0.0)
        return np.sum((push + brake)[..., None] * away, axis=-2)
