"""Complex multiplication on (re, im) pairs, rounded like numpy (:mod:`uuv_env.kernels.probe`)."""

from __future__ import annotations

import numpy as np

from ._jit import fma, inline, jit

__all__ = ["cmul", "cmul_arrays"]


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
