"""Delayed consensus formation controller (paper eq. 3-6, corrected; docs/model.md, section 5).

The law, in error coordinates ``e_i = p_i - slot_i`` (m), with ``M = w L + beta B``
(``L`` the graph Laplacian of the adjacency ``a_ij``, ``B = diag(b_i)`` the leader pinning,
``w`` = ``coupling`` and ``beta`` = ``pinning_gain``, both 1 in the paper)::

    e_i'' = - sum_j w a_ij [ (e_i - e_j)(t - tau_ij) + gamma (e_i' - e_j')(t - tau_ij) ]
            - beta b_i (e_i + gamma e_i')(t - tau_i) - gamma e_i'(t - tau_i)           (1)

plus the slot-acceleration feed-forward, i.e. ``e'' = -M e(t - tau) - gamma (I + M) e'(t - tau)``
for a uniform delay. The ``-gamma e_i'`` term is the paper's ``-gamma (v_i - f)``: every vehicle
knows the reference velocity (it is in its observation). Per eigenvalue lambda of ``M`` the
characteristic equation is ``s^2 + exp(-s tau) (gamma (1 + lambda) s + lambda) = 0`` and the
network is stable for a uniform delay below (eq. 5-6 with the sign inside omega corrected)::

    tau*(lambda) = arctan((1 + lambda) gamma omega / lambda) / omega,
    omega^2 = ((1 + lambda)^2 gamma^2 + sqrt((1 + lambda)^4 gamma^4 + 4 lambda^2)) / 2,
    tau*(0+) = pi / (2 gamma),    tau* = min over the eigenvalues = tau*(lambda_max)      (2)

Two variants (``variant=``):

- ``"delayed"``: the own terms are delayed like the neighbour terms, the form (2) covers. The
  own error in each coupling term is looked up at that neighbour's message age in a
  per-episode history of the vehicle's own observations; the pinning and damping terms use the
  mean age of the linked neighbours' messages (equal to tau for a constant delay).
- ``"current"``: the own state is used undelayed (the practical form; (2) is only a guide).

Vehicle interface (docs/model.md, section 5): the law drives the hand point ``h = p + L (cos psi,
sin psi)``, which is exactly feedback-linearisable, towards the moving point
``slot + L (cos chi_d, sin chi_d)``, ``chi_d`` = direction of the slot velocity plus the
steady sideslip ``atan(m1 omega / Yv)`` of a vehicle turning at the slot's turn rate omega (from
``v' = 0`` in the sway equation). So in straight motion and in steady turns the vehicle centre
itself sits on its slot. The output is either the env's ``action_mode="accel"`` (the env applies
the linearisation) or thrust and torque computed here with ``hand_point_thrust``, normalised
and clipped to the actuator limits.

Neighbours' hand points (exact coupling): the message carries psi_j and r_j, so the
neighbour's hand-point error ``eh_j = e_j + L (c_j - d_j)`` and its rate
``e_j' + L (r_j J c_j - omega_j J d_j)`` are formed from the delayed message itself
(:meth:`ConsensusPolicy.neighbour_hand_errors`): ``d_j`` is the direction of slot j's
velocity at the message time (``v_j - e_j'``, both in the message) turned by the sideslip
of the turn rate; ``omega_j`` is taken as the own slot's turn rate (equal for every slot of
the rigidly turning formation in straight motion and steady turns, where the coupling is exact
to float32 precision; inside the reference's 4 s turn-rate ramps they differ by about
``alpha`` times the along-track offset / U, which on keep-v0 leaves up to 0.3 m of hand-point
error and 0.15 m/s of rate for the pairs farthest apart along the track; the message carries
no slot acceleration to do better). Every coupling term is then a difference of hand-point
errors, as in (1). The avoidance's target shift (obstacle-v0) is applied to the own terms
only: a neighbour's shift is not broadcast.

Saturation (the default vehicle has little yaw authority, 25 N m, and is directionally
unstable: the Munk moment ``(m1 - m2) u v`` grows with sway, so a saturated torque loses the
heading for good). :meth:`ConsensusPolicy.tuned` therefore (a) saturates the feedback in a
body-frame ellipse (``accel_limit``: along, across; the feed-forward is added on top),
(b) saturates feedback plus avoidance fields in a larger ellipse (``envelope``), and (c) keeps
the surge above ``min_speed`` (the hand point's zero dynamics need forward motion). With the
paper's unit gains and no saturation the formation diverges on keep-v0 even without delay.
Unsaturated (wide actuators, small control period), the full environment reproduces (2):
convergent at 0.8 tau*, growing at 1.25 tau* (tests/test_consensus.py).
"""

from __future__ import annotations

import warnings

import numpy as np

from uuv_env import comms
from uuv_env.config import EnvConfig
from uuv_env.dynamics import VehicleParams, hand_point_thrust
from uuv_env.observations import ObservationLayout

from baselines.scripted.finned_autopilot import FinnedAutopilot
from baselines.scripted.margin import (constant_delay_for, delay_margin, effective_delay, network_matrix,
                                       simulate_linear_network, tau_star)
from baselines.scripted.information import fill_relative
from baselines.scripted.base import BatchPolicy, WorldObservation, decode_world, perp, to_obs_frame

__all__ = ["tau_star", "network_matrix", "delay_margin", "effective_delay", "constant_delay_for",
           "simulate_linear_network",
           "ConsensusPolicy", "VARIANTS"]

VARIANTS = ("delayed", "current")
_HISTORY_SLACK = 200  # control steps of own history kept beyond the largest configured delay


class ConsensusPolicy(BatchPolicy):
    """The delayed consensus controller (1) on the hand points, as a :class:`BatchPolicy`.

    Args:
        config: the environment's config (topology, pinning, control period, action mode,
            hand length, vehicle and observation frame are read from it).
        gamma: damping gain of (1), 1/s.
        coupling: ``w``, weight of every link ``a_ij`` (the paper: 1).
        pinning_gain: ``beta``, weight of the leader pinning ``b_i`` (the paper: 1).
        variant: ``"delayed"`` (own state delayed: the form bound (2) covers) or ``"current"``.
        accel_limit: saturation (m/s^2) of the feedback acceleration (the feed-forward is added
            on top): a number (norm) or ``(along, across)`` semi-axes of an ellipse in the body
            frame (surge and yaw channels); the direction is kept. None = no saturation
            (the actuators still clip).
        sideslip_ff: aim the hand point along the slot velocity turned by the steady sideslip
            of the slot's turn rate, so the centre (not the hand point) ends on the slot.
        avoidance: optional :class:`baselines.scripted.avoidance.ObstacleAvoidance` (or any object with
            ``target_shift(w) -> (shift, rate, acc)`` moving the tracked target and
            ``acceleration(w)`` added after the saturation; world frame, SI units).
        hand_length: L (m) of the hand point; default ``config.hand_length`` (in
            ``action_mode="accel"`` it must equal it: the env linearises about that point).
        envelope: body-frame ellipse (m/s^2, like ``accel_limit``) that saturates the saturated
            feedback plus the avoidance fields together: the avoidance may exceed the formation
            feedback but not the yaw authority; None = no such limit.
        min_speed: surge speed (m/s) below which no further deceleration is commanded (the
            hand point needs forward motion); None = no floor.
        warn: emit a ``UserWarning`` when the configured maximum delay exceeds the margin.
        link_limit: saturation (m) of each link's error difference ``e_i - e_j`` before the
            coupling sums them (a saturated-consensus variant: one far-off vehicle cannot
            dominate a vehicle's feedback); None = linear coupling, as in (1).
    """

    def __init__(self, config: EnvConfig, gamma: float = 1.0, coupling: float = 1.0,
                 pinning_gain: float = 1.0, variant: str = "delayed",
                 accel_limit: float | None = None, sideslip_ff: bool = True,
                 avoidance=None, hand_length: float | None = None,
                 min_speed: float | None = None, envelope=None, warn: bool = True,
                 link_limit: float | None = None) -> None:
        super().__init__(config.num_vehicles)
        if variant not in VARIANTS:
            raise ValueError(f"variant={variant!r}: expected one of {VARIANTS}")
        if not gamma > 0 or coupling < 0 or pinning_gain < 0:
            raise ValueError(f"gamma={gamma}, coupling={coupling}, pinning_gain={pinning_gain}: "
                             "expected gamma > 0 and non-negative weights")
        self.config = config
        self.gamma, self.coupling, self.pinning_gain = float(gamma), float(coupling), float(pinning_gain)
        self.variant = variant
        self.accel_limit = accel_limit
        self.sideslip_ff = sideslip_ff
        self.avoidance = avoidance
        self.min_speed = min_speed
        self.envelope = envelope
        self.link_limit = link_limit
        self.params: VehicleParams = config.params
        #: speed and course autopilot of the finned vehicle (``baselines/scripted/finned_autopilot.py``)
        self.autopilot = FinnedAutopilot(config.params) if config.finned else None
        if hand_length is not None and config.action_mode == "accel" \
                and abs(hand_length - config.hand_length) > 1e-12:
            raise ValueError(f"hand_length={hand_length}: in action_mode='accel' the env "
                             f"linearises about config.hand_length={config.hand_length}")
        self.hand_length = float(config.hand_length if hand_length is None else hand_length)
        self.period = float(config.control_period)
        n = config.num_vehicles
        self.layout = ObservationLayout.for_config(config)
        self.relative = config.reference_access == "pinned"
        self.others = ObservationLayout.neighbour_index(n)
        self.adjacency = comms.static_adjacency(config.topology, n, config.adjacency)
        self.pinning = comms.pinning_vector(config.pinned_indices, n)
        self.margin = delay_margin(self.adjacency, self.pinning, self.gamma, self.coupling,
                                   self.pinning_gain)
        #: largest delay a message can have in the env: rounded up to whole control periods
        self.max_delay = config.delay_steps_max * self.period
        if warn and self.max_delay > self.margin:
            warnings.warn(
                f"configured maximum delay {self.max_delay:.3f} s (delay model "
                f"{config.delay_model!r}, {config.max_delay:.3f} s rounded up to control periods) "
                f"exceeds the consensus delay margin tau* = {self.margin:.3f} s "
                f"(gamma={self.gamma}, coupling={self.coupling}, pinning_gain={self.pinning_gain},"
                f" topology {config.topology!r}); the formation may oscillate or diverge",
                UserWarning, stacklevel=2)
        self.depth = config.delay_steps_max + 1 + _HISTORY_SLACK
        self._hist: np.ndarray | None = None  # (H, B, N, 4) own hand error and rate, world
        self._step: np.ndarray | None = None  # (B,) steps seen in the current episode

    #: Gains tuned for keep-v0 / obstacle-v0 on the default vehicle (the sweeps: docs/experiments.md):
    #: weak coupling, moderate pinning, strong damping, and a feedback saturation inside the
    #: actuators' reach (yaw authority is small).
    TUNED = dict(gamma=1.5, coupling=0.05, pinning_gain=0.5, accel_limit=(0.15, 0.06),
                 min_speed=0.5, envelope=(0.3, 0.12))

    #: Gains for leaders-only information (``reference_access="pinned"``, the v1 scenarios):
    #: only three vehicles are pinned, so the followers need a stronger coupling, and each
    #: link's error difference is saturated at 2 m so that one vehicle far from its slot (a
    #: scattered start, a re-formation) cannot drag its neighbours along (the sweep:
    #: docs/experiments.md).
    TUNED_PINNED = dict(TUNED, coupling=0.15, link_limit=2.0)

    @classmethod
    def tuned_gains(cls, config: EnvConfig) -> dict:
        """The tuned gains of ``config``'s information structure: :attr:`TUNED_PINNED` with
        leaders-only information, else :attr:`TUNED`."""
        return cls.TUNED_PINNED if config.reference_access == "pinned" else cls.TUNED

    @classmethod
    def tuned(cls, config: EnvConfig, **overrides) -> ConsensusPolicy:
        """The controller with the :meth:`tuned_gains` of ``config``; ``overrides`` win."""
        return cls(config, **{**cls.tuned_gains(config), **overrides})

    @classmethod
    def from_env(cls, env, **kwargs) -> ConsensusPolicy:
        """Build for a PettingZoo env or a Core (anything with a ``config`` attribute)."""
        return cls(env.config, **kwargs)

    # ---------------------------------------------------------------- memory
    def reset(self, seed=None, mask: np.ndarray | None = None) -> None:
        """New episodes in ``mask`` (default all): their own-state history is cleared."""
        if self._step is None or mask is None:
            self._hist, self._step = None, None
            return
        mask = np.asarray(mask, bool)
        self._step[mask] = -1  # the next observation starts a new history

    def _remember(self, eh: np.ndarray, ehd: np.ndarray) -> None:
        b = eh.shape[0]
        rec = np.concatenate([eh, ehd], axis=-1)
        if self._hist is None or self._hist.shape[1] != b:
            self._hist = np.repeat(rec[None], self.depth, axis=0)
            self._step = np.zeros(b, np.int64)
            return
        self._step += 1
        fresh = self._step == 0
        if fresh.any():  # before the episode began, the history holds the initial state
            self._hist[:, fresh] = rec[fresh][None]
        self._hist[self._step % self.depth, np.arange(b)] = rec

    def own_at(self, age: np.ndarray) -> np.ndarray:
        """Own (hand error, rate) (..., 4) ``age`` seconds ago; ``age`` (B, N[, k])."""
        back = np.rint(age / self.period).astype(np.int64)
        step = self._step.reshape((-1,) + (1,) * (age.ndim - 1))
        back = np.minimum(back, np.minimum(step, self.depth - 1))
        idx = (step - back) % self.depth
        b_idx = np.arange(age.shape[0]).reshape((-1,) + (1,) * (age.ndim - 1))
        i_idx = np.arange(age.shape[1]).reshape((1, -1) + (1,) * (age.ndim - 2))
        return self._hist[idx, b_idx, i_idx]

    # ---------------------------------------------------------------- the law
    def hand_errors(self, w: WorldObservation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Own hand-point error (m), its rate (m/s) and the hand target's acceleration (m/s^2).

        All (B, N, 2), world frame; the target is ``slot + L d`` with ``d`` the unit slot
        velocity turned by the sideslip feed-forward, rotating at the slot's turn rate omega
        (so ``d' = omega J d`` and ``d'' = -omega^2 d``, exact inside line and arc segments;
        inside the reference's turn-rate ramps the omega' and sideslip-rate terms are left out,
        ``L omega' <= 0.005 m/s^2`` on keep-v0).
        """
        L, c = self.hand_length, w.heading
        _, t_hat, omega = self._slot_turn(w, self._water(w))
        beta = self._sideslip(omega)
        cb, sb = np.cos(beta)[..., None], np.sin(beta)[..., None]
        d = cb * t_hat + sb * perp(t_hat)
        sa = w.slot_acceleration
        eh = w.error + L * (c - d)
        ehd = w.error_rate + L * (w.r[..., None] * perp(c) - omega[..., None] * perp(d))
        ff = sa - L * (omega * omega)[..., None] * d
        return eh, ehd, ff

    def _water(self, w: WorldObservation) -> np.ndarray | None:
        """The current (B, N, 1, 2)-broadcastable estimate, world: ground velocity minus the
        water-relative velocity, or None without the relative-velocity current model."""
        if self.config.current_model != "relative":
            return None
        return w.velocity - (w.u[..., None] * w.heading + w.v[..., None] * perp(w.heading))

    def _slot_turn(self, w: WorldObservation, water: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Own slot: moving flag (B, N), unit heading to hold (B, N, 2), turn rate omega (B, N).

        The heading to hold is along the slot's velocity through the water (``water``, the
        current, subtracted: a vehicle crabs into a cross-current)."""
        sv, sa = w.slot_velocity, w.slot_acceleration
        if water is not None:
            through = sv - water
            s2 = np.sum(through * through, axis=-1)
            ok = s2 > 1e-6
            t_w = np.where(ok[..., None], through / np.sqrt(np.where(ok, s2, 1.0))[..., None],
                           w.heading)
        else:
            t_w = None
        speed2 = np.sum(sv * sv, axis=-1)
        moving = speed2 > 1e-6
        safe = np.where(moving, speed2, 1.0)
        t_hat = np.where(moving[..., None], sv / np.sqrt(safe)[..., None], w.heading)
        if t_w is not None:
            t_hat = t_w
        omega = np.where(moving, (sv[..., 0] * sa[..., 1] - sv[..., 1] * sa[..., 0]) / safe, 0.0)
        return moving, t_hat, omega

    def _sideslip(self, omega: np.ndarray) -> np.ndarray:
        """Steady sideslip angle (rad) of a vehicle turning at ``omega`` (0 if disabled)."""
        if not self.sideslip_ff or self.autopilot is not None:  # finned: no model sideslip
            return np.zeros_like(omega)
        return np.arctan(self.params.m1 * omega / self.params.Yv)

    def neighbour_hand_errors(self, w: WorldObservation) -> tuple[np.ndarray, np.ndarray]:
        """Each neighbour's hand-point error (m) and rate (m/s) at its message time,
        (B, N, k, 2) world, from the delayed message (module docstring). Without the heading
        fields (a hand-built observation) the centre errors are returned."""
        if w.nb_heading is None or w.nb_yaw_rate is None:
            return w.nb_error, w.nb_error_rate
        L = self.hand_length
        _, _, omega = self._slot_turn(w)
        om = omega[..., None, None]  # slot j's turn rate ~ the own (equal in steady turns)
        c_j = w.nb_heading  # (cos, sin) psi_j: unit to float32 precision
        sv_j = w.nb_velocity - w.nb_error_rate  # slot j's velocity at the message time
        water = self._water(w)
        if water is not None:  # through the water: the same (uniform) current for j
            sv_j = sv_j - water[..., None, :]
        speed = np.sqrt(sv_j[..., :1] ** 2 + sv_j[..., 1:] ** 2)
        t_j = np.where(speed > 1e-3, sv_j / np.maximum(speed, 1e-9), c_j)
        beta = self._sideslip(omega)[..., None, None]
        d_j = np.cos(beta) * t_j + np.sin(beta) * perp(t_j)
        eh = w.nb_error + L * (c_j - d_j)
        ehd = w.nb_error_rate + L * (w.nb_yaw_rate[..., None] * perp(c_j) - om * perp(d_j))
        return eh, ehd

    def neighbour_weights(self, w: WorldObservation) -> np.ndarray:
        """Coupling weight ``a_ij`` of each neighbour block (B, N, k): the configured adjacency
        at the block's vehicle (``w.nb_index``; index order when absent), 0 when unlinked."""
        idx = self.others[None] if w.nb_index is None else w.nb_index
        rows = np.arange(self.num_vehicles).reshape((1, -1) + (1,) * (idx.ndim - 2))
        return self.adjacency[rows, idx] * (w.nb_link > 0)

    def feedback(self, w: WorldObservation, eh: np.ndarray, ehd: np.ndarray) -> np.ndarray:
        """The feedback part of (1) (B, N, 2), m/s^2, world frame (no feed-forward)."""
        g, cw, pw = self.gamma, self.coupling, self.pinning_gain
        a_ij = self.neighbour_weights(w)  # (B, N, k)
        if self.variant == "delayed":
            own_nb = self.own_at(w.nb_age)  # (B, N, k, 4) own state at each message's age
            linked = a_ij > 0
            count = linked.sum(axis=-1)
            mean_age = np.where(count > 0, (w.nb_age * linked).sum(-1) / np.maximum(count, 1), 0.0)
            own = self.own_at(mean_age)  # (B, N, 4)
            e_self, v_self = own[..., :2], own[..., 2:]
            e_cpl, v_cpl = own_nb[..., :2], own_nb[..., 2:]
        else:
            e_self, v_self = eh, ehd
            e_cpl, v_cpl = eh[..., None, :], ehd[..., None, :]
        nb_e, nb_v = self.neighbour_hand_errors(w)
        d_pos = e_cpl - nb_e
        if self.link_limit is not None:
            norm = np.sqrt(np.sum(d_pos * d_pos, axis=-1, keepdims=True))
            d_pos = d_pos * np.minimum(1.0, self.link_limit / np.maximum(norm, 1e-12))
        diff = d_pos + g * (v_cpl - nb_v)
        coupling = cw * np.sum(a_ij[..., None] * diff, axis=-2)
        b = (w.pinned > 0.5)[..., None]
        return -coupling - pw * b * (e_self + g * v_self) - g * v_self

    @staticmethod
    def _saturate(fb: np.ndarray, heading: np.ndarray, limit) -> np.ndarray:
        """Scale ``fb`` (world) into the body-frame ellipse with semi-axes ``limit``."""
        lim = np.broadcast_to(np.asarray(limit, dtype=float), (2,))
        body = to_obs_frame(fb, heading, "body") / lim
        norm = np.linalg.norm(body, axis=-1, keepdims=True)
        return fb / np.maximum(norm, 1.0)

    def desired_acceleration(self, w: WorldObservation) -> np.ndarray:
        """Hand-point acceleration (B, N, 2), m/s^2, world: feed-forward + saturated feedback
        (+ avoidance). Updates the own-state history: call once per control step."""
        eh, ehd, ff = self.hand_errors(w)
        if self.avoidance is not None:  # track the shifted target around obstacles
            shift, rate, acc_shift = self.avoidance.target_shift(w)
            eh, ehd, ff = eh - shift, ehd - rate, ff + acc_shift
        self._remember(eh, ehd)
        fb = self.feedback(w, eh, ehd)
        if self.accel_limit is not None:
            fb = self._saturate(fb, w.heading, self.accel_limit)
        if self.avoidance is not None:
            fb = fb + self.avoidance.acceleration(w)
            if self.envelope is not None:
                fb = self._saturate(fb, w.heading, self.envelope)
        acc = ff + fb
        if self.min_speed is not None:
            acc = self._speed_floor(acc, w)
        return acc

    def _speed_floor(self, acc: np.ndarray, w: WorldObservation) -> np.ndarray:
        """Keep the surge above ``min_speed``: below it, the body-x acceleration may not be less
        than ``(min_speed - u) / 1 s``. The hand point's zero dynamics (the heading) are stable
        only in forward motion; braking to a stop or reversing to wait for a slot behind the
        vehicle makes it spin (seen on obstacle-v0 after crossings)."""
        body = to_obs_frame(acc, w.heading, "body")
        floor = np.where(w.u < self.min_speed, self.min_speed - w.u, -np.inf)
        body[..., 0] = np.maximum(body[..., 0], floor)
        c, s = w.heading[..., 0], w.heading[..., 1]
        return np.stack([c * body[..., 0] - s * body[..., 1], s * body[..., 0] + c * body[..., 1]],
                        axis=-1)

    def to_action(self, w: WorldObservation, acc_world: np.ndarray) -> np.ndarray:
        """World hand-point acceleration -> normalised action (B, N, 2) in [-1, 1]."""
        cfg = self.config
        if cfg.action_mode == "accel":
            a = to_obs_frame(acc_world, w.heading, cfg.obs_frame) / cfg.accel_max
            # keep the direction when the command exceeds the action range
            scale = np.maximum(1.0, np.max(np.abs(a), axis=-1, keepdims=True))
            return a / scale
        if self.autopilot is not None:
            return self.autopilot.action(w.heading, w.u, w.r, w.velocity, acc_world)
        p = self.params
        a_body = to_obs_frame(acc_world, w.heading, "body")
        tau = hand_point_thrust(w.u, w.v, w.r, np.moveaxis(a_body, -1, 0), p, self.hand_length)
        tau_u = np.clip(tau[0], p.tau_u_min, p.tau_u_max)
        rev = -p.tau_u_min
        a_u = np.where(tau_u >= 0, tau_u / p.tau_u_max, tau_u / rev if rev > 0 else 0.0)
        a_r = np.clip(tau[1] / p.tau_r_max, -1.0, 1.0)
        return np.clip(np.stack([a_u, a_r], axis=-1), -1.0, 1.0)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        w = decode_world(obs, self.layout, self.config.obs_frame,
                         ground=self.config.current_model == "relative")
        if self.relative:  # leaders-only information: estimate what is withheld
            w = fill_relative(w)
        return self.to_action(w, self.desired_acceleration(w))
