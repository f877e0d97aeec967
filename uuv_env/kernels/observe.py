"""Fused kernel of the observe stage: own block, gather of the held messages, rotation, clip.

:class:`KernelObservations` is :class:`uuv_env.observations.ObservationBuilder` with ``build``
done in one loop per vehicle: the own block (slot error with navigation drift, withheld without
reference access, rotated into the body frame), the neighbour blocks read straight from the
channel's ring or its stale copies (every delay model and topology, the full layout and the
``max_neighbours`` selection of the nearest linked senders), the design's ``slot_offset``, the
charted obstacles, v2's send-time ranging (``ranging_time="send"``) and plan through messages
(``plan_source="messages"``: the plan each vehicle knows and each leader's broadcast read from
the reference bank by :mod:`uuv_env.kernels.plan_bank`, or from a fixed reference by
:mod:`uuv_env.plan_view`, numpy, and rotated and written in the loop) and the clip
to the published bounds. It performs the numpy path's float32 and float64 operations in the
same order, with numpy's complex-multiply rounding found by :mod:`uuv_env.kernels.probe`, so
the observations are bit-identical to the numpy path's.
The ranging noise is drawn in the loop (:mod:`uuv_env.kernels.noise`, each receiver's blocks
before its neighbour loop) where numpy's ``log1p`` is the C library's, else by
:func:`uuv_env.navigation.ranging_noise` (numpy) for every pair and added in the loop. A
leader's broadcast plan is evaluated once per environment and send step
(:func:`uuv_env.kernels.plan_bank.broadcast_kept`), and each neighbour block prefetches the
next environment's held message there (:func:`uuv_env.kernels._jit.prefetch`; neither changes
a value). With a sonar the obstacle blocks are read from its memory in the loop;
the memory itself is updated by :meth:`uuv_env.sonar.Sonar.update` (numpy) before ``build``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import navigation
from ..comms import offdiag
from ..manoeuvres import ReferenceBank
from ..observations import ObservationBuilder
from ._complex import cmul
from ._jit import inline, jit, prefetch
from .observe_layout import (_AGE, _BODY_VELOCITY, _FROM_MESSAGE, _HEADING, _LINK, _MSG_FLOATS,
                             _MSG_ROTATED_START, _MSG_ROTATED_STOP, _MSG_VX, _MSG_VY, _MSG_X, _MSG_Y,
                             _OB_POSITION, _OB_PRESENT, _OB_RADIUS, _OB_SIZE, _PINNED, _SLOT_ACCELERATION,
                             _SLOT_ERROR, _SLOT_ERROR_RATE, _SLOT_VELOCITY, KernelFlags, KernelOffsets,
                             kernel_offsets)
from .noise import ranging_draws
from .plan_bank import broadcast_kept, known_plan

__all__ = ["KernelObservations", "KernelOffsets", "kernel_offsets", "supports"]

_F32_INF = np.float32(np.inf)
#: a send step no held message has (int32 steps): the noise cache's empty entry
_NO_DRAW = np.int64(-(2 ** 62))



def supports(config) -> bool:
    """Whether the kernel covers ``config``: every observation option of v0, v1 and v2 but the
    plan through messages together with ``max_neighbours`` (that pair runs on numpy)."""
    return config.plan_source == "current" or config.max_neighbours is None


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
    obs[b, i, _HEADING] = np.float32(x_c)
    obs[b, i, _HEADING + 1] = np.float32(x_s)
    _pair(obs, b, i, _SLOT_ERROR, ex, ey, x_c, x_s, body, fused)
    _pair(obs, b, i, _SLOT_ERROR_RATE, kevx[b, i], kevy[b, i], x_c, x_s, body, fused)
    _pair(obs, b, i, _SLOT_VELOCITY, svel[b, i, 0], svel[b, i, 1], x_c, x_s, body, fused)
    _pair(obs, b, i, _SLOT_ACCELERATION, sacc[b, i, 0], sacc[b, i, 1], x_c, x_s, body, fused)
    obs[b, i, _BODY_VELOCITY] = np.float32(ku[b, i])
    obs[b, i, _BODY_VELOCITY + 1] = np.float32(kv[b, i])
    obs[b, i, _BODY_VELOCITY + 2] = np.float32(kr[b, i])
    obs[b, i, _PINNED] = np.float32(pinning[i])


@inline
def _as_complex(x, y, fused):
    """numpy's ``x + 1j * y`` of two float64 (the signed zeros included)."""
    re, im = cmul(0.0, 1.0, y, 0.0, fused)
    return x + re, 0.0 + im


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
            px, py = stale[b, i, j, _MSG_X], stale[b, i, j, _MSG_Y]
        else:
            px, py = hist[b, h & mask, j, _MSG_X], hist[b, h & mask, j, _MSG_Y]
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
    obs[b, i, at + _OB_POSITION] = np.float32(ox)
    obs[b, i, at + _OB_POSITION + 1] = np.float32(oy)
    obs[b, i, at + _OB_RADIUS] = np.float32(rad)
    obs[b, i, at + _OB_PRESENT] = np.float32(pres)


@jit
def _build(obs, kin, own_ex, own_ey, svel, sacc, drift, pinning, held, hist, stale, link, step, ring,
           obstacles, low, high, flags, cp, lay, k, n_ob, noise_x, noise_y, sonar, seen, centre,
           stale_own, delta, turn, plan_fields, table, period, steps, comm_key, episode, sigma,
           cache_h, cache_v, cache_key, cache_ep, use_cache):
    """``kin``: the tuple of ``KernelObservations._FIELDS`` (each (B, N)); ``lay``: where each
    field sits (:class:`KernelOffsets`); ``k``, ``n_ob``: neighbour and obstacle blocks;
    ``own_ex``, ``own_ey`` (B, N): the own block's slot error; ``flags``: :class:`KernelFlags`;
    ``noise_x``, ``noise_y`` (B, N, N-1) float32: the ranging noise of every neighbour block
    (with ``draw`` drawn in the kernel instead from ``comm_key``, ``episode`` (B,) and ``sigma``);
    ``sonar``: the obstacle blocks come from the sonar's memory ``seen`` (B, N, K) and ``centre``
    (B, N, K, 2) as :meth:`uuv_env.sonar.Sonar.block` builds them. With ``send_time``
    (``ranging_time="send"``) the position is taken relative to the receiver's own broadcast of
    the send step (the ring, or ``stale_own`` (B, N, N, 2) when older). With ``plan`` (the plan
    through messages) the design offset is ``delta`` (B, N, 2) rotated by each receiver's plan
    heading ``turn`` (B, N, 2: cos, sin as numpy's ``exp(1j h)``), and ``plan_fields``
    (B, N, N-1, 6) are the broadcast plan of every neighbour block, world frame; with ``bank``
    the broadcast plan is evaluated in the kernel from the reference bank's ``table`` (``period``,
    ``steps``: its grid, :mod:`uuv_env.kernels.plan_bank`) and ``plan_fields`` is not read.
    With ``use_cache`` the drawn noise is kept between calls: ``cache_v`` (B, N, N-1, 2) float32
    holds the draw of the send step ``cache_h`` (B, N, N-1) int64 of each neighbour block, valid
    for the comms key ``cache_key`` (B,) and episode ``cache_ep`` (B,) of its environment; a
    block whose held message is still the one drawn for is read back instead of drawn again
    (the draw is a function of key, episode, send step and block alone, so the value is the
    same)."""
    navigating, body, fused, nearest, with_offset, ranging, send_time, plan, bank, draw = flags
    nb_start, nb_size, offset_at, id_at, present_at, ob_start, plan_at = lay
    kx, ku, kv, kr, kc, ks, kvx, kvy, ky, kex, key, kevx, kevy = kin  # once: no per-access refcounts
    near_d2 = np.empty(max(k, 1), np.float32)
    nbv, n = held.shape[0], held.shape[1]
    mask = ring - 1
    m2 = _MSG_FLOATS
    senders = np.empty(max(k, 1), np.int64)
    order = np.empty(max(n_ob, 1), np.int64)
    surf = np.empty(max(n_ob, 1), np.float64)
    n_obstacles = obstacles.shape[0]
    width = obs.shape[2]
    flat = obs.reshape(-1)
    msg = np.empty(m2, np.float32)
    pf = np.zeros(6)
    drawn = np.empty((max(k, 1), 2), np.float32)
    kept_h, kept = np.empty(ring, np.int64), np.empty((ring, 6))  # broadcast_kept's plans
    for b in range(nbv):
        kept_h[:] = _NO_DRAW  # no plan kept for this environment yet
        if use_cache and (cache_key[b] != comm_key[b] or cache_ep[b] != episode[b]):
            cache_h[b] = _NO_DRAW  # another episode: nothing drawn for it yet
            cache_key[b], cache_ep[b] = comm_key[b], episode[b]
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
            if ranging and draw:  # the draws of every block first (uuv_env/kernels/noise.py)
                ranging_draws(b, i, count, senders, held, comm_key, episode, sigma, cache_h, cache_v,
                              use_cache, drawn)
            for q in range(k):
                at = nb_start + q * nb_size
                if q >= count:
                    for f in range(nb_size):
                        flat[base + at + f] = _clip(np.float32(0.0), low[at + f], high[at + f])
                    continue
                j = senders[q]
                h = np.int64(held[b, i, j])
                if b + 1 < nbv:  # ask early for the next environment's message (and plan) there
                    h1 = np.int64(held[b + 1, i, j])
                    prefetch(hist, (b + 1, h1 & mask, j, 0))
                    prefetch(hist, (b + 1, h1 & mask, j, m2 - 1))
                    if bank and pinning[j] > 0:
                        prefetch(table, (b + 1, min(max(h1, 0), steps), 0))
                        prefetch(table, (b + 1, min(max(h1, 0), steps) + 1, 4))
                if h <= np.int64(step[b]) - ring:
                    for f in range(m2):
                        msg[f] = stale[b, i, j, f]
                else:
                    hb = h & mask
                    for f in range(m2):
                        msg[f] = hist[b, hb, j, f]
                if send_time:  # p_j(t_s) - p_i(t_s): the receiver's own broadcast of that step
                    if h <= np.int64(step[b]) - ring:
                        msg[_MSG_X] -= stale_own[b, i, j, 0]
                        msg[_MSG_Y] -= stale_own[b, i, j, 1]
                    else:
                        msg[_MSG_X] -= hist[b, h & mask, i, _MSG_X]
                        msg[_MSG_Y] -= hist[b, h & mask, i, _MSG_Y]
                else:
                    msg[_MSG_X] -= x32
                    msg[_MSG_Y] -= y32
                msg[_MSG_VX] -= vx32
                msg[_MSG_VY] -= vy32
                if ranging and draw:
                    nx, ny = drawn[q, 0], drawn[q, 1]
                elif ranging:
                    blk = j if j < i else j - 1
                    nx, ny = noise_x[b, i, blk], noise_y[b, i, blk]
                if ranging:
                    msg[_MSG_X] += nx
                    msg[_MSG_Y] += ny
                if body:
                    for p in range(_MSG_ROTATED_START, _MSG_ROTATED_STOP):
                        msg[2 * p], msg[2 * p + 1] = cmul(msg[2 * p], msg[2 * p + 1], c32, ms32, fused)
                o = at + _FROM_MESSAGE
                for f in range(m2):
                    flat[base + o + f] = _clip(msg[f], low[o + f], high[o + f])
                o = at + _AGE
                flat[base + o] = _clip(np.float32(np.int64(step[b]) - h) * cp, low[o], high[o])
                o = at + _LINK
                flat[base + o] = _clip(np.float32(link[b, i, j]), low[o], high[o])
                if with_offset and plan:  # the design, rotated by the plan heading the receiver knows
                    djr, dji = _as_complex(delta[b, j, 0], delta[b, j, 1], fused)
                    dir_, dii = _as_complex(delta[b, i, 0], delta[b, i, 1], fused)
                    ore, oim = cmul(djr - dir_, dji - dii, turn[b, i, 0], turn[b, i, 1], fused)
                    if body:
                        ore, oim = cmul(ore, oim, kc[b, i], -ks[b, i], fused)
                    o = at + offset_at
                    flat[base + o] = _clip(np.float32(ore), low[o], high[o])
                    flat[base + o + 1] = _clip(np.float32(oim), low[o + 1], high[o + 1])
                elif with_offset:
                    ore = (kx[b, j] - kex[b, j]) - (kx[b, i] - kex[b, i])
                    oim = (ky[b, j] - key[b, j]) - (ky[b, i] - key[b, i])
                    if body:
                        ore, oim = cmul(ore, oim, kc[b, i], -ks[b, i], fused)
                    o = at + offset_at
                    flat[base + o] = _clip(np.float32(ore), low[o], high[o])
                    flat[base + o + 1] = _clip(np.float32(oim), low[o + 1], high[o + 1])
                if plan:  # the plan the sender broadcast (zeros unless a leader)
                    if not bank:
                        pf[:] = plan_fields[b, i, q, :]
                    elif pinning[j] > 0:
                        broadcast_kept(table, b, h, period, steps, kept_h, kept, pf)
                    else:
                        pf[:] = 0.0
                    hre, him = pf[0], pf[1]
                    if body:
                        hre, him = _as_complex(hre, him, fused)
                        hre, him = cmul(hre, him, kc[b, i], -ks[b, i], fused)
                    o = at + plan_at
                    flat[base + o] = _clip(np.float32(hre), low[o], high[o])
                    flat[base + o + 1] = _clip(np.float32(him), low[o + 1], high[o + 1])
                    for f in range(2, 6):
                        flat[base + o + f] = _clip(np.float32(pf[f]), low[o + f], high[o + f])
                if nearest:
                    o = at + id_at
                    flat[base + o] = _clip(np.float32(j / (n - 1)), low[o], high[o])
                    o = at + present_at
                    flat[base + o] = _clip(np.float32(1.0), low[o], high[o])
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
                    at = ob_start + _OB_SIZE * q
                    if sonar:
                        _sonar_block(obs, b, i, at, q, got, order, seen, centre, obstacles, px, py,
                                     kc[b, i], ks[b, i], body)
                        continue
                    if q >= got:
                        for f in range(_OB_SIZE):
                            obs[b, i, at + f] = 0.0
                        continue
                    o = order[q]
                    ox, oy = obstacles[o, 0] - px, obstacles[o, 1] - py
                    if body:
                        cc, ss = kc[b, i], ks[b, i]
                        ox, oy = cc * ox + ss * oy, cc * oy - ss * ox
                    obs[b, i, at + _OB_POSITION] = np.float32(ox)
                    obs[b, i, at + _OB_POSITION + 1] = np.float32(oy)
                    obs[b, i, at + _OB_RADIUS] = np.float32(obstacles[o, 2])
                    obs[b, i, at + _OB_PRESENT] = 1.0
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
_EVX = _FIELDS.index("evx")  # evx, evy: replaced by the plan's with the plan through messages




class KernelObservations(ObservationBuilder):
    """:class:`uuv_env.observations.ObservationBuilder` whose ``build`` is one fused loop.

    Args: those of :class:`uuv_env.observations.ObservationBuilder`, ``fused``: numpy's
    complex-multiply rounding on this machine (:func:`uuv_env.kernels.probe.complex_rounding`),
    and ``draws``: the kernel draws the ranging noise itself (:mod:`uuv_env.kernels.noise`;
    where :func:`uuv_env.kernels.probe.log1p_matches`), else it adds the numpy function's.
    """

    #: keep the kernel's ranging draws between steps (``_build``'s ``use_cache``; off: every
    #: block drawn anew each step, the same values, for measuring what keeping them saves)
    keep_draws: bool = True

    def __init__(self, layout, config, num_envs, obstacles, pinning, access, link=1.0,
                 fused: bool = True, draws: bool = False) -> None:
        super().__init__(layout, config, num_envs, obstacles, pinning, access, link=link)
        if not supports(config):
            raise ValueError("KernelObservations: this configuration has no kernel")
        self._offsets = kernel_offsets(layout)
        self._flags = KernelFlags(self._navigating, self._body, bool(fused), layout.nearest,
                                  layout.slot_offset, config.ranging_noise > 0.0, self._send_time,
                                  bool(self._plan), False, bool(draws))
        self._no_noise = np.zeros((1, 1, 1), np.float32)
        self._no_stale_own = np.zeros((1, 1, 1, 2), np.float32)
        self._no_delta, self._no_fields = np.zeros((1, 1, 2)), np.zeros((1, 1, 1, 6))
        self._no_table = np.zeros((1, 2, 5))
        self._no_seen, self._no_centre = np.zeros((1, 1, 1), bool), np.zeros((1, 1, 1, 2))
        self._access = np.ascontiguousarray(access, dtype=np.float64)
        self._pinning = np.ascontiguousarray(pinning, dtype=np.float64)
        self._obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
        self._cp = np.float32(config.control_period)
        self._cache = self._noise_cache(num_envs, config.num_vehicles,
                                        bool(draws) and config.ranging_noise > 0.0)

    @staticmethod
    def _noise_cache(b: int, n: int, on: bool) -> tuple[np.ndarray, ...]:
        """The kept ranging draws of ``_build`` (send steps, values, comms key and episode of
        each environment) for B = ``b``, or placeholders when the kernel draws no noise."""
        if not on:
            b = n = 2
        h = np.full((b, n, n - 1), _NO_DRAW, np.int64)
        return h, np.zeros((b, n, n - 1, 2), np.float32), np.zeros(b, np.uint64), np.full(b, -1, np.int64)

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

    def _plan_view(self, kin, channel, step: np.ndarray, delta: np.ndarray
                   ) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray, bool]:
        """With the plan through messages: the own slot error rate x, y (B, N), slot velocity
        and acceleration (B, N, 2) each vehicle knows, the rotation (B, N, 2) of its plan
        heading, the broadcast plan (B, N, N-1, 6) of every neighbour block and whether the
        kernel reads it from the reference bank itself (then the broadcast plan is a
        placeholder). A reference bank is evaluated by :func:`uuv_env.kernels.plan_bank.known_plan`,
        another reference by the numpy path's :meth:`known_plan` and :meth:`broadcast_plan`."""
        refs = self.references
        bank = isinstance(refs, ReferenceBank)
        if bank:
            b, n = kin.x.shape
            svel, sacc, heading = np.empty((b, n, 2)), np.empty((b, n, 2)), np.empty((b, n))
            evx, evy = np.empty((b, n)), np.empty((b, n))
            now = self._contiguous(delta, kin.svel, kin.sacc, kin.vx, kin.vy)
            known_plan(channel.held, self._pinning, self._access, step, refs.table, float(refs.period),
                       int(refs.steps), *now, svel, sacc, evx, evy, heading)
            own, fields = (evx, evy, svel, sacc), self._no_fields
        else:
            svel, sacc, heading = self.known_plan(kin, channel, step, delta)
            own = (kin.vx - svel[..., 0], kin.vy - svel[..., 1], svel, sacc)
            fields = np.ascontiguousarray(self.broadcast_plan(offdiag(channel.held)))
        turn = np.exp(1j * heading)
        return self._contiguous(*own), np.ascontiguousarray(turn).view(np.float64).reshape(turn.shape + (2,)), \
            fields, bank

    @staticmethod
    def _contiguous(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        """Each array as a C-contiguous float64 array (the kernels' layout)."""
        return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in arrays)

    def build(self, kin, channel, step: np.ndarray, drift: np.ndarray, comm_key: np.ndarray,
              episode: np.ndarray, delta: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`uuv_env.observations.ObservationBuilder.build`, one fused loop (with the
        plan through messages, after the numpy reference evaluations of :meth:`_plan_view`)."""
        lay = self.layout
        b, n = kin.x.shape
        obs = np.empty((b, n, lay.size), np.float32)
        cols = tuple(np.ascontiguousarray(getattr(kin, f), dtype=np.float64) for f in _FIELDS)
        svel, sacc = kin.svel, kin.sacc
        dl, turn, fields, bank = self._no_delta, self._no_delta, self._no_fields, False
        table, period, steps = self._no_table, 1.0, 0
        if self._plan:
            (evx, evy, svel, sacc), turn, fields, bank = self._plan_view(kin, channel, step, delta)
            if bank:
                table = self.references.table
                period, steps = float(self.references.period), int(self.references.steps)
            cols = cols[:_EVX] + (evx, evy) + cols[_EVX + 2:]
            dl = np.ascontiguousarray(delta, dtype=np.float64)
        stale_own = self._no_stale_own
        if self._send_time:
            stale_own = channel.stale_own.view(np.float32).reshape(b, n, n, 2)
        f32 = np.float32
        nx = ny = self._no_noise
        flags = KernelFlags(*self._flags)  # a plain tuple once restored from a saved state
        if self.config.ranging_noise > 0.0 and not flags.draw:  # the numpy draws
            nx, ny = navigation.ranging_noise(comm_key, episode, offdiag(channel.held),
                                              self.config.ranging_noise)
            nx, ny = nx.astype(f32), ny.astype(f32)
        own_ex, own_ey = self._own_error(kin, drift)
        use_cache = bool(self.keep_draws and flags.draw and flags.ranging)
        cache = getattr(self, "_cache", None)  # None in a state saved before the cache existed
        if cache is None or (use_cache and cache[0].shape[:2] != (b, n)):
            cache = self._cache = self._noise_cache(b, n, use_cache)
        _build(obs, cols, own_ex, own_ey, np.ascontiguousarray(svel, dtype=np.float64),
               np.ascontiguousarray(sacc, dtype=np.float64), drift, self._pinning, channel.held,
               _by_env(channel).view(f32), channel.stale.view(f32), channel.link, step,
               int(channel.ring), self._obstacles, self.low, self.high, flags._replace(bank=bank),
               self._cp, self._offsets, lay.num_neighbours, lay.num_obstacles, nx, ny, *self._sonar_memory(),
               stale_own, dl, turn, fields, table, period, steps, comm_key, episode,
               float(self.config.ranging_noise), *cache, use_cache)
        return obs
