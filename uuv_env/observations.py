"""Observation layout: named slices of each vehicle's float32 observation vector.

Every vehicle gets the same fixed-size vector (N = number of vehicles, K = obstacles observed):

==========  ======================  =====================================================  ========
block        field                   quantity                                               units
==========  ======================  =====================================================  ========
own          heading                 cos psi, sin psi (world frame)                          -
own          slot_error              e_i = p_i - slot_i                                      m
own          slot_error_rate         v_i - slot velocity                                     m/s
own          slot_velocity           velocity of the own slot (reference velocity f(t))      m/s
own          slot_acceleration       acceleration of the own slot (f'(t))                    m/s^2
own          body_velocity           u, v, r                                                 m/s, rad/s
own          pinned                  1 if the vehicle is pinned to the reference             -
neighbour k  rel_position            p_j(t - tau) - p_i(t)                                   m
neighbour k  rel_velocity            v_j(t - tau) - v_i(t)                                   m/s
neighbour k  error                   e_j(t - tau), the slot error j broadcast                m
neighbour k  error_rate              de_j/dt (t - tau)                                       m/s
neighbour k  heading                 cos, sin of psi_j(t - tau) (relative to psi_i in body)  -
neighbour k  yaw_rate                r_j(t - tau)                                            rad/s
neighbour k  pinned                  1 if vehicle j is pinned to the reference               -
neighbour k  age                     age of the held message, tau                            s
neighbour k  link                    a_ij (0 = no link: the other fields are stale)          -
neighbour k  slot_offset             slot_j - slot_i, the formation design (optional)        m
neighbour k  plan_heading            cos, sin of the plan heading a leader broadcast (v2)    -
neighbour k  plan_speed              the plan's speed at the send time (v2)                  m/s
neighbour k  plan_turn_rate          the plan's turn rate at the send time (v2)              rad/s
neighbour k  plan_accel              the plan's tangential acceleration (v2)                 m/s^2
neighbour k  plan_valid              1 if the sender broadcasts the plan (a leader) (v2)     -
neighbour k  vehicle_id              j / (N - 1), who the block is (``max_neighbours`` only)  -
neighbour k  present                 1 = a neighbour, 0 = padding (``max_neighbours`` only)  -
obstacle k   rel_position            obstacle centre - p_i                                   m
obstacle k   radius                  obstacle radius                                         m
obstacle k   present                 1 if this entry is an obstacle, 0 = padding             -
==========  ======================  =====================================================  ========

``slot_offset`` is present only with ``EnvConfig.obs_slot_offset`` (the v1 scenarios): with it
``rel_position - slot_offset`` is the relative formation error of the pair, which a vehicle can
use without knowing the reference position. With ``reference_access="pinned"`` the own
``slot_error`` of an unpinned vehicle and the ``error`` / ``error_rate`` fields of an unpinned
sender are zero (the ``pinned`` flags say which).

With ``EnvConfig.plan_source="messages"`` (v2) the plan reaches a vehicle without the
reference only through the leaders' messages (:mod:`uuv_env.plan_view`): its ``slot_velocity``,
``slot_acceleration`` and ``slot_error_rate`` and the rotation of every ``slot_offset`` are
those of the plan at the send time of its freshest leader message, and the ``plan_*`` fields
carry what each leader broadcast. With ``EnvConfig.ranging_time="send"`` (v2)
``rel_position`` is ``p_j(t_s) - p_i(t_s)``, the geometry when the packet was sent (plus the
ranging noise): a vehicle carries its own motion across the message's age itself.

Neighbour blocks list the other vehicles in increasing index order (vehicle i skips itself).
With ``EnvConfig.max_neighbours = k`` there are instead ``min(k, N - 1)`` blocks: the k
*linked* neighbours (``a_ij > 0`` now) nearest by the distance the vehicle knows, the
``rel_position`` of its latest held message, nearest first (ties: lower index first), padded
with all-zero blocks (``link = present = 0``) when fewer are linked; ``vehicle_id`` tells which
vehicle a block is, so a block's position in the vector carries no identity. The selection
reads one complex number per pair (the held position) and the observation writes O(N k) floats
per environment. With ``k >= N - 1`` and every pair linked the blocks hold exactly the full
layout's information, in distance order. Obstacle blocks are sorted by distance to the
surface. Vector quantities are expressed in the configured frame: ``"body"`` (x forward, y to
port of vehicle i, the default) or ``"world"``. Values are clipped to the published bounds.
Every 2-D vector starts at an even index and every block has an even width, so the core can
fill the vector as complex64 pairs (x + iy).
"""

from __future__ import annotations

import numpy as np

from . import navigation
from .channel import MESSAGE_FIELDS, MESSAGE_VECTORS, MESSAGE_WIDTH, AcousticChannel, message_pair
from .comms import offdiag
from .kinematics import Kinematics
from .observation_fields import (NEIGHBOUR, NEIGHBOUR_ID, OBSTACLE, OWN, SLOT_OFFSET, TYPICAL_SCALES,
                                 names_and_widths, rotated)
from .observation_layout import ObservationLayout, obstacle_block, observation_scales
from .plan_view import design_offsets, freshest_leader_steps, neighbour_plan, own_plan

__all__ = ["ObservationLayout", "ObservationBuilder", "OWN_FIELDS", "NEIGHBOUR_FIELDS",
           "NEIGHBOUR_FIELDS_WITH_OFFSET", "NEIGHBOUR_ID_FIELDS", "OBSTACLE_FIELDS", "NEIGHBOUR_FROM_MESSAGE",
           "OWN_ROTATED", "TYPICAL_SCALES", "obstacle_block", "observation_scales", "offdiag"]

#: ``(name, width)`` of each field of a block, from the table of :mod:`uuv_env.observation_fields`.
OWN_FIELDS = names_and_widths(OWN)
NEIGHBOUR_FIELDS = names_and_widths(NEIGHBOUR)
#: The neighbour block with the design field (``EnvConfig.obs_slot_offset``).
NEIGHBOUR_FIELDS_WITH_OFFSET = names_and_widths(NEIGHBOUR + SLOT_OFFSET)
#: Fields appended to the neighbour block with ``EnvConfig.max_neighbours`` (k nearest).
NEIGHBOUR_ID_FIELDS = names_and_widths(NEIGHBOUR_ID)
OBSTACLE_FIELDS = names_and_widths(OBSTACLE)
#: Neighbour fields copied from the held message, with the message fields they come from.
NEIGHBOUR_FROM_MESSAGE = (("rel_position", ("x", "y")), ("rel_velocity", ("vx", "vy")),
                          ("error", ("ex", "ey")), ("error_rate", ("evx", "evy")),
                          ("heading", ("cos_psi", "sin_psi")), ("yaw_rate", ("r",)),
                          ("pinned", ("pinned",)))
#: Own 2-D vectors expressed in the vehicle's body frame with ``obs_frame="body"``.
OWN_ROTATED = rotated(OWN)


def _pairs(fields: dict[str, slice], first: str, last: str | None = None) -> slice:
    """Complex (x + iy) entries covering the fields ``first`` .. ``last`` (default ``first``)."""
    start, stop = fields[first].start, fields[last or first].stop
    if start % 2 or stop % 2:
        raise AssertionError(f"fields {first!r}..{last or first!r} do not start and end on a "
                             "complex pair (observation blocks must keep even offsets)")
    return slice(start // 2, stop // 2)


class ObservationBuilder:
    """Writes the observations of B environments (layout: :class:`ObservationLayout`).

    The vector is filled as complex64 pairs (every 2-D vector starts at an even column), so
    a relative vector is one complex subtraction and a rotation into the body frame one
    complex multiplication; every write goes through the layout's named slices.

    Args:
        layout: the observation layout.
        config: the :class:`uuv_env.config.EnvConfig` (frame, navigation errors, limits).
        num_envs: B.
        obstacles: (K, 3) rows ``x, y, radius``.
        pinning, access: (N,) pinned flags and reference access (0/1) of each vehicle.
        link: the largest link weight (for the bounds).
    """

    def __init__(self, layout: ObservationLayout, config, num_envs: int, obstacles: np.ndarray,
                 pinning: np.ndarray, access: np.ndarray, link: float = 1.0) -> None:
        if layout.own_size % 2 or layout.neighbour_size % 2 or layout.obstacle_size % 2:
            raise AssertionError("observation blocks must have even widths (complex packing)")
        self.layout, self.config, self.num_envs = layout, config, int(num_envs)
        self.obstacles, self.pinning, self.access = obstacles, pinning, access
        self.low, self.high = layout.bounds(config.obs_position_limit, config.obs_velocity_limit,
                                            config.obs_age_limit, link=link)
        self._body = config.obs_frame == "body"
        self._navigating = config.nav_drift > 0.0
        self._restricted = config.reference_access == "pinned"
        own = layout.own
        self._heading = _pairs(own, "heading")
        self._rotated = _pairs(own, OWN_ROTATED[0], OWN_ROTATED[-1])
        if self._rotated.stop - self._rotated.start != len(OWN_ROTATED):
            raise AssertionError(f"own fields {OWN_ROTATED} must be adjacent 2-D vectors")
        self._own = _pairs(own, next(iter(own)), list(own)[-1])
        # The neighbour block starts with the message, field for field, so the held message
        # is copied in one go; check that the two formats agree by name.
        for name, sent in NEIGHBOUR_FROM_MESSAGE:
            at = [MESSAGE_FIELDS.index(f) for f in sent]
            if at != list(range(layout.neighbour[name].start, layout.neighbour[name].stop)):
                raise AssertionError(f"neighbour field {name!r} is not where message fields "
                                     f"{sent} are")
        self._from_message = _pairs(layout.neighbour, NEIGHBOUR_FROM_MESSAGE[0][0],
                                    NEIGHBOUR_FROM_MESSAGE[-1][0])
        # The body-frame rotations below are those the field table marks (rotated = True).
        vectors = {pair for pair in MESSAGE_VECTORS}
        turned = tuple(name for name, sent in NEIGHBOUR_FROM_MESSAGE if tuple(sent) in vectors) \
            + ("slot_offset", "plan_heading")
        if rotated(layout.neighbour_table) != tuple(
                name for name in turned if name in layout.neighbour) \
                or rotated(layout.obstacle_table) != ("rel_position",):
            raise AssertionError("the builder rotates other fields than the field table marks")
        self._msg_position = message_pair("x")
        self._msg_rotated = message_pair("x", "sin_psi")
        self._mine = [MESSAGE_FIELDS.index(f) for f in ("x", "y", "vx", "vy")]
        n = config.num_vehicles
        self._own_buf = np.empty((self.num_envs, n, layout.own_size // 2), np.complex128)
        self._plan = layout.plan
        self._send_time = getattr(config, "ranging_time", "receive") == "send"
        self._leaders = np.asarray(pinning) > 0
        #: each environment's reference (set by the core; needed with ``plan_source="messages"``)
        self.references = None
        #: the :class:`uuv_env.sonar.Sonar` memory (``EnvConfig.sonar_range``), or None: charted
        self.sonar = None

    def _own_block(self, kin: Kinematics, drift: np.ndarray,
                   plan: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Own block (B, N, own_size / 2) complex128 (a scratch array); ``plan``: the slot
        velocity and acceleration (B, N, 2) each vehicle knows, when not the current ones."""
        own, lay = self._own_buf, self.layout.own
        ow = own.view(np.float64)
        h, e, er = lay["heading"].start, lay["slot_error"], lay["slot_error_rate"].start
        ow[..., h], ow[..., h + 1] = kin.c, kin.s
        ow[..., e.start], ow[..., e.start + 1] = kin.ex, kin.ey
        if self._navigating:  # the slot error as the vehicle computes it from its own fix
            ow[..., e] += drift
        if self._restricted:  # withheld from vehicles that do not know the reference
            ow[..., e] *= self.access[None, :, None]
        if plan is None:
            ow[..., er], ow[..., er + 1] = kin.evx, kin.evy
            ow[..., lay["slot_velocity"]] = kin.svel
            ow[..., lay["slot_acceleration"]] = kin.sacc
        else:
            svel, sacc = plan
            ow[..., er], ow[..., er + 1] = kin.vx - svel[..., 0], kin.vy - svel[..., 1]
            ow[..., lay["slot_velocity"]] = svel
            ow[..., lay["slot_acceleration"]] = sacc
        if self._body:
            own[..., self._rotated] *= own[..., self._heading].conj()
        bv = lay["body_velocity"].start
        ow[..., bv], ow[..., bv + 1], ow[..., bv + 2] = kin.u, kin.v, kin.r
        ow[..., lay["pinned"].start] = self.pinning[None, :]
        return own

    def build(self, kin: Kinematics, channel: AcousticChannel, step: np.ndarray,
              drift: np.ndarray, comm_key: np.ndarray, episode: np.ndarray,
              delta: np.ndarray | None = None) -> np.ndarray:
        """Observations (B, N, D) float32, a fresh array.

        Args:
            kin: this step's kinematics.
            channel: the channel whose held messages the vehicles see.
            step, comm_key, episode: (B,) step counters and the environments' link keys.
            drift: (B, N, 2) navigation drift of each vehicle's own position fix.
            delta: (B, N, 2) target slots, formation frame (needed with ``plan_source="messages"``).
        """
        cfg, lay = self.config, self.layout
        b, n = kin.x.shape
        obs = np.empty((b, n, lay.size), np.float32)
        obs_c = obs.view(np.complex64)
        plan = plan_heading = None
        if self._plan:
            *plan, plan_heading = self.known_plan(kin, channel, step, delta)
        own = self._own_block(kin, drift, plan)
        obs_c[..., self._own] = own
        # Neighbours: the held messages as complex numbers (B, N, N-1, M) minus the own
        # position and velocity, then the vectors rotated (one complex multiply each).
        k = lay.num_neighbours
        senders = present = position = None
        if lay.nearest:  # the k nearest linked senders: only their messages are read
            senders, present = channel.nearest(step, kin.x, kin.y, k)
            position = np.arange(n)[:, None] * (n - 1) + senders - (senders > np.arange(n)[:, None])
        g, held = channel.held_messages(step, senders)
        # All arithmetic on the contiguous gather buffer (strided complex ops are ~5x slower).
        mine = np.zeros((b, n, 1, MESSAGE_WIDTH), np.complex64)
        mf = mine.view(np.float32)
        for col, value in zip(self._mine, (kin.x, kin.y, kin.vx, kin.vy)):
            mf[..., col] = value[..., None]
        sent_from = g[..., self._msg_position.start].copy() if self._send_time else None
        np.subtract(g, mine, out=g)
        if sent_from is not None:  # the geometry at the send time: p_j(t_s) - p_i(t_s)
            g[..., self._msg_position.start] = sent_from - channel.own_at_send(step, held, senders)
        if cfg.ranging_noise > 0.0:
            nx, ny = navigation.ranging_noise(comm_key, episode, held, cfg.ranging_noise, position)
            g[..., self._msg_position.start] += (nx + 1j * ny).astype(np.complex64)
        if self._body:
            turn = np.ones((b, n, 1, MESSAGE_WIDTH), np.complex64)
            turn[..., self._msg_rotated] = own[..., self._heading, None].conj()
            np.multiply(g, turn, out=g)
        nb_lay = lay.neighbour
        nbc = obs_c[..., lay.neighbour_start // 2:lay.obstacle_start // 2]
        nbc.reshape(b, n, k, lay.neighbour_size // 2)[..., self._from_message] = g
        nb = obs[..., lay.neighbour_start:lay.obstacle_start].reshape(b, n, k, lay.neighbour_size)
        nb[..., nb_lay["age"].start] = (step[:, None, None] - held).astype(np.float32) \
            * np.float32(cfg.control_period)
        nb[..., nb_lay["link"].start] = channel.neighbour_links(senders)
        if lay.slot_offset and plan_heading is not None:  # the design as of the known plan
            off = design_offsets(delta, plan_heading, senders)
            if self._body:
                off = off * own[..., self._heading].conj()
            o = nb_lay["slot_offset"].start
            nb[..., o], nb[..., o + 1] = off.real, off.imag
        elif lay.slot_offset:  # the design: slot_j - slot_i, now, in the observation frame
            sp = (kin.x - kin.ex) + 1j * (kin.y - kin.ey)  # (B, N) world slots
            if senders is None:
                off = offdiag(sp[:, None, :] - sp[:, :, None])  # (B, N, N-1): slot_j - slot_i
            else:
                off = np.take_along_axis(sp[:, None, :], senders.reshape(b, 1, n * k), -1)
                off = off.reshape(b, n, k) - sp[:, :, None]
            if self._body:
                off = off * own[..., self._heading].conj()
            o = nb_lay["slot_offset"].start
            nb[..., o], nb[..., o + 1] = off.real, off.imag
        if lay.plan:  # what each leader broadcast of the plan, as of its send time
            fields = self.broadcast_plan(held, senders)
            if self._body:
                hc = (fields[..., 0] + 1j * fields[..., 1]) * own[..., self._heading.start, None].conj()
                fields[..., 0], fields[..., 1] = hc.real, hc.imag
            p = nb_lay["plan_heading"].start
            nb[..., p:p + 6] = fields
        if senders is not None:
            nb[..., nb_lay["vehicle_id"].start] = senders / (n - 1)
            nb[..., nb_lay["present"].start] = present
            nb[~present] = 0.0  # padding: an all-zero block
        if lay.num_obstacles and not self.obstacles.shape[0]:
            obs[..., lay.obstacle_start:] = 0.0
        elif lay.num_obstacles:
            obs[..., lay.obstacle_start:] = self._obstacle_blocks(kin, drift).reshape(b, n, -1)
        # fmin/fmax (unlike minimum/clip) also map NaN to a bound: never a NaN observation.
        with np.errstate(over="ignore", invalid="ignore"):
            np.fmin(obs, self.high, out=obs)
            np.fmax(obs, self.low, out=obs)
        return obs

    def known_plan(self, kin: Kinematics, channel: AcousticChannel, step: np.ndarray,
                   delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """With ``plan_source="messages"``: the slot velocity and acceleration (B, N, 2) each
        vehicle knows (the plan at its freshest leader message; now for vehicles with the
        reference) and the plan heading (B, N) there (:mod:`uuv_env.plan_view`)."""
        known = freshest_leader_steps(channel.held, self._leaders, self.access, step)
        svel, sacc, heading = own_plan(self.references, known, delta, self.config.control_period)
        with_ref = self.access[None, :, None] > 0  # they observe the plan now, as in v1
        return np.where(with_ref, kin.svel, svel), np.where(with_ref, kin.sacc, sacc), heading

    def broadcast_plan(self, held: np.ndarray, senders: np.ndarray | None = None) -> np.ndarray:
        """The plan (B, N, k, 6), world frame, that the sender of each neighbour block broadcast
        at its send step ``held`` (B, N, k) (:func:`uuv_env.plan_view.neighbour_plan`); ``senders``
        as in :meth:`uuv_env.channel.AcousticChannel.held_messages`."""
        ids = self.layout.neighbour_index(held.shape[1])[None] if senders is None else senders
        lead = np.broadcast_to(self._leaders[ids], held.shape)
        return neighbour_plan(self.references, held, lead, self.config.control_period)

    def _obstacle_blocks(self, kin: Kinematics, drift: np.ndarray) -> np.ndarray:
        """Obstacle blocks (B, N, K, 4) in the observation frame."""
        x, y = kin.x, kin.y
        if self._navigating:  # charted obstacles, seen from the position the vehicle believes
            x, y = x + drift[..., 0], y + drift[..., 1]
        if self.sonar is not None:  # only what the sonar has seen (uuv_env/sonar.py)
            blk = self.sonar.block(x, y, self.layout.num_obstacles)
        else:
            blk = obstacle_block(x, y, self.obstacles, self.layout)
        if self._body:
            p = self.layout.obstacle["rel_position"].start
            ox, oy = blk[..., p].copy(), blk[..., p + 1]
            cc, ss = kin.c[..., None], kin.s[..., None]
            blk[..., p] = cc * ox + ss * oy
            blk[..., p + 1] = cc * oy - ss * ox
        return blk
