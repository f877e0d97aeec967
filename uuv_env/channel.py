"""The acoustic channel: the message format, the broadcast ring buffer, delays, loss and reads.

The model (delay rounding, "keep the newest", loss, the buffer pre-fill) is described in
:mod:`uuv_env.comms` and docs/model.md, section 2; this module holds the batched state that
implements it for B environments of N vehicles:

- ``history`` (H, B, N, M) complex64: the ring of broadcast messages, indexed by
  ``send_step % H``; H (:func:`ring_length`) is a power of two at least ``depth + 8`` so that
  a held message is normally still in it;
- ``stale`` (B, N, N, M) complex64: a copy of each held message older than the ring (made
  just before its ring slot is overwritten);
- ``held`` (B, N, N) int32: the send step of the message receiver i holds of sender j;
- ``link`` (B, N, N): the current adjacency ``a_ij``;
- ``stale_own`` (B, N, N) complex64, only with ``EnvConfig.ranging_time="send"``: receiver i's
  own position at the send step of the message it holds of j, for held messages older than
  the ring (inside the ring it is read from i's own broadcast at that step).

:meth:`AcousticChannel.nearest` picks, per receiver, the k linked senders nearest by the held
position (the observation's ``max_neighbours`` layout); :meth:`AcousticChannel.held_messages`
and :meth:`AcousticChannel.neighbour_links` then read only those k senders.

A message is ``MESSAGE_FIELDS`` in order, stored as M = 6 complex64 numbers (x + iy pairs), so
that the observation builder can subtract and rotate 2-D vectors with one complex operation.
"""

from __future__ import annotations

import numpy as np

from . import comms, link
from .comms import offdiag
from .kinematics import Kinematics

__all__ = ["AcousticChannel", "MESSAGE_FIELDS", "MESSAGE_WIDTH", "MESSAGE_VECTORS", "message_pair",
           "RING_MARGIN", "ring_length", "ring_bytes"]

#: Fields of one broadcast message, world frame. A vehicle that may not know the reference
#: sends zeros as its slot error and rate; the slot error it sends includes its navigation drift.
MESSAGE_FIELDS = ("x", "y", "vx", "vy", "ex", "ey", "evx", "evy", "cos_psi", "sin_psi", "r", "pinned")
#: complex64 entries per message (2-D vectors packed as x + iy)
MESSAGE_WIDTH = len(MESSAGE_FIELDS) // 2
#: the 2-D vectors of a message (rotated into a receiver's body frame); (r, pinned) is not one
MESSAGE_VECTORS = (("x", "y"), ("vx", "vy"), ("ex", "ey"), ("evx", "evy"), ("cos_psi", "sin_psi"))

_INDEX = {name: i for i, name in enumerate(MESSAGE_FIELDS)}
# message field -> Kinematics attribute it is sent from ("pinned" comes from the config)
_SOURCE = {"x": "x", "y": "y", "vx": "vx", "vy": "vy", "ex": "ex", "ey": "ey", "evx": "evx",
           "evy": "evy", "cos_psi": "c", "sin_psi": "s", "r": "r"}
_PACK = tuple((_INDEX[name], attr) for name, attr in _SOURCE.items())
#: Steps the ring keeps beyond the deepest delay.
RING_MARGIN = 8


def ring_length(depth: int) -> int:
    """Length H of the ring for messages up to ``depth - 1`` steps old: the smallest power of
    two >= ``depth + RING_MARGIN`` (a power of two, so that ``send_step % H`` is a mask)."""
    return 1 << (int(depth) + RING_MARGIN - 1).bit_length()


def ring_bytes(depth: int, n: int, send_time: bool = False) -> int:
    """Bytes per environment of the ring (H x ``n`` messages) and of the copies of held
    messages older than it (``n`` x ``n`` messages): what :class:`AcousticChannel` allocates
    as ``history`` and ``stale``; with ``send_time`` (``EnvConfig.ranging_time="send"``) also
    the receivers' positions at those messages' send times (``stale_own``, ``n`` x ``n``)."""
    item = np.dtype(np.complex64).itemsize
    own = n * n * item if send_time else 0
    return (ring_length(depth) * n + n * n) * MESSAGE_WIDTH * item + own


def message_pair(first: str, last: str | None = None) -> slice:
    """Complex entries of the message covering the fields ``first`` .. ``last`` (inclusive;
    default ``first`` and the field after it, one 2-D vector)."""
    i = _INDEX[first]
    j = _INDEX[last] if last is not None else i + 1
    if i % 2 or j % 2 == 0:
        raise ValueError(f"message fields {first!r}..{last!r} do not span whole complex entries")
    return slice(i // 2, (j + 1) // 2)


_POSITION = message_pair("x")
_VELOCITY = message_pair("vx")
_SENT_ERROR = slice(_INDEX["ex"], _INDEX["evy"] + 1)  # float columns zeroed without the reference
_ROTATED = message_pair(MESSAGE_VECTORS[0][0], MESSAGE_VECTORS[-1][1])
_INF_BITS = int(np.array(np.inf, np.float32).view(np.int32))  # int32 bits of float32 +inf
_SENDER_BITS = 8  # a sender index fits in 8 bits (config.MAX_VEHICLES = 256)


class AcousticChannel:
    """Batched broadcast channel of B environments x N vehicles (state described above).

    Args:
        config: the :class:`uuv_env.config.EnvConfig` (topology, delay, loss, pinning).
        num_envs: B.
    """

    def __init__(self, config, num_envs: int) -> None:
        self.config = config
        self.num_envs = b = int(num_envs)
        self.n = n = config.num_vehicles
        self.static_adjacency = comms.static_adjacency(config.topology, n, config.adjacency)
        self.pinning = comms.pinning_vector(config.pinned_indices, n)
        #: 1 for vehicles that know the reference position (they send their slot error), else 0
        self.access = config.knows_reference
        self._restricted = config.reference_access == "pinned"
        self._navigating = config.nav_drift > 0.0
        self._range = config.topology == "range"
        self.depth = config.delay_steps_max + 1
        self.ring = ring_length(self.depth)
        self._ring_mask = self.ring - 1
        m = MESSAGE_WIDTH
        self.history = np.zeros((self.ring, b, n, m), np.complex64)
        self.stale = np.zeros((b, n, n, m), np.complex64)
        self.held = np.zeros((b, n, n), np.int32)
        self.link = np.repeat(self.static_adjacency[None], b, axis=0)
        #: the link layer (``uuv_env/link.py``) when the config asks for more than the ideal broadcast
        self.link_layer = link.LinkLayer(config, b) if link.active(config) else None
        # flat row b * N + j of sender j in the ring, for every (receiver, sender) pair, and for
        # the neighbour blocks (senders other than the receiver, in index order)
        self._rows_all = np.arange(b)[:, None, None] * n + np.arange(n)[None, None, :]
        others = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64)
        self._rows_off = (np.arange(b)[:, None, None] * n + others[None]).astype(np.int32)
        k = config.max_neighbours
        self._gather_buf = np.empty((b, n, n - 1 if k is None else min(k, n - 1), m), np.complex64)
        self.stale_own = np.zeros((b, n, n), np.complex64) if config.ranging_time == "send" else None
        #: per-environment constant delay in steps (``EnvConfig.delay_range``), drawn at reset
        self.episode_delay = np.zeros((b, 1, 1), np.int32) if config.delay_range is not None else None
        #: link weights of the neighbour blocks when the topology does not change (not "range")
        self.static_links = None if self._range else \
            offdiag(self.static_adjacency[None])[0].astype(np.float32)

    # ------------------------------------------------------------------ sending
    def pack(self, kin: Kinematics, drift: np.ndarray | None = None) -> np.ndarray:
        """Messages (B, N, M) complex64 of the vehicles in ``kin``; ``.view(np.float32)`` gives
        ``MESSAGE_FIELDS`` in order. ``drift`` (B, N, 2): navigation drift of each vehicle's
        own position fix (added to the slot error it sends)."""
        out = np.empty(kin.x.shape + (MESSAGE_WIDTH,), np.complex64)
        f = out.view(np.float32)
        for col, attr in _PACK:
            f[..., col] = getattr(kin, attr)
        f[..., _INDEX["pinned"]] = self.pinning[None, :]
        if self._navigating and drift is not None:
            f[..., _INDEX["ex"]] = kin.ex + drift[..., 0]
            f[..., _INDEX["ey"]] = kin.ey + drift[..., 1]
        if self._restricted:
            f[..., _SENT_ERROR] *= self.access[None, :, None].astype(np.float32)
        return out

    def reset(self, b: int, message: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Start environment ``b``: every link holds ``message`` (N, M), the initial broadcast
        (never zeros); ``x, y`` (N,) positions for a range-limited topology."""
        self.history[:, b] = message[None]
        self.stale[b] = message[None, :, :]
        self.held[b] = 0
        if self.stale_own is not None:
            self.stale_own[b] = message[:, _POSITION.start][:, None]
        self.link[b] = self.static_adjacency
        if self.link_layer is not None:
            self.link_layer.reset(b)
        if self._range:
            xb, yb = x[None], y[None]
            dist = np.hypot(xb[:, :, None] - xb[:, None, :], yb[:, :, None] - yb[:, None, :])
            self.link[[b]] = comms.range_adjacency(self.static_adjacency, dist, self.config.comm_range)

    def draw_delay(self, b: int, rng: np.random.Generator) -> float:
        """Environment ``b``'s delay for the new episode, U(``delay_range``) seconds from ``rng``
        (rounded up to whole control periods like every delay); returns the seconds drawn."""
        lo, hi = self.config.delay_range
        seconds = float(rng.uniform(lo, hi))
        self.episode_delay[b] = comms.delay_steps("constant", seconds, self.config.control_period,
                                                  self.depth)
        return seconds

    def send(self, step: np.ndarray, kin: Kinematics, drift: np.ndarray | None = None) -> None:
        """Every vehicle broadcasts its message (``pack(kin, drift)``) at ``step`` (B,)."""
        self.broadcast(step, self.pack(kin, drift))

    def broadcast(self, step: np.ndarray, message: np.ndarray) -> None:
        """Every vehicle sends ``message`` (B, N, M) at ``step`` (B,)."""
        self.history[step & self._ring_mask, np.arange(self.num_envs)] = message

    # ------------------------------------------------------------------ receiving
    def distances(self, kin: Kinematics) -> np.ndarray:
        """Vehicle-vehicle distances (B, N, N) of ``kin`` (what ``deliver`` and the metrics use)."""
        return kin.distances()

    def deliver(self, step: np.ndarray, key: np.ndarray, episode: np.ndarray,
                dist: np.ndarray) -> None:
        """Links from the distances ``dist`` (B, N, N), then delays and losses of this step:
        each receiver keeps the newest message that has arrived."""
        cfg = self.config
        if self._range:
            self.link = comms.range_adjacency(self.static_adjacency, dist, cfg.comm_range)
        model = cfg.delay_model
        needs_draw = model == "uniform" or (model == "acoustic" and cfg.delay_jitter > 0) \
            or cfg.packet_loss > 0 or cfg.loss_model != "iid"
        u_delay = u_loss = None
        if needs_draw:
            u_delay, u_loss = comms.draw_link_randomness(key, episode, step, self.n)
        if self.link_layer is not None:
            self.held = self.link_layer.deliver(self.held, self.link, step, key, episode, dist,
                                                u_delay, u_loss)
        else:
            d = self.episode_delay if self.episode_delay is not None else \
                comms.delay_steps(model, cfg.delay_seconds, cfg.control_period, self.depth,
                                  u_delay=u_delay, dist=dist, sound_speed=cfg.sound_speed,
                                  jitter=cfg.delay_jitter, max_range=cfg.acoustic_max_range)
            delivered = self.link > 0
            if cfg.packet_loss > 0:
                delivered = delivered & (u_loss >= cfg.packet_loss)
            self.held = comms.update_held(self.held, step, d, delivered)
        # Held messages whose ring slot the next broadcast overwrites: keep a copy.
        expiring = self.held == (step[:, None, None] + 1 - self.ring)
        if expiring.any():
            bi, ri, si = np.nonzero(expiring)
            self.stale[bi, ri, si] = self.history[self.held[bi, ri, si] % self.ring, bi, si]
            if self.stale_own is not None:
                self.stale_own[bi, ri, si] = self.history[self.held[bi, ri, si] % self.ring, bi, ri,
                                                          _POSITION.start]

    def _ring_rows(self, held: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ring as rows of messages (H B N, M) and the row of each held message (send step
        ``held``, flat sender row ``rows`` = b N + j)."""
        return self.history.reshape(-1, MESSAGE_WIDTH), \
            (held & self._ring_mask) * np.int32(self.num_envs * self.n) + rows

    def _gather(self, held: np.ndarray, rows: np.ndarray, step: np.ndarray,
                out: np.ndarray | None = None, senders: np.ndarray | None = None) -> np.ndarray:
        """Held messages (``held`` (B, N, N), its neighbour blocks (B, N, N-1), or the blocks
        of ``senders`` (B, N, k)): from the ring, or from ``stale`` when older than the ring."""
        flat, index = self._ring_rows(held, rows)
        g = np.take(flat, index, axis=0, out=out)
        old = held <= (step[:, None, None] - self.ring)
        if old.any():
            if senders is not None:
                bi, ri, ki = np.nonzero(old)
                g[old] = self.stale[bi, ri, senders[bi, ri, ki]]
            else:
                g[old] = (self.stale if held.shape[-1] == self.n else offdiag(self.stale))[old]
        return g

    def nearest(self, step: np.ndarray, x: np.ndarray, y: np.ndarray,
                k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k linked senders nearest each receiver by the distance it knows.

        The distance is that of the held message's position to the receiver's position ``x, y``
        (B, N) now (float32, as in the observation); ties go to the lower sender index.
        Returns ``senders`` (B, N, k) int64, nearest first, and ``present`` (B, N, k) bool:
        False where fewer than k senders are linked (the sender index there is meaningless).
        Reads one complex number per pair; ``k`` must be in [1, N - 1]."""
        n, b = self.n, self.num_envs
        if not 1 <= k <= n - 1:
            raise ValueError(f"nearest: k={k}: expected an integer in [1, {n - 1}]")
        entry = ((self.held & self._ring_mask) * np.int32(b * n) + self._rows_all) * MESSAGE_WIDTH
        pos = np.take(self.history.reshape(-1), entry + _POSITION.start)  # (B, N, N) complex64
        old = self.held <= (step[:, None, None] - self.ring)
        if old.any():
            pos[old] = self.stale[..., _POSITION.start][old]
        here = (x + 1j * y).astype(np.complex64)
        rel = pos - here[..., None]
        d2 = np.fmin(rel.real * rel.real + rel.imag * rel.imag, np.float32(np.inf))  # NaN -> inf
        key = d2.view(np.int32).astype(np.int64)
        link = self.link if self.static_links is None else self.static_adjacency[None]
        if not link.all():
            key[np.broadcast_to(link <= 0, key.shape)] = _INF_BITS
        diag = np.arange(n)
        key[:, diag, diag] = _INF_BITS + 1  # never the receiver itself
        key <<= _SENDER_BITS
        key |= diag
        if k < n:
            key = np.partition(key, k - 1, axis=-1)[..., :k]
        key.sort(axis=-1)
        senders = key & ((1 << _SENDER_BITS) - 1)
        present = (key >> _SENDER_BITS) < _INF_BITS
        return senders, present

    def known(self, step: np.ndarray) -> np.ndarray:
        """Message (B, N, N, 12) float32 that each receiver i holds of each sender j at
        ``step`` (B,), fields ``MESSAGE_FIELDS`` (world frame)."""
        return self._gather(self.held, self._rows_all, step).view(np.float32)

    def held_messages(self, step: np.ndarray, senders: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The neighbour blocks' messages and send steps at ``step`` (B,): (B, N, N-1, M)
        complex64 and (B, N, N-1) int32, senders in index order skipping the receiver; or,
        given ``senders`` (B, N, k) (from :meth:`nearest`), those senders' (B, N, k, M) and
        (B, N, k).

        The messages are written into a scratch array that the next call overwrites (the
        observation builder works on it in place)."""
        if senders is None:
            held = offdiag(self.held)
            return self._gather(held, self._rows_off, step, out=self._gather_buf), held
        held = np.take_along_axis(self.held, senders, axis=-1)
        rows = (np.arange(self.num_envs)[:, None, None] * self.n + senders).astype(np.int32)
        if self._gather_buf.shape[2] != senders.shape[-1]:
            self._gather_buf = np.empty(senders.shape + (MESSAGE_WIDTH,), np.complex64)
        return self._gather(held, rows, step, out=self._gather_buf, senders=senders), held

    def own_at_send(self, step: np.ndarray, held: np.ndarray,
                    senders: np.ndarray | None = None) -> np.ndarray:
        """Each receiver's own position (B, N, k) complex64 at the send steps ``held`` (B, N, k)
        of its neighbour blocks (``senders`` as in :meth:`held_messages`; None: every other
        vehicle in index order): its own broadcast of that step from the ring, or the copy
        kept in ``stale_own`` when older (needs ``EnvConfig.ranging_time="send"``)."""
        if self.stale_own is None:
            raise RuntimeError("own_at_send needs EnvConfig.ranging_time='send'")
        own_rows = np.broadcast_to(self._rows_all.transpose(0, 2, 1), held.shape)  # b N + i: the receiver
        flat, index = self._ring_rows(held, own_rows)
        out = flat[index, _POSITION.start]
        old = held <= (step[:, None, None] - self.ring)
        if old.any():
            stale = self.stale_own
            if senders is None:
                out[old] = offdiag(stale)[old]
            else:
                bi, ri, ki = np.nonzero(old)
                out[old] = stale[bi, ri, senders[bi, ri, ki]]
        return out

    def neighbour_links(self, senders: np.ndarray | None = None) -> np.ndarray:
        """Link weights ``a_ij`` of the neighbour blocks (B or 1, N, N-1), or of the blocks of
        ``senders`` (B, N, k)."""
        if senders is not None:
            link = self.link if self.static_links is None else self.static_adjacency[None]
            link = np.broadcast_to(link, (senders.shape[0],) + link.shape[1:])
            return np.take_along_axis(link, senders, axis=-1)
        return self.static_links[None] if self.static_links is not None else offdiag(self.link)
