"""The plant: actuators, the ocean current and one control period of the vehicles' dynamics.

:class:`Plant` turns normalised actions into saturated thrust and yaw torque (``thrust`` mode)
or into the thrust that realises a desired hand-point acceleration (``accel`` mode, exact
feedback linearisation, docs/model.md, section 5), evaluates the current (constant plus a
sinusoidal part of random direction and phase per environment) and integrates
``EnvConfig.substeps`` RK4 steps of :func:`uuv_env.dynamics.rk4`. The finned vehicle
(``vehicle="remus100_finned"``, :mod:`uuv_env.finned`) takes thrust and a rudder command
(``a[..., 1] * rudder_max``) instead, and the plant keeps its rudder angle (B, N), zero at
reset. A non-finite state, or one beyond any physical magnitude, ends that environment and
keeps its last good state.
"""

from __future__ import annotations

import numpy as np

from . import finned
from .dynamics import hand_point_thrust, rk4

__all__ = ["Plant", "STATE_LIMIT"]

#: |x|, |y| in m, speeds in m/s, rates in rad/s: beyond this is a blow-up
STATE_LIMIT = 1e6


class Plant:
    """Dynamics of N vehicles in B environments (arrays (6, B, N) = x, y, psi, u, v, r).

    Args:
        config: the :class:`uuv_env.config.EnvConfig`.
    """

    def __init__(self, config, num_envs: int = 1) -> None:
        self.config = config
        self.params = config.params
        self.finned = config.finned
        #: rudder angle (B, N) in rad of the finned vehicle (zeros otherwise, unused)
        self.rudder = np.zeros((int(num_envs), config.num_vehicles))
        self.n = config.num_vehicles
        #: the current model is "relative": the dynamics see the water-relative velocity
        self.relative_current = config.current_model == "relative"
        cx, cy = config.current
        self.has_current = not (cx == 0.0 and cy == 0.0 and config.current_amplitude == 0.0)
        #: the finned vehicle's integrator (:func:`uuv_env.finned.rk4`; a kernel under numba)
        self.finned_rk4 = finned.rk4

    def inputs(self, phys: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Normalised actions (B, N, 2) -> (tau_u, tau_r) (2, B, N), saturated."""
        p, cfg = self.params, self.config
        a = np.clip(actions, -1.0, 1.0)
        if self.finned:  # thrust and rudder command (rad)
            tau_u = np.where(a[..., 0] >= 0, a[..., 0] * p.tau_u_max, -a[..., 0] * p.tau_u_min)
            return np.stack([tau_u, a[..., 1] * p.rudder_max])
        if cfg.action_mode == "thrust":
            tau_u = np.where(a[..., 0] >= 0, a[..., 0] * p.tau_u_max, -a[..., 0] * p.tau_u_min)
            tau_r = a[..., 1] * p.tau_r_max
        else:
            _, _, psi, u, v, r = phys
            acc = a * cfg.accel_max
            if cfg.obs_frame == "world":
                c, s = np.cos(psi), np.sin(psi)
                acc = np.stack([c * acc[..., 0] + s * acc[..., 1],
                                -s * acc[..., 0] + c * acc[..., 1]], axis=-1)
            tau = hand_point_thrust(u, v, r, np.moveaxis(acc, -1, 0), p, cfg.hand_length)
            tau_u = np.clip(tau[0], p.tau_u_min, p.tau_u_max)
            tau_r = np.clip(tau[1], -p.tau_r_max, p.tau_r_max)
        return np.stack([tau_u, tau_r])

    def reset(self, b: int) -> None:
        """Environment ``b`` starts: rudder amidships."""
        self.rudder[b] = 0.0

    def current_at(self, phase: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Current (2, B, N) and its time derivative (2, B, N) at times ``t`` (B,), or None.

        ``phase`` (B, 2): direction and phase of each environment's varying part."""
        if not self.has_current:
            return None
        cfg = self.config
        cx, cy = cfg.current
        ang, ph = phase[:, 0], phase[:, 1]
        w = 2 * np.pi / cfg.current_period
        amp = cfg.current_amplitude * np.sin(w * t + ph)
        rate = cfg.current_amplitude * w * np.cos(w * t + ph)
        cur = np.stack([cx + amp * np.cos(ang), cy + amp * np.sin(ang)])  # (2, B)
        acc = np.stack([rate * np.cos(ang), rate * np.sin(ang)])
        return np.repeat(cur[:, :, None], self.n, axis=2), np.repeat(acc[:, :, None], self.n, axis=2)

    def ground_current(self, phase: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        """The current (2, B, N) over ground at the start of a period (relative model), or None."""
        cur = self.current_at(phase, t) if self.relative_current else None
        return None if cur is None else cur[0]

    def _drift_current(self, phase: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        """Current (2, B, N) of the drift model at times ``t``, held over the period, or None."""
        if not self.has_current:
            return None
        cfg = self.config
        cx, cy = cfg.current
        ang, ph = phase[:, 0], phase[:, 1]
        amp = cfg.current_amplitude * np.sin(2 * np.pi * t / cfg.current_period + ph)
        cur = np.stack([cx + amp * np.cos(ang), cy + amp * np.sin(ang)])  # (2, B)
        return np.repeat(cur[:, :, None], self.n, axis=2)

    def advance(self, phys: np.ndarray, actions: np.ndarray, t: np.ndarray,
                phase: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """One control period from ``phys`` at times ``t`` (B,) under ``actions`` (B, N, 2).

        Returns the new state and, per environment, ``""`` or why it blew up
        (``"non_finite_state"`` / ``"state_out_of_bounds"``); a blown-up environment keeps
        its state of ``phys``, so observations stay finite."""
        cfg = self.config
        tau = self.inputs(phys, actions)
        rudder = None
        with np.errstate(over="ignore", invalid="ignore"):
            if self.relative_current:
                cur = self.current_at(phase, t + 0.5 * cfg.control_period)
                cur, acc = (None, None) if cur is None else cur
            else:
                cur, acc = self._drift_current(phase, t), None
            if self.finned:
                new, rudder = self.finned_rk4(phys, tau, cfg.dt, cfg.substeps, self.params, self.rudder,
                                              cur, acc)
            else:
                new = rk4(phys, tau, cfg.dt, cfg.substeps, self.params, cur, acc)
            finite = np.all(np.isfinite(new), axis=(0, 2))
            sane = np.all(np.abs(new) < STATE_LIMIT, axis=(0, 2))
        reason = [""] * phys.shape[1]
        bad = ~(finite & sane)
        if rudder is not None:
            self.rudder = np.where(bad[:, None], self.rudder, rudder)
        if bad.any():
            new[:, bad] = phys[:, bad]
            for b in np.flatnonzero(bad):
                reason[b] = "non_finite_state" if not finite[b] else "state_out_of_bounds"
        return new, reason
