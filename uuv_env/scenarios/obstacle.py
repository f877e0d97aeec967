"""The obstacle family: the paper's scenario, a gap between obstacles and the re-formation
behind it (obstacle-v0, obstacle-v1, obstacle-real-v1, obstacle-v2, obstacle-real-v2).

Coordinates chosen for the paper's scenario (which gives none) are kept in this module, in one
place.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import EnvConfig
from ..reference import Reference
from ..shapes import make_shape
from ..task import FormationTask, SubFormation
from .base import Event, Scenario
from .information import OCEAN_REALISM, V1_INFORMATION, V2_SPEED_ONLY, version_2
from .reform import two_groups

__all__ = ["ObstacleScenario", "ObstacleScenarioV1", "OBSTACLE_V0_OBSTACLES", "OBSTACLE_V1_OBSTACLES",
           "OBSTACLE_V0", "OBSTACLE_V1", "OBSTACLE_REAL_V1", "OBSTACLE_V2", "OBSTACLE_REAL_V2"]

#: Obstacles of the paper's scenario (x, y, radius in m): two large obstacles 26 m apart
#: (surface to surface) straddling the path at x = 110 m, and a smaller one before them.
OBSTACLE_V0_OBSTACLES = np.array([
    [110.0, 25.0, 12.0],
    [110.0, -25.0, 12.0],
    [60.0, -32.0, 6.0],
])


@dataclass(frozen=True)
class ObstacleScenario(Scenario):
    """obstacle-v0: the paper's scenario (docs/model.md, section 6; paper section 5).

    9 UUVs (default; any N >= 4 works) in two sub-formations, a triangle (6, left) and a
    longitudinal line (3, right), formed at reset by the planner from positions within ~4 m
    of the nominal slots. The reference sails straight along +x at 1.2 m/s. Two large obstacles
    (radius 12 m) stand at x = 110 m, y = +-25 m, leaving a 26 m gap on the path, narrower than
    the formation (~36 m wide); a smaller one (radius 6 m) stands at (60, -32). The
    vehicles must squeeze through the gap (obstacle avoidance is the policy's job) and
    re-form. The reform trigger fires at t = 115 s, when the reference point is 16 m past the
    obstacles' far side: the planner reassigns slots from the positions the leader (vehicle
    0) knows, delayed. Episode: 1800 steps of 0.1 s (180 s).
    """

    def task(self, config: EnvConfig) -> FormationTask:
        return two_groups(config, lateral=12.0, box=4.0)


OBSTACLE_V0 = ObstacleScenario(
    name="obstacle-v0",
    defaults=dict(max_cycles=1800, planner="exact"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.2),
    obstacles=OBSTACLE_V0_OBSTACLES,
    plan_at_reset=True,
    reform_times=(115.0,),
    init_mode="near_slots", init_spread=4.0, init_heading_spread=0.2, init_speed=1.0,
)


#: obstacle-v1: two large obstacles leave a 10 m gap (surface to surface) on the path at
#: x = 110 m, narrower than any two-abreast arrangement with a safe separation; the small one of
#: v0 stays where it was.
OBSTACLE_V1_OBSTACLES = np.array([
    [110.0, 17.0, 12.0],
    [110.0, -17.0, 12.0],
    [60.0, -32.0, 6.0],
])


@dataclass(frozen=True)
class ObstacleScenarioV1(ObstacleScenario):
    """obstacle-v1: the paper's scenario with a re-formation that the assignment decides.

    9 vehicles start as in obstacle-v0 in a triangle (6, left, y = +12 m) and a column (3, right,
    y = -12 m); the reference sails along +x at 1.2 m/s. Two obstacles of radius 12 m at
    x = 110 m, y = +-17 m leave a 10 m gap on the path, so the group must pass in single file:

    1. at t = 20 s (a timed event, fixed in the plan) the planner assigns the vehicles to a single
       column of 9 slots 6 m apart on the path, centred on the reference point;
    2. when every vehicle, as the leader (vehicle 0) knows them from its delayed messages, is
       more than 4 m past the obstacles' far side (x > 126 m; a state-based event, never before
       t = 60 s), the planner assigns them back to a triangle and a column (scale in
       [0.8, 1.25], centroids within 4 m boxes at y = +-12 m). The vehicles' order in the
       column generally differs from their original slots, so the assignment (IACO, exact, or
       keeping the slots) decides the path sailed to re-form.

    ``info["reassigned"]`` counts the vehicles whose slot changed at the latest event (against
    the slot they last held in that formation, or slot index i for a formation not flown
    before); ``info["reform_trigger_time"]`` is the time of the latest event. Leaders-only
    information as in :data:`uuv_env.scenarios.V1_INFORMATION`. Episode: 2100 steps of 0.1 s
    (210 s).

    Version history: v0 a fixed-time reform at t = 115 s after a 26 m gap that the vehicles
    passed two abreast and left in their own order, so the planner reassigned nobody (30 of 30
    episodes); v1 a 10 m gap passed in a planned column, a state-based trigger, leaders-only
    information, ground velocities, navigation drift and ranging noise.
    """

    def tasks(self, config: EnvConfig) -> tuple[FormationTask, ...]:
        n = config.num_vehicles
        column = SubFormation(make_shape("column", n, 6.0), a_min=1.0, a_max=1.0,
                              region_lo=np.zeros(2), region_hi=np.zeros(2), rotation=0.0,
                              name="single file")
        return (self.task(config), FormationTask((column,), cost=config.cost))


OBSTACLE_V1 = ObstacleScenarioV1(
    name="obstacle-v1",
    defaults=dict(max_cycles=2100, planner="exact", **V1_INFORMATION),
    reference=OBSTACLE_V0.reference,
    obstacles=OBSTACLE_V1_OBSTACLES,
    plan_at_reset=True,
    events=(Event(task=1, time=20.0),
            Event(task=0, clear_point=(126.0, 0.0), clear_direction=(1.0, 0.0), min_time=60.0)),
    init_mode="near_slots", init_spread=4.0, init_heading_spread=0.2, init_speed=1.0,
)

OBSTACLE_REAL_V1 = replace(
    OBSTACLE_V1, name="obstacle-real-v1", defaults=dict(OBSTACLE_V1.defaults, **OCEAN_REALISM),
    description="""obstacle-real-v1: obstacle-v1 with a real acoustic modem, a finned hull and a sonar.

    The task, obstacles, events and leaders-only information of obstacle-v1 (a triangle of 6 and
    a column of 3 go into single file through a 10 m gap at x = 110 m and re-form behind it;
    reference along +x at 1.2 m/s) with the link, vehicle and sensing of
    :data:`uuv_env.scenarios.OCEAN_REALISM`:

    - the channel is TDMA on an 80 bit/s FSK modem: vehicle j transmits in slot j of a 34.2 s
      frame, so each neighbour's message is refreshed once per frame and is between 3.7 s (time
      on air plus travel) and one frame plus that old when used; a vehicle hears nothing while it
      transmits; packets are lost with the modem's range-dependent probability;
    - the vehicles are the course-stable finned REMUS 100 (actions: thrust and rudder command);
    - obstacles are unknown until the forward sonar (50 m, 120 deg) has seen them;
    - the leader plans the re-formations from its messages carried to now in the moving
      formation (``uuv_env/events.py``): the state-based event fires when the column is past,
      not a frame later.

    Episode: 2100 steps of 0.1 s (210 s).

    Version history: v1 first version; v1, revised: the leader's reform picture is carried from
    each message's send time (before, its 34 s old positions read in the formation frame of the
    event time put the column up to 40 m back, fired the final event at 160 s instead of 125 s
    and scrambled the assignment); v1, revised again: a vehicle the leader has not heard from
    since the reset is planned at its slot, not at its reset position (the column event at 20 s
    falls in the first TDMA frame, before vehicles 5-8 have sent; their reset positions crossed
    two vehicles' paths). ``tests/data/v1_digests.json`` pins the revised trajectory.
    """)

OBSTACLE_V2 = version_2(OBSTACLE_V1, "obstacle-v2", V2_SPEED_ONLY, "obstacle-v1's single file "
                        "through the 10 m gap at x = 110 m and the re-formation behind it, the "
                        "reference changing speed.")
OBSTACLE_REAL_V2 = version_2(OBSTACLE_REAL_V1, "obstacle-real-v2", V2_SPEED_ONLY, "obstacle-real-v1 "
                             "(TDMA modem link, finned hull, sonar) with the v2 information structure.")
