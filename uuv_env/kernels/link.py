"""Kernel of the TDMA link layer (:meth:`uuv_env.link.LinkLayer.deliver` with ``tdma``).

:class:`KernelLinkLayer` finds, in one loop per link, the newest packet of every sender that is
complete at every receiver (:func:`uuv_env.medium_access.tdma_newest_packet`), marks the packets
decided this step, spoils those that overlap the receiver's own slots (half-duplex) or a third
vehicle's packet (:func:`uuv_env.medium_access.tdma_blocked`) and keeps the newest delivered
send step, with the numpy functions' operations in the same order. The loss decisions are the
numpy path's own call (the counter-based draws against the loss model's probability at the link
distance, which for the physical and logistic models takes numpy's ``log10``, ``exp`` and
``tanh``), made, as there, only on a step where some packet is decided. Slotted ALOHA and the
broadcast link layer keep the numpy ``deliver``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import link as link_module
from .. import medium_access
from ._jit import inline, jit

__all__ = ["KernelLinkLayer"]


@inline
def _overlaps(a0, a1, tx0, period, duration, eps):
    """:func:`uuv_env.medium_access.overlaps_periodic` of one window."""
    m = max(math.floor((a0 - duration - tx0) / period + eps) + 1.0, 0.0)
    start = tx0 + m * period
    return start < a1 - eps and start + duration > a0 + eps


@jit
def _newest(t, first, dist, max_range, duration, sound_speed, frame, eps, decided, k_out, start_out):
    """Packet index and start (B, N, N) of the newest complete packets; returns whether any
    link has a packet newer than ``decided`` (the diagonal never)."""
    nb, n = dist.shape[0], dist.shape[1]
    anynew = False
    for b in range(nb):
        for i in range(n):
            for j in range(n):
                timing = min(dist[b, i, j], max_range)
                flight = duration + timing / sound_speed
                k = np.int64(math.floor((t[b] - flight - first[j]) / frame + eps))
                k = max(k, np.int64(-1))
                k_out[b, i, j] = k
                start_out[b, i, j] = first[j] + np.float64(k) * frame
                if i != j and k > decided[b, i, j]:
                    anynew = True
    return anynew


@jit
def _decide(k_arr, start, dist, max_range, first, duration, sound_speed, frame, eps, half_duplex,
            link, lost, period, decided, held):
    """Decide the new packets: ``decided`` and ``held`` updated in place."""
    nb, n = dist.shape[0], dist.shape[1]
    for b in range(nb):
        for i in range(n):
            for j in range(n):
                k = k_arr[b, i, j]
                if i == j or not k > decided[b, i, j]:
                    continue
                decided[b, i, j] = k
                timing = min(dist[b, i, j], max_range)
                a0 = start[b, i, j] + timing / sound_speed
                a1 = a0 + duration
                blocked = half_duplex and _overlaps(a0, a1, first[i], frame, duration, eps)
                for m in range(n):
                    if blocked:
                        break
                    if m == i or m == j:
                        continue
                    tx0 = first[m] + min(dist[b, i, m], max_range) / sound_speed
                    blocked = _overlaps(a0, a1, tx0, frame, duration, eps)
                if blocked or not link[b, i, j] > 0 or lost[b, i, j]:
                    continue
                sent = np.int64(np.rint(start[b, i, j] / period))
                if sent > held[b, i, j]:
                    held[b, i, j] = np.int32(sent)


class KernelLinkLayer(link_module.LinkLayer):
    """:class:`uuv_env.link.LinkLayer` whose TDMA ``deliver`` is the kernel above (the other
    media keep the numpy method)."""

    def __init__(self, config, num_envs: int) -> None:
        super().__init__(config, num_envs)
        cfg = config
        medium_access._check_tdma(self.slot, self.duration, self.n)
        if link_module._EPS != medium_access._EPS:
            raise AssertionError("the link layer's and medium access's tolerances differ")
        # 0.0 + slot index * slot: the numpy functions' ``t0 + slot_of * slot_length``
        self._first = 0.0 + np.asarray(self.slot_of, float) * self.slot
        self._consts = (float(cfg.acoustic_max_range), float(self.duration), float(cfg.sound_speed),
                        float(self.frame), float(medium_access._EPS))
        self._k = np.empty((self.num_envs, self.n, self.n), np.int64)
        self._start = np.empty((self.num_envs, self.n, self.n))

    def deliver(self, held, link, step, key, episode, dist, u_delay=None, u_loss=None) -> np.ndarray:
        """As :meth:`uuv_env.link.LinkLayer.deliver`."""
        if self.mode != "tdma":
            return super().deliver(held, link, step, key, episode, dist, u_delay, u_loss)
        max_range, duration, c, frame, eps = self._consts
        t = step * self.period
        dist = np.ascontiguousarray(dist, dtype=np.float64)
        if not _newest(t, self._first, dist, max_range, duration, c, frame, eps, self.decided,
                       self._k, self._start):
            return held
        lost = self._lost(key, episode, step, dist)
        new = np.array(held, np.int32, copy=True)
        _decide(self._k, self._start, dist, max_range, self._first, duration, c, frame, eps,
                bool(self.config.half_duplex), np.ascontiguousarray(link, dtype=np.float64), lost,
                self.period, self.decided, new)
        return new
