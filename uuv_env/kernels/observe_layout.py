"""The observation vector's offsets as the observation kernel (:mod:`uuv_env.kernels.observe`)
reads them: the module constants of the fields that no configuration changes, and
:class:`KernelOffsets` (the offsets a configuration's layout sets) and :class:`KernelFlags` (the
options the kernel branches on), handed to the kernel as arguments."""

from __future__ import annotations

from typing import NamedTuple

from ..channel import MESSAGE_FIELDS, MESSAGE_VECTORS, MESSAGE_WIDTH, message_pair
from ..observations import NEIGHBOUR_FROM_MESSAGE, OWN_ROTATED, ObservationLayout

__all__ = ["KernelOffsets", "KernelFlags", "kernel_offsets"]

# Offsets that no configuration changes, taken from the numpy modules that define them (numba
# compiles a global as a constant; the kernels' cache key covers the values, uuv_env/kernels/_jit.py).
_OWN = ObservationLayout(2, 0).own
_HEADING, _SLOT_ERROR, _SLOT_ERROR_RATE = (_OWN[f].start for f in ("heading", "slot_error", "slot_error_rate"))
_SLOT_VELOCITY, _SLOT_ACCELERATION = _OWN["slot_velocity"].start, _OWN["slot_acceleration"].start
_BODY_VELOCITY, _PINNED = _OWN["body_velocity"].start, _OWN["pinned"].start
#: message fields (float index into a held message, uuv_env.channel.MESSAGE_FIELDS)
_MSG_X, _MSG_Y, _MSG_VX, _MSG_VY = (MESSAGE_FIELDS.index(f) for f in ("x", "y", "vx", "vy"))
_MSG_FLOATS = 2 * MESSAGE_WIDTH
#: the complex entries of a message rotated into the receiver's body frame
_ROTATED = message_pair(MESSAGE_VECTORS[0][0], MESSAGE_VECTORS[-1][1])
_MSG_ROTATED_START, _MSG_ROTATED_STOP = _ROTATED.start, _ROTATED.stop
_NEIGHBOUR = ObservationLayout(2, 0).neighbour  # the fields every neighbour block starts with
_FROM_MESSAGE, _AGE, _LINK = (_NEIGHBOUR[f].start for f in (NEIGHBOUR_FROM_MESSAGE[0][0], "age", "link"))
_OBSTACLE = ObservationLayout(2, 1).obstacle
_OB_SIZE = ObservationLayout(2, 1).obstacle_size
_OB_POSITION, _OB_RADIUS, _OB_PRESENT = (_OBSTACLE[f].start for f in ("rel_position", "radius", "present"))


class KernelOffsets(NamedTuple):
    """The offsets of the observation vector that depend on the configuration, taken from its
    :class:`uuv_env.observations.ObservationLayout` when the stage is built and handed to the
    kernel as an argument (:func:`kernel_offsets`): where the neighbour and obstacle blocks
    start, the neighbour block's size, and the start inside a neighbour block of the optional
    fields (-1: the layout has no such field). The offsets that no configuration changes are
    module constants taken from :mod:`uuv_env.observations` and :mod:`uuv_env.channel`."""

    nb_start: int
    nb_size: int
    slot_offset: int
    vehicle_id: int
    present: int
    ob_start: int
    plan: int


class KernelFlags(NamedTuple):
    """The options ``_build`` branches on."""

    navigating: bool
    body: bool
    fused: bool
    nearest: bool
    slot_offset: bool
    ranging: bool
    send_time: bool
    plan: bool
    bank: bool
    draw: bool


#: the own fields the kernel writes, with their widths (checked against the layout)
_OWN_WIDTHS = {"heading": 2, "slot_error": 2, "slot_error_rate": 2, "slot_velocity": 2,
               "slot_acceleration": 2, "body_velocity": 3, "pinned": 1}
#: the plan fields of a neighbour block, in order, with their widths (``plan_source="messages"``)
_PLAN_WIDTHS = {"plan_heading": 2, "plan_speed": 1, "plan_turn_rate": 1, "plan_accel": 1, "plan_valid": 1}
#: the own fields the kernel rotates into the body frame (``_own``)
_OWN_ROTATED = ("slot_error", "slot_error_rate", "slot_velocity", "slot_acceleration")


def kernel_offsets(layout) -> KernelOffsets:
    """The :class:`KernelOffsets` of an :class:`uuv_env.observations.ObservationLayout`; raises
    ``AssertionError`` if its blocks are not those the kernel writes."""
    own, nb = layout.own, layout.neighbour
    widths = {name: sl.stop - sl.start for name, sl in own.items()}
    if own != _OWN or widths != _OWN_WIDTHS or tuple(OWN_ROTATED) != _OWN_ROTATED:
        raise AssertionError(f"own block {widths} (rotated {OWN_ROTATED}): the observation kernel "
                             f"writes {_OWN_WIDTHS} (rotated {_OWN_ROTATED})")
    if any(nb[name] != sl for name, sl in _NEIGHBOUR.items()) or layout.obstacle != _OBSTACLE:
        raise AssertionError("the neighbour or obstacle block does not start with the fields the "
                             "observation kernel writes")
    first, last = NEIGHBOUR_FROM_MESSAGE[0][0], NEIGHBOUR_FROM_MESSAGE[-1][0]
    if nb[last].stop - nb[first].start != _MSG_FLOATS:
        raise AssertionError("the neighbour block must copy the whole message (the kernel copies "
                             f"{_MSG_FLOATS} floats)")

    def at(name):
        return nb[name].start if name in nb else -1
    if layout.plan:
        start = nb["plan_heading"].start
        for name, width in _PLAN_WIDTHS.items():
            if nb.get(name) != slice(start, start + width):
                raise AssertionError(f"the plan fields must be adjacent, as {_PLAN_WIDTHS} (the "
                                     "observation kernel writes them in one go)")
            start += width
    return KernelOffsets(layout.neighbour_start, layout.neighbour_size, at("slot_offset"), at("vehicle_id"),
                         at("present"), layout.obstacle_start, at("plan_heading"))
