"""Kernel of the finned vehicle's RK4 (:func:`uuv_env.finned.rk4`), bit-identical to numpy.

Two operations of the numpy path cannot be rebuilt from the C library: ``np.exp`` of float64
(numpy has its own SIMD exponential on AVX-512 machines, which differs from ``libm``'s in the
last bit for a few percent of arguments) and the cross-flow moment ``q @ stations``, a BLAS
matrix-vector product whose summation order depends on the BLAS build and the number of
vehicles. Both therefore stay numpy calls on exactly the arrays the numpy path builds, and the
rest of each RK4 stage (stage inputs, the angle-addition rotation, the 21-station cross-flow
profile, numpy's pairwise sum of the sway force, the derivatives and the RK4 combination) is one
loop over the vehicles per stage. The rudder angles at the stage times do not depend on the
state: :func:`uuv_env.finned.rudder_response` evaluates them once per call for all substeps.
"""

from __future__ import annotations

import math

import numpy as np

from .. import finned
from ._jit import inline, jit
from ._rotate import rotate as _rotate

__all__ = ["FinnedKernel"]

# rows of the (40, B, N) workspace
_STATE, _CS, _IN, _UU, _NEG3, _YCF, _K = 0, 6, 8, 13, 14, 15, 16


@inline
def _pairwise(q, b, i, n):
    """numpy's ``add.reduce`` of the row ``q[b, i, :n]``, 8 <= n <= 128 (``_block`` of
    :mod:`uuv_env.kernels.metrics` without a row view)."""
    r0, r1, r2, r3 = q[b, i, 0], q[b, i, 1], q[b, i, 2], q[b, i, 3]
    r4, r5, r6, r7 = q[b, i, 4], q[b, i, 5], q[b, i, 6], q[b, i, 7]
    top = n - n % 8
    m = 8
    while m < top:
        r0 += q[b, i, m]
        r1 += q[b, i, m + 1]
        r2 += q[b, i, m + 2]
        r3 += q[b, i, m + 3]
        r4 += q[b, i, m + 4]
        r5 += q[b, i, m + 5]
        r6 += q[b, i, m + 6]
        r7 += q[b, i, m + 7]
        m += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while m < n:
        res += q[b, i, m]
        m += 1
    return res


@jit
def _stage(j, ws, q, fade, mm, delta, tau_u, acc, accel, k, st, h):
    """Finish RK4 stage ``j - 1`` (``j > 0``: its derivatives into ``ws[_K + 6 (j - 1):]`` from
    numpy's ``fade = exp(-3 U)`` and ``mm = q @ stations``), then prepare stage ``j`` (``j < 4``:
    its inputs, ``U^2``, ``-3 U``, the profile ``q`` and the sway sum) or, for ``j == 4``,
    combine the four stages into the new state. ``k``: m, d11, d22, d66, drag, rudder, x_r, cf,
    1/m11, 1/m22, 1/m66."""
    nb, nv = ws.shape[1], ws.shape[2]
    hh = 0.5 * h
    w6 = h / 6.0
    big2 = 0.1 * 0.1
    ns = st.shape[0]
    for b in range(nb):
        for i in range(nv):
            if j > 0:
                u, v, r = ws[_IN, b, i], ws[_IN + 1, b, i], ws[_IN + 2, b, i]
                c, s = ws[_IN + 3, b, i], ws[_IN + 4, b, i]
                uu, ycf, dl, fd = ws[_UU, b, i], ws[_YCF, b, i], delta[b, i], fade[b, i]
                ncf = -mm[b, i]
                yr = -k[5] * uu * dl
                du = (k[0] * v * r - k[1] * fd * u - k[4] * uu - k[5] * uu * dl * dl + tau_u[b, i]) * k[8]
                dv = (-k[0] * u * r - k[2] * fd * v + k[7] * ycf + yr) * k[9]
                dr = (-k[3] * r + k[7] * ncf + k[6] * yr) * k[10]
                if accel:
                    ax, ay = acc[0, b, i], acc[1, b, i]
                    du = du - (c * ax + s * ay)
                    dv = dv - (c * ay - s * ax)
                o = _K + 6 * (j - 1)
                ws[o, b, i], ws[o + 1, b, i] = u * c - v * s, u * s + v * c
                ws[o + 2, b, i], ws[o + 3, b, i], ws[o + 4, b, i], ws[o + 5, b, i] = du, dv, dr, r
            c0, s0 = ws[_CS, b, i], ws[_CS + 1, b, i]
            u0, v0, r0 = ws[3, b, i], ws[4, b, i], ws[5, b, i]
            if j == 4:
                for m in range(6):
                    z = w6 * (ws[_K + m, b, i] + 2.0 * (ws[_K + 6 + m, b, i] + ws[_K + 12 + m, b, i])
                              + ws[_K + 18 + m, b, i])
                    if m < 2:
                        ws[m, b, i] = ws[m, b, i] + z
                    elif m < 5:
                        ws[m + 1, b, i] = ws[m + 1, b, i] + z
                    else:
                        cn, sn = _rotate(c0, s0, z, big2)
                        ws[_CS, b, i], ws[_CS + 1, b, i] = cn, sn
                        ws[2, b, i] = ws[2, b, i] + z
                continue
            if j == 0:
                u, v, r, c, s = u0, v0, r0, c0, s0
            else:
                o = _K + 6 * (j - 1)
                g = hh if j < 3 else h
                u = u0 + g * ws[o + 2, b, i]
                v = v0 + g * ws[o + 3, b, i]
                r = r0 + g * ws[o + 4, b, i]
                c, s = _rotate(c0, s0, g * (r0 if j == 1 else ws[o + 5, b, i]), big2)
            ws[_IN, b, i], ws[_IN + 1, b, i], ws[_IN + 2, b, i] = u, v, r
            ws[_IN + 3, b, i], ws[_IN + 4, b, i] = c, s
            uu = u * u + v * v
            ws[_UU, b, i] = uu
            ws[_NEG3, b, i] = -3.0 * math.sqrt(uu)
            for m in range(ns):
                w = v + r * st[m]
                q[b, i, m] = abs(w) * w
            ws[_YCF, b, i] = -_pairwise(q, b, i, ns)


class FinnedKernel:
    """:func:`uuv_env.finned.rk4` with its per-stage arithmetic in :func:`_stage` (same
    arguments and results, bit for bit)."""

    def __init__(self, params: finned.FinnedParams) -> None:
        self.params = params
        co = finned._Coefficients(params)
        self._k = np.array([co.m, co.d11, co.d22, co.d66, co.drag, co.rudder, co.x_r, co.cf, *co.inv])
        self._st = np.ascontiguousarray(co.stations)
        if not 8 <= self._st.shape[0] <= 128:
            raise AssertionError("the cross-flow stations no longer match uuv_env.finned")
        self._none = np.zeros((2, 1, 1))

    def __call__(self, state: np.ndarray, inputs: np.ndarray, dt: float, substeps: int,
                 params: finned.FinnedParams, rudder: np.ndarray, current: np.ndarray | None = None,
                 current_accel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """As :func:`uuv_env.finned.rk4`."""
        if params is not self.params:
            raise ValueError("FinnedKernel: called with other parameters than it was built for")
        nb, nv = state.shape[1], state.shape[2]
        h = float(dt)
        delta0 = np.asarray(rudder, float)
        command = inputs[1]
        times = np.array([t for i in range(substeps) for t in (i * h, i * h + 0.5 * h, (i + 1) * h)])
        deltas = finned.rudder_response(delta0, command, times[:, None, None], params)
        ws = np.empty((_K + 24, nb, nv))
        ws[:6] = state
        ws[_CS], ws[_CS + 1] = np.cos(state[2]), np.sin(state[2])
        q = np.empty((nb, nv, self._st.shape[0]))
        tau_u = np.ascontiguousarray(inputs[0])
        accel = current_accel is not None
        acc = np.ascontiguousarray(current_accel) if accel else self._none
        k, st = self._k, self._st
        fade = mm = ws[0]  # unread before the first stage
        for i in range(substeps):
            for j in range(5):
                d = deltas[3 * i + j // 2]  # the rudder of the stage that call j finishes
                _stage(j, ws, q, fade, mm, d, tau_u, acc, accel, k, st, h)
                if j < 4:
                    fade = np.exp(ws[_NEG3])
                    mm = q @ st
        x, y = ws[0], ws[1]
        if current is not None:
            t_total = h * substeps
            x = x + current[0] * t_total
            y = y + current[1] * t_total
        new = np.stack([x, y, ws[2], ws[3], ws[4], ws[5]])
        return new, finned.rudder_response(delta0, command, h * substeps, params)
