"""Seeded random streams: named ``np.random.Generator`` streams and a counter-based hash.

Determinism rules (``docs/design.md``, "Determinism"): no global RNG; ``reset(seed)`` builds
``SeedSequence(seed)`` and spawns one child per named stream, so turning on packet loss never
changes the initial positions drawn for the same seed; ``reset()`` without a seed continues the streams.

Per-step draws of the batched core (delays and packet loss of every link) use a counter-based
generator: the uniform number for (environment key, episode, step, purpose, link) is a pure
function of those integers (SplitMix64 finaliser). It vectorises over the whole batch and gives
each environment its own stream that does not depend on the other environments in the batch,
so a vectorised environment and a single environment with the same seed draw the same numbers.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STREAMS", "spawn_streams", "stream_key", "hash_uniform_pair", "hash_normal_pair",
           "hash_normal_at"]

#: Named streams spawned from the reset seed, in a fixed order. A new stream is appended, never
#: inserted: child k of a ``SeedSequence`` depends only on k, so the earlier streams keep their
#: numbers ("manoeuvres": the per-episode reference plans of the v2 scenarios; "links": the
#: per-episode delay of ``EnvConfig.delay_range``).
STREAMS = ("init", "comms", "currents", "planner", "manoeuvres", "links")

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S32 = np.uint64(32)
_LOW32 = np.uint64(0xFFFFFFFF)


def spawn_streams(seed: int | None) -> dict[str, np.random.SeedSequence]:
    """One ``SeedSequence`` per named stream, spawned from ``SeedSequence(seed)``."""
    root = np.random.SeedSequence(seed)
    return dict(zip(STREAMS, root.spawn(len(STREAMS))))


def stream_key(seq: np.random.SeedSequence) -> np.uint64:
    """A 64-bit key for the counter-based hash, drawn from a seed sequence."""
    return np.uint64(seq.generate_state(1, dtype=np.uint64)[0])


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def _mix_inplace(z: np.ndarray) -> None:
    """``_mix`` without temporaries beyond one shifted copy (large arrays)."""
    t = z >> _S30
    z ^= t
    z *= _M1
    np.right_shift(z, _S27, out=t)
    z ^= t
    z *= _M2
    np.right_shift(z, _S31, out=t)
    z ^= t


def hash_uniform_pair(key: np.ndarray, counter: np.ndarray,
                      shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Two independent uniform arrays in [0, 1) (32-bit resolution), a pure function of ``key``
    and ``counter``: one 64-bit SplitMix64 hash per element, split into its two halves.

    Args:
        key: uint64 array of shape (B,) (one key per environment).
        counter: uint64 array of shape (B,) (episode/step/purpose counter per environment).
        shape: trailing shape of the draw per environment, e.g. (N, N).

    Returns:
        Two float64 arrays of shape (B, *shape).
    """
    n = int(np.prod(shape)) if shape else 1
    base = _mix(key.astype(np.uint64) ^ (counter.astype(np.uint64) * _GOLDEN))
    with np.errstate(over="ignore"):
        idx = np.arange(1, n + 1, dtype=np.uint64) * _GOLDEN
        z = base[:, None] + idx[None, :]
        _mix_inplace(z)
    scale = 1.0 / 4294967296.0
    hi = (z >> _S32).astype(np.float64)
    hi *= scale
    z &= _LOW32
    lo = z.astype(np.float64)
    lo *= scale
    out_shape = (-1,) + tuple(shape)
    return hi.reshape(out_shape), lo.reshape(out_shape)


def _box_muller(u1: np.ndarray, u2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two independent standard normals from two uniforms in [0, 1) (1 - u1 avoids log 0)."""
    rad = np.sqrt(-2.0 * np.log1p(-u1))
    ang = 2.0 * np.pi * u2
    return rad * np.cos(ang), rad * np.sin(ang)


def hash_normal_pair(key: np.ndarray, counter: np.ndarray,
                     shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Two independent standard-normal arrays (B, *shape): ``hash_uniform_pair`` + Box-Muller."""
    return _box_muller(*hash_uniform_pair(key, counter, shape))


def hash_normal_at(key: np.ndarray, counter: np.ndarray,
                   position: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two standard-normal arrays shaped like ``counter`` (B, ...), each element a pure function
    of its environment's key, its own counter and its position in the array (so a message
    keeps the same draw for as long as it is held). ``position`` (shaped like ``counter``,
    non-negative integers): use these positions instead (elements of a selection keep the
    draws they have at those positions in the whole array)."""
    b = counter.shape[0]
    flat = counter.reshape(b, -1).astype(np.uint64)
    if position is None:
        pos = np.arange(flat.shape[1], dtype=np.uint64)[None, :]
    else:
        pos = np.broadcast_to(position, counter.shape).reshape(b, -1).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = _mix(key.astype(np.uint64)[:, None] ^ (flat * _GOLDEN))
        z += (pos + np.uint64(1)) * _GOLDEN
        _mix_inplace(z)
    scale = 1.0 / 4294967296.0
    hi = (z >> _S32).astype(np.float64) * scale
    lo = (z & _LOW32).astype(np.float64) * scale
    z1, z2 = _box_muller(hi, lo)
    return z1.reshape(counter.shape), z2.reshape(counter.shape)
