"""The observation fields: every field's facts in one table, from which the layout, its bounds,
the typical scales and the kernels' offsets are derived.

A row (:class:`Field`) gives a field's name, its width (floats), the kind of its bound (the
published clipping limit, :data:`BOUND_KINDS`), whether it is signed (``[-b, b]``) or not
(``[0, b]``), its typical magnitude (the divisor of :func:`uuv_env.observations.observation_scales`)
and whether it is a 2-D vector expressed in the vehicle's body frame with ``obs_frame="body"``.
The blocks of the vector are tuples of rows, in vector order: :data:`OWN`, :data:`NEIGHBOUR`
followed by the optional :data:`SLOT_OFFSET`, :data:`PLAN` and :data:`NEIGHBOUR_ID`, and
:data:`OBSTACLE`. What each field means, with units, is the table of :mod:`uuv_env.observations`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Field", "BOUND_KINDS", "OWN", "NEIGHBOUR", "SLOT_OFFSET", "PLAN", "NEIGHBOUR_ID", "OBSTACLE",
           "ALL", "TYPICAL_SCALES", "names_and_widths", "rotated"]

#: Kinds of bound and what each is (the arguments of ``ObservationLayout.bounds``): ``one`` 1;
#: ``position`` the position limit; ``velocity`` the velocity limit; ``relative_velocity`` twice
#: it; ``rate`` the yaw-rate limit; ``acceleration``; ``age`` the age limit; ``link`` the
#: largest link weight.
BOUND_KINDS = ("one", "position", "velocity", "relative_velocity", "rate", "acceleration", "age", "link")


@dataclass(frozen=True)
class Field:
    """One field of an observation block.

    Attributes:
        name: the field's name in the layout.
        width: floats.
        bound: kind of its bound (:data:`BOUND_KINDS`).
        signed: bounds ``[-b, b]``; False: ``[0, b]``.
        scale: typical magnitude in normal operation, in the field's units.
        rotated: a 2-D vector expressed in the vehicle's body frame with ``obs_frame="body"``.
        last: the name of another field whose bound and typical scale the field's last entry
            takes (the yaw rate ``r`` of ``body_velocity`` is a ``yaw_rate``); None: the same.
    """

    name: str
    width: int
    bound: str
    signed: bool
    scale: float
    rotated: bool = False
    last: str | None = None

    def __post_init__(self) -> None:
        if self.bound not in BOUND_KINDS:
            raise ValueError(f"Field {self.name!r}: bound={self.bound!r}, expected one of {BOUND_KINDS}")
        if self.rotated and self.width != 2:
            raise ValueError(f"Field {self.name!r}: only a 2-D vector can be rotated")


#: The own block.
OWN: tuple[Field, ...] = (
    Field("heading", 2, "one", True, 1.0),
    Field("slot_error", 2, "position", True, 5.0, rotated=True),
    Field("slot_error_rate", 2, "velocity", True, 1.0, rotated=True),
    Field("slot_velocity", 2, "velocity", True, 1.0, rotated=True),
    Field("slot_acceleration", 2, "acceleration", True, 0.1, rotated=True),
    Field("body_velocity", 3, "velocity", True, 1.0, last="yaw_rate"),
    Field("pinned", 1, "one", False, 1.0),
)
#: The neighbour block: the held message field for field (``uuv_env.channel.MESSAGE_FIELDS``),
#: then its age and the link weight.
NEIGHBOUR: tuple[Field, ...] = (
    Field("rel_position", 2, "position", True, 20.0, rotated=True),
    Field("rel_velocity", 2, "relative_velocity", True, 1.0, rotated=True),
    Field("error", 2, "position", True, 5.0, rotated=True),
    Field("error_rate", 2, "velocity", True, 1.0, rotated=True),
    Field("heading", 2, "one", True, 1.0, rotated=True),
    Field("yaw_rate", 1, "rate", True, 0.1),
    Field("pinned", 1, "one", False, 1.0),
    Field("age", 1, "age", False, 1.0),
    Field("link", 1, "link", False, 1.0),
)
#: Appended to the neighbour block with ``EnvConfig.obs_slot_offset``: the formation design.
SLOT_OFFSET: tuple[Field, ...] = (Field("slot_offset", 2, "position", True, 20.0, rotated=True),)
#: Appended with ``EnvConfig.plan_source="messages"`` (v2): the plan a leader broadcast
#: (:mod:`uuv_env.plan_view`).
PLAN: tuple[Field, ...] = (
    Field("plan_heading", 2, "one", True, 1.0, rotated=True),
    Field("plan_speed", 1, "velocity", False, 1.0),
    Field("plan_turn_rate", 1, "rate", True, 0.02),
    Field("plan_accel", 1, "acceleration", True, 0.1),
    Field("plan_valid", 1, "one", False, 1.0),
)
#: Appended last with ``EnvConfig.max_neighbours``: who the block is, and whether it is one.
NEIGHBOUR_ID: tuple[Field, ...] = (Field("vehicle_id", 1, "one", False, 1.0),
                                   Field("present", 1, "one", False, 1.0))
#: The obstacle block.
OBSTACLE: tuple[Field, ...] = (
    Field("rel_position", 2, "position", True, 20.0, rotated=True),
    Field("radius", 1, "position", False, 20.0),
    Field("present", 1, "one", False, 1.0),
)


#: Every row of every block.
ALL: tuple[Field, ...] = OWN + NEIGHBOUR + SLOT_OFFSET + PLAN + NEIGHBOUR_ID + OBSTACLE


def names_and_widths(block: tuple[Field, ...]) -> tuple[tuple[str, int], ...]:
    """``((name, width), ...)`` of a block, in order."""
    return tuple((f.name, f.width) for f in block)


def rotated(block: tuple[Field, ...]) -> tuple[str, ...]:
    """Names of a block's fields expressed in the body frame, in order."""
    return tuple(f.name for f in block if f.rotated)


def _typical_scales() -> dict[str, float]:
    out: dict[str, float] = {}
    facts: dict[str, tuple] = {}
    for f in ALL:
        fact = (f.bound, f.signed, f.scale)
        if facts.setdefault(f.name, fact) != fact:  # one name, one quantity, in every block
            raise AssertionError(f"observation field {f.name!r} has different facts in two blocks")
        out[f.name] = f.scale
    return out


#: Typical magnitude of each field by name (units of the field), for
#: :func:`uuv_env.observations.observation_scales`.
TYPICAL_SCALES: dict[str, float] = _typical_scales()
