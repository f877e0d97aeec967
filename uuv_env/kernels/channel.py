"""Fused kernels of the communicate stage: distances, delays, losses and the held send steps.

:class:`KernelChannel` is :class:`uuv_env.channel.AcousticChannel` with ``deliver`` done in one
loop per environment: the counter-based hash of :func:`uuv_env.rng.hash_uniform_pair` (the same
SplitMix64 integer arithmetic, so the same draws), the delay of every model of
:func:`uuv_env.comms.delay_steps`, i.i.d. packet loss, the range-limited topology, the "keep
the newest" update, the per-episode delays of ``delay_range`` and the copy of held messages
whose ring slot is about to be overwritten (with ``ranging_time="send"`` also of the receiver's
own position at the send step, ``stale_own``).
With the link layer (``uuv_env/link.py``) the channel keeps the numpy ``deliver`` around
:class:`uuv_env.kernels.link.KernelLinkLayer`, whose TDMA decisions are a kernel; slotted ALOHA
and the broadcast link layer (a modem's time on air, ``message_period``) are outside the cover
(:func:`supports_link`) and keep the numpy channel.
"""

from __future__ import annotations

import math

import numpy as np

from .. import link
from ..channel import MESSAGE_FIELDS, AcousticChannel, message_pair
from ..comms import _PURPOSE_DELAY_LOSS
from ._jit import inline, jit
from .kinematics import PACKED_FIELDS, pack_and_broadcast

__all__ = ["KernelChannel", "distances", "supports_link"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
#: the message entry (complex64) of the sender's position, copied into ``stale_own``
_POSITION_ENTRY = message_pair("x").start


@inline
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@jit
def distances(x, y, out):
    """Vehicle-vehicle distances ``out`` (B, N, N) from positions (B, N), as
    :meth:`uuv_env.kinematics.Kinematics.distances` computes them."""
    nb, n = x.shape
    for b in range(nb):
        for i in range(n):
            for j in range(n):
                dx = x[b, i] - x[b, j]
                dy = y[b, i] - y[b, j]
                out[b, i, j] = math.sqrt(dx * dx + dy * dy)


@jit
def _deliver(held, link, static, dist, step, key, episode, model, tau, cp, depth, jitter,
             max_range, sound_speed, const_d, loss, draw, ranged, comm_range, ring, history, stale,
             per_env, env_delay, send_time, stale_own):
    """Models: 0 none, 1 constant (``const_d`` steps), 2 uniform, 3 acoustic; ``per_env``: each
    environment's own constant delay ``env_delay`` (B,) instead (``delay_range``);
    ``send_time``: also copy the receiver's own position into ``stale_own`` (B, N, N)."""
    nb, n = held.shape[0], held.shape[1]
    scale = 1.0 / 4294967296.0
    low32 = np.uint64(0xFFFFFFFF)
    mask = ring - 1
    for b in range(nb):
        if ranged:
            for i in range(n):
                for j in range(n):
                    link[b, i, j] = static[i, j] * (1.0 if dist[b, i, j] < comm_range else 0.0)
        base = np.uint64(0)
        if draw:
            counter = (np.uint64(episode[b]) << np.uint64(32)) + np.uint64(step[b]) * np.uint64(8) \
                + np.uint64(_PURPOSE_DELAY_LOSS)
            base = _mix(np.uint64(key[b]) ^ (counter * _GOLDEN))
        st = np.int64(step[b])
        for i in range(n):
            for j in range(n):
                u_delay = 0.0
                u_loss = 0.0
                if draw:
                    z = _mix(base + np.uint64(i * n + j + 1) * _GOLDEN)
                    u_delay = np.float64(z >> np.uint64(32)) * scale
                    u_loss = np.float64(z & low32) * scale
                if per_env:
                    d = np.int64(env_delay[b])
                elif model == 0:
                    d = 0
                elif model == 1:
                    d = const_d
                else:
                    if model == 2:
                        seconds = u_delay * tau
                    else:
                        seconds = min(dist[b, i, j], max_range) / sound_speed + tau
                        if jitter > 0.0:
                            seconds = seconds + u_delay * jitter
                    d = min(np.int64(np.int32(math.ceil(seconds / cp - 1e-9))), depth - 1)
                delivered = (link[b, i, j] if ranged else static[i, j]) > 0
                if loss > 0:
                    delivered = delivered and u_loss >= loss
                cand = st - d
                if delivered and cand > held[b, i, j]:
                    held[b, i, j] = cand
                h = np.int64(held[b, i, j])
                if h == st + 1 - ring:
                    stale[b, i, j, :] = history[b, h & mask, j, :]
                    if send_time:
                        stale_own[b, i, j] = history[b, h & mask, i, _POSITION_ENTRY]


def supports_link(config) -> bool:
    """Whether the channel kernels cover ``config``'s link layer: none (the ideal broadcast) or
    TDMA (any modem, loss model and guard); slotted ALOHA and the broadcast link layer do not.
    The receivers' own send-time positions (``ranging_time="send"``) and the per-episode delays
    (``delay_range``) are covered."""
    return not link.active(config) or config.medium_access == "tdma"


class KernelChannel(AcousticChannel):
    """:class:`uuv_env.channel.AcousticChannel` whose ``deliver`` is one fused loop (the ideal
    broadcast path) or the numpy one with the TDMA kernel (:func:`supports_link`)."""

    def __init__(self, config, num_envs: int) -> None:
        super().__init__(config, num_envs)
        if self.link_layer is not None:
            if not supports_link(config):
                raise ValueError(f"KernelChannel: medium_access={config.medium_access!r} has no "
                                 "kernel (only 'tdma' of the link layer, uuv_env/link.py)")
            from .link import KernelLinkLayer

            self.link_layer = KernelLinkLayer(config, num_envs)
        cfg = config
        model = cfg.delay_model
        self._model = ("none", "constant", "uniform", "acoustic").index(model)
        self._const_d = 0
        if model == "constant":
            self._const_d = min(int(np.ceil(cfg.delay_seconds / cfg.control_period - 1e-9)), self.depth - 1)
        self._draw = model == "uniform" or (model == "acoustic" and cfg.delay_jitter > 0) \
            or cfg.packet_loss > 0
        self.link = np.ascontiguousarray(self.link, dtype=np.float64)
        if sorted(MESSAGE_FIELDS) != sorted(PACKED_FIELDS):
            raise AssertionError(f"message fields {MESSAGE_FIELDS}: the broadcast kernel writes "
                                 f"{PACKED_FIELDS}")
        self._no_drift = np.zeros((num_envs, self.n, 2))
        self._no_env_delay = np.zeros(1, np.int32)
        self._no_stale_own = np.zeros((1, 1, 1), np.complex64)

    # The ring is laid out environment-major in memory, ``history_by_env`` (B, H, N, M), so that
    # one environment's messages are close together for the kernels; ``history`` is the
    # (H, B, N, M) view of it that the numpy methods index. A property, not a second attribute:
    # a copy of the channel (pickle, deepcopy: SuperSuit copies every environment so) would
    # otherwise hold two arrays, the kernels writing one and the numpy methods reading the other.
    @property
    def history(self) -> np.ndarray:
        return self.history_by_env.transpose(1, 0, 2, 3)

    @history.setter
    def history(self, value: np.ndarray) -> None:
        self.history_by_env = np.ascontiguousarray(np.asarray(value).transpose(1, 0, 2, 3))

    def deliver(self, step: np.ndarray, key: np.ndarray, episode: np.ndarray,
                dist: np.ndarray) -> None:
        """As :meth:`uuv_env.channel.AcousticChannel.deliver`, one fused loop; with the link
        layer, the numpy method around the TDMA kernel of :mod:`uuv_env.kernels.link`."""
        cfg = self.config
        if self.link_layer is not None:
            super().deliver(step, key, episode, dist)
            self.link = np.ascontiguousarray(self.link, dtype=np.float64)
            return
        _deliver(self.held, self.link, self.static_adjacency, dist, step, key, episode, self._model,
                 float(cfg.delay_seconds), float(cfg.control_period), int(self.depth),
                 float(cfg.delay_jitter), float(cfg.acoustic_max_range), float(cfg.sound_speed),
                 int(self._const_d), float(cfg.packet_loss), self._draw, self._range,
                 float(cfg.comm_range), int(self.ring), self.history_by_env, self.stale,
                 self.episode_delay is not None,
                 self._no_env_delay if self.episode_delay is None else self.episode_delay.reshape(-1),
                 self.stale_own is not None,
                 self._no_stale_own if self.stale_own is None else self.stale_own)

    def _ring_rows(self, held: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`uuv_env.channel.AcousticChannel._ring_rows` for the environment-major ring
        (B H N, M): a view, where the (H, B, N, M) ``history`` would be copied by the reshape."""
        n = self.n
        env = rows // n
        index = (env * self.ring + (held & self._ring_mask)) * n + (rows - env * n)
        return self.history_by_env.reshape(-1, self.history_by_env.shape[-1]), index

    def send(self, step: np.ndarray, kin, drift: np.ndarray | None = None) -> None:
        """As :meth:`uuv_env.channel.AcousticChannel.send`, one fused loop into the ring."""
        pack_and_broadcast(self, step, kin, self._no_drift if drift is None else drift)

    def distances(self, kin) -> np.ndarray:
        """As :meth:`uuv_env.kinematics.Kinematics.distances`, one fused loop."""
        x = np.ascontiguousarray(kin.x)
        out = np.empty(x.shape + (x.shape[1],))
        distances(x, np.ascontiguousarray(kin.y), out)
        return out
