"""Fused kernel of the observe stage: own block, gather of the held messages, rotation, clip.

:class:`KernelObservations` is :class:`uuv_env.observations.ObservationBuilder` with ``build``
done in one loop per vehicle: the own block (slot error with navigation drift, withheld without
reference access, rotated into the body frame), the neighbour blocks read straight from the
channel's ring or its stale copies (every delay model and topology, the full layout and the
``max_neighbours`` selection of the nearest linked senders), the design's ``slot_offset``, the
charted obstacles and the clip to the published bounds. It performs the numpy path's float32 and
float64 operations in the same order, with numpy's complex-multiply rounding found by
:mod:`uuv_env.kernels.probe`, so the observations are bit-identical to the numpy path's.
The ranging noise is drawn by :func:`uuv_env.navigation.ranging_noise` (numpy) for every pair
and added in the loop. With a sonar the obstacle blocks are read from its memory in the loop;
the memory itself is updated by :meth:`uuv_env.sonar.Sonar.update` (numpy) before ``build``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import navigation
from ..channel import MESSAGE_WIDTH
from ..comms import offdiag
from ..observations import ObservationBuilder
from ._complex import cmul
from ._jit import inline, jit

__all__ = ["KernelObservations", "supports"]

_F32_INF = np.float32(np.inf)


def supports(config) -> bool:
    """Whether the kernel covers ``config``: every observation option of v0 and v1; not yet the
    plan read from messages nor the send-time ranging of v2 (those run on numpy)."""
    return config.plan_source == "current" and config.ranging_time == "receive"


@inline
def _pair(obs, b, i, at, re, im, c, s, body, fused):
    """An own 2-D vector at ``at``, rotated by -psi in the body frame (complex128, as numpy)."""
    if body:
        re, im = cmul(re, im, c, -s, fused)
    obs[b, i, at] = np.float32(re)
    obs[b, i, at + 1] = np.float32(im)


@inline
def _own(obs, b, i, ku, kv, kr, kc, ks, own_ex, own_ey, kevx, kevy, svel, sacc, pinning, body, fused):
    """``own_ex``, ``own_ey``: the slot error as the vehicle knows it (drift added, withheld
    without reference access; :meth:`KernelObservations._own_error`)."""
    x_c, x_s = kc[b, i], ks[b, i]
    ex, ey = own_ex[b, i], own_ey[b, i]
    obs[b, i, 0] = np.float32(x_c)
    obs[b, i, 1] = np.float32(x_s)
    _pair(obs, b, i, 2, ex, ey, x_c, x_s, body, fused)
    _pair(obs, b, i, 4, kevx[b, i], kevy[b, i], x_c, x_s, body, fused)
    _pair(obs, b, i, 6, svel[b, i, 0], svel[b, i, 1], x_c, x_s, body, fused)
    _pair(obs, b, i, 8, sacc[b, i, 0], sacc[b, i, 1], x_c, x_s, body, fused)
    obs[b, i, 10] = np.float32(ku[b, i])
    obs[b, i, 11] = np.float32(kv[b, i])
    obs[b, i, 12] = np.float32(kr[b, i])
    obs[b, i, 13] = np.float32(pinning[i])


@inline
def _keep_smallest(keys, ids, count, k, key, ident):
    """Insert ``(key, ident)`` into the ascending ``keys[:count]``, keeping at most ``k``; a key
    equal to one already kept goes after it (a stable selection: the earlier ident wins ties).
    Returns the new count."""
    if count == k and not key < keys[k - 1]:
        return count
    at = count if count < k else k - 1
    while at > 0 and key < keys[at - 1]:
        keys[at] = keys[at - 1]
        ids[at] = ids[at - 1]
        at -= 1
    keys[at] = key
    ids[at] = ident
    return count + 1 if count < k else count


@inline
def _nearest(b, i, kx, ky, held, hist, stale, link, step, ring, k, senders, dist):
    """The k linked senders nearest receiver i (ties: lower index); returns how many."""
    n = held.shape[1]
    hx, hy = np.float32(kx[b, i]), np.float32(ky[b, i])
    count = 0
    mask = ring - 1
    for j in range(n):
        if j == i or not link[b, i, j] > 0:
            continue
        h = np.int64(held[b, i, j])
        if h <= np.int64(step[b]) - ring:
            px, py = stale[b, i, j, 0], stale[b, i, j, 1]
        else:
            px, py = hist[b, h & mask, j, 0], hist[b, h & mask, j, 1]
        rx, ry = px - hx, py - hy
        d2 = rx * rx + ry * ry
        if not d2 < _F32_INF:  # NaN or inf: never selected (as the numpy path's bit keys)
            continue
        count = _keep_smallest(dist, senders, count, k, d2, j)
    return count


@inline
def _clip(val, lo, hi):
    """numpy's ``fmax(fmin(val, hi), lo)``: NaN becomes the upper bound."""
    if not val <= hi:
        val = hi
    if val < lo:
        val = lo
    return val


@inline
def _sonar_block(obs, b, i, at, q, got, order, seen, centre, obstacles, px, py, cc, ss, body):
    """Obstacle block ``q`` from the sonar's memory with the numpy path's arithmetic: values
    times ``present`` (so a not-yet-seen obstacle gives signed zeros), padding zeros, and the
    body-frame rotation applied to both."""
    ox = oy = rad = pres = 0.0
    if q < got:
        o = order[q]
        pres = 1.0 if seen[b, i, o] else 0.0
        ox = (centre[b, i, o, 0] - px) * pres
        oy = (centre[b, i, o, 1] - py) * pres
        rad = obstacles[o, 2] * pres
    if body:
        ox, oy = cc * ox + ss * oy, cc * oy - ss * ox
    obs[b, i, at] = np.float32(ox)
    obs[b, i, at + 1] = np.float32(oy)
    obs[b, i, at + 2] = np.float32(rad)
    obs[b, i, at + 3] = np.float32(pres)


@jit
def _build(obs, kin, own_ex, own_ey, svel, sacc, drift, pinning, held, hist, stale, link, step, ring,
           obstacles, low, high, flags, cp, nb_start, nb_size, k, offset_at, id_at, ob_start, n_ob,
           noise_x, noise_y, sonar, seen, centre):
    """``kin``: the tuple of ``KernelObservations._FIELDS`` (each (B, N));
    ``own_ex``, ``own_ey`` (B, N): the own block's slot error; ``flags``: navigating, restricted,
    body, fused, nearest, slot_offset, ranging noise;
    ``noise_x``, ``noise_y`` (B, N, N-1) float32: the ranging noise of every neighbour block;
    ``sonar``: the obstacle blocks come from the sonar's memory ``seen`` (B, N, K) and ``centre``
    (B, N, K, 2) as :meth:`uuv_env.sonar.Sonar.block` builds them."""
    navigating, body, fused, nearest, with_offset, ranging = (  # flags[1] is used by _own_error
        flags[0], flags[2], flags[3], flags[4], flags[5], flags[6])
    kx, ku, kv, kr, kc, ks, kvx, kvy, ky, kex, key, kevx, kevy = kin  # once: no per-access refcounts
    near_d2 = np.empty(max(k, 1), np.float32)
    nbv, n = held.shape[0], held.shape[1]
    mask = ring - 1
    m2 = 2 * MESSAGE_WIDTH
    senders = np.empty(max(k, 1), np.int64)
    order = np.empty(max(n_ob, 1), np.int64)
    surf = np.empty(max(n_ob, 1), np.float64)
    n_obstacles = obstacles.shape[0]
    width = obs.shape[2]
    flat = obs.reshape(-1)
    msg = np.empty(m2, np.float32)
    for b in range(nbv):
        for i in range(n):
            _own(obs, b, i, ku, kv, kr, kc, ks, own_ex, own_ey, kevx, kevy, svel, sacc, pinning, body, fused)
            c32, ms32 = np.float32(kc[b, i]), np.float32(-ks[b, i])
            x32, y32 = np.float32(kx[b, i]), np.float32(ky[b, i])
            vx32, vy32 = np.float32(kvx[b, i]), np.float32(kvy[b, i])
            if nearest:
                count = _nearest(b, i, kx, ky, held, hist, stale, link, step, ring, k, senders, near_d2)
            else:
                count = k
                for q in range(k):
                    senders[q] = q if q < i else q + 1
            base = (b * n + i) * width
            for q in range(k):
                at = nb_start + q * nb_size
                if q >= count:
                    for f in range(nb_size):
                        flat[base + at + f] = _clip(np.float32(0.0), low[at + f], high[at + f])
                    continue
                j = senders[q]
                h = np.int64(held[b, i, j])
                if h <= np.int64(step[b]) - ring:
                    for f in range(m2):
                        msg[f] = stale[b, i, j, f]
                else:
                    hb = h & mask
                    for f in range(m2):
                        msg[f] = hist[b, hb, j, f]
                msg[0] -= x32
                msg[1] -= y32
                msg[2] -= vx32
                msg[3] -= vy32
                if ranging:
                    blk = j if j < i else j - 1
                    msg[0] += noise_x[b, i, blk]
                    msg[1] += noise_y[b, i, blk]
                if body:
                    for p in range(5):
                        msg[2 * p], msg[2 * p + 1] = cmul(msg[2 * p], msg[2 * p + 1], c32, ms32, fused)
                for f in range(m2):
                    flat[base + at + f] = _clip(msg[f], low[at + f], high[at + f])
                o = at + m2
                flat[base + o] = _clip(np.float32(np.int64(step[b]) - h) * cp, low[o], high[o])
                flat[base + o + 1] = _clip(np.float32(link[b, i, j]), low[o + 1], high[o + 1])
                if with_offset:
                    ore = (kx[b, j] - kex[b, j]) - (kx[b, i] - kex[b, i])
                    oim = (ky[b, j] - key[b, j]) - (ky[b, i] - key[b, i])
                    if body:
                        ore, oim = cmul(ore, oim, kc[b, i], -ks[b, i], fused)
                    o = at + offset_at
                    flat[base + o] = _clip(np.float32(ore), low[o], high[o])
                    flat[base + o + 1] = _clip(np.float32(oim), low[o + 1], high[o + 1])
                if nearest:
                    o = at + id_at
                    flat[base + o] = _clip(np.float32(j / (n - 1)), low[o], high[o])
                    flat[base + o + 1] = _clip(np.float32(1.0), low[o + 1], high[o + 1])
            if n_ob:
                px, py = kx[b, i], ky[b, i]
                if navigating:
                    px, py = px + drift[b, i, 0], py + drift[b, i, 1]
                got = 0
                for o in range(n_obstacles):  # stable selection of the n_ob nearest surfaces
                    if sonar:  # remembered centres; not yet seen: +inf (after every seen one)
                        sd = math.hypot(centre[b, i, o, 0] - px, centre[b, i, o, 1] - py) - obstacles[o, 2]
                        if not seen[b, i, o]:
                            sd = math.inf
                    else:
                        sd = math.hypot(obstacles[o, 0] - px, obstacles[o, 1] - py) - obstacles[o, 2]
                    got = _keep_smallest(surf, order, got, n_ob, sd, o)
                for q in range(n_ob):
                    at = ob_start + 4 * q
                    if sonar:
                        _sonar_block(obs, b, i, at, q, got, order, seen, centre, obstacles, px, py,
                                     kc[b, i], ks[b, i], body)
                        continue
                    if q >= got:
                        for f in range(4):
                            obs[b, i, at + f] = 0.0
                        continue
                    o = order[q]
                    ox, oy = obstacles[o, 0] - px, obstacles[o, 1] - py
                    if body:
                        cc, ss = kc[b, i], ks[b, i]
                        ox, oy = cc * ox + ss * oy, cc * oy - ss * ox
                    obs[b, i, at] = np.float32(ox)
                    obs[b, i, at + 1] = np.float32(oy)
                    obs[b, i, at + 2] = np.float32(obstacles[o, 2])
                    obs[b, i, at + 3] = 1.0
            for f in range(nb_start):  # the own block (the neighbours are clipped as written)
                flat[base + f] = _clip(flat[base + f], low[f], high[f])
            for f in range(ob_start, width):
                flat[base + f] = _clip(flat[base + f], low[f], high[f])

def _by_env(channel) -> np.ndarray:
    """The channel's ring as (B, H, N, M): the kernel channel's own array, else a view."""
    by_env = getattr(channel, "history_by_env", None)
    return by_env if by_env is not None else channel.history.transpose(1, 0, 2, 3)


#: the Kinematics attributes handed to the kernel, in this order (unpacked once in ``_build``)
_FIELDS = ("x", "u", "v", "r", "c", "s", "vx", "vy", "y", "ex", "ey", "evx", "evy")
#: the own block as the kernel writes it (checked against the layout at construction)
_OWN = {"heading": slice(0, 2), "slot_error": slice(2, 4), "slot_error_rate": slice(4, 6),
        "slot_velocity": slice(6, 8), "slot_acceleration": slice(8, 10),
        "body_velocity": slice(10, 13), "pinned": slice(13, 14)}


class KernelObservations(ObservationBuilder):
    """:class:`uuv_env.observations.ObservationBuilder` whose ``build`` is one fused loop.

    Args: those of :class:`uuv_env.observations.ObservationBuilder`, and ``fused``: numpy's
    complex-multiply rounding on this machine (:func:`uuv_env.kernels.probe.complex_rounding`).
    """

    def __init__(self, layout, config, num_envs, obstacles, pinning, access, link=1.0,
                 fused: bool = True) -> None:
        super().__init__(layout, config, num_envs, obstacles, pinning, access, link=link)
        if not supports(config):
            raise ValueError("KernelObservations: this configuration has no kernel")
        if dict(layout.own) != _OWN or layout.neighbour["age"].start != 2 * MESSAGE_WIDTH \
                or layout.neighbour["link"].start != 2 * MESSAGE_WIDTH + 1:
            raise AssertionError("the observation layout no longer matches the kernel")
        nb = layout.neighbour
        self._offset_at = nb["slot_offset"].start if layout.slot_offset else -1
        self._id_at = nb["vehicle_id"].start if layout.nearest else -1
        if layout.nearest and nb["present"].start != self._id_at + 1:
            raise AssertionError("vehicle_id and present must be adjacent in the neighbour block")
        self._flags = np.array([self._navigating, self._restricted, self._body, bool(fused),
                                layout.nearest, layout.slot_offset, config.ranging_noise > 0.0])
        self._no_noise = np.zeros((1, 1, 1), np.float32)
        self._no_seen, self._no_centre = np.zeros((1, 1, 1), bool), np.zeros((1, 1, 1, 2))
        self._access = np.ascontiguousarray(access, dtype=np.float64)
        self._pinning = np.ascontiguousarray(pinning, dtype=np.float64)
        self._obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
        self._cp = np.float32(config.control_period)

    def _own_error(self, kin, drift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The own slot error (B, N) x and y with the numpy path's operations: plus the drift
        when navigating, times the reference access when it is restricted."""
        ex, ey = kin.ex, kin.ey
        if self._navigating:
            ex, ey = ex + drift[..., 0], ey + drift[..., 1]
        if self._restricted:
            ex, ey = ex * self._access[None, :], ey * self._access[None, :]
        return np.ascontiguousarray(ex, dtype=np.float64), np.ascontiguousarray(ey, dtype=np.float64)

    def _sonar_memory(self) -> tuple[bool, np.ndarray, np.ndarray]:
        """``(sonar, seen, centre)`` for ``_build``: the sonar's memory, or placeholders without
        a sonar or without obstacles (then the blocks are zeros, as in the numpy path)."""
        if self.sonar is None or not self._obstacles.shape[0]:
            return False, self._no_seen, self._no_centre
        return True, self.sonar.seen, np.ascontiguousarray(self.sonar.centre)

    def build(self, kin, channel, step: np.ndarray, drift: np.ndarray, comm_key: np.ndarray,
              episode: np.ndarray) -> np.ndarray:
        """As :meth:`uuv_env.observations.ObservationBuilder.build`, one fused loop."""
        lay = self.layout
        b, n = kin.x.shape
        obs = np.empty((b, n, lay.size), np.float32)
        cols = tuple(np.ascontiguousarray(getattr(kin, f), dtype=np.float64) for f in _FIELDS)
        f32 = np.float32
        nx = ny = self._no_noise
        if self.config.ranging_noise > 0.0:  # the numpy draws, one per held message and block
            nx, ny = navigation.ranging_noise(comm_key, episode, offdiag(channel.held),
                                              self.config.ranging_noise)
            nx, ny = nx.astype(f32), ny.astype(f32)
        own_ex, own_ey = self._own_error(kin, drift)
        _build(obs, cols, own_ex, own_ey, np.ascontiguousarray(kin.svel, dtype=np.float64),
               np.ascontiguousarray(kin.sacc, dtype=np.float64), drift, self._pinning, channel.held,
               _by_env(channel).view(f32), channel.stale.view(f32), channel.link, step,
               int(channel.ring), self._obstacles, self.low, self.high, self._flags, self._cp,
               lay.neighbour_start, lay.neighbour_size, lay.num_neighbours, self._offset_at,
               self._id_at, lay.obstacle_start, lay.num_obstacles, nx, ny, *self._sonar_memory())
        return obs
