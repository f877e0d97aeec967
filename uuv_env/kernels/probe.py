"""How this machine's numpy multiplies complex numbers, so that the kernels round the same way.

numpy's complex multiply ``(ar + i ai)(br + i bi)`` is, in builds whose SIMD loops use fused
multiply-adds (x86-64 with AVX2/AVX-512, for example), ``re = fma(ar, br, -(ai bi))`` and
``im = fma(ar, bi, ai br)``; on other builds the plain ``ar br - ai bi`` and ``ar bi + ai br``.
The observation kernel reproduces either, chosen by multiplying a fixed set of numbers with
numpy and comparing bit for bit. If neither formula reproduces numpy, :func:`complex_rounding`
returns None and the observation stage keeps its numpy implementation. :func:`libm_matches`
checks the same for ``cos``, ``sin`` and ``hypot``, :func:`log1p_matches` for ``log1p`` (the
Box-Muller draws of the ranging noise).
"""

from __future__ import annotations

from functools import cache

import numpy as np

__all__ = ["complex_rounding", "libm_matches", "log1p_matches"]


def _samples(dtype) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(12345)
    a = (rng.normal(size=4096) + 1j * rng.normal(size=4096)).astype(dtype)
    b = (rng.normal(size=4096) + 1j * rng.normal(size=4096)).astype(dtype)
    return a, b


@cache
def complex_rounding() -> str | None:
    """``"fused"``, ``"plain"`` or None (neither matches numpy for complex64 and complex128,
    contiguous and broadcast operands)."""
    from ._complex import cmul_arrays

    found = set()
    for dtype in (np.complex64, np.complex128):
        a, b = _samples(dtype)
        wide = a.reshape(-1, 4)
        col = b[: wide.shape[0]].reshape(-1, 1)
        cases = ((a, b, a * b), (wide.ravel(), np.repeat(col, 4, 1).ravel(), (wide * col).ravel()))
        for x, y, want in cases:
            ok = []
            for fused in (True, False):
                re, im = cmul_arrays(x.real.copy(), x.imag.copy(), y.real.copy(), y.imag.copy(), fused)
                ok.append(np.array_equal(re.view(np.uint8), want.real.copy().view(np.uint8))
                          and np.array_equal(im.view(np.uint8), want.imag.copy().view(np.uint8)))
            found.add("fused" if ok[0] else "plain" if ok[1] else None)
    return found.pop() if len(found) == 1 else None


@cache
def libm_matches() -> bool:
    """Whether numpy's float64 ``cos``, ``sin`` and ``hypot`` give the kernels' results (the C
    library's) on a fixed sample of angles and lengths; where they do not (a numpy build with
    its own vectorised versions), the stages that use them keep numpy."""
    from ._complex import libm_arrays

    rng = np.random.default_rng(2024)
    x = np.concatenate([rng.normal(0.0, 3.0, 4096), rng.uniform(-1e4, 1e4, 1024), [0.0, -0.0, 1e-300]])
    y = rng.normal(0.0, 50.0, x.size)
    c, s, h = libm_arrays(x, y)
    return all(np.array_equal(a.view(np.uint64), b.view(np.uint64))
               for a, b in ((c, np.cos(x)), (s, np.sin(x)), (h, np.hypot(x, y))))


@cache
def log1p_matches() -> bool:
    """Whether numpy's float64 ``log1p`` gives the C library's results on the arguments of the
    Box-Muller draws (``-u`` for uniforms ``u`` in [0, 1) of 32-bit resolution, the edges
    included); where it does not, the ranging noise is drawn by the numpy function."""
    from ._complex import log1p_array

    rng = np.random.default_rng(77)
    u = np.concatenate([rng.integers(0, 1 << 32, 8192) / 4294967296.0,
                        [0.0, 1.0 / 4294967296.0, 0.5, 1.0 - 1.0 / 4294967296.0]])
    return np.array_equal(log1p_array(-u).view(np.uint64), np.log1p(-u).view(np.uint64))
