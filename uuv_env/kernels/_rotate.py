"""The angle-addition heading update of the RK4 kernels (dynamics and the finned vehicle)."""

from __future__ import annotations

import math

from ._jit import inline

__all__ = ["rotate"]


@inline
def rotate(c0, s0, d, big2):
    """cos/sin of ``psi0 + d`` from those of ``psi0``: :func:`uuv_env.dynamics._rotate` for one
    value (its Taylor series up to ``d^2 = big2``, ``math.cos``/``math.sin`` above)."""
    d2 = d * d
    if d2 > big2:
        cd, sd = math.cos(d), math.sin(d)
    else:
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd
