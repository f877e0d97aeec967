"""Thrust and rudder for the finned vehicle from a desired hand-point acceleration.

The consensus law (``baselines/scripted/consensus.py``) outputs the acceleration its hand point should
have. The default hull turns that into thrust and yaw torque by exact feedback linearisation;
the finned REMUS 100 (``uuv_env/finned.py``) has no yaw torque input, only a rudder whose moment
scales with the square of the speed, and is course-stable, so a speed and course autopilot is
the natural interface:

- the commanded velocity is the present velocity plus ``lead`` seconds of the desired
  acceleration, ``V_d = V + lead a_d``; its norm (clipped to ``[min_speed, u_max]``) is the
  speed command ``U_d`` and its direction the course command ``chi_d``;
- thrust: the steady thrust of ``U_d`` (``uuv_env.finned.steady_thrust``) plus a proportional
  term ``m11 (U_d - u) / speed_time`` (N), normalised by the thrust limits;
- rudder: ``delta = k_course wrap(chi_d - psi) - k_rate r`` (rad), normalised by the deflection
  limit. A positive rudder angle turns the vehicle to port (``psi`` grows): with the rudder aft
  (``x_r < 0``) its side force ``-0.5 rho U^2 2 A CL delta`` gives a positive yaw moment.

The course gains (4 rad/rad, 3 s) are a course-keeping autopilot, not an optimum; the sweep that
chose them is in ``docs/experiments.md`` ("The finned vehicle's course autopilot").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuv_env.finned import FinnedParams

__all__ = ["FinnedAutopilot"]


@dataclass(frozen=True)
class FinnedAutopilot:
    """Speed and course autopilot of the finned vehicle (module docstring).

    Attributes:
        params: the vehicle's :class:`uuv_env.finned.FinnedParams`.
        lead: look-ahead (s) from desired acceleration to commanded velocity.
        min_speed: smallest commanded speed (m/s): the rudder needs flow.
        speed_time: time constant (s) of the speed loop.
        k_course: rudder angle per radian of course error.
        k_rate: rudder angle per rad/s of yaw rate.
    """

    params: FinnedParams
    lead: float = 3.0
    min_speed: float = 0.5
    speed_time: float = 2.0
    k_course: float = 4.0
    k_rate: float = 3.0

    def action(self, heading: np.ndarray, u: np.ndarray, r: np.ndarray, velocity: np.ndarray,
               acc_world: np.ndarray) -> np.ndarray:
        """Normalised action (B, N, 2) = (thrust, rudder command) in [-1, 1].

        Args:
            heading: (B, N, 2) cos psi, sin psi (world).
            u, r: (B, N) surge speed (m/s) and yaw rate (rad/s).
            velocity: (B, N, 2) world velocity (m/s).
            acc_world: (B, N, 2) desired hand-point acceleration (m/s^2, world).
        """
        p = self.params
        want = velocity + self.lead * acc_world
        speed = np.clip(np.hypot(want[..., 0], want[..., 1]), self.min_speed, p.u_max)
        course = np.arctan2(want[..., 1], want[..., 0])
        psi = np.arctan2(heading[..., 1], heading[..., 0])
        err = np.angle(np.exp(1j * (course - psi)))
        # steady_thrust of uuv_env.finned, vectorised (speed >= 0 here)
        steady = p.masses[0] / p.t_surge * np.exp(-3.0 * speed) * speed \
            + 0.5 * p.rho * speed * speed * p.wetted_area * p.cd0
        tau = steady + p.masses[0] * (speed - u) / self.speed_time
        a_u = np.where(tau >= 0, tau / p.tau_u_max, tau / -p.tau_u_min)
        delta = self.k_course * err - self.k_rate * r
        return np.clip(np.stack([a_u, delta / p.rudder_max], axis=-1), -1.0, 1.0)
