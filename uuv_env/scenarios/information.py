"""What the scenario versions change: the v1 information structure, the ocean-realism link,
vehicle and sensing, and the v2 information structure with its manoeuvres.

v1 (every ``*-v1`` scenario, :data:`V1_INFORMATION`): only the leaders know the reference
position. v2 (:func:`version_2`): the reference plan reaches followers only through the leaders'
delayed messages, every episode manoeuvres on a path of its own, and ranging gives send-time
geometry. In v1 a follower observed its own slot's velocity and acceleration *now* and the
design rotated by today's heading, so a stale leader message was carried forward exactly and a
law that ignores the delay held the formation at any delay. In v2 (``docs/environment.md``, "v2"):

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

import numpy as np

from ..manoeuvres import Manoeuvres
from .base import Scenario

__all__ = ["V1_INFORMATION", "OCEAN_REALISM", "V2_INFORMATION", "V2_MANOEUVRES", "V2_SPEED_ONLY",
           "version_2"]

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

#: The v2 information structure: v1's plus the plan through the messages and send-time ranging.
V2_INFORMATION: dict[str, Any] = dict(V1_INFORMATION, plan_source="messages", ranging_time="send")

#: The manoeuvres of keep-v2: turns and speed changes throughout. At 0.03 rad/s the wedge's
#: outer slots of keep-v1 would need more than 2 m/s (only 6-7 of 10 episodes form with no
#: delay, seeds 2000-2009), hence the 0.02 rad/s unit.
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


def version_2(parent: Scenario, name: str, manoeuvres: Manoeuvres, summary: str,
              **defaults: Any) -> Scenario:
    """The v2 scenario ``name`` built from its v1 ``parent``: the v2 information structure
    (:data:`V2_INFORMATION`), per-episode ``manoeuvres``, and ``defaults`` on top of the
    parent's; the description is ``summary`` followed by the list of changes."""
    kind = "turns and speed changes" if manoeuvres.turns_until is None else "speed changes only"
    seconds = defaults.get("max_cycles", parent.defaults.get("max_cycles")) / 10
    text = f"{name}: {summary}" + _CHANGES.format(base=parent.name, manoeuvres=kind) \
        + f"\n\n    Episode: {seconds:.0f} s of 0.1 s steps.\n"
    return replace(parent, name=name, manoeuvres=manoeuvres, description=text,
                   defaults={**parent.defaults, **V2_INFORMATION, **defaults})
