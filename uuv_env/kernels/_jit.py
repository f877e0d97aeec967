"""numba plumbing shared by the kernels: the compile options, the compile cache and a fused
multiply-add.

Every kernel is compiled without ``fastmath`` (IEEE semantics, no reassociation, no contraction
of a multiply and an add into one instruction) and without ``parallel`` (one thread, like the
numpy path), and cached on disk in :func:`uuv_env.kernels.cache_dir` (a user cache directory,
so that an install into a read-only ``site-packages`` caches too; numba's own places are the
fallback when it is not writable). The first compile in a process prints one line to stderr.
The only fused multiply-add is the explicit :func:`fma`, used where numpy's own complex multiply
fuses (:mod:`uuv_env.kernels.probe`). :func:`prefetch` asks for memory a loop reads later.

The cache. numba compiles a global that a kernel reads (an offset such as
``uuv_env.observations``' own-block layout, a constant of ``uuv_env.channel``) into the machine
code as a constant, and numba's own cache is invalidated only when the kernel's source file
changes, not when a constant or a jitted helper in another file does. :class:`KernelCache` adds
to each entry's key a fingerprint of the kernel's bytecode, the values of the constant globals
it reads and, recursively, the same of every jitted helper it calls, so a changed offset or
helper compiles afresh instead of loading stale machine code.
"""

from __future__ import annotations

import hashlib
import os
import sys
import types

import numba
import numpy as np
from llvmlite import ir
from numba.core import caching, cgutils
from numba.core import types as nbtypes
from numba.core.dispatcher import Dispatcher
from numba.extending import intrinsic

from . import cache_dir

__all__ = ["jit", "inline", "fma", "prefetch", "KernelCache", "fingerprint"]

_OPTIONS = dict(fastmath=False, parallel=False, nogil=True)


def _constant(value) -> str | None:
    """A deterministic text of a constant global (numbers, strings, numpy scalars and arrays,
    tuples of them); None for anything else (modules, classes, functions)."""
    if isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"{value.dtype.str}{value.shape}{hashlib.sha256(value.tobytes()).hexdigest()}"
    if isinstance(value, (tuple, slice)):
        items = (value.start, value.stop, value.step) if isinstance(value, slice) else value
        parts = [_constant(v) if v is not None else "None" for v in items]
        return None if None in parts else f"{type(value).__name__}({','.join(parts)})"
    return None


def fingerprint(func) -> str:
    """sha256 of ``func``'s bytecode and constants, the constant globals it reads and the same
    of every jitted function it calls, recursively (what the compiled code depends on beyond
    its own source file)."""
    digest = hashlib.sha256()
    seen: set[int] = set()
    todo = [func]
    while todo:
        f = todo.pop()
        if id(f) in seen:
            continue
        seen.add(id(f))
        digest.update(f.__qualname__.encode())
        codes = [f.__code__]
        while codes:
            code = codes.pop()
            digest.update(code.co_code)
            nested = [c for c in code.co_consts if isinstance(c, types.CodeType)]
            codes.extend(nested)
            digest.update(repr([_constant(c) for c in code.co_consts if c not in nested]).encode())
            for name in code.co_names:
                value = f.__globals__.get(name)
                if isinstance(value, Dispatcher):
                    todo.append(value.py_func)
                    continue
                text = _constant(value)
                if text is not None:
                    digest.update(f"{name}={text};".encode())
    return digest.hexdigest()


# numba >= 0.68 names the locators without the leading underscore
_UserWideLocator = getattr(caching, "UserWideCacheLocator", None) or caching._UserWideCacheLocator


class _KernelCacheLocator(_UserWideLocator):
    """numba's user-wide locator, rooted in :func:`uuv_env.kernels.cache_dir`."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(cache_dir(), self.get_suitable_cache_subpath(py_file))


class _KernelCacheImpl(caching.CompileResultCacheImpl):
    _locator_classes = [_KernelCacheLocator, *caching.CompileResultCacheImpl._locator_classes]


_announced = False


class KernelCache(caching.FunctionCache):
    """numba's on-disk function cache in :func:`uuv_env.kernels.cache_dir`, whose index key
    also holds :func:`fingerprint`, and which says on stderr, once per process, that it compiles."""

    _impl_class = _KernelCacheImpl
    _fingerprint: str | None = None

    def _index_key(self, sig, codegen):
        if self._fingerprint is None:  # on first use: every helper of the module exists by then
            self._fingerprint = fingerprint(self._py_func)
        return super()._index_key(sig, codegen) + (self._fingerprint,)

    def load_overload(self, sig, target_context):
        found = super().load_overload(sig, target_context)
        global _announced
        if found is None and not _announced:  # numba compiles next
            _announced = True
            print(f"uuv-env: compiling the numba kernels for this machine; this happens once (about "
                  f"a minute), later runs load them from {self.cache_path}", file=sys.stderr, flush=True)
        return found


def _compile(func, **options):
    disp = numba.njit(cache=False, **_OPTIONS, **options)(func)
    try:
        disp._cache = KernelCache(disp.py_func)
    except Exception:  # a numba whose cache machinery differs: its own cache, keyed on the source
        disp.enable_caching()
    return disp


def jit(func):
    """``numba.njit`` with the kernels' options (cached, no fastmath, no threads)."""
    return _compile(func)


def inline(func):
    """:func:`jit` for helpers called in the loops, inlined into the caller at numba's IR level
    (a plain call that takes arrays pays their reference counting on every call)."""
    return _compile(func, inline="always")


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma``), in the type of ``a``."""
    sig = a(a, a, a)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, index):
    """A hint to the processor to fetch the cache line of ``arr[index]`` now (``index``: a tuple,
    one integer per dimension; LLVM's ``llvm.prefetch``: for a read, kept in every cache level).
    It reads and writes no value, so it changes no result, only when the memory arrives."""
    if not isinstance(arr, nbtypes.Array) or not isinstance(index, nbtypes.UniTuple) \
            or index.count != arr.ndim or not isinstance(index.dtype, nbtypes.Integer):
        return None
    sig = nbtypes.void(arr, index)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        at = [context.cast(builder, v, idxty.dtype, nbtypes.intp)
              for v in cgutils.unpack_tuple(builder, args[1], idxty.count)]
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, at, wraparound=False)
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        kind = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, kind, "llvm.prefetch.p0i8")
        read, keep, data = (ir.Constant(i32, v) for v in (0, 3, 1))  # read, every level, data cache
        builder.call(fn, [builder.bitcast(ptr, i8p), read, keep, data])
        return context.get_dummy_value()

    return sig, codegen
