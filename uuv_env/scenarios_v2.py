"""The v2 scenarios: the reference plan reaches followers only through the leaders' delayed
messages, every episode manoeuvres on a path of its own, and ranging gives send-time geometry.

In v1 a follower observed its own slot's velocity and acceleration *now* and the design rotated
by today's heading, so a stale leader message was carried forward exactly and a law that
ignores the delay held the formation at any delay. In v2 (``docs/environment.md``, "v2"):

- **the plan through the messages** (``plan_source="messages"``, :mod:`uuv_env.plan_view`): a
  follower knows the plan as of the send time of its freshest leader message; leaders'
  neighbour blocks carry the broadcast reference state (``plan_*`` fields);
- **per-episode manoeuvres** (:mod:`uuv_env.manoeuvres`): after 10 s straight, segments of
  6-16 s with speeds U(1.0, 1.4) m/s and (keep-v2) turn rates ``{-1, 0, +1} x U(0.5, 1) x 0.02``
  rad/s, changed over 4 s ramps, drawn per environment from its seed;
- **send-time ranging** (``ranging_time="send"``): ``rel_position = p_j(t_s) - p_i(t_s)`` plus
  the ranging noise; a vehicle carries its own motion across the age itself.

Each v2 scenario is its v1 predecessor with these changes (``dataclasses.replace``); geometry,
events, vehicles and links are v1's.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from .manoeuvres import Manoeuvres
from .scenarios import SCENARIOS, V1_INFORMATION, register_scenario

__all__ = ["V2_INFORMATION", "V2_MANOEUVRES", "V2_SPEED_ONLY"]

#: The v2 information structure: v1's plus the plan through the messages and send-time ranging.
V2_INFORMATION: dict[str, Any] = dict(V1_INFORMATION, plan_source="messages", ranging_time="send")

#: The manoeuvres of keep-v2 and reform-v2: turns and speed changes throughout. At 0.03 rad/s
#: the wedge's outer slots of keep-v1 would need more than 2 m/s (only 6-7 of 10 episodes form
#: with no delay, seeds 2000-2009), hence the 0.02 rad/s unit.
V2_MANOEUVRES = Manoeuvres(straight=10.0, segment=(6.0, 16.0), turn_rate=0.02, turn_scale=(0.5, 1.0),
                           speed=(1.0, 1.4), ramp=4.0)

#: The manoeuvres of reform-v2 and the obstacle scenarios: speed changes throughout and no
#: turns. In the obstacle scenarios the route along +x must still pass the 10 m gap at
#: x = 110 m, with the events where v1 has them. In reform-v2 the slots sit up to ~25 m off the
#: reference point, so a turning plan slows the inner ones to ~0.3 m/s, below the 0.5 m/s surge
#: floor of the scripted laws; with turns the predictor formed 0 of 5 episodes at a 2 s delay
#: (seeds 2000-2004), with speed changes only 5 of 5.
V2_SPEED_ONLY = replace(V2_MANOEUVRES, turns_until=0.0)


_CHANGES = """
    Changes from {base}: the plan reaches followers only through the leaders' delayed messages
    (``plan_source="messages"``: own slot velocity, acceleration and error rate and the design
    rotation as of the freshest leader message; ``plan_*`` neighbour fields), send-time ranging
    (``ranging_time="send"``) and a reference drawn per episode ({manoeuvres})."""


def _v2(name: str, base: str, manoeuvres: Manoeuvres, summary: str, **defaults: Any) -> None:
    parent = SCENARIOS[base]
    kind = "turns and speed changes" if manoeuvres.turns_until is None else "speed changes only"
    seconds = defaults.get("max_cycles", parent.defaults.get("max_cycles")) / 10
    text = f"{name}: {summary}" + _CHANGES.format(base=base, manoeuvres=kind) \
        + f"\n\n    Episode: {seconds:.0f} s of 0.1 s steps.\n"
    register_scenario(replace(parent, name=name, manoeuvres=manoeuvres, description=text,
                              defaults={**parent.defaults, **V2_INFORMATION, **defaults}))


def register_v2() -> None:
    """Register keep-v2, reform-v2, obstacle-v2 and obstacle-real-v2 (once)."""
    if "keep-v2" in SCENARIOS.list():
        return
    _v2("keep-v2", "keep-v1", V2_MANOEUVRES, "hold keep-v1's 8 m wedge of 9 vehicles (leaders 0, "
        "3 and 8) while the reference turns and changes speed.", max_cycles=1200)
    _v2("reform-v2", "reform-v1", V2_SPEED_ONLY, "scattered vehicles form reform-v1's triangle "
        "and column (planner at reset) while the reference changes speed.")
    _v2("obstacle-v2", "obstacle-v1", V2_SPEED_ONLY, "obstacle-v1's single file through the 10 m "
        "gap at x = 110 m and the re-formation behind it, the reference changing speed.")
    _v2("obstacle-real-v2", "obstacle-real-v1", V2_SPEED_ONLY, "obstacle-real-v1 (TDMA modem "
        "link, finned hull, sonar) with the v2 information structure.")
