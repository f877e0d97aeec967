"""What a vehicle knows of the reference plan when the plan reaches it only through messages.

With ``EnvConfig.plan_source="messages"`` (the v2 scenarios) the pinned vehicles (the leaders,
which know the reference) broadcast the reference state with every message: the plan's heading,
speed, turn rate and tangential acceleration at the send time. A vehicle without the reference
knows the plan only as of the send time ``s_i`` of the freshest leader message it holds; before
any leader message has arrived, as of t = 0 (every link holds the reset broadcast). So, for an
unpinned vehicle i:

- its own ``slot_velocity`` and ``slot_acceleration`` are those of its slot under the plan at
  ``s_i``, and its ``slot_error_rate`` is its velocity now minus that slot velocity;
- the design ``slot_offset = slot_j - slot_i`` of every neighbour block is rotated by the plan's
  heading at ``s_i`` (not today's heading, which would leak the current turn);
- the neighbour blocks of leaders carry the broadcast reference state (``plan_*`` fields,
  :data:`NEIGHBOUR_PLAN_FIELDS`) as of that message's send time.

Leaders observe the plan now, as in v1. The broadcast state is read from each environment's
reference at the held message's send step (``uuv_env/manoeuvres.py``), which is exactly what a
leader that knows the reference would put in its packet; the ring of messages does not need to
carry it.
"""

from __future__ import annotations

import numpy as np

from .comms import offdiag
from .observation_fields import PLAN, names_and_widths

__all__ = ["NEIGHBOUR_PLAN_FIELDS", "freshest_leader_steps", "own_plan", "neighbour_plan",
           "design_offsets"]

#: Neighbour fields of the broadcast reference state (``plan_source="messages"``): the plan's
#: heading (cos, sin; relative to the receiver's heading in the body frame), speed (m/s), turn
#: rate (rad/s), tangential acceleration (m/s^2) at the message's send time, and 1 when the
#: sender is a leader that broadcasts them (0: the other fields are 0).
NEIGHBOUR_PLAN_FIELDS = names_and_widths(PLAN)


def freshest_leader_steps(held: np.ndarray, leaders: np.ndarray, access: np.ndarray,
                          step: np.ndarray) -> np.ndarray:
    """Send step (B, N) of the plan each vehicle knows: ``step`` for vehicles with the reference
    (``access`` 1), else the newest send step among the messages held from leaders other than
    itself (``held`` (B, N, N) send steps, ``leaders`` (N,) bool), 0 before any has arrived."""
    n = held.shape[1]
    lead = np.where(leaders[None, None, :], held, -1)
    idx = np.arange(n)
    lead[:, idx, idx] = -1
    newest = np.maximum(lead.max(axis=-1), 0)
    return np.where(access[None, :] > 0, step[:, None], newest).astype(np.int64)


def own_plan(references, steps: np.ndarray, delta: np.ndarray, period: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slot velocity and acceleration (B, N, 2) of each vehicle's slot ``delta`` (B, N, 2,
    formation frame) under the plan at its step ``steps`` (B, N), and the plan's heading
    (B, N) there."""
    b, n = steps.shape
    envs = np.repeat(np.arange(b), n)
    sample = references.at(envs, steps.reshape(-1) * period)
    _, vel, acc = sample.slots(delta.reshape(b * n, 1, 2))
    return vel.reshape(b, n, 2), acc.reshape(b, n, 2), sample.heading.reshape(b, n)


def design_offsets(delta: np.ndarray, heading: np.ndarray, senders: np.ndarray | None) -> np.ndarray:
    """``slot_j - slot_i`` (B, N, k) complex, world frame, of each neighbour block: the design
    rotated by each receiver's plan heading ``heading`` (B, N). ``senders`` (B, N, k), or None
    for every other vehicle in index order."""
    d = delta[..., 0] + 1j * delta[..., 1]  # (B, N)
    if senders is None:
        diff = offdiag(d[:, None, :] - d[:, :, None])
    else:
        b, n, k = senders.shape
        diff = np.take_along_axis(d[:, None, :], senders.reshape(b, 1, n * k), -1).reshape(b, n, k) \
            - d[:, :, None]
    return diff * np.exp(1j * heading)[..., None]


def neighbour_plan(references, held: np.ndarray, sender_leader: np.ndarray, period: float
                   ) -> np.ndarray:
    """The broadcast reference state (B, N, k, 6), world frame, of each neighbour block: cos and
    sin of the plan heading, speed, turn rate, tangential acceleration and the valid flag, at the
    block's send step ``held`` (B, N, k); zeros where ``sender_leader`` (B, N, k) is False. The
    reference is evaluated at the leaders' blocks only (each sample is elementwise in its
    environment and time, so the others would be computed only to be zeroed)."""
    b, n, k = held.shape
    lead = np.broadcast_to(sender_leader, held.shape).reshape(-1)
    at = np.flatnonzero(lead)
    envs = at // (n * k)
    t = held.reshape(-1)[at] * period
    sample = references.at(envs, t)
    out = np.zeros((b * n * k, 6))
    out[at, 0], out[at, 1] = np.cos(sample.heading), np.sin(sample.heading)
    out[at, 2] = np.hypot(sample.velocity[:, 0], sample.velocity[:, 1])
    out[at, 3] = sample.omega
    out[at, 4] = 0.0 if sample.speed_rate is None else sample.speed_rate  # None: constant speed
    out[at, 5] = 1.0
    return out.reshape(b, n, k, 6)
