"""Which floating-point code paths this machine takes: a fingerprint for the digest tests.

Most of a rollout is exact IEEE arithmetic and gives the same bits on every CPU, but some
results depend on the vector unit and the libraries' choice of kernel for it:

- numpy dispatches its float64 ``exp``, ``log``, ``log10``, ``log1p``, ``arctan2``, ``power``
  and others to SVML on AVX-512 machines and to its own or glibc's code elsewhere (see
  ``numpy.lib.introspect.opt_func_info``);
- numpy's complex multiply and ``abs`` use fused multiply-adds on AVX2 and AVX-512, plain
  multiplies and adds on the SSE baseline;
- OpenBLAS picks a dot-product kernel per CPU (Haswell, SkylakeX, ...), whose summation order
  and use of FMA differ;
- torch's float32 matrix products go through MKL, whose kernels differ per instruction set and
  CPU vendor, and ATen's vectorised ``tanh`` differs per ``ATEN_CPU_CAPABILITY``.

:func:`fingerprint` runs a fixed probe of each such operation on fixed inputs and hashes the
results, one short hash per operation. Two machines with equal hashes for every operation a
rollout uses compute that rollout bit for bit alike, so its exact digest is comparable; where a
hash differs, only a comparison with a tolerance is (``tests/digests.py``). :class:`Trace`
records which of the traceable numpy functions a rollout calls, so the recorded fingerprint of
a case covers at least those.
"""

from __future__ import annotations

import functools
import importlib
import hashlib
import os
import sys
import warnings
from collections.abc import Callable, Iterable

import numpy as np

#: numpy functions whose float results may depend on the vector unit or on libm; each has a
#: probe of the same name and is recorded by :class:`Trace` when a rollout calls it.
NUMPY_FUNCTIONS = ("exp", "expm1", "exp2", "log", "log2", "log10", "log1p", "sin", "cos", "tan",
                   "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "power",
                   "cbrt", "hypot", "sqrt")

#: probes that no tracer can see, named by hand per case: "arith" (complex and float
#: arithmetic, used by every rollout), "blas" (numpy float64 matrix products through OpenBLAS)
#: and "torch" (float32 linear layers and tanh of a torch MLP).
OTHER_PROBES = ("arith", "blas", "torch")

_N = 4096


def _uniform(seed: int, lo: float, hi: float, n: int = _N) -> np.ndarray:
    """Inputs the same on every machine: PCG64 bits, then exact scaling."""
    return lo + (hi - lo) * np.random.default_rng(seed).random(n)


def _wide(seed: int, lo_exp: int, hi_exp: int, n: int = _N) -> np.ndarray:
    """Positive inputs spread over 2**lo_exp .. 2**hi_exp (ldexp is exact)."""
    g = np.random.default_rng(seed)
    return np.ldexp(1.0 + g.random(n), g.integers(lo_exp, hi_exp, n))


def _domain(name: str) -> tuple[np.ndarray, ...]:
    if name in ("exp", "expm1", "exp2"):
        return (np.concatenate([_uniform(1, -40.0, 10.0), _uniform(2, -1e-3, 1e-3, 256)]),)
    if name in ("log", "log2", "log10", "sqrt", "cbrt"):
        return (np.concatenate([_wide(3, -30, 30), _uniform(4, 0.9, 1.1, 512)]),)
    if name == "log1p":
        return (_uniform(5, -0.999999, 10.0),)
    if name in ("sin", "cos", "tan"):
        return (np.concatenate([_uniform(6, -20.0, 20.0), _uniform(7, -1e4, 1e4, 256)]),)
    if name in ("arcsin", "arccos"):
        return (_uniform(8, -1.0, 1.0),)
    if name in ("sinh", "cosh", "tanh"):
        return (_uniform(9, -8.0, 8.0),)
    if name == "arctan":
        return (_uniform(10, -60.0, 60.0),)
    if name in ("arctan2", "hypot"):
        return _uniform(11, -100.0, 100.0), _uniform(12, -100.0, 100.0)
    if name == "power":
        return _wide(13, -10, 10), _uniform(14, -3.0, 3.0)
    raise KeyError(name)


def _probe_numpy(name: str) -> list[np.ndarray]:
    """``name`` on float64 inputs: contiguous, strided, in short arrays and as scalars (numpy's
    loops treat each differently), and on float32."""
    f = getattr(np, name)
    args = _domain(name)
    out = [f(*args), f(*(a[::3] for a in args))]
    out += [f(*(a[k:k + n] for a in args)) for k, n in ((0, 1), (5, 3), (9, 7), (17, 9))]
    out.append(np.array([f(*(np.float64(a[i]) for a in args)) for i in range(64)]))
    out.append(f(*(a.astype(np.float32) for a in args)))
    return out


def _probe_arith() -> list[np.ndarray]:
    x, y = _uniform(20, -300.0, 300.0), _uniform(21, -300.0, 300.0)
    u, v = _uniform(22, -1.0, 1.0), _uniform(23, -1.0, 1.0)
    z, w = x + 1j * y, u + 1j * v
    out = []
    for a, b in ((z, w), (z.astype(np.complex64), w.astype(np.complex64))):
        out += [a * b, a[::2] * b[::2], a / (b + 2), np.abs(a), np.abs(a[::2]), a * b.conj()]
    for a, b in ((x, y), (x.astype(np.float32), y.astype(np.float32))):
        out += [a * b + a, a / (np.abs(b) + 1), np.array([a.sum(), (a * b).sum(), a.mean()]),
                a.reshape(64, -1).sum(axis=1), a.reshape(64, -1).sum(axis=0)]
    return out


def _probe_blas() -> list[np.ndarray]:
    q = _uniform(30, -2.0, 2.0, 9 * 21).reshape(1, 9, 21)
    s = np.linspace(-0.8, 0.8, 21)
    m = _uniform(31, -50.0, 50.0, 18).reshape(9, 2)
    r = np.array([[0.6, 0.8], [-0.8, 0.6]])
    a, b = _uniform(32, -1.0, 1.0, 50 * 64).reshape(50, 64), _uniform(33, -1.0, 1.0, 64 * 64).reshape(64, 64)
    return [q @ s, q[0] @ s, m @ r, a @ b, np.array([np.dot(q[0, 0], s)])]


def _probe_torch() -> list[np.ndarray]:
    import torch

    def t(seed, *shape):
        values = _uniform(seed, -1.0, 1.0, int(np.prod(shape))).reshape(shape)
        return torch.from_numpy(values.astype(np.float32))

    x = t(40, 100, 138) * 3.0
    w1, b1, w2, b2, w3, b3 = t(41, 64, 138), t(42, 64), t(43, 64, 64), t(44, 64), t(45, 2, 64), t(46, 2)
    out = []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # MKL splits some small products differently per thread count
    try:
        with torch.no_grad():
            for rows in (x, x[:1], x[:7]):
                h = torch.relu(torch.nn.functional.linear(rows, w1 * 0.2, b1))
                h = torch.relu(torch.nn.functional.linear(h, w2 * 0.3, b2))
                out.append(torch.tanh(torch.nn.functional.linear(h, w3, b3)).numpy())
            out.append(torch.tanh(t(47, 4096) * 6.0).numpy())
    finally:
        torch.set_num_threads(threads)
    return out


_PROBES: dict[str, Callable[[], list[np.ndarray]]] = {
    **{name: (lambda name=name: _probe_numpy(name)) for name in NUMPY_FUNCTIONS},
    "arith": _probe_arith, "blas": _probe_blas, "torch": _probe_torch,
}


@functools.cache
def probe_hash(name: str) -> str:
    """Hash of the probe ``name`` on this machine (16 hex digits; computed once per process)."""
    h = hashlib.sha256()
    with np.errstate(all="ignore"):
        for a in _PROBES[name]():
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def fingerprint(names: Iterable[str]) -> dict[str, str]:
    """``{name: probe_hash(name)}`` for each of ``names`` (sorted)."""
    return {name: probe_hash(name) for name in sorted(set(names))}


def differing(recorded: dict[str, str]) -> list[str]:
    """The names in ``recorded`` whose probe gives a different hash on this machine."""
    return [name for name, want in sorted(recorded.items()) if probe_hash(name) != want]


class DigestNotComparable(UserWarning):
    """This machine computes some operation of a recorded result differently from the machine
    that recorded it: only the comparison within a tolerance was made."""


#: Calls whose result cannot move a bit of any rollout, by (function, calling file): not
#: recorded, so that they do not tie a case's exact digest to the function's implementation.
UNRECORDED_CALLS = {
    # the channel's ring length, 1 << ceil(log2(integer)): only its power of two is used
    ("log2", "uuv_env/channel.py"),
}


def _load_lazy_imports() -> None:
    """Import now what the project imports only on first use, so that their import-time code
    runs before the wrappers go in: numba builds its table of numpy ufuncs from the real
    ``np.<name>`` when its CPU target first loads (with the default backend, inside a traced
    rollout, where they are wrappers without a ufunc's attributes), and importing scipy calls
    ``np.log`` and others that no rollout computes (the exact planner and the PSK bit-error rate
    import it on first call: a case run before any other in the process recorded them). The
    kernels' CPU probes (``uuv_env/kernels/probe.py``, cached) compute ``np.log1p`` and others on
    their first call, which is inside the first traced rollout that plans its stages."""
    try:
        import numba.np.npyimpl  # noqa: F401  (registers the ufuncs on import)
    except ImportError:  # no numba: the numpy backend, nothing to load
        pass
    else:
        from uuv_env.kernels import probe

        probe.complex_rounding(), probe.libm_matches(), probe.log1p_matches()
    for module in ("scipy.optimize", "scipy.special"):  # uuv_env/planning.py, uuv_env/acoustics.py
        importlib.import_module(module)


class Trace:
    """Records which of :data:`NUMPY_FUNCTIONS` are called through ``np.<name>`` inside the
    ``with`` block (each is wrapped and restored on exit; results are unchanged), except the
    :data:`UNRECORDED_CALLS`."""

    def __init__(self) -> None:
        self.called: set[str] = set()
        self._saved: dict[str, Callable] = {}

    def __enter__(self) -> Trace:
        _load_lazy_imports()
        for name in NUMPY_FUNCTIONS:
            f = self._saved[name] = getattr(np, name)
            setattr(np, name, self._wrap(name, f))
        return self

    def _wrap(self, name: str, f: Callable) -> Callable:
        skip = tuple(path for fn, path in UNRECORDED_CALLS if fn == name)

        def traced(*args, **kwargs):
            if name not in self.called:
                caller = sys._getframe(1).f_code.co_filename.replace(os.sep, "/")
                if not skip or not caller.endswith(skip):
                    self.called.add(name)
            return f(*args, **kwargs)

        return traced

    def __exit__(self, *exc) -> None:
        for name, f in self._saved.items():
            setattr(np, name, f)


def exact_where_comparable(name: str, recorded: list[str] | dict, what: str) -> bool:
    """True when this machine computes the operations of ``recorded`` as the recording machine
    did, so the caller may compare bits; otherwise warn :class:`DigestNotComparable` (naming the
    differing operations and ``what`` is still compared) and return False."""
    differ = differing(recorded)
    if differ:
        warnings.warn(DigestNotComparable(
            f"{name}: {', '.join(differ)} give other bits here than on the recording machine; "
            f"{what}"), stacklevel=3)
        return False
    return True
