"""Fused kernel of the episode metrics (:func:`uuv_env.metrics.update_metrics`).

One loop per environment updates path lengths, the formation error, separations, contacts and
the reform figures in place. Sums over the vehicles reproduce numpy's ``add.reduce`` of a
contiguous row exactly (its pairwise summation: eight running partial sums over blocks of at
most 128 values, halved recursively above that), so the metrics equal the numpy path's bit for
bit; the reward terms that read them stay numpy.
"""

from __future__ import annotations

import math

import numpy as np

from ..metrics import Metrics, StepMetrics
from ._jit import inline, jit

__all__ = ["update_metrics", "row_sum"]

_BLOCK = 128  # numpy's PW_BLOCKSIZE


@inline
def _block(a, off, n):
    if n < 8:
        res = -0.0
        for q in range(n):
            res += a[off + q]
        return res
    r0, r1, r2, r3 = a[off], a[off + 1], a[off + 2], a[off + 3]
    r4, r5, r6, r7 = a[off + 4], a[off + 5], a[off + 6], a[off + 7]
    top = n - n % 8
    q = 8
    while q < top:
        r0 += a[off + q]
        r1 += a[off + q + 1]
        r2 += a[off + q + 2]
        r3 += a[off + q + 3]
        r4 += a[off + q + 4]
        r5 += a[off + q + 5]
        r6 += a[off + q + 6]
        r7 += a[off + q + 7]
        q += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while q < n:
        res += a[off + q]
        q += 1
    return res


@inline
def _split(n):
    half = n // 2
    return half - half % 8


@inline
def _level1(a, off, n):
    if n <= _BLOCK:
        return _block(a, off, n)
    h = _split(n)
    return _block(a, off, h) + _block(a, off + h, n - h)


@inline
def _level2(a, off, n):
    if n <= _BLOCK:
        return _block(a, off, n)
    h = _split(n)
    return _level1(a, off, h) + _level1(a, off + h, n - h)


@jit
def row_sum(a, n):
    """``np.add.reduce`` of ``a[:n]`` (contiguous float64, n <= 512) with numpy's rounding."""
    return 0.0 + _level2(a, 0, n)


@jit
def _update(x, y, px, py, ex, ey, rc, rs, rpx, rpy, dist, obstacles, length, coll, formed_thr, t,
            path, path_rel, prev_rel, error, error_sum, steps, min_sep, min_sep_ep, contact_pair,
            contact_obs, collisions, formed, trig_time, trig_path, trig_path_rel, reform_time,
            reform_path, reform_path_rel, slot_distance, hits, formed_now):
    nb, n = x.shape
    k = obstacles.shape[0]
    tmp = np.empty(n)
    for b in range(nb):
        for i in range(n):
            sx, sy = x[b, i] - px[b, i], y[b, i] - py[b, i]
            path[b, i] += math.sqrt(sx * sx + sy * sy)
        c, s = rc[b], rs[b]
        for i in range(n):
            dx, dy = x[b, i] - rpx[b], y[b, i] - rpy[b]
            r0, r1 = c * dx + s * dy, -s * dx + c * dy
            d0, d1 = r0 - prev_rel[b, i, 0], r1 - prev_rel[b, i, 1]
            tmp[i] = math.sqrt(d0 * d0 + d1 * d1)
            prev_rel[b, i, 0], prev_rel[b, i, 1] = r0, r1
        path_rel[b] += row_sum(tmp, n)
        for i in range(n):
            e2 = ex[b, i] * ex[b, i] + ey[b, i] * ey[b, i]
            tmp[i] = e2
            slot_distance[b, i] = math.sqrt(e2)
        error[b] = math.sqrt(row_sum(tmp, n) / n)
        error_sum[b] += error[b]
        steps[b] += 1
        best = np.inf
        new_pairs = 0
        for i in range(n):
            h = 0
            for j in range(n):
                if i == j:
                    continue
                d = dist[b, i, j]
                if d < best or d != d:
                    if best == best:
                        best = d
                touch = d < coll
                if touch and not contact_pair[b, i, j]:
                    h += 1
                contact_pair[b, i, j] = touch
            new_pairs += h
            for o in range(k):
                od = math.hypot(x[b, i] - obstacles[o, 0], y[b, i] - obstacles[o, 1])
                touch = od < obstacles[o, 2] + 0.5 * length
                if touch and not contact_obs[b, i, o]:
                    h += 1
                    collisions[b] += 1
                contact_obs[b, i, o] = touch
            hits[b, i] = h
        for i in range(n):
            contact_pair[b, i, i] = False
        min_sep[b] = best
        m = min_sep_ep[b]
        min_sep_ep[b] = best if (best < m or best != best) else m
        collisions[b] += new_pairs // 2
        now = error[b] < formed_thr
        if now and not formed[b]:
            for i in range(n):
                tmp[i] = path[b, i]
            reform_time[b] = t[b] - trig_time[b]
            reform_path[b] = row_sum(tmp, n) - trig_path[b]
            reform_path_rel[b] = path_rel[b] - trig_path_rel[b]
        formed[b] = now
        formed_now[b] = now


def update_metrics(m: Metrics, cfg, prev_xy: np.ndarray, kin, dist: np.ndarray,
                   obstacles: np.ndarray, t: np.ndarray, ref) -> StepMetrics:
    """As :func:`uuv_env.metrics.update_metrics` (same arguments and result), one fused loop;
    the arrays of ``m`` are updated in place."""
    b, n = kin.x.shape
    if n > 512:
        raise ValueError(f"kernel metrics: {n} vehicles, at most 512 supported")
    if m.contact_obstacle.shape[-1] != obstacles.shape[0]:
        m.contact_obstacle = np.zeros((b, n, obstacles.shape[0]), bool)
    slot_distance, hits, formed_now = np.empty((b, n)), np.empty((b, n), np.int64), np.empty(b, bool)
    c = np.ascontiguousarray
    _update(c(kin.x), c(kin.y), c(prev_xy[0]), c(prev_xy[1]), c(kin.ex), c(kin.ey), np.cos(ref.heading),
            np.sin(ref.heading), c(ref.position[:, 0]), c(ref.position[:, 1]), dist,
            c(obstacles, dtype=np.float64).reshape(-1, 3), float(cfg.params.length),
            float(cfg.collision_distance), float(cfg.formed_threshold), c(t, dtype=np.float64), m.path,
            m.path_rel, m.prev_rel, m.error, m.error_sum, m.steps, m.min_sep, m.min_sep_episode,
            m.contact_pair, m.contact_obstacle, m.collisions, m.formed, m.trigger_time, m.trigger_path,
            m.trigger_path_rel, m.reform_time, m.reform_path, m.reform_path_rel, slot_distance, hits,
            formed_now)
    return StepMetrics(slot_distance=slot_distance, new_contacts=hits, formed=formed_now)
