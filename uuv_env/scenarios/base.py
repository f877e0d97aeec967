"""The scenario record: :class:`Scenario` (abstract: a family supplies ``task``) and :class:`Event`.

A scenario is a named, versioned preset: default config values, the formation task (shapes,
scale bounds, centroid regions), the reference path, the obstacles, how vehicles start and when
the planner (re)assigns slots. Changing any of these for an existing name bumps its ``-vN``.
The families (``keep.py``, ``reform.py``, ``obstacle.py``, ``large.py`` beside this module)
subclass :class:`Scenario` once per kind of task and build later versions from earlier ones with
``dataclasses.replace``; ``uuv_env/scenarios/__init__.py`` registers them all.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import EnvConfig
from ..manoeuvres import Manoeuvres
from ..pose import push_apart
from ..reference import Reference
from ..reward import RewardTerm
from ..task import FormationTask

__all__ = ["Scenario", "Event"]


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
class Scenario(ABC):
    """Base scenario (abstract). A family subclass implements :meth:`task` and may override
    :meth:`tasks` and :meth:`initial_state`; later versions of a family are usually the same
    class with other field values (``dataclasses.replace``) and a ``description``.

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

    @abstractmethod
    def task(self, config: EnvConfig) -> FormationTask:
        """The formation flown from reset (for ``config.num_vehicles`` vehicles)."""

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
