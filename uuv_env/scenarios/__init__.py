"""Named scenarios: the registry and every built-in scenario, registered here and only here.

A scenario (:class:`Scenario`, ``base.py``) is a named, versioned preset: default config values,
the formation task, the reference path, the obstacles, how vehicles start and when the planner
(re)assigns slots. The built-in ones are data in one module per family, each version built from
its predecessor with ``dataclasses.replace``:

==============  ===============================================================================
module          scenarios
==============  ===============================================================================
``keep``        keep-v0, keep-v1, keep-v2
``reform``      reform-v0, reform-v1, reform-v2
``obstacle``    obstacle-v0, obstacle-v1, obstacle-real-v1, obstacle-v2, obstacle-real-v2
``large``       keep-large-v1
==============  ===============================================================================

``information.py`` holds what a version changes (:data:`V1_INFORMATION`, :data:`OCEAN_REALISM`,
the v2 information structure and manoeuvres). Importing a family module registers nothing:
:data:`BUILTIN` lists every built-in scenario and this package registers it when it is
imported, so :func:`get_scenario` always sees them. A scenario of one's own goes in with
:func:`register_scenario`. Each scenario's ``doc`` describes the task; the observation, action
and reward layout common to all scenarios is documented on :class:`uuv_env.env.UUVFormationEnv`.
"""

from __future__ import annotations

from ..registry import Registry
from .base import Event, Scenario
from .information import OCEAN_REALISM, V1_INFORMATION, V2_INFORMATION, V2_MANOEUVRES, V2_SPEED_ONLY
from .keep import KEEP_V0, KEEP_V1, KEEP_V2, KeepScenario
from .large import KEEP_LARGE_V1, LARGE_SPACING, KeepLargeScenario
from .obstacle import (OBSTACLE_REAL_V1, OBSTACLE_REAL_V2, OBSTACLE_V0, OBSTACLE_V0_OBSTACLES, OBSTACLE_V1,
                       OBSTACLE_V1_OBSTACLES, OBSTACLE_V2, ObstacleScenario, ObstacleScenarioV1)
from .reform import REFORM_V0, REFORM_V1, REFORM_V2, ReformScenario

__all__ = ["DEFAULT_SCENARIO", "Scenario", "Event", "register_scenario", "get_scenario", "list_scenarios",
           "SCENARIOS", "BUILTIN", "V1_INFORMATION", "OCEAN_REALISM", "V2_INFORMATION", "V2_MANOEUVRES",
           "V2_SPEED_ONLY", "OBSTACLE_V0_OBSTACLES", "OBSTACLE_V1_OBSTACLES", "LARGE_SPACING",
           "KeepScenario", "ReformScenario", "ObstacleScenario", "ObstacleScenarioV1", "KeepLargeScenario"]

#: The scenario of ``make_env()`` with no arguments.
DEFAULT_SCENARIO = "keep-v2"

#: Every built-in scenario, in registration order.
BUILTIN: tuple[Scenario, ...] = (
    KEEP_V0, REFORM_V0, OBSTACLE_V0,
    KEEP_V1, REFORM_V1, OBSTACLE_V1, OBSTACLE_REAL_V1, KEEP_LARGE_V1,
    KEEP_V2, REFORM_V2, OBSTACLE_V2, OBSTACLE_REAL_V2,
)


def _check_version(name: str) -> None:
    head, _, ver = name.rpartition("-v")
    if not head or not ver.isdigit():
        raise ValueError(f"scenario name {name!r}: expected '<name>-v<N>'")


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


for _scenario in BUILTIN:
    register_scenario(_scenario)
del _scenario
