"""Predictor-based delay compensation: leaders-only pinning on a present reconstructed from the
delayed messages with a motion model.

A follower's information is old in three ways (``uuv_env/plan_view.py``): it knows the plan as
of the send time ``s*`` of its freshest leader message (age ``tau*``), each leader's message is
that leader's state at its own send time, and with send-time ranging each relative position is
the geometry at the send time. The predictor carries all three to now before it tracks the slot
as leaders-only pinning does (:class:`baselines.scripted.slow_link.SlowLinkConsensus`):

- the plan: slot velocity ``v(s*) + tau* a(s*)``; the design rotated by the broadcast turn rate
  times ``tau*`` (the broadcast rate, not one read from the slot acceleration, which also holds
  the centripetal and ramp terms);
- the geometry: ``p_j(s_j) - p_i(t) = [p_j(s_j) - p_i(s_j)] - [p_i(t) - p_i(s_j)]``, the own
  displacement over the age dead-reckoned from the vehicle's own velocity history (trapezoid
  rule over the control periods since the reset);
- the leader's slot: slot j moved along its velocity from ``s_j`` to now, the velocity taken
  linear in time from the plan at ``s*``:
  ``int v_slot_j = tau_j v_j(s*) + a_j / 2 (tau*^2 - (tau* - tau_j)^2)``.

The own slot error is then the mean over the linked leaders of
``e_j(s_j) - (p_j(s_j) - p_i(t)) + offset_ij(t) - int v_slot_j``, and its rate the own velocity
minus the carried slot velocity. This is the standard remedy of the literature
(predictor-based delay compensation for marine vehicle formations: J. Mar. Sci. Eng. 12(9):1533,
2024, doi:10.3390/jmse12091533; Yukhimets and Filaretov, J. Mar. Sci. Eng. 10(8):1141, 2022,
doi:10.3390/jmse10081141). On layouts without the broadcast plan (v1) the plan terms drop
out (the own plan is current) and, with receive-time ranging, so does the odometry; without the
design field (v0, where every vehicle observes its own slot error) it is leaders-only pinning.

**Yaw damping.** The hand-point linearisation (``uuv_env.dynamics.hand_point_thrust``) leaves
the heading as internal dynamics, and the default hull is directionally unstable (its Munk
moment ``(m1 - m2) u v``) with a small yaw authority (25 N m, i.e. about 0.3 m/s^2 of lateral
hand-point acceleration at ``L = 1`` m). In the turn reversals of keep-v2 the torque saturates
and the heading of the outer vehicles falls into a limit cycle (yaw rate swinging +-0.3 rad/s,
slot errors of several metres at zero delay). The predictor therefore adds to the lateral
hand-point acceleration ``-k (r - r_c)``, where ``r`` is the vehicle's yaw rate and ``r_c`` the
rate at which the commanded acceleration turns the hand point's velocity ``h'``:
``r_c = (h' x a) / |h'|^2`` (``|h'|`` floored at 0.5 m/s). It damps the heading against the
course the law asks for, not against turning, so the manoeuvres of the re-forming scenarios
keep their pace. ``k = yaw_damping`` (m/s per rad/s, default :data:`YAW_DAMPING`); 0 gives the
law without it. It acts only where the hand-point linearisation does (not on the finned hull,
whose autopilot closes its own heading loop). Measured on keep-v2 with 20 seeds (1000-1019, no
delay / 1 / 2 / 4 s): formed 18 / 16 / 16 / 11 without it, 20 / 20 / 20 / 16 with it; the
sweep and the other scenarios: ``docs/baselines.md``, "Yaw damping".
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from baselines.scripted.base import WorldObservation, decode_world, perp, rotate
from baselines.scripted.information import freshest_leader, slot_turn_rate
from baselines.scripted.slow_link import FAR_AWAY, SlowLinkConsensus

__all__ = ["PredictorPinning", "ODOMETRY_STEPS", "YAW_DAMPING"]

#: Control periods of own velocity history kept for dead reckoning (the observation's ages are
#: clipped at ``EnvConfig.obs_age_limit``, 60 s = 600 periods by default).
ODOMETRY_STEPS = 1024

#: m/s per rad/s: lateral hand-point acceleration per unit of yaw rate off the commanded course
#: rate (module docstring, "Yaw damping").
YAW_DAMPING = 0.5

#: m/s: floor of the hand-point speed in the commanded course rate
_COURSE_SPEED_FLOOR = 0.5


class PredictorPinning(SlowLinkConsensus):
    """Leaders-only pinning on the reconstructed present (module docstring). Arguments as
    :class:`baselines.scripted.slow_link.SlowLinkConsensus`; the design-change detector and
    the slot-side avoidance are the same.

    Args:
        yaw_damping: ``k`` of the yaw damping (module docstring), m/s per rad/s, >= 0; 0 turns
            it off (the law as published before it).
    """

    def __init__(self, config, yaw_damping: float = YAW_DAMPING, **kwargs) -> None:
        if not (isinstance(yaw_damping, (int, float)) and np.isfinite(yaw_damping) and yaw_damping >= 0):
            raise ValueError(f"yaw_damping={yaw_damping!r}: expected a finite number >= 0 "
                             "(m/s of lateral hand-point acceleration per rad/s)")
        super().__init__(config, **kwargs)
        self.yaw_damping = float(yaw_damping)
        self.send_time = getattr(config, "ranging_time", "receive") == "send"
        self._track: np.ndarray | None = None  # (H, B, N, 2) dead-reckoned positions
        self._last_v: np.ndarray | None = None  # (B, N, 2) velocity at the last call
        self._count: np.ndarray | None = None  # (B,) calls since each environment's reset

    def reset(self, seed=None, mask: np.ndarray | None = None) -> None:
        super().reset(seed, mask)
        if self._track is None or mask is None:
            self._track = self._last_v = self._count = None
        else:
            self._count[np.asarray(mask, bool)] = 0

    # ------------------------------------------------------------------ odometry
    def _odometry(self, velocity: np.ndarray) -> None:
        """Advance the dead-reckoned position with the trapezoid rule on the own velocity."""
        b, n = velocity.shape[:2]
        if self._track is None or self._track.shape[1:3] != (b, n):
            self._track = np.zeros((ODOMETRY_STEPS, b, n, 2))
            self._last_v = velocity.copy()
            self._count = np.zeros(b, np.int64)
        fresh = self._count == 0
        last = np.where(fresh[:, None, None], velocity, self._last_v)
        prev = self._track[(self._count - 1) % ODOMETRY_STEPS, np.arange(b)]
        here = np.where(fresh[:, None, None], 0.0, prev + 0.5 * self.period * (last + velocity))
        self._track[self._count % ODOMETRY_STEPS, np.arange(b)] = here
        self._last_v = velocity.copy()
        self._count = self._count + 1

    def displacement(self, age: np.ndarray) -> np.ndarray:
        """Own displacement ``p_i(t) - p_i(t - age)`` (B, N, k, 2) over the blocks' ages (B, N, k),
        from the dead-reckoned track (back to the reset at most)."""
        b = age.shape[0]
        now = self._count - 1  # (B,)
        back = np.minimum(np.rint(age / self.period).astype(np.int64), now[:, None, None])
        back = np.minimum(back, ODOMETRY_STEPS - 1)
        rows = (now[:, None, None] - back) % ODOMETRY_STEPS
        envs = np.broadcast_to(np.arange(b)[:, None, None], age.shape)
        veh = np.broadcast_to(np.arange(age.shape[1])[None, :, None], age.shape)
        then = self._track[rows, envs, veh]
        here = self._track[now % ODOMETRY_STEPS, np.arange(b)][:, :, None, :]
        return here - then

    # ------------------------------------------------------------------ the law
    def reconstruct(self, w: WorldObservation) -> WorldObservation:
        """``w`` with the own slot error, its rate, the slot velocity, the design and the
        neighbours' relative positions carried to now (module docstring)."""
        self._odometry(w.velocity)
        nb_position = w.nb_position
        if self.send_time:
            nb_position = nb_position - self.displacement(w.nb_age)
        k, has_leader = freshest_leader(w)
        tau = np.take_along_axis(w.nb_age, k[..., None], -1)[..., 0]
        tau = np.where(has_leader, tau, 0.0)
        omega = slot_turn_rate(w)  # broadcast with the plan through messages, else from the slot
        sv_s, sa_s = w.slot_velocity, w.slot_acceleration
        own_ref = w.pinned > 0.5  # these observe the plan now
        plan_known = w.nb_plan_turn_rate is not None  # else the own plan is current
        tau_p = np.where(own_ref, 0.0, tau) if plan_known else np.zeros_like(tau)
        sv_now = sv_s + tau_p[..., None] * sa_s
        off_s = w.nb_slot_offset
        angle = (omega * tau_p)[..., None]
        off_now = rotate(off_s, np.cos(angle), np.sin(angle))
        # slot j from its send time to now, velocity linear in time from the plan at s*
        tau_j = w.nb_age
        v_j = sv_s[..., None, :] + omega[..., None, None] * perp(off_s)
        a_j = sa_s[..., None, :] - (omega * omega)[..., None, None] * off_s
        ts = tau_p[..., None]
        moved = tau_j[..., None] * v_j + 0.5 * a_j * (ts * ts - (ts - tau_j) ** 2)[..., None]
        guess_j = w.nb_error - nb_position + off_now - moved
        lead = (w.nb_link > 0) & (w.nb_pinned > 0.5)
        count = lead.sum(axis=-1)
        guess = np.sum(np.where(lead[..., None], guess_j, 0.0), axis=-2) / np.maximum(count, 1)[..., None]
        error = np.where(own_ref[..., None], w.error, np.where(count[..., None] > 0, guess, 0.0))
        rate = np.where(own_ref[..., None], w.error_rate, w.velocity - sv_now)
        return replace(w, error=error, error_rate=rate, slot_velocity=sv_now, nb_slot_offset=off_now,
                       nb_position=nb_position)

    def to_action(self, w: WorldObservation, acc_world: np.ndarray) -> np.ndarray:
        """The hand-point acceleration with the yaw damping (module docstring) -> action."""
        if self.yaw_damping and self.autopilot is None:
            acc_world = acc_world + self.damp_yaw(w, acc_world)
        return super().to_action(w, acc_world)

    def damp_yaw(self, w: WorldObservation, acc_world: np.ndarray) -> np.ndarray:
        """World acceleration (B, N, 2) ``-k (r - r_c)`` along the body y axis, ``r_c`` the
        rate at which ``acc_world`` turns the hand point's velocity."""
        side = perp(w.heading)
        hand_v = w.velocity + (self.hand_length * w.r)[..., None] * side
        speed2 = np.maximum(np.sum(hand_v * hand_v, axis=-1), _COURSE_SPEED_FLOOR ** 2)
        course_rate = (hand_v[..., 0] * acc_world[..., 1] - hand_v[..., 1] * acc_world[..., 0]) / speed2
        return -(self.yaw_damping * (w.r - course_rate))[..., None] * side

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        if not self.layout.slot_offset:  # v0: every vehicle observes its own slot error now
            return super().act_batch(obs)
        w = decode_world(obs, self.layout, self.config.obs_frame,
                         ground=self.config.current_model == "relative")
        w = replace(w, nb_pinned=self._fresh_leaders(w))
        w = self.reconstruct(w)
        w = replace(w, pinned=np.ones_like(w.pinned))  # every vehicle tracks its own estimate
        if self.separation_age is not None:
            stale = (w.nb_age > self.separation_age)[..., None]
            w = replace(w, nb_position=np.where(stale, FAR_AWAY, w.nb_position),
                        nb_velocity=np.where(stale, w.velocity[..., None, :], w.nb_velocity))
        return self.to_action(w, self.desired_acceleration(w))
