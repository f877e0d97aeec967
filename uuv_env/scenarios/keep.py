"""The keep family: hold a wedge while the reference turns (keep-v0, keep-v1, keep-v2)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import EnvConfig
from ..reference import Reference
from ..shapes import make_shape
from ..task import FormationTask, SubFormation
from .base import Scenario
from .information import V1_INFORMATION, V2_MANOEUVRES, version_2

__all__ = ["KeepScenario", "KEEP_V0", "KEEP_V1", "KEEP_V2"]


@dataclass(frozen=True)
class KeepScenario(Scenario):
    """keep-v0: keep a wedge formation while following a reference with turns.

    N vehicles (default 9) start within ~1 m of their slots of a wedge (8 m spacing, apex
    forward) and must hold it while the reference sails at 1.2 m/s: 15 s straight, a 20 s
    left turn at 0.02 rad/s, 10 s straight, a 20 s right turn, then straight (turn rates ramp
    over 4 s, so slot velocities are continuous). The formation
    turns with the reference (fixed rotation in the formation frame, scale fixed at 1, centroid
    on the reference point), so the outer vehicles must speed up in turns. No reassignment
    (planner ``fixed``), no obstacles. Episode: 900 steps of 0.1 s (90 s).
    """

    def task(self, config: EnvConfig) -> FormationTask:
        n = config.num_vehicles
        sub = SubFormation(make_shape("wedge", n, 8.0), a_min=1.0, a_max=1.0,
                           region_lo=np.zeros(2), region_hi=np.zeros(2), rotation=0.0, name="wedge")
        return FormationTask((sub,), cost=config.cost)


KEEP_V0 = KeepScenario(
    name="keep-v0",
    defaults=dict(max_cycles=900, planner="fixed"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.2,
                        segments=((15.0, 0.0), (20.0, 0.02), (10.0, 0.0), (20.0, -0.02))),
    plan_at_reset=False,
    init_mode="near_slots", init_spread=1.0, init_heading_spread=0.1, init_speed=1.0,
)

KEEP_V1 = replace(
    KEEP_V0, name="keep-v1", defaults=dict(KEEP_V0.defaults, **V1_INFORMATION),
    description="""keep-v1: keep-v0's wedge and reference with leaders-only information.

    As keep-v0 (9 vehicles, 8 m wedge, 1.2 m/s reference with two ramped turns, 900 steps of
    0.1 s, fixed slots) but only vehicles 0, 3 and 8 (the paper's leaders) observe their slot
    error; the others see the formation design (``slot_offset``), the reference velocity plan,
    their own motion and the delayed, lossy messages, so the links decide how well they hold the
    formation. Currents in the relative-velocity form, navigation drift and ranging noise as in
    :data:`uuv_env.scenarios.V1_INFORMATION`. Episode: 900 steps of 0.1 s (90 s).

    Version history: v0 every vehicle observed its own slot error (the links barely mattered);
    v1 leaders-only reference, ``slot_offset`` field, ground velocities with a current,
    navigation drift and ranging noise.
    """)

KEEP_V2 = version_2(KEEP_V1, "keep-v2", V2_MANOEUVRES, "hold keep-v1's 8 m wedge of 9 vehicles "
                    "(leaders 0, 3 and 8) while the reference turns and changes speed.", max_cycles=1200)
