"""numba plumbing shared by the kernels: the compile options and a fused multiply-add.

Every kernel is compiled with ``cache=True`` (the machine code is kept in ``__pycache__`` or in
``NUMBA_CACHE_DIR``), without ``fastmath`` (IEEE semantics, no reassociation, no contraction of
a multiply and an add into one instruction) and without ``parallel`` (one thread, like the numpy
path). The only fused multiply-add is the explicit :func:`fma`, used where numpy's own complex
multiply fuses (:mod:`uuv_env.kernels.probe`).
"""

from __future__ import annotations

import numba
from numba.extending import intrinsic

__all__ = ["jit", "inline", "fma"]


def jit(func):
    """``numba.njit`` with the kernels' options (cached, no fastmath, no threads)."""
    return numba.njit(cache=True, fastmath=False, parallel=False, nogil=True)(func)


def inline(func):
    """:func:`jit` for helpers called in the loops, inlined into the caller at numba's IR level
    (a plain call that takes arrays pays their reference counting on every call)."""
    return numba.njit(cache=True, fastmath=False, parallel=False, nogil=True, inline="always")(func)


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma``), in the type of ``a``."""
    sig = a(a, a, a)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen
