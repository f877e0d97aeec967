"""Formation shapes and closed-form similarity alignment (docs/model.md, section 3).

Conventions
-----------
All coordinates are 2-D, metres, arrays of shape ``(n, 2)`` whose rows are slots
(or vehicles).  Slots are expressed in the *formation frame*: the frame of the
moving reference point, ``x`` forward along the reference heading, ``y`` to the
left.  Angles are radians, positive counter-clockwise (from ``x`` towards ``y``).

Shapes (paper section 2.1, eq. 1)
---------------------------------
A shape ``S`` is a set of slot positions defined up to rotation, scale and
translation: ``[S] = {a R S + d}``.  :func:`make_shape` builds a library of
common marine formations, every one centred (mean slot = 0) and with nearest
neighbouring slots exactly ``spacing`` metres apart (``min_slot_spacing(S) ==
spacing``).  Slot 0 is always the leading (front-most, then left-most) slot:

* ``line_abreast`` -- one rank along ``y``, slot 0 on the left.
* ``column``       -- one file along ``x``, slot 0 in front.
* ``wedge``        -- apex forward, two arms trailing at 45 deg either side of
  the reverse heading (line-of-bearing convention); odd slots left, even right.
* ``v``            -- apex forward, narrow arms at 30 deg; the apex and the two
  first arm slots form an equilateral triangle.  Odd slots left, even right.
* ``triangle``     -- filled equilateral triangle, apex forward, rows of
  1, 2, 3, ... slots; a partial last row takes the central lattice sites.
* ``diamond``      -- filled square lattice turned 45 deg (apex forward), rows
  of 1, 2, ..., k, ..., 2, 1 slots for ``n = k*k``; otherwise the rear rows are
  partial (central sites first).  ``n = 4`` is the classic diamond.
* ``circle``       -- regular polygon, chord ``spacing``, slot 0 in front,
  counter-clockwise.
* ``grid``         -- ``ceil(sqrt(n))`` columns, rows front to back, a partial
  last row takes the central sites.

:func:`custom_shape` validates and centres any user-given slot set.

Similarity alignment (paper eq. 11-13, Umeyama 1991 in 2-D)
-----------------------------------------------------------
Given current positions ``P`` and slots ``S`` with a known correspondence (row k
of ``P`` belongs to row k of ``S``), find

    min_{a, theta, d} sum_k || a R(theta) s_k + d - p_k ||^2
    s.t. a_min <= a <= a_max,   d in Omega = [lo, hi] (axis-aligned box).

The paper's ``||P - Q||`` is the Frobenius norm, so the pose is a least-squares
fit.  With ``S`` centred (``sum_k s_k = 0``) the objective separates into
``n ||d - mean(P)||^2`` plus a term free of ``d``, so the optimal centroid is the
projection of ``mean(P)`` onto ``Omega`` (exact, because a box projection is the
unique minimiser of a separable convex quadratic).  Writing
``A = sum_k s_k . p_k`` and ``B = sum_k s_k x p_k`` (2-D cross product), the
rotation term is ``-2 a (A cos theta + B sin theta)``, maximised for every
``a > 0`` by ``theta* = atan2(B, A)``: the rotation does not depend on the scale
and is always proper (``det R = +1``; a reflection is never considered).  The
objective is then a convex quadratic in ``a`` with unconstrained minimiser
``a* = hypot(A, B) / sum_k |s_k|^2``, so clipping ``a*`` to ``[a_min, a_max]`` is
exact.  With a fixed rotation ``theta0`` the same holds with
``a* = (A cos theta0 + B sin theta0) / sum_k |s_k|^2`` (which may be negative and
is then clipped to ``a_min``).  If ``S`` is not centred it is centred internally
and the returned translation is adjusted so that ``slots = a R S + d`` still
holds; the region then constrains the slots' centroid.

Degenerate cases: if all ``P`` coincide (``A = B = 0``) the free rotation is 0;
if ``S`` is a single slot the scale is ``clip(1, a_min, a_max)`` (any scale
gives the same slot).

The formation error (the headline metric) is the RMS distance, in metres,
between each vehicle and its slot: :func:`formation_error`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .pose import place, pose_from_moments, wrap_angle

__all__ = [
    "SHAPE_NAMES",
    "Alignment",
    "align_similarity",
    "custom_shape",
    "formation_error",
    "make_shape",
    "min_slot_spacing",
    "pairwise_distances",
]

SHAPE_NAMES: tuple[str, ...] = (
    "line_abreast",
    "column",
    "wedge",
    "triangle",
    "diamond",
    "v",
    "circle",
    "grid",
)

_WEDGE_HALF_ANGLE = math.radians(45.0)
_V_HALF_ANGLE = math.radians(30.0)
_REL_OVERLAP = 1e-6


# --------------------------------------------------------------------------- shapes
def _line_abreast(n: int, s: float) -> np.ndarray:
    y = s * ((n - 1) / 2.0 - np.arange(n))
    return np.column_stack([np.zeros(n), y])


def _column(n: int, s: float) -> np.ndarray:
    x = s * ((n - 1) / 2.0 - np.arange(n))
    return np.column_stack([x, np.zeros(n)])


def _arms(n: int, s: float, half_angle: float) -> np.ndarray:
    k = np.arange(n)
    level = (k + 1) // 2  # 0 for the apex, then 1, 1, 2, 2, ...
    side = np.where(k % 2 == 1, 1.0, -1.0)  # odd slots left (+y), even right
    x = -level * s * math.cos(half_angle)
    y = side * level * s * math.sin(half_angle)
    return np.column_stack([x, y])


def _take_rows(rows: list[np.ndarray], n: int) -> np.ndarray:
    """Concatenate rows (each ordered left to right) until n slots are taken.

    A partial last row keeps its most central sites (smallest |y|, ties to the
    left), still ordered left to right, so lattice spacing is preserved.
    """
    out: list[np.ndarray] = []
    left = n
    for row in rows:
        if left <= 0:
            break
        if len(row) <= left:
            out.append(row)
            left -= len(row)
            continue
        y = row[:, 1]
        order = np.lexsort((-y, np.round(np.abs(y), 9)))[:left]
        part = row[np.sort(order)]  # rows are ordered left to right already
        out.append(part)
        left = 0
    return np.concatenate(out, axis=0)


def _triangle(n: int, s: float) -> np.ndarray:
    rows = []
    r, total = 0, 0
    while total < n:
        k = np.arange(r + 1)
        y = s * (r / 2.0 - k)
        x = np.full(r + 1, -r * s * math.sqrt(3.0) / 2.0)
        rows.append(np.column_stack([x, y]))
        total += r + 1
        r += 1
    return _take_rows(rows, n)


def _diamond(n: int, s: float) -> np.ndarray:
    k = math.ceil(math.sqrt(n))
    h = s / math.sqrt(2.0)
    rows = []
    for r in range(2 * k - 1):
        i = np.arange(max(0, r - k + 1), min(r, k - 1) + 1)
        j = r - i
        y = (j - i) * h
        order = np.argsort(-y)
        rows.append(np.column_stack([np.full(len(i), -r * h), y[order]]))
    return _take_rows(rows, n)


def _circle(n: int, s: float) -> np.ndarray:
    radius = s / (2.0 * math.sin(math.pi / n))
    ang = 2.0 * math.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(ang), np.sin(ang)])


def _grid(n: int, s: float) -> np.ndarray:
    cols = math.ceil(math.sqrt(n))
    nrows = math.ceil(n / cols)
    y = s * ((cols - 1) / 2.0 - np.arange(cols))
    rows = [np.column_stack([np.full(cols, -r * s), y]) for r in range(nrows)]
    return _take_rows(rows, n)


_BUILDERS = {
    "line_abreast": _line_abreast,
    "column": _column,
    "wedge": lambda n, s: _arms(n, s, _WEDGE_HALF_ANGLE),
    "triangle": _triangle,
    "diamond": _diamond,
    "v": lambda n, s: _arms(n, s, _V_HALF_ANGLE),
    "circle": _circle,
    "grid": _grid,
}


def make_shape(name: str, n: int, spacing: float = 10.0) -> np.ndarray:
    """Slot positions ``(n, 2)`` (m, formation frame) of a named formation.

    The result is centred (mean 0) and its nearest slots are ``spacing`` metres
    apart.  ``name`` is one of :data:`SHAPE_NAMES` (use :func:`custom_shape` for
    anything else); ``n >= 2``; ``spacing`` finite and > 0.
    """
    if not isinstance(name, str) or name not in _BUILDERS:
        hint = " (use custom_shape(points) for a custom shape)" if name == "custom" else ""
        raise ValueError(f"shape name={name!r} is unknown; expected one of {SHAPE_NAMES}{hint}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"shape n={n!r} is invalid; expected an integer >= 2")
    try:
        s = float(spacing)
    except (TypeError, ValueError):
        raise ValueError(f"shape spacing={spacing!r} is invalid; expected a finite number > 0")
    if not math.isfinite(s) or s <= 0.0:
        raise ValueError(f"shape spacing={spacing!r} is invalid; expected a finite number > 0")
    pts = np.asarray(_BUILDERS[name](int(n), s), dtype=float)
    return pts - pts.mean(axis=0)


def pairwise_distances(S: np.ndarray) -> np.ndarray:
    """Distances between every two distinct slots of ``S`` (n, 2), pairs (i, j) with i < j in
    row-major order (the order and arithmetic of ``scipy.spatial.distance.pdist``)."""
    i, j = np.triu_indices(S.shape[0], 1)
    d = S[i] - S[j]
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


def min_slot_spacing(S: np.ndarray) -> float:
    """Smallest distance (m) between two distinct slots of ``S`` (inf if < 2 slots)."""
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[1] != 2:
        raise ValueError(f"slots shape={S.shape} is invalid; expected (n, 2)")
    if S.shape[0] < 2:
        return math.inf
    return float(pairwise_distances(S).min())


def custom_shape(points) -> np.ndarray:
    """Validate a user-given shape and return a centred float copy ``(n, 2)``.

    Requirements: numeric, finite, shape ``(n, 2)`` with ``n >= 2``, and no two
    slots closer than ``1e-6`` times the shape's largest slot-to-slot distance.
    """
    try:
        S = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"custom shape points={points!r} are not numeric; expected (n, 2)")
    if S.ndim != 2 or S.shape[1] != 2 or S.shape[0] < 2:
        raise ValueError(f"custom shape has shape {S.shape}; expected (n, 2) with n >= 2")
    if not np.all(np.isfinite(S)):
        raise ValueError("custom shape points contain NaN or inf; expected finite metres")
    d = pairwise_distances(S)
    if d.max() <= 0.0 or d.min() <= _REL_OVERLAP * d.max():
        raise ValueError(
            f"custom shape slots overlap: min spacing={d.min():.3g} m; expected > "
            f"{_REL_OVERLAP:g} x largest slot distance ({d.max():.3g} m)"
        )
    return S - S.mean(axis=0)


# ----------------------------------------------------------------------- alignment
@dataclass(frozen=True)
class Alignment:
    """Result of a similarity fit ``slots = scale * R(rotation) @ S + translation``.

    rotation: rad (formation frame, counter-clockwise), wrapped to (-pi, pi].
    scale: dimensionless.  translation: (2,) m.  slots: (n, 2) m.
    rms: RMS distance (m) between the fitted slots and the positions they fit.
    """

    rotation: float
    scale: float
    translation: np.ndarray
    slots: np.ndarray
    rms: float


def _fit_centred(
    P: np.ndarray,
    S: np.ndarray,
    ss: float,
    a_min: float,
    a_max: float,
    lo: tuple[float, float],
    hi: tuple[float, float],
    rotation: float | None,
) -> tuple[float, float, float, float]:
    """Closed-form constrained fit of a *centred* S (``ss = sum |s_k|^2``) to P."""
    sx, sy = S[:, 0], S[:, 1]
    px, py = P[:, 0], P[:, 1]
    A = float(sx @ px + sy @ py)
    B = float(sx @ py - sy @ px)
    m = P.mean(axis=0)
    return pose_from_moments(A, B, float(m[0]), float(m[1]), ss, a_min, a_max, lo, hi, rotation)


def _as_points(X, name: str) -> np.ndarray:
    A = np.asarray(X, dtype=float)
    if A.ndim != 2 or A.shape[1] != 2:
        raise ValueError(f"{name} has shape {A.shape}; expected (n, 2) in metres")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} contains NaN or inf; expected finite metres")
    return A


def _check_scale_bounds(a_min: float, a_max: float) -> tuple[float, float]:
    a_min, a_max = float(a_min), float(a_max)
    if not (math.isfinite(a_min) and a_min >= 0.0):
        raise ValueError(f"a_min={a_min!r} is invalid; expected a finite number >= 0")
    if math.isnan(a_max) or a_max < a_min:
        raise ValueError(f"a_max={a_max!r} is invalid; expected a number in [a_min={a_min}, inf]")
    return a_min, a_max


def _check_region(region) -> tuple[tuple[float, float], tuple[float, float]]:
    if region is None:
        return (-math.inf, -math.inf), (math.inf, math.inf)
    try:
        lo, hi = region
        lo = np.asarray(lo, dtype=float).reshape(2)
        hi = np.asarray(hi, dtype=float).reshape(2)
    except (TypeError, ValueError):
        raise ValueError(f"region={region!r} is invalid; expected (lo (2,), hi (2,)) in metres")
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ValueError(f"region lo={lo}, hi={hi} is invalid; expected lo <= hi, no NaN")
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def align_similarity(
    P: np.ndarray,
    S: np.ndarray,
    a_min: float = 0.0,
    a_max: float = math.inf,
    region=None,
    rotation: float | None = None,
) -> Alignment:
    """Least-squares similarity fit ``Q = a R S + d`` of slots S to positions P.

    Row k of ``P`` (n, 2, m) corresponds to row k of ``S`` (n, 2).  The rotation
    is proper (never a reflection); ``rotation=None`` fits it freely, a float
    fixes it (rad).  The scale is clipped to ``[a_min, a_max]`` and the centroid
    is projected onto ``region = (lo, hi)`` (axis-aligned box, m; None =
    unbounded).  Closed form and exact; see the module docstring (docs/model.md, section 3).
    """
    P = _as_points(P, "P")
    S = _as_points(S, "S")
    if P.shape != S.shape:
        raise ValueError(f"P has shape {P.shape} but S has shape {S.shape}; expected equal")
    a_min, a_max = _check_scale_bounds(a_min, a_max)
    lo, hi = _check_region(region)
    if rotation is not None:
        rotation = float(rotation)
        if not math.isfinite(rotation):
            raise ValueError(f"rotation={rotation!r} is invalid; expected None or a finite angle")
    s_mean = S.mean(axis=0)
    Sc = S - s_mean
    ss = float(np.sum(Sc * Sc))
    theta, a, cx, cy = _fit_centred(P, Sc, ss, a_min, a_max, lo, hi, rotation)
    Q = place(Sc, theta, a, cx, cy)
    c, s = math.cos(theta), math.sin(theta)
    d = np.array([cx, cy]) - a * np.array([c * s_mean[0] - s * s_mean[1],
                                           s * s_mean[0] + c * s_mean[1]])
    return Alignment(
        rotation=wrap_angle(theta),
        scale=float(a),
        translation=d,
        slots=Q,
        rms=formation_error(P, Q),
    )


def formation_error(P: np.ndarray, Q: np.ndarray) -> float:
    """RMS distance (m) between matching rows of P and Q: sqrt(mean_k |p_k - q_k|^2)."""
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 2:
        raise ValueError(f"P shape {P.shape} and Q shape {Q.shape}; expected equal (n, 2)")
    if P.shape[0] == 0:
        return 0.0
    d = P - Q
    return float(math.sqrt(np.sum(d * d) / P.shape[0]))
