"""The observation layout: named slices of each vehicle's float32 observation vector, built
from the field table of :mod:`uuv_env.observation_fields`, with its bounds and typical scales.

The table of what each field means, with units, is :mod:`uuv_env.observations`; the builder
that writes the vector is :class:`uuv_env.observations.ObservationBuilder`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import observation_fields as fields
from .observation_fields import TYPICAL_SCALES, Field

__all__ = ["ObservationLayout", "obstacle_block", "observation_scales", "TYPICAL_SCALES"]


@dataclass(frozen=True)
class ObservationLayout:
    """Where each quantity sits in the observation vector.

    Attributes:
        num_vehicles: N.
        num_obstacles: K.
        slot_offset: neighbour blocks carry the ``slot_offset`` field.
        max_neighbours: None = one block per other vehicle, index order; k = ``min(k, N - 1)``
            blocks of the nearest linked neighbours with ``vehicle_id`` and ``present``.
        plan: neighbour blocks carry the broadcast plan (``plan_*`` fields; v2).
        own: field -> slice into the vector.
        neighbour_start, neighbour_size: neighbour k's block starts at
            ``neighbour_start + k * neighbour_size``.
        neighbour: field -> slice *within* a neighbour block.
        obstacle_start, obstacle_size, obstacle: the same for obstacle blocks.
        size: total length.
    """

    num_vehicles: int
    num_obstacles: int
    slot_offset: bool = False
    max_neighbours: int | None = None
    plan: bool = False

    @classmethod
    def for_config(cls, config) -> ObservationLayout:
        """The layout of an :class:`uuv_env.config.EnvConfig`."""
        return cls(config.num_vehicles, config.num_obstacles_obs, bool(config.obs_slot_offset),
                   getattr(config, "max_neighbours", None),
                   getattr(config, "plan_source", "current") == "messages")

    @cached_property
    def nearest(self) -> bool:
        """Blocks of the k nearest linked neighbours (with ids) instead of every vehicle."""
        return self.max_neighbours is not None

    @cached_property
    def num_neighbours(self) -> int:
        """Number of neighbour blocks: N - 1, or ``min(max_neighbours, N - 1)``."""
        n = self.num_vehicles - 1
        return n if self.max_neighbours is None else min(int(self.max_neighbours), n)

    @cached_property
    def own_table(self) -> tuple[Field, ...]:
        """The own block's rows of :mod:`uuv_env.observation_fields`."""
        return fields.OWN

    @cached_property
    def neighbour_table(self) -> tuple[Field, ...]:
        """The neighbour block's rows: the base block, then ``slot_offset``, the ``plan_*``
        fields and ``vehicle_id`` / ``present`` as the layout has them."""
        return fields.NEIGHBOUR + (fields.SLOT_OFFSET if self.slot_offset else ()) \
            + (fields.PLAN if self.plan else ()) + (fields.NEIGHBOUR_ID if self.nearest else ())

    @cached_property
    def obstacle_table(self) -> tuple[Field, ...]:
        """The obstacle block's rows."""
        return fields.OBSTACLE

    @cached_property
    def neighbour_fields(self) -> tuple[tuple[str, int], ...]:
        """``(name, width)`` of each neighbour field, in block order."""
        return fields.names_and_widths(self.neighbour_table)

    @cached_property
    def own(self) -> dict[str, slice]:
        return _slices(self.own_table, 0)

    @cached_property
    def own_size(self) -> int:
        return sum(f.width for f in self.own_table)

    @cached_property
    def neighbour(self) -> dict[str, slice]:
        return _slices(self.neighbour_table, 0)

    @cached_property
    def neighbour_size(self) -> int:
        return sum(f.width for f in self.neighbour_table)

    @cached_property
    def neighbour_start(self) -> int:
        return self.own_size

    @cached_property
    def obstacle(self) -> dict[str, slice]:
        return _slices(self.obstacle_table, 0)

    @cached_property
    def obstacle_size(self) -> int:
        return sum(f.width for f in self.obstacle_table)

    @cached_property
    def obstacle_start(self) -> int:
        return self.own_size + self.num_neighbours * self.neighbour_size

    @cached_property
    def size(self) -> int:
        return self.obstacle_start + self.num_obstacles * self.obstacle_size

    def neighbours(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of every neighbour block: (..., num_neighbours, width)."""
        blocks = obs[..., self.neighbour_start:self.obstacle_start]
        blocks = blocks.reshape(obs.shape[:-1] + (self.num_neighbours, self.neighbour_size))
        return blocks[..., self.neighbour[name]]

    def obstacles(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of every obstacle block: (..., K, width)."""
        blocks = obs[..., self.obstacle_start:self.size]
        blocks = blocks.reshape(obs.shape[:-1] + (self.num_obstacles, self.obstacle_size))
        return blocks[..., self.obstacle[name]]

    def own_field(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Own field ``name``: (..., width)."""
        return obs[..., self.own[name]]

    @staticmethod
    def neighbour_index(n: int) -> np.ndarray:
        """(N, N-1) index of the vehicle in each neighbour block of each vehicle (full layout)."""
        return np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64)

    def neighbour_ids(self, obs: np.ndarray) -> np.ndarray:
        """(..., N, num_neighbours) int64 index of the vehicle in each neighbour block of
        observations (..., N, D): decoded from ``vehicle_id`` with ``max_neighbours`` (padding
        blocks give 0: check ``present``), else the fixed index order."""
        if not self.nearest:
            full = self.neighbour_index(self.num_vehicles)
            return np.broadcast_to(full, obs.shape[:-1] + full.shape[-1:])
        vid = self.neighbours(obs, "vehicle_id")[..., 0]
        return np.rint(np.asarray(vid, np.float64) * (self.num_vehicles - 1)).astype(np.int64)

    def blocks(self):
        """``(start, rows)`` of every block of the vector in order: the own block, each neighbour
        block, each obstacle block."""
        yield 0, self.own_table
        for k in range(self.num_neighbours):
            yield self.neighbour_start + k * self.neighbour_size, self.neighbour_table
        for k in range(self.num_obstacles):
            yield self.obstacle_start + k * self.obstacle_size, self.obstacle_table

    def per_entry(self, value) -> np.ndarray:
        """A float32 vector of the layout's size with ``value(row, name)`` at every entry of
        every field: ``name`` is the row's own name, or ``row.last`` for a field's last entry
        when the table says it is another quantity."""
        out = np.empty(self.size, np.float32)
        for start, rows in self.blocks():
            at = start
            for row in rows:
                out[at:at + row.width] = value(row, row.name)
                if row.last is not None:
                    out[at + row.width - 1] = value(row, row.last)
                at += row.width
        return out

    def bounds(self, pos: float, vel: float, age: float, rate: float = 5.0,
               acc: float = 10.0, link: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Finite (low, high) float32 bounds of the vector (``link``: largest a_ij): each entry's
        bound kind (:data:`uuv_env.observation_fields.BOUND_KINDS`) from the field table."""
        per = {"one": 1.0, "position": pos, "velocity": vel, "relative_velocity": 2 * vel, "rate": rate,
               "acceleration": acc, "age": age, "link": link}
        kind = {f.name: f for f in fields.ALL}
        hi = self.per_entry(lambda row, name: per[kind[name].bound])
        lo = self.per_entry(lambda row, name: -per[kind[name].bound] if kind[name].signed else 0.0)
        return lo, hi


def _slices(rows: tuple[Field, ...], base: int) -> dict[str, slice]:
    out, i = {}, base
    for row in rows:
        out[row.name] = slice(i, i + row.width)
        i += row.width
    return out


def obstacle_block(x: np.ndarray, y: np.ndarray, obstacles: np.ndarray,
                   layout: ObservationLayout) -> np.ndarray:
    """Obstacle blocks (B, N, K, 4), world frame: the K nearest by distance to the surface
    (relative centre, radius, present = 1), zero-padded when there are fewer than K."""
    k = layout.num_obstacles
    b, n = x.shape
    block = np.zeros((b, n, k, layout.obstacle_size))
    ob = obstacles
    if ob.shape[0] == 0:
        return block
    dx = ob[None, None, :, 0] - x[..., None]
    dy = ob[None, None, :, 1] - y[..., None]
    surface = np.hypot(dx, dy) - ob[None, None, :, 2]
    order = np.argsort(surface, axis=-1, kind="stable")[..., :k]
    m = order.shape[-1]
    block[..., :m, 0] = np.take_along_axis(dx, order, -1)
    block[..., :m, 1] = np.take_along_axis(dy, order, -1)
    block[..., :m, 2] = ob[order, 2]
    block[..., :m, 3] = 1.0
    return block


def observation_scales(layout: ObservationLayout, **overrides: float) -> np.ndarray:
    """Per-entry divisors (float32, shape ``(layout.size,)``) that bring observations to O(1).

    ``obs / observation_scales(layout)`` has entries of order one in normal operation. The
    published bounds (``ObservationLayout.bounds``) are clipping limits (500 m for positions),
    far larger than the values a vehicle sees while it holds a formation, so each field is
    divided by its *typical* magnitude instead: :data:`TYPICAL_SCALES` (m, m/s, m/s^2, rad/s, s
    or 1, from the table of :mod:`uuv_env.observation_fields`), keyed by the field names of the
    layout; the yaw rate ``r`` of ``body_velocity`` uses ``yaw_rate``. ``overrides`` replace
    entries of :data:`TYPICAL_SCALES` by name (a positive finite number each); an unknown name
    raises ``ValueError``.
    """
    per = dict(TYPICAL_SCALES)
    for name, value in overrides.items():
        if name not in per:
            raise ValueError(f"observation_scales: unknown field {name!r}; known fields are "
                             f"{sorted(per)}")
        if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool) \
                or not np.isfinite(value) or value <= 0:
            raise ValueError(f"observation_scales: {name}={value!r}: expected a positive finite number")
        per[name] = float(value)
    return layout.per_entry(lambda row, name: per[name])
