"""Fused kernels of the kinematics stage and of the broadcast: slots, velocities, slot errors,
the message of every vehicle and its write into the channel's ring.

:func:`kinematics` computes what :meth:`uuv_env.kinematics.Kinematics.from_state` and
:meth:`uuv_env.reference.ReferenceSample.slots` compute (the same operations in the same order;
the reference sample itself, B values, stays numpy). :func:`pack_and_broadcast` writes the
message of :meth:`uuv_env.channel.AcousticChannel.pack` straight into the ring slot of this
step, as ``broadcast`` would.
"""

from __future__ import annotations

import math

import numpy as np

from ..channel import MESSAGE_FIELDS
from ..kinematics import Kinematics
from ._jit import jit

__all__ = ["kinematics", "pack_and_broadcast", "PACKED_FIELDS"]

#: the message fields ``_pack`` writes (``uuv_env.channel.MESSAGE_FIELDS``, in any order)
PACKED_FIELDS = ("x", "y", "vx", "vy", "ex", "ey", "evx", "evy", "cos_psi", "sin_psi", "r", "pinned")
_X, _Y, _VX, _VY, _EX, _EY, _EVX, _EVY, _COS, _SIN, _R, _PINNED = (
    MESSAGE_FIELDS.index(f) for f in PACKED_FIELDS)
#: the float columns a vehicle without the reference sends as zeros (its slot error and rate)
_SENT_ERROR = (_EX, _EY, _EVX, _EVY)


@jit
def _kinematics(phys, ch, sh, pos, w, vel, acc, alpha, delta, cur, has_cur,
                c, s, vx, vy, ex, ey, evx, evy, svel, sacc):
    nb, n = phys.shape[1], phys.shape[2]
    for b in range(nb):
        cb, sb, wb, ab = ch[b], sh[b], w[b], alpha[b]
        w2 = wb * wb
        for i in range(n):
            d0, d1 = delta[b, i, 0], delta[b, i, 1]
            rx = cb * d0 - sb * d1
            ry = sb * d0 + cb * d1
            p0 = pos[b, 0] + rx
            p1 = pos[b, 1] + ry
            v0 = vel[b, 0] - wb * ry
            v1 = vel[b, 1] + wb * rx
            sacc[b, i, 0] = acc[b, 0] - w2 * rx - ab * ry
            sacc[b, i, 1] = acc[b, 1] - w2 * ry + ab * rx
            svel[b, i, 0], svel[b, i, 1] = v0, v1
            psi, u, v = phys[2, b, i], phys[3, b, i], phys[4, b, i]
            cc, ss = math.cos(psi), math.sin(psi)
            wx, wy = u * cc - v * ss, u * ss + v * cc
            if has_cur:
                wx, wy = wx + cur[0, b, i], wy + cur[1, b, i]
            c[b, i], s[b, i], vx[b, i], vy[b, i] = cc, ss, wx, wy
            ex[b, i] = phys[0, b, i] - p0
            ey[b, i] = phys[1, b, i] - p1
            evx[b, i] = wx - v0
            evy[b, i] = wy - v1


def kinematics(phys: np.ndarray, ref, delta: np.ndarray, current: np.ndarray | None = None) -> Kinematics:
    """As :meth:`uuv_env.kinematics.Kinematics.from_state` (same arguments, same result)."""
    b, n = phys.shape[1], phys.shape[2]
    out = [np.empty((b, n)) for _ in range(8)]
    svel, sacc = np.empty((b, n, 2)), np.empty((b, n, 2))
    cur = np.zeros((2, 1, 1)) if current is None else np.ascontiguousarray(current, dtype=np.float64)
    c = np.ascontiguousarray
    _kinematics(c(phys, dtype=np.float64), np.cos(ref.heading), np.sin(ref.heading), c(ref.position),
                c(ref.omega, dtype=np.float64), c(ref.velocity), c(ref.acceleration),
                c(ref.alpha, dtype=np.float64), c(delta, dtype=np.float64), cur, current is not None,
                *out, svel, sacc)
    cc, ss, vx, vy, ex, ey, evx, evy = out
    return Kinematics(x=phys[0], y=phys[1], u=phys[3], v=phys[4], r=phys[5], c=cc, s=ss, vx=vx, vy=vy,
                      ex=ex, ey=ey, evx=evx, evy=evy, svel=svel, sacc=sacc, reference=ref)


@jit
def _pack(step, mask, x, y, vx, vy, ex, ey, evx, evy, c, s, r, pinning, drift, navigating,
          restricted, access32, ring):
    nb, n = x.shape
    for b in range(nb):
        slot = np.int64(step[b]) & mask
        for i in range(n):
            e0, e1 = ex[b, i], ey[b, i]
            if navigating:
                e0, e1 = e0 + drift[b, i, 0], e1 + drift[b, i, 1]
            msg = ring[b, slot, i]
            msg[_X], msg[_Y] = np.float32(x[b, i]), np.float32(y[b, i])
            msg[_VX], msg[_VY] = np.float32(vx[b, i]), np.float32(vy[b, i])
            msg[_EX], msg[_EY] = np.float32(e0), np.float32(e1)
            msg[_EVX], msg[_EVY] = np.float32(evx[b, i]), np.float32(evy[b, i])
            if restricted:
                for f in _SENT_ERROR:
                    msg[f] = msg[f] * access32[i]
            msg[_COS], msg[_SIN] = np.float32(c[b, i]), np.float32(s[b, i])
            msg[_R], msg[_PINNED] = np.float32(r[b, i]), np.float32(pinning[i])


def pack_and_broadcast(channel, step: np.ndarray, kin: Kinematics, drift: np.ndarray) -> None:
    """Write every vehicle's message (``channel.pack(kin, drift)``) into the ring slot of
    ``step`` of the kernel channel's environment-major ring."""
    c = np.ascontiguousarray
    _pack(step, channel.ring - 1, c(kin.x), c(kin.y), c(kin.vx), c(kin.vy), c(kin.ex), c(kin.ey),
          c(kin.evx), c(kin.evy), c(kin.c), c(kin.s), c(kin.r), channel.pinning, drift,
          channel._navigating, channel._restricted, channel.access.astype(np.float32),
          channel.history_by_env.view(np.float32))
