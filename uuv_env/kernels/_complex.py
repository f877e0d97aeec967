"""Complex multiplication on (re, im) pairs, rounded like numpy, and the C library's ``cos``,
``sin``, ``hypot`` and ``log1p`` as the kernels call them (:mod:`uuv_env.kernels.probe`)."""

from __future__ import annotations

import math

import numpy as np

from ._jit import fma, inline, jit

__all__ = ["cmul", "cmul_arrays", "libm_arrays", "log1p_array"]


@inline
def cmul(ar, ai, br, bi, fused):
    """``(ar + i ai)(br + i bi)`` as ``(re, im)``; ``fused``: numpy's fused-multiply-add rounding."""
    if fused:
        return fma(ar, br, -(ai * bi)), fma(ar, bi, ai * br)
    return ar * br - ai * bi, ar * bi + ai * br


@jit
def _cmul_loop(ar, ai, br, bi, fused, re, im):
    for k in range(ar.size):
        re[k], im[k] = cmul(ar[k], ai[k], br[k], bi[k], fused)


def cmul_arrays(ar: np.ndarray, ai: np.ndarray, br: np.ndarray, bi: np.ndarray,
                fused: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cmul` elementwise over 1-D arrays of one float dtype (for the probe and tests)."""
    re, im = np.empty_like(ar), np.empty_like(ar)
    _cmul_loop(ar, ai, br, bi, bool(fused), re, im)
    return re, im


@jit
def _libm_loop(x, y, c, s, h):
    for k in range(x.size):
        c[k], s[k], h[k] = math.cos(x[k]), math.sin(x[k]), math.hypot(x[k], y[k])


def libm_arrays(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cos(x)``, ``sin(x)``, ``hypot(x, y)`` as the kernels compute them (for the probe)."""
    c, s, h = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    _libm_loop(x, y, c, s, h)
    return c, s, h


@jit
def _log1p_loop(x, out):
    for k in range(x.size):
        out[k] = math.log1p(x[k])


def log1p_array(x: np.ndarray) -> np.ndarray:
    """``log1p(x)`` as the kernels compute it (for the probe)."""
    out = np.empty_like(x)
    _log1p_loop(x, out)
    return out
