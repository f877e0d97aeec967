"""Fused kernel of the plant stage: action scaling, saturation, RK4 and the blow-up check.

One loop over the vehicles does what :meth:`uuv_env.plant.Plant.advance` does with array
operations (both action modes, every current model) for the unfinned vehicle, with the same
operations in the same order as :func:`uuv_env.dynamics.rk4` (the angle-addition rotation with
its Taylor series, the ``np.cos``/``np.sin`` fallback above 0.1 rad), so the state it returns is
bit-identical to the numpy path's. The current over the period is evaluated by the plant's own
numpy code (B values, outside the loop). The finned vehicle's RK4 is :mod:`uuv_env.kernels.finned`.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics import _SMALL_ANGLE, _Coefficients
from ..plant import STATE_LIMIT, Plant
from ._jit import inline, jit
from ._rotate import rotate as _rotate

__all__ = ["KernelPlant"]

_BIG2 = _SMALL_ANGLE * _SMALL_ANGLE


@inline
def _stage(u, v, r, c, s, fu, fr, k, ax, ay, accel):
    du = k[0] * (v * r) - k[1] * u + fu
    dv = -k[2] * (u * r) - k[3] * v
    dr = k[4] * (u * v) - k[5] * r + fr
    if accel:
        du = du - (c * ax + s * ay)
        dv = dv - (c * ay - s * ax)
    return u * c - v * s, u * s + v * c, du, dv, dr, r


@jit
def _advance(phys, actions, cur, acc, has_cur, accel, mode_accel, world, lim, k, h, substeps,
             out, code):
    """``lim``: tau_u_max, tau_u_min, tau_r_max, accel_max, hand_length, m1, m2, m3, Xu, Yv,
    Nr, inv_m1, inv_m3; ``k``: the six folded coefficients of ``_Coefficients``."""
    nb, nv = phys.shape[1], phys.shape[2]
    hh = 0.5 * h
    w = h / 6.0
    big2 = 0.1 * 0.1
    for b in range(nb):
        for i in range(nv):
            x, y, psi, u, v, r = (phys[0, b, i], phys[1, b, i], phys[2, b, i], phys[3, b, i],
                                  phys[4, b, i], phys[5, b, i])
            a0 = min(max(actions[b, i, 0], -1.0), 1.0)
            a1 = min(max(actions[b, i, 1], -1.0), 1.0)
            if not mode_accel:
                tau_u = a0 * lim[0] if a0 >= 0 else -a0 * lim[1]
                tau_r = a1 * lim[2]
            else:
                acc0, acc1 = a0 * lim[3], a1 * lim[3]
                if world:
                    cw, sw = math.cos(psi), math.sin(psi)
                    acc0, acc1 = cw * acc0 + sw * acc1, -sw * acc0 + cw * acc1
                m1, m2, m3, L = lim[5], lim[6], lim[7], lim[4]
                du0 = (m2 * v * r - lim[8] * u) / m1
                dv0 = (-m1 * u * r - lim[9] * v) / m2
                dr0 = ((m1 - m2) * u * v - lim[10] * r) / m3
                bx = du0 - r * (v + L * r)
                by = dv0 + L * dr0 + r * u
                tau_u = m1 * (acc0 - bx)
                tau_r = (m3 / L) * (acc1 - by)
                tau_u = lim[1] if tau_u < lim[1] else lim[0] if tau_u > lim[0] else tau_u
                tau_r = -lim[2] if tau_r < -lim[2] else lim[2] if tau_r > lim[2] else tau_r
            fu = tau_u * lim[11]
            fr = tau_r * lim[12]
            ax = acc[0, b] if accel else 0.0
            ay = acc[1, b] if accel else 0.0
            c, s = math.cos(psi), math.sin(psi)
            for _ in range(substeps):
                k1 = _stage(u, v, r, c, s, fu, fr, k, ax, ay, accel)
                c2, s2 = _rotate(c, s, hh * r, big2)
                k2 = _stage(u + hh * k1[2], v + hh * k1[3], r + hh * k1[4], c2, s2, fu, fr, k, ax, ay, accel)
                c3, s3 = _rotate(c, s, hh * k2[5], big2)
                k3 = _stage(u + hh * k2[2], v + hh * k2[3], r + hh * k2[4], c3, s3, fu, fr, k, ax, ay, accel)
                c4, s4 = _rotate(c, s, h * k3[5], big2)
                k4 = _stage(u + h * k3[2], v + h * k3[3], r + h * k3[4], c4, s4, fu, fr, k, ax, ay, accel)
                x = x + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
                y = y + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
                u = u + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
                v = v + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
                r = r + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
                dpsi = w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
                c, s = _rotate(c, s, dpsi, big2)
                psi = psi + dpsi
            if has_cur:
                t_total = h * substeps
                x = x + cur[0, b] * t_total
                y = y + cur[1, b] * t_total
            out[0, b, i], out[1, b, i], out[2, b, i] = x, y, psi
            out[3, b, i], out[4, b, i], out[5, b, i] = u, v, r
        # the blow-up check of the environment: keep its last good state
        finite, sane = True, True
        for q in range(6):
            for i in range(nv):
                val = out[q, b, i]
                if not math.isfinite(val):
                    finite = False
                elif not abs(val) < 1e6:
                    sane = False
        code[b] = 0 if finite and sane else 1 if not finite else 2
        if code[b]:
            for q in range(6):
                for i in range(nv):
                    out[q, b, i] = phys[q, b, i]


class KernelPlant(Plant):
    """:class:`uuv_env.plant.Plant` whose ``advance`` is the fused kernel; the finned vehicle
    keeps the numpy ``advance`` around the RK4 of :class:`uuv_env.kernels.finned.FinnedKernel`."""

    def __init__(self, config, num_envs: int = 1) -> None:
        super().__init__(config, num_envs)
        if self.finned:
            from .finned import FinnedKernel

            self.finned_rk4 = FinnedKernel(self.params)
            return
        if STATE_LIMIT != 1e6 or _BIG2 != 0.1 * 0.1:
            raise AssertionError("the kernel's constants no longer match uuv_env.plant/dynamics")
        p, cfg = self.params, config
        self._lim = np.array([p.tau_u_max, p.tau_u_min, p.tau_r_max, cfg.accel_max, cfg.hand_length,
                              p.m1, p.m2, p.m3, p.Xu, p.Yv, p.Nr, 1.0 / p.m1, 1.0 / p.m3])
        co = _Coefficients(p)
        self._k = np.array([co.vr_u, co.u_u, co.ur_v, co.v_v, co.uv_r, co.r_r])
        if co.inv_m1 != self._lim[11] or co.inv_m3 != self._lim[12]:
            raise AssertionError("the kernel's inverse masses differ from uuv_env.dynamics")
        self._none = np.zeros((2, 1))

    def advance(self, phys: np.ndarray, actions: np.ndarray, t: np.ndarray,
                phase: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """As :meth:`uuv_env.plant.Plant.advance`, one fused loop (unfinned vehicle)."""
        if self.finned:
            return super().advance(phys, actions, t, phase)
        cfg = self.config
        cur = acc = None
        with np.errstate(over="ignore", invalid="ignore"):
            if self.relative_current:
                got = self.current_at(phase, t + 0.5 * cfg.control_period)
                cur, acc = (None, None) if got is None else (got[0][:, :, 0], got[1][:, :, 0])
            elif self.has_current:
                cur = self._drift_current(phase, t)[:, :, 0]
        out = np.empty_like(phys)
        code = np.zeros(phys.shape[1], np.int8)
        _advance(phys, actions, self._none if cur is None else np.ascontiguousarray(cur),
                 self._none if acc is None else np.ascontiguousarray(acc), cur is not None,
                 acc is not None, cfg.action_mode == "accel", cfg.obs_frame == "world", self._lim,
                 self._k, float(cfg.dt), int(cfg.substeps), out, code)
        reason = [""] * phys.shape[1]
        if code.any():
            for b in np.flatnonzero(code):
                reason[b] = "non_finite_state" if code[b] == 1 else "state_out_of_bounds"
        return out, reason
