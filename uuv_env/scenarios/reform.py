"""The reform family: scattered vehicles form two sub-formations (reform-v0, reform-v1,
reform-v2), and :func:`two_groups`, the triangle and column that the obstacle family flies too."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import EnvConfig
from ..reference import Reference
from ..shapes import make_shape
from ..task import FormationTask, SubFormation
from .base import Scenario
from .information import V1_INFORMATION, V2_SPEED_ONLY, version_2

__all__ = ["ReformScenario", "two_groups", "REFORM_V0", "REFORM_V1", "REFORM_V2"]


def two_groups(config: EnvConfig, lateral: float, box: float) -> FormationTask:
    """A triangle (N - N//3 vehicles, left) and a column (N//3, right), 8 m spacing."""
    n = config.num_vehicles
    n_col = max(1, n // 3)
    n_tri = n - n_col
    tri = SubFormation(make_shape("triangle", n_tri, 8.0) if n_tri >= 2 else np.zeros((1, 2)),
                       a_min=0.8, a_max=1.25,
                       region_lo=np.array([-box, lateral - box]),
                       region_hi=np.array([box, lateral + box]), rotation=0.0, name="triangle")
    col = SubFormation(make_shape("column", n_col, 8.0) if n_col >= 2 else np.zeros((1, 2)),
                       a_min=0.8, a_max=1.25,
                       region_lo=np.array([-box, -lateral - box]),
                       region_hi=np.array([box, -lateral + box]), rotation=0.0, name="column")
    return FormationTask((tri, col), cost=config.cost)


@dataclass(frozen=True)
class ReformScenario(Scenario):
    """reform-v0: scattered vehicles form two sub-formations (the paper's reorganisation).

    N vehicles (default 9) start scattered uniformly in a 70 m x 70 m box, headings within
    +-0.6 rad of the reference, at half the reference speed. At reset the planner (default
    ``exact``) chooses the pose of each sub-formation (scale in [0.8, 1.25], centroid within
    a 10 m box left or right of the reference, rotation fixed along the heading) and assigns
    vehicles to slots, which includes allocating vehicles to sub-formations: a triangle of
    N - N//3 vehicles on the left (y = +14 m) and a column of N//3 on the right (y = -14 m).
    The reference sails straight at 1.0 m/s. Episode: 1200 steps of 0.1 s (120 s).
    """

    def task(self, config: EnvConfig) -> FormationTask:
        return two_groups(config, lateral=14.0, box=5.0)


REFORM_V0 = ReformScenario(
    name="reform-v0",
    defaults=dict(max_cycles=1200, planner="exact"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.0),
    plan_at_reset=True,
    init_mode="scattered", init_spread=35.0, init_heading_spread=0.6, init_speed=0.5,
)

REFORM_V1 = replace(
    REFORM_V0, name="reform-v1", defaults=dict(REFORM_V0.defaults, **V1_INFORMATION),
    description="""reform-v1: reform-v0's scattered start with leaders-only information.

    As reform-v0 (9 vehicles scattered in a 70 m box form a triangle of 6 on the left and a
    column of 3 on the right; the planner assigns sub-formations and slots at reset; 1.0 m/s
    straight reference; 1200 steps of 0.1 s) with the v1 information structure of
    :data:`uuv_env.scenarios.V1_INFORMATION`: a follower finds its slot through the leaders'
    messages. Episode: 1200 steps of 0.1 s (120 s).

    Version history: v0 every vehicle observed its own slot error; v1 leaders-only reference,
    ``slot_offset`` field, ground velocities with a current, navigation drift, ranging noise.
    """)

REFORM_V2 = version_2(REFORM_V1, "reform-v2", V2_SPEED_ONLY, "scattered vehicles form reform-v1's "
                      "triangle and column (planner at reset) while the reference changes speed.")
