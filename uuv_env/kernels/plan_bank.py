"""The plan through messages (:mod:`uuv_env.plan_view`) read from a reference bank in the kernels.

With ``plan_source="messages"`` and a :class:`uuv_env.manoeuvres.ReferenceBank` (the v2
scenarios), the observation kernel evaluates the bank's table itself instead of calling
:meth:`uuv_env.manoeuvres.ReferenceBank.at` on numpy arrays: :func:`known_plan` gives the slot
velocity, acceleration and plan heading each vehicle knows (:func:`uuv_env.plan_view.own_plan`
after :func:`uuv_env.plan_view.freshest_leader_steps`), and :func:`broadcast_at` the plan a
leader broadcast at a send step (:func:`uuv_env.plan_view.neighbour_plan`). Both perform the
numpy functions' float64 operations in the same order, with the C library's ``cos``, ``sin``
and ``hypot`` (the observe stage runs on the kernels only where they match numpy's,
:func:`uuv_env.kernels.probe.libm_matches`), so the values are bit-identical.
"""

from __future__ import annotations

import math

import numpy as np

from ..manoeuvres import ReferenceBank
from ..reference import ReferenceSample
from ._jit import inline, jit

__all__ = ["known_plan", "broadcast_at", "broadcast_kept", "sample_at", "bank_now"]


@inline
def sample_at(table, b, t, period, steps):
    """:meth:`uuv_env.manoeuvres.ReferenceBank.at` of environment ``b`` at time ``t`` (s):
    ``(heading, cos, sin, omega, speed, speed_rate, alpha)`` of the plan there."""
    t = t if t >= 0.0 else 0.0
    x = t / period
    k = min(np.int64(math.floor(x + 1e-9)), steps)
    frac = x - k
    if not frac >= 0.0:
        frac = 0.0
    w0, w1 = table[b, k, 3], table[b, k + 1, 3]
    u0, u1 = table[b, k, 4], table[b, k + 1, 4]
    alpha = (w1 - w0) / period
    du = (u1 - u0) / period
    beyond = x > steps
    fr = frac
    if beyond:
        alpha, du, fr = 0.0, 0.0, 0.0
    w = w0 + alpha * fr * period
    u = u0 + du * fr * period
    if beyond:
        th = table[b, k, 2] + w0 * (t - k * period)
    else:
        th = table[b, k, 2] + period * fr * (w0 + 0.5 * alpha * fr * period)
    return th, math.cos(th), math.sin(th), w, u, du, alpha


@inline
def broadcast_at(table, b, h, period, steps, out):
    """The plan (6,) a leader broadcast at send step ``h`` into ``out``: cos and sin of the
    heading, speed, turn rate, tangential acceleration and 1 (the valid flag), world frame."""
    _, c, s, w, u, du, _ = sample_at(table, b, h * period, period, steps)
    out[0], out[1] = c, s
    out[2] = math.hypot(u * c, u * s)
    out[3], out[4], out[5] = w, du, 1.0


@inline
def broadcast_kept(table, b, h, period, steps, kept_h, kept, out):
    """:func:`broadcast_at` into ``out``, each send step evaluated once per environment: the
    plan depends on ``b`` and ``h`` alone, so the receivers of one environment share it.
    ``kept_h`` (H,) holds the send step whose plan ``kept`` (H, 6) holds, slot ``h & (H - 1)``
    (H a power of two; the caller clears ``kept_h`` to a step no message has for each ``b``)."""
    slot = h & (kept_h.shape[0] - 1)
    if kept_h[slot] != h:
        broadcast_at(table, b, h, period, steps, out)
        kept_h[slot] = h
        for f in range(6):
            kept[slot, f] = out[f]
    else:
        for f in range(6):
            out[f] = kept[slot, f]


@jit
def known_plan(held, leader, access, step, table, period, steps, delta, svel_now, sacc_now, vx, vy,
               svel, sacc, evx, evy, heading):
    """The plan each vehicle knows: the slot velocity ``svel`` and acceleration ``sacc``
    (B, N, 2) of its slot ``delta`` under the plan at the send step of its freshest leader
    message (now, ``svel_now`` and ``sacc_now``, for vehicles with the reference: ``access``
    (N,) > 0), its slot error rate ``evx``, ``evy`` (B, N) (velocity ``vx``, ``vy`` minus the
    slot velocity) and the plan heading (B, N) there. ``held`` (B, N, N) send steps,
    ``leader`` (N,) > 0 for the leaders, ``table``: the bank's (B, steps + 2, 5)."""
    nb, n = held.shape[0], held.shape[1]
    for b in range(nb):
        for i in range(n):
            newest = np.int64(-1)
            for j in range(n):
                if j != i and leader[j] > 0 and held[b, i, j] > newest:
                    newest = np.int64(held[b, i, j])
            known = np.int64(step[b]) if access[i] > 0 else max(newest, np.int64(0))
            th, c, s, w, u, du, alpha = sample_at(table, b, known * period, period, steps)
            d0, d1 = delta[b, i, 0], delta[b, i, 1]
            rx = c * d0 - s * d1
            ry = s * d0 + c * d1
            heading[b, i] = th
            if access[i] > 0:  # they observe the plan now, as in v1
                v0, v1 = svel_now[b, i, 0], svel_now[b, i, 1]
                sacc[b, i, 0], sacc[b, i, 1] = sacc_now[b, i, 0], sacc_now[b, i, 1]
            else:
                v0 = u * c - w * ry
                v1 = u * s + w * rx
                w2 = w * w
                uw = u * w
                sacc[b, i, 0] = (du * c - uw * s) - w2 * rx - alpha * ry
                sacc[b, i, 1] = (du * s + uw * c) - w2 * ry + alpha * rx
            svel[b, i, 0], svel[b, i, 1] = v0, v1
            evx[b, i] = vx[b, i] - v0
            evy[b, i] = vy[b, i] - v1


@jit
def _bank_samples(table, t, period, steps, pos, th, w, vel, acc, alpha, du):
    """:meth:`uuv_env.manoeuvres.ReferenceBank.at` of every environment ``b`` at ``t[b]``."""
    for b in range(t.shape[0]):
        tb = t[b]
        if tb < 0.0:  # np.maximum(t, 0.0)
            tb = 0.0
        x = tb / period
        k = min(np.int64(math.floor(x + 1e-9)), steps)
        frac = x - k
        if frac < 0.0:
            frac = 0.0
        beyond = x > steps
        fr = 0.0 if beyond else frac
        px = table[b, k, 0] + fr * (table[b, k + 1, 0] - table[b, k, 0])
        py = table[b, k, 1] + fr * (table[b, k + 1, 1] - table[b, k, 1])
        extra = (tb - k * period if beyond else 0.0) * table[b, k, 4]
        pos[b, 0] = px + extra * math.cos(table[b, k, 2])
        pos[b, 1] = py + extra * math.sin(table[b, k, 2])
        th[b], c, s, w[b], u, du[b], alpha[b] = sample_at(table, b, tb, period, steps)
        vel[b, 0], vel[b, 1] = u * c, u * s
        acc[b, 0] = du[b] * c - u * w[b] * s
        acc[b, 1] = du[b] * s + u * w[b] * c


def bank_now(references, t: np.ndarray) -> ReferenceSample:
    """``references(t)``: every environment's reference at its own time ``t`` (B,), for a
    :class:`uuv_env.manoeuvres.ReferenceBank` evaluated in one loop (bit-identical), for any
    other reference by calling it."""
    if type(references) is not ReferenceBank:
        return references(t)
    b = references.num_envs
    t = np.ascontiguousarray(t, dtype=np.float64).reshape(-1)
    if t.shape[0] != b:  # one time for every environment
        t = np.full(b, t[0])
    pos, vel, acc = np.empty((b, 2)), np.empty((b, 2)), np.empty((b, 2))
    th, w, alpha, du = np.empty(b), np.empty(b), np.empty(b), np.empty(b)
    _bank_samples(references.table, t, float(references.period), int(references.steps), pos, th, w,
                  vel, acc, alpha, du)
    return ReferenceSample(pos, th, w, vel, acc, alpha, speed_rate=du)
