"""The counter-based normal draws in the kernels: :func:`uuv_env.navigation.ranging_noise` of one
held message (drawn in the observation kernel) and :func:`uuv_env.navigation.drift_step` (the
navigation drift of the dynamics stage), the same counter-based hash
(:func:`uuv_env.rng.hash_normal_at`, :func:`uuv_env.rng.hash_uniform_pair`: SplitMix64) and
Box-Muller transform in the same order. The transform's ``log1p``, ``cos`` and ``sin`` are the
C library's; the kernels draw only where numpy's agree with them
(:func:`uuv_env.kernels.probe.log1p_matches`, :func:`uuv_env.kernels.probe.libm_matches`), else
the numpy functions draw."""

from __future__ import annotations

import math

import numpy as np

from ..navigation import _PURPOSE_DRIFT, _PURPOSE_RANGING
from ._jit import inline, jit
from .channel import _GOLDEN, _mix

__all__ = ["normal_pair", "ranging_draw", "ranging_draws", "drift_step"]

_SCALE = 1.0 / 4294967296.0
_LOW32 = np.uint64(0xFFFFFFFF)
_TWO_PI = 2.0 * np.pi


@inline
def normal_pair(key, episode, step, purpose, position):
    """Two standard normals (float64) of element ``position`` of the draw ``purpose`` at step
    ``step`` of an environment with comms key ``key`` in episode ``episode``."""
    counter = (np.uint64(episode) << np.uint64(32)) + np.uint64(step) * np.uint64(8) \
        + np.uint64(purpose)
    z = _mix(np.uint64(key) ^ (counter * _GOLDEN))
    z = _mix(z + (np.uint64(position) + np.uint64(1)) * _GOLDEN)
    u1 = np.float64(z >> np.uint64(32)) * _SCALE
    u2 = np.float64(z & _LOW32) * _SCALE
    rad = math.sqrt(-2.0 * math.log1p(-u1))
    ang = _TWO_PI * u2
    return rad * math.cos(ang), rad * math.sin(ang)


@inline
def ranging_draw(key, episode, sent, position, sigma):
    """The ranging error (x, y), float32, of the message sent at step ``sent`` in the neighbour
    block at flat ``position`` ``i (N - 1) + block`` of an environment with comms key ``key``
    in episode ``episode``, standard deviation ``sigma`` (m)."""
    z1, z2 = normal_pair(key, episode, sent, _PURPOSE_RANGING, position)
    return np.float32(sigma * z1), np.float32(sigma * z2)


@inline
def ranging_draws(b, i, count, senders, held, comm_key, episode, sigma, cache_h, cache_v, use_cache, out):
    """The ranging errors of receiver ``i``'s neighbour blocks ``q < count`` (sender
    ``senders[q]``) of environment ``b`` into ``out`` (k, 2) float32, by :func:`ranging_draw`,
    in a loop of their own (few values are live across its C library calls there, so few are
    saved and restored around them; the values are the same); with ``use_cache`` a
    block whose held message is the one ``cache_h`` (B, N, N-1) records is read back from
    ``cache_v`` (B, N, N-1, 2), and a new draw is recorded there."""
    n = held.shape[1]
    for q in range(count):
        j = senders[q]
        h = np.int64(held[b, i, j])
        blk = j if j < i else j - 1
        if use_cache and cache_h[b, i, blk] == h:  # drawn before: read back
            out[q, 0], out[q, 1] = cache_v[b, i, blk, 0], cache_v[b, i, blk, 1]
        else:
            zx, zy = ranging_draw(comm_key[b], episode[b], h, i * (n - 1) + blk, sigma)
            out[q, 0], out[q, 1] = zx, zy
            if use_cache:
                cache_h[b, i, blk] = h
                cache_v[b, i, blk, 0], cache_v[b, i, blk, 1] = zx, zy


@jit
def _drift(drift, key, episode, step, scale, free):
    for b in range(drift.shape[0]):
        for i in range(drift.shape[1]):
            z1, z2 = normal_pair(key[b], episode[b], step[b], _PURPOSE_DRIFT, i)
            gain = scale * free[i]
            drift[b, i, 0] += gain * z1
            drift[b, i, 1] += gain * z2


def drift_step(drift: np.ndarray, key: np.ndarray, episode: np.ndarray, step: np.ndarray,
               sigma: float, period: float, free: np.ndarray) -> None:
    """:func:`uuv_env.navigation.drift_step` in one loop: the drift (B, N, 2) advanced in place
    by one control period, bit-identical."""
    scale = sigma * np.sqrt(period)  # the numpy function's gain, before the per-vehicle factor
    _drift(drift, key, episode, step, float(scale), np.ascontiguousarray(free, dtype=np.float64))
