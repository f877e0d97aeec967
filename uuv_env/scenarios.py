"""Named scenarios: the registry and the three built-in tasks.

A scenario is a named, versioned preset: default config values, the formation task (shapes,
scale bounds, centroid regions), the reference path, the obstacles, how vehicles start and when
the planner (re)assigns slots. Changing any of these for an existing name bumps its ``-vN``.
Coordinates chosen for the paper's scenario (which gives none) are kept in this module, in one place.

Scenario docstrings describe the task; the observation, action and reward layout common to all
scenarios is documented on :class:`uuv_env.env.UUVFormationEnv`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import EnvConfig
from .pose import push_apart
from .registry import Registry
from .reward import RewardTerm
from .task import FormationTask, SubFormation
from .manoeuvres import Manoeuvres
from .reference import Reference
from .shapes import make_shape

__all__ = ["DEFAULT_SCENARIO", "Scenario", "Event", "register_scenario", "get_scenario", "list_scenarios",
           "SCENARIOS", "V1_INFORMATION", "OCEAN_REALISM"]


@dataclass(frozen=True)
class Event:
    """A reform event: the planner assigns the vehicles to the slots of ``task`` when it fires.

    Attributes:
        task: index into :meth:`Scenario.tasks` of the formation to form.
        time: for a timed event, the time (s) at which it fires.
        clear_point, clear_direction: for a state-based event (``time`` None), it fires as soon
            as every vehicle, as the leader (the first pinned vehicle) knows their positions
            from its delayed messages, is past the line through ``clear_point`` (m, world)
            perpendicular to ``clear_direction``, i.e. ``(p - clear_point) . direction > 0``.
        min_time: a state-based event never fires before this time (s).
    """

    task: int = 0
    time: float | None = None
    clear_point: tuple[float, float] = (0.0, 0.0)
    clear_direction: tuple[float, float] = (1.0, 0.0)
    min_time: float = 0.0

    @property
    def timed(self) -> bool:
        return self.time is not None


@dataclass(frozen=True)
class Scenario:
    """Base scenario. Subclasses override :meth:`task` and may override the rest.

    Attributes:
        name: registry name with version, e.g. ``"keep-v0"``.
        defaults: EnvConfig field values this scenario uses unless overridden.
        reference: the reference path.
        obstacles: (K, 3) rows ``x, y, radius`` in m, world frame.
        plan_at_reset: run the planner at reset (else the fixed index assignment is used).
        reform_times: times (s) at which the planner reassigns slots (the reform trigger).
        init_mode: ``"near_slots"`` (slot + Gaussian noise) or ``"scattered"`` (uniform box).
        init_spread: std (near_slots) or half-width (scattered) of the initial positions, m.
        init_heading_spread: half-width of the initial heading error, rad.
        init_speed: initial surge as a fraction of the reference speed.
        events: reform events (:class:`Event`); when given they replace ``reform_times`` and
            may switch between the formations of :meth:`tasks`.
        reward_terms: the reward terms (:mod:`uuv_env.reward`); None: ``DEFAULT_TERMS``.
        description: what the scenario is, when it is built from another one with
            ``dataclasses.replace`` (``doc`` falls back to the class docstring).
        manoeuvres: per-episode manoeuvre plans (:class:`uuv_env.manoeuvres.Manoeuvres`): each
            environment draws its own reference at reset, starting from ``reference``'s start,
            heading and speed; None: every episode sails ``reference``.
    """

    name: str = ""
    defaults: dict[str, Any] = field(default_factory=dict)
    reference: Reference = field(default_factory=Reference)
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_at_reset: bool = False
    reform_times: tuple[float, ...] = ()
    init_mode: str = "near_slots"
    init_spread: float = 1.0
    init_heading_spread: float = 0.1
    init_speed: float = 1.0
    events: tuple[Event, ...] = ()
    reward_terms: tuple[RewardTerm, ...] | None = None
    manoeuvres: Manoeuvres | None = None
    description: str = ""

    @property
    def doc(self) -> str:
        """The scenario's documentation: ``description``, else its class docstring."""
        return self.description or type(self).__doc__ or ""

    def task(self, config: EnvConfig) -> FormationTask:  # pragma: no cover - abstract
        raise NotImplementedError

    def tasks(self, config: EnvConfig) -> tuple[FormationTask, ...]:
        """Every formation of the scenario; the first is flown from reset, events switch."""
        return (self.task(config),)

    def initial_state(self, rng: np.random.Generator, config: EnvConfig,
                      nominal_world: np.ndarray) -> np.ndarray:
        """Initial state (6, N) drawn from ``rng``; ``nominal_world`` (N, 2) nominal slots."""
        n = config.num_vehicles
        ref = self.reference(np.zeros(1))
        th = float(ref.heading[0])
        if self.init_mode == "near_slots":
            pos = nominal_world + rng.normal(0.0, self.init_spread, size=(n, 2))
            pos = push_apart(pos, 2.0 * config.collision_distance)
        else:
            centre = nominal_world.mean(axis=0)
            pos = centre + rng.uniform(-self.init_spread, self.init_spread, size=(n, 2))
            pos = push_apart(pos, 2.0 * config.collision_distance)
        psi = th + rng.uniform(-self.init_heading_spread, self.init_heading_spread, size=n)
        u = np.full(n, self.init_speed * self.reference.speed)
        zeros = np.zeros(n)
        return np.stack([pos[:, 0], pos[:, 1], psi, u, zeros, zeros])


def _check_version(name: str) -> None:
    head, _, ver = name.rpartition("-v")
    if not head or not ver.isdigit():
        raise ValueError(f"scenario name {name!r}: expected '<name>-v<N>'")


#: The scenario of ``make_env()`` with no arguments (registered by ``uuv_env/scenarios_v2.py``).
DEFAULT_SCENARIO = "keep-v2"

#: Every registered scenario by name (:class:`uuv_env.registry.Registry`; names end in ``-vN``).
SCENARIOS: Registry[Scenario] = Registry("scenario", check_name=_check_version)


def register_scenario(scenario: Scenario) -> Scenario:
    """Add a scenario to the registry (its name must end in ``-vN`` and be new)."""
    return SCENARIOS.register(scenario.name, scenario)


def get_scenario(name: str) -> Scenario:
    """The registered scenario ``name``; an unknown name raises ValueError listing the known."""
    return SCENARIOS.get(name)


def list_scenarios() -> list[str]:
    """Names of every registered scenario."""
    return SCENARIOS.list()


# ------------------------------------------------------------------------------ keep-v0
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


register_scenario(KeepScenario(
    name="keep-v0",
    defaults=dict(max_cycles=900, planner="fixed"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.2,
                        segments=((15.0, 0.0), (20.0, 0.02), (10.0, 0.0), (20.0, -0.02))),
    plan_at_reset=False,
    init_mode="near_slots", init_spread=1.0, init_heading_spread=0.1, init_speed=1.0,
))


def _two_groups(config: EnvConfig, lateral: float, box: float) -> FormationTask:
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


# ----------------------------------------------------------------------------- reform-v0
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
        return _two_groups(config, lateral=14.0, box=5.0)


register_scenario(ReformScenario(
    name="reform-v0",
    defaults=dict(max_cycles=1200, planner="exact"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.0),
    plan_at_reset=True,
    init_mode="scattered", init_spread=35.0, init_heading_spread=0.6, init_speed=0.5,
))


# --------------------------------------------------------------------------- obstacle-v0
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
        return _two_groups(config, lateral=12.0, box=4.0)


register_scenario(ObstacleScenario(
    name="obstacle-v0",
    defaults=dict(max_cycles=1800, planner="exact"),
    reference=Reference(start=(0.0, 0.0), heading=0.0, speed=1.2),
    obstacles=OBSTACLE_V0_OBSTACLES,
    plan_at_reset=True,
    reform_times=(115.0,),
    init_mode="near_slots", init_spread=4.0, init_heading_spread=0.2, init_speed=1.0,
))



# ================================================================================== v1
#: Information structure and sensing shared by the v1 scenarios. Only the paper's leaders (its
#: UUVs 1, 4 and 9: indices 0, 3, 8) know the reference position; the others form from relative
#: information (``slot_offset``) and what the leaders' messages carry. Currents use the
#: relative-velocity form. Navigation: an unpinned vehicle's own position fix drifts as a random
#: walk of 0.05 m/sqrt(s) (0.67 m after 180 s, ~0.3 % of the distance sailed at 1.2 m/s, inside
#: the 0.1-1 % of distance travelled quoted for DVL-aided inertial navigation by Paull et al.,
#: "AUV navigation and localization: a review", IEEE J. Oceanic Eng. 39(1), 2014); acoustic
#: ranging adds 0.2 m (std) to every received relative position (docs/model.md, section 7).
V1_INFORMATION: dict[str, Any] = dict(reference_access="pinned", pinned="leaders",
                                      obs_slot_offset=True, current_model="relative",
                                      nav_drift=0.05, ranging_noise=0.2)


@dataclass(frozen=True)
class KeepScenarioV1(KeepScenario):
    """keep-v1: keep-v0's wedge and reference with leaders-only information.

    As keep-v0 (9 vehicles, 8 m wedge, 1.2 m/s reference with two ramped turns, 900 steps of
    0.1 s, fixed slots) but only vehicles 0, 3 and 8 (the paper's leaders) observe their slot
    error; the others see the formation design (``slot_offset``), the reference velocity plan,
    their own motion and the delayed, lossy messages, so the links decide how well they hold the
    formation. Currents in the relative-velocity form, navigation drift and ranging noise as in
    :data:`V1_INFORMATION`. Episode: 900 steps of 0.1 s (90 s).

    Version history: v0 every vehicle observed its own slot error (the links barely mattered);
    v1 leaders-only reference, ``slot_offset`` field, ground velocities with a current,
    navigation drift and ranging noise.
    """


register_scenario(KeepScenarioV1(
    name="keep-v1",
    defaults=dict(max_cycles=900, planner="fixed", **V1_INFORMATION),
    reference=SCENARIOS["keep-v0"].reference,
    plan_at_reset=False,
    init_mode="near_slots", init_spread=1.0, init_heading_spread=0.1, init_speed=1.0,
))


@dataclass(frozen=True)
class ReformScenarioV1(ReformScenario):
    """reform-v1: reform-v0's scattered start with leaders-only information.

    As reform-v0 (9 vehicles scattered in a 70 m box form a triangle of 6 on the left and a
    column of 3 on the right; the planner assigns sub-formations and slots at reset; 1.0 m/s
    straight reference; 1200 steps of 0.1 s) with the v1 information structure of
    :data:`V1_INFORMATION`: a follower finds its slot through the leaders' messages.
    Episode: 1200 steps of 0.1 s (120 s).

    Version history: v0 every vehicle observed its own slot error; v1 leaders-only reference,
    ``slot_offset`` field, ground velocities with a current, navigation drift, ranging noise.
    """


register_scenario(ReformScenarioV1(
    name="reform-v1",
    defaults=dict(max_cycles=1200, planner="exact", **V1_INFORMATION),
    reference=SCENARIOS["reform-v0"].reference,
    plan_at_reset=True,
    init_mode="scattered", init_spread=35.0, init_heading_spread=0.6, init_speed=0.5,
))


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
    information as in :data:`V1_INFORMATION`. Episode: 2100 steps of 0.1 s (210 s).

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


register_scenario(ObstacleScenarioV1(
    name="obstacle-v1",
    defaults=dict(max_cycles=2100, planner="exact", **V1_INFORMATION),
    reference=SCENARIOS["obstacle-v0"].reference,
    obstacles=OBSTACLE_V1_OBSTACLES,
    plan_at_reset=True,
    events=(Event(task=1, time=20.0),
            Event(task=0, clear_point=(126.0, 0.0), clear_direction=(1.0, 0.0), min_time=60.0)),
    init_mode="near_slots", init_spread=4.0, init_heading_spread=0.2, init_speed=1.0,
))


# ================================================================================ ocean realism
#: The link, vehicle and sensing of the realistic scenarios (docs/model.md, section 8): the
#: low-rate WHOI Micro-Modem class FSK modem (256-bit packets, 3.7 s on air) shared by TDMA (one
#: 3.8 s slot per vehicle, a 34.2 s frame for 9 vehicles), half-duplex, range-dependent loss from
#: the SNR chain, the finned REMUS 100 (thrust and rudder) and a forward-looking sonar of 50 m
#: range and 120 deg field of view with 0.5 m range noise (forward-looking imaging sonars of
#: this class are specified to about 100 m; 50 m is a conservative working range).
OCEAN_REALISM: dict[str, Any] = dict(modem="micromodem_fsk", medium_access="tdma", half_duplex=True,
                                     loss_model="physical", tdma_guard=0.1,
                                     vehicle="remus100_finned", sonar_range=50.0,
                                     sonar_fov=2.0 * np.pi / 3.0, sonar_range_noise=0.5)


@dataclass(frozen=True)
class ObstacleScenarioReal(ObstacleScenarioV1):
    """obstacle-real-v1: obstacle-v1 with a real acoustic modem, a finned vehicle and a sonar.

    The task, obstacles, events and leaders-only information of obstacle-v1 (a triangle of 6 and
    a column of 3 go into single file through a 10 m gap at x = 110 m and re-form behind it;
    reference along +x at 1.2 m/s) with the link, vehicle and sensing of :data:`OCEAN_REALISM`:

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
    """


register_scenario(ObstacleScenarioReal(
    name="obstacle-real-v1",
    defaults=dict(SCENARIOS["obstacle-v1"].defaults, **OCEAN_REALISM),
    reference=SCENARIOS["obstacle-v1"].reference,
    obstacles=OBSTACLE_V1_OBSTACLES,
    plan_at_reset=True,
    events=SCENARIOS["obstacle-v1"].events,
    init_mode="near_slots", init_spread=4.0, init_heading_spread=0.2, init_speed=1.0,
))
