"""The ranging noise drawn in the observation kernel: :func:`uuv_env.navigation.ranging_noise`
of one held message, the same counter-based hash (:func:`uuv_env.rng.hash_normal_at`, SplitMix64)
and Box-Muller transform in the same order. The transform's ``log1p``, ``cos`` and ``sin`` are
the C library's; the kernel draws the noise itself only where numpy's agree with them
(:func:`uuv_env.kernels.probe.log1p_matches`, :func:`uuv_env.kernels.probe.libm_matches`),
else it adds the numpy function's draws."""

from __future__ import annotations

import math

import numpy as np

from ..navigation import _PURPOSE_RANGING
from ._jit import inline
from .channel import _GOLDEN, _mix

__all__ = ["ranging_draw"]

_SCALE = 1.0 / 4294967296.0
_LOW32 = np.uint64(0xFFFFFFFF)
_TWO_PI = 2.0 * np.pi


@inline
def ranging_draw(key, episode, sent, position, sigma):
    """The ranging error (x, y), float32, of the message sent at step ``sent`` in the neighbour
    block at flat ``position`` ``i (N - 1) + block`` of an environment with comms key ``key``
    in episode ``episode``, standard deviation ``sigma`` (m)."""
    counter = (np.uint64(episode) << np.uint64(32)) + np.uint64(sent) * np.uint64(8) \
        + np.uint64(_PURPOSE_RANGING)
    z = _mix(np.uint64(key) ^ (counter * _GOLDEN))
    z = _mix(z + (np.uint64(position) + np.uint64(1)) * _GOLDEN)
    u1 = np.float64(z >> np.uint64(32)) * _SCALE
    u2 = np.float64(z & _LOW32) * _SCALE
    rad = math.sqrt(-2.0 * math.log1p(-u1))
    ang = _TWO_PI * u2
    return np.float32(sigma * (rad * math.cos(ang))), np.float32(sigma * (rad * math.sin(ang)))
