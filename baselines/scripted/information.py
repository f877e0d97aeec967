"""What a vehicle without the reference position can infer from relative information.

With ``reference_access="pinned"`` only pinned vehicles observe their slot error ``e_i = p_i -
slot_i``; the others know the formation design (``slot_offset = slot_j - slot_i``), the
reference velocity plan (their own slot velocity and acceleration), their own motion and the
delayed messages: the neighbour's relative position ``p_j(t - tau) - p_i(t)`` (acoustic ranging)
and velocity, and the slot error that pinned senders broadcast. From these (docs/model.md,
section 7):

- the **relative error** of a link, ``e_i(t) - e_j(t - tau) = -(p_j(t - tau) - p_i(t)) +
  (slot_j - slot_i) - tau * v_slot_j``, with slot j's velocity ``v_slot_j = v_slot_i + omega J
  (slot_j - slot_i)`` for a formation turning rigidly at the slot turn rate ``omega`` (the
  ``tau`` term moves slot j back to the send time; first order in ``tau``);
- the neighbour's **error rate** at the send time, ``v_j(t - tau) - v_slot_j``;
- the vehicle's **own error** estimated from the linked pinned neighbours,
  ``e_i ~ mean_j (e_j(t - tau) + [e_i(t) - e_j(t - tau)])``: the reference reaches a follower
  through the leaders' messages, with their delay. With no pinned neighbour linked the estimate
  is 0 and only differences of errors are meaningful.

:func:`fill_relative` returns a copy of a decoded observation in which the withheld fields are
replaced by these estimates, so that the consensus law (eq. 3 uses only differences of errors
over the links, plus the pinning term of pinned vehicles) and the avoidance work unchanged.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from baselines.scripted.base import WorldObservation, perp

__all__ = ["fill_relative", "relative_errors", "freshest_leader", "broadcast_turn_rate", "slot_turn_rate"]


def freshest_leader(w: WorldObservation) -> tuple[np.ndarray, np.ndarray]:
    """Per vehicle (B, N): the block index of the freshest linked leader message (the one the
    own plan fields come from with the plan through the messages) and whether there is one."""
    lead = (w.nb_link > 0) & (w.nb_pinned > 0.5)
    if w.nb_plan_valid is not None:
        lead &= w.nb_plan_valid > 0.5
    age = np.where(lead, w.nb_age, np.inf)
    return np.argmin(age, axis=-1), lead.any(axis=-1)


def broadcast_turn_rate(w: WorldObservation) -> np.ndarray | None:
    """The plan's turn rate (B, N) as the freshest linked leader broadcast it, or None when the
    layout has no broadcast plan (v0, v1)."""
    if w.nb_plan_turn_rate is None:
        return None
    k, ok = freshest_leader(w)
    rate = np.take_along_axis(w.nb_plan_turn_rate, k[..., None], -1)[..., 0]
    return np.where(ok, rate, 0.0)


def slot_turn_rate(w: WorldObservation) -> np.ndarray:
    """Turn rate (B, N) of the own slot: the leaders' broadcast turn rate where the layout has
    it (the slot acceleration also holds the alpha J R delta and centripetal terms, biased in
    the ramps), else from the slot velocity and acceleration (0 when at rest)."""
    broadcast = broadcast_turn_rate(w)
    if broadcast is not None:
        return broadcast
    sv, sa = w.slot_velocity, w.slot_acceleration
    speed2 = np.sum(sv * sv, axis=-1)
    return np.where(speed2 > 1e-6, (sv[..., 0] * sa[..., 1] - sv[..., 1] * sa[..., 0])
                    / np.maximum(speed2, 1e-6), 0.0)


def relative_errors(w: WorldObservation) -> tuple[np.ndarray, np.ndarray]:
    """``e_i(t) - e_j(t - tau)`` (B, N, k, 2) and the neighbour's error rate at its send time
    (B, N, k, 2), world frame, from relative information only (module docstring)."""
    if w.nb_slot_offset is None:
        raise ValueError("relative_errors needs the slot_offset field (EnvConfig.obs_slot_offset)")
    omega = slot_turn_rate(w)[..., None, None]
    v_slot_j = w.slot_velocity[..., None, :] + omega * perp(w.nb_slot_offset)
    rel = -w.nb_position + w.nb_slot_offset - w.nb_age[..., None] * v_slot_j
    rate_j = w.nb_velocity - v_slot_j
    return rel, rate_j


def fill_relative(w: WorldObservation) -> WorldObservation:
    """A copy of ``w`` with the own error of unpinned vehicles and the error fields of unpinned
    senders replaced by their estimates from relative information."""
    rel, rate_j = relative_errors(w)
    linked = w.nb_link > 0
    leader = linked & (w.nb_pinned > 0.5)
    count = leader.sum(axis=-1)
    guess = np.sum(np.where(leader[..., None], w.nb_error + rel, 0.0), axis=-2) \
        / np.maximum(count, 1)[..., None]
    own_pinned = (w.pinned > 0.5)[..., None]
    error = np.where(own_pinned, w.error, np.where(count[..., None] > 0, guess, 0.0))
    sender_pinned = (w.nb_pinned > 0.5)[..., None]
    nb_error = np.where(sender_pinned, w.nb_error, error[..., None, :] - rel)
    nb_rate = np.where(sender_pinned, w.nb_error_rate, rate_j)
    return replace(w, error=error, nb_error=nb_error, nb_error_rate=nb_rate)
