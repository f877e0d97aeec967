"""The large-team family: keep-large-v1, a compact formation of 50-256 vehicles.

A wedge, line or circle of 100 vehicles spans hundreds of metres: in keep-v0's 0.02 rad/s
turns its outer slots would have to move faster than the vehicle can (``u_max`` = 2 m/s on the
default vehicle), and even 27 vehicles in keep-v0's wedge cannot hold it through the turns
(RMS error ~30 m, seen with the scripted baseline). keep-large-v1 therefore flies a square
``grid`` (8 m spacing: 10 x 10 slots span 72 m at N = 100, 16 x 16 span 120 m at N = 256) on a
slower, gentler reference, so every slot's speed stays inside [0.5, 1.5] m/s for N up to
``config.MAX_VEHICLES`` (the scripted baseline's surge floor is 0.5 m/s).

Each vehicle observes its ``max_neighbours = 8`` nearest linked neighbours
(:mod:`uuv_env.observations`), so an observation has the same size for any N and a step costs
O(N k) in the observation (the channel's held-message state stays O(N^2) per environment).
``num_vehicles`` may be overridden anywhere in [2, MAX_VEHICLES]; the other shapes of
:func:`uuv_env.shapes.make_shape` (``line_abreast``, ``column``, ``wedge``, ``v``, ``triangle``,
``diamond``, ``circle``) are built for any N as well, for custom scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import EnvConfig
from ..reference import Reference
from ..shapes import make_shape
from ..task import FormationTask, SubFormation
from .base import Scenario
from .information import V1_INFORMATION

__all__ = ["KeepLargeScenario", "LARGE_SPACING", "KEEP_LARGE_V1"]

#: slot spacing of the grid, m
LARGE_SPACING = 8.0


@dataclass(frozen=True)
class KeepLargeScenario(Scenario):
    """keep-large-v1: keep a grid of N vehicles (default 100) on a slow reference.

    The reference sails at 1.0 m/s: 15 s straight, a 30 s left turn at 0.005 rad/s, 15 s
    straight, a 30 s right turn, then straight (4 s ramps); the grid turns with it (scale 1,
    fixed slots). Vehicles start within ~1 m of their slots. Information as keep-v1
    (:data:`uuv_env.scenarios.V1_INFORMATION`: only the paper's leaders, vehicles 0, 3 and 8,
    observe their slot error), each vehicle observing its 8 nearest linked neighbours.
    Episode: 1200 steps of 0.1 s (120 s).
    """

    def task(self, config: EnvConfig) -> FormationTask:
        sub = SubFormation(make_shape("grid", config.num_vehicles, LARGE_SPACING), a_min=1.0,
                           a_max=1.0, region_lo=np.zeros(2), region_hi=np.zeros(2), rotation=0.0,
                           name="grid")
        return FormationTask((sub,), cost=config.cost)


KEEP_LARGE_V1 = KeepLargeScenario(
    name="keep-large-v1",
    defaults=dict(num_vehicles=100, max_neighbours=8, max_cycles=1200, planner="fixed",
                  **V1_INFORMATION),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.0,
                        segments=((15.0, 0.0), (30.0, 0.005), (15.0, 0.0), (30.0, -0.005))),
    plan_at_reset=False,
    init_mode="near_slots", init_spread=1.0, init_heading_spread=0.1, init_speed=1.0,
)
