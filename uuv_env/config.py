"""Environment configuration: one frozen, validated dataclass, with derived values as properties.

Every field can be overridden through ``make_env(scenario, **overrides)``; an unknown key raises a
``ValueError`` listing the known ones. Invalid values raise ``ValueError`` at construction naming
the field, the value and the allowed range. Besides types and ranges, the module constants bound
what one step may cost: RK4 substeps per control period (:data:`MAX_SUBSTEPS`), team size
(:data:`MAX_VEHICLES`), the delay ring's memory per environment (:data:`DELAY_RING_LIMIT_BYTES`,
estimated by :meth:`EnvConfig.delay_ring_bytes`) and the smallest frame the renderer draws
(:data:`MIN_RENDER_SIZE`); each rejection takes microseconds. More in ``docs/design.md``,
section "Bad input".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .bounds import MAX_BATCH_BYTES, MAX_STEP_SUBSTEPS, batch_bytes, check_step_cost
from .channel import ring_bytes
from .dynamics import PRESETS, VehicleParams
from .finned import FINNED_PRESETS, FinnedParams
from .kernels import BACKENDS
from .link import LOSS_MODELS, MEDIUM_ACCESS, link_max_delay, modem_params, validate_link

__all__ = ["EnvConfig", "DELAY_MODELS", "TOPOLOGIES", "ACTION_MODES", "RENDER_MODES", "OBS_FRAMES",
           "REFERENCE_ACCESS", "CURRENT_MODELS", "PAPER_LEADERS", "MEDIUM_ACCESS", "LOSS_MODELS",
           "SHAPINGS", "MAX_SUBSTEPS", "MAX_STEP_SUBSTEPS", "MAX_VEHICLES", "DELAY_RING_LIMIT_BYTES",
           "MAX_BATCH_BYTES", "MIN_RENDER_SIZE", "MAX_CYCLES_LIMIT"]

DELAY_MODELS = ("none", "constant", "uniform", "acoustic")
TOPOLOGIES = ("complete", "ring", "leader_follower", "range", "given")
ACTION_MODES = ("thrust", "accel")
RENDER_MODES = (None, "rgb_array", "human")
OBS_FRAMES = ("body", "world")
REFERENCE_ACCESS = ("all", "pinned")
PLAN_SOURCES = ("current", "messages")
RANGING_TIMES = ("receive", "send")
CURRENT_MODELS = ("kinematic", "relative")
SHAPINGS = ("none", "predicted_error")
#: The paper's leaders, its UUVs 1, 4 and 9, as vehicle indices.
PAPER_LEADERS = (0, 3, 8)


#: RK4 substeps per control period (``control_period / dt``) accepted. One substep costs
#: about as much as the rest of a step for the default team, so 1000 substeps make one step
#: roughly 1000x slower than the default (one substep); a smaller dt than that buys no
#: accuracy the model needs (``EnvConfig`` docstring: dt = 0.1 s is already within 3e-5 m of a
#: 0.0025 s reference).
MAX_SUBSTEPS = 1000
#: Largest team. Every vehicle's observation holds a block per other vehicle, so one step
#: costs O(N^2) time and memory (about 0.03 s at N = 200 and 0.13 s at N = 400 on one core),
#: and a reset that plans an assignment grows faster still (1.5 s at N = 400).
MAX_VEHICLES = 256
#: Upper bound of the memory the delayed-message ring (and the copy of held messages older than
#: it) may take per environment, in bytes; :meth:`EnvConfig.delay_ring_bytes` estimates it.
DELAY_RING_LIMIT_BYTES = 256 * 2**20
#: Smallest frame the renderer draws (``uuv_env.render.Renderer`` needs >= 96 x 96 px).
MIN_RENDER_SIZE = 96
#: Largest ``max_cycles``: the step counter is an int32.
MAX_CYCLES_LIMIT = 2**31 - 1
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _bad(name: str, value: Any, expected: str) -> ValueError:
    return ValueError(f"EnvConfig.{name}={value!r}: expected {expected}")


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _int(name: str, value: Any, lo: int, hi: int, why: str = "") -> None:
    if not _is_int(value) or not lo <= value <= hi:
        raise _bad(name, value, f"an integer in [{lo}, {hi}]{why}")


def _choice(name: str, value: Any, options: tuple, extra: str = "") -> None:
    ok = (value is None or isinstance(value, str)) and value in options
    if not ok:
        raise _bad(name, value, f"one of {options}{extra}")


def _finite(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf,
            lo_open: bool = False) -> None:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok or not math.isfinite(float(value)):
        raise _bad(name, value, "a finite number")
    v = float(value)
    if v < lo or v > hi or (lo_open and v == lo):
        left = "(" if lo_open else "["
        raise _bad(name, value, f"a value in {left}{lo}, {hi}]")


def _matrix(name: str, value: Any, n: int, square: bool) -> None:
    """A finite, non-negative matrix within float32 range (``n x n`` when ``square``)."""
    expected = (f"a non-negative {n}x{n} matrix of finite numbers <= {_FLOAT32_MAX:.4g} "
                "(float32 range)")
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise _bad(name, value, expected)
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "fiu" or a.ndim != 2:
            raise ValueError
        a = a.astype(float)
    except (TypeError, ValueError):
        raise _bad(name, value, expected + " (rows of equal length)") from None
    if (square and a.shape != (n, n)) or not np.all(np.isfinite(a)) or np.any(a < 0) \
            or np.any(a > _FLOAT32_MAX):
        raise _bad(name, value, expected)


@dataclass(frozen=True)
class EnvConfig:
    """All parameters of one environment instance.

    Attributes are grouped as: episode and time, vehicle, actions, communication, task and
    events, reward weights, metrics, observations, rendering. Units are SI (m, s, rad, N).

    Time step: the default physics step equals the control period, 0.1 s (one RK4 step per env
    step). Against a 0.0025 s reference, 60 s of full-range random thrust and torque changed
    every 0.1 s end within 3e-5 m in position and 2e-6 rad in heading (the model's fastest
    eigenvalues are ~2 1/s, so h * lambda ~ 0.2); ``tests/test_dynamics.py`` checks it.
    """

    # --- episode and time -------------------------------------------------------------------
    scenario: str = "keep-v0"
    num_vehicles: int = 9
    max_cycles: int = 600
    dt: float = 0.1  # physics (RK4) step, s (see EnvConfig docstring on accuracy)
    control_period: float = 0.1  # one env step, s; a whole multiple of dt
    # --- vehicle ------------------------------------------------------------------------------
    vehicle: VehicleParams | str = "default"
    # --- actions ------------------------------------------------------------------------------
    action_mode: str = "thrust"  # "thrust": (tau_u, tau_r) scaled; "accel": hand-point acceleration
    accel_max: float = 1.0  # m/s^2 of the hand point at action magnitude 1 (accel mode)
    hand_length: float = 1.0  # m, distance of the feedback-linearised hand point ahead of the centre
    # s the action is held for (a whole multiple of control_period); None: one control period.
    # Longer periods make one env step several control periods (uuv_env.decision).
    decision_period: float | None = None
    # --- communication ------------------------------------------------------------------------
    delay: str | float = "uniform"  # a model name, or a number of seconds = constant delay
    delay_time: float = 0.3  # constant: tau; uniform: tau_max; acoustic: fixed latency (s)
    delay_jitter: float = 0.0  # acoustic: extra uniform delay in [0, jitter] per message (s)
    # Delay randomisation (training over delays): with the constant model, each episode of each
    # environment draws its delay uniformly from (low, high) s, from its seeded "links" stream;
    # None: delay_time for every episode.
    delay_range: tuple[float, float] | None = None
    sound_speed: float = 1500.0  # m/s (seawater 1450-1540)
    acoustic_max_range: float = 1500.0  # m, range beyond which the acoustic delay stops growing
    packet_loss: float = 0.0  # probability that a message is lost
    topology: str = "complete"
    adjacency: tuple[tuple[float, ...], ...] | None = None  # for topology="given"
    comm_range: float = 200.0  # m, for topology="range"
    # --- link layer (uuv_env/link.py, docs/model.md section 8); defaults = the ideal broadcast ----
    medium_access: str = "broadcast"  # "broadcast" | "tdma" | "slotted_aloha"
    modem: str | None = None  # None or a preset of uuv_env.acoustics.MODEM_PRESETS
    message_bits: int | None = None  # payload bits per packet (None: the modem preset's)
    loss_model: str = "iid"  # "iid" (packet_loss) | "physical" | "logistic" (need a modem)
    half_duplex: bool = True  # tdma / slotted_aloha: a transmitting modem hears nothing
    tdma_guard: float = 0.1  # s added to the packet duration in a TDMA / ALOHA slot
    aloha_p: float = 0.1  # slotted_aloha: transmit probability per vehicle and slot
    message_period: float | None = None  # broadcast: s between messages (None: control_period)
    # vehicles pinned to the reference: "all", indices, or "leaders" = the paper's leaders
    # (its UUVs 1, 4, 9: indices 0, 3, 8) among the vehicles that exist
    pinned: tuple[int, ...] | str = "all"
    # --- environment --------------------------------------------------------------------------
    current: tuple[float, float] = (0.0, 0.0)  # constant ocean current, world frame, m/s
    current_amplitude: float = 0.0  # m/s, slow sinusoidal variation of the current speed
    current_period: float = 120.0  # s
    # "kinematic" (v0): the current only moves positions; velocities everywhere are water-relative.
    # "relative": Fossen's relative-velocity form; every velocity measured or sent is over ground.
    current_model: str = "kinematic"
    # --- information structure and navigation (v1) ----------------------------------------------
    reference_access: str = "all"  # "all": every vehicle knows the reference; "pinned": only pinned
    obs_slot_offset: bool = False  # neighbour field slot_offset = slot_j - slot_i (the design)
    nav_drift: float = 0.0  # m/sqrt(s), random-walk drift of an unpinned vehicle's own position fix
    ranging_noise: float = 0.0  # m, std of the acoustic-ranging error on each received rel. position
    # --- what reaches a follower through the links (v2; docs/environment.md, "v2") -------------
    # "current": every vehicle observes the reference plan now (its own slot velocity and
    # acceleration, the design rotated by today's heading); "messages": a vehicle without the
    # reference observes the plan as of the send time of its freshest leader message.
    plan_source: str = "current"
    # "receive": rel_position = p_j(t - tau) - p_i(t); "send": p_j(t_s) - p_i(t_s), the geometry
    # when the packet was sent (one-way travel-time ranging).
    ranging_time: str = "receive"
    # --- obstacle sensing (uuv_env/sonar.py) -----------------------------------------------------
    sonar_range: float | None = None  # m, forward sonar range; None: obstacles are charted
    sonar_fov: float = 2.0 * math.pi / 3.0  # rad, full field of view centred on the heading
    sonar_range_noise: float = 0.0  # m, std of the range error of a sonar fix
    # --- task and events ----------------------------------------------------------------------
    planner: Any = "exact"  # planner name or a Planner instance (uuv_env.planning)
    cost: str = "distance"  # assignment cost: "distance" (paper) or "squared" (CAPT)
    # --- reward weights -----------------------------------------------------------------------
    w_slot: float = 0.1  # per metre of own slot error
    w_effort: float = 0.01  # per unit of squared normalised action
    w_collision: float = 10.0  # per collision this step
    w_formed: float = 0.0  # bonus while the formation is formed
    # potential-based shaping (uuv_env.decision): "none" or "predicted_error",
    # Phi = -shaping_weight * |e + shaping_horizon * de/dt| per vehicle, from the true state
    shaping: str = "none"
    shaping_weight: float = 1.0  # per metre of predicted slot error
    shaping_horizon: float = 2.0  # s, look-ahead H of the predicted error
    shaping_gamma: float = 0.99  # discount per decision; must equal the learner's gamma
    # --- metrics ------------------------------------------------------------------------------
    collision_distance: float = 1.6  # m, vehicle-vehicle distance counted as a collision
    formed_threshold: float = 1.0  # m RMS formation error below which the formation is formed
    # --- observations -------------------------------------------------------------------------
    obs_frame: str = "body"
    num_obstacles_obs: int = 3
    # neighbour blocks: None = one per other vehicle (index order); k = the k nearest linked
    # neighbours by the distance each vehicle knows, with their vehicle_id (uuv_env.observations)
    max_neighbours: int | None = None
    obs_position_limit: float = 500.0  # m, relative positions are clipped to +-this
    obs_velocity_limit: float = 10.0  # m/s
    obs_age_limit: float = 60.0  # s
    # --- rendering ----------------------------------------------------------------------------
    render_mode: str | None = None
    render_size: int = 640
    trail_length: int = 200
    # --- implementation -----------------------------------------------------------------------
    # "auto": numba where it imports, else numpy; "numpy" | "numba" (uuv_env/kernels). The results
    # are bit-identical; only the speed differs.
    backend: str = "auto"
    seed_offset: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        """Validate every field (type, range, and the cost bounds of the module constants);
        a rejected value raises ValueError naming the field, the value and what is accepted."""
        if not isinstance(self.scenario, str):
            raise _bad("scenario", self.scenario, "a scenario name (str)")
        _int("num_vehicles", self.num_vehicles, 2, MAX_VEHICLES,
             " (MAX_VEHICLES: one step costs O(N^2), see uuv_env.config)")
        _int("max_cycles", self.max_cycles, 1, MAX_CYCLES_LIMIT)
        _finite("dt", self.dt, 0.0, 10.0, lo_open=True)
        _finite("control_period", self.control_period, 0.0, 60.0, lo_open=True)
        ratio = float(self.control_period) / float(self.dt)
        if not ratio <= MAX_SUBSTEPS + 0.5:
            raise _bad("dt", self.dt, f"a value in [control_period / {MAX_SUBSTEPS}, control_period] = "
                       f"[{self.control_period / MAX_SUBSTEPS:.6g}, {self.control_period}] "
                       f"(MAX_SUBSTEPS = {MAX_SUBSTEPS} RK4 steps per control period)")
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise _bad("control_period", self.control_period,
                       f"a whole multiple of dt={self.dt} (ratio is {ratio:.6g})")
        if isinstance(self.vehicle, str):
            if self.vehicle not in PRESETS and self.vehicle not in FINNED_PRESETS:
                raise _bad("vehicle", self.vehicle, "a VehicleParams, a FinnedParams or one of "
                           f"{sorted(PRESETS) + sorted(FINNED_PRESETS)}")
        elif not isinstance(self.vehicle, (VehicleParams, FinnedParams)):
            raise _bad("vehicle", self.vehicle, "a VehicleParams, a FinnedParams or a preset name")
        _choice("action_mode", self.action_mode, ACTION_MODES)
        if self.finned and self.action_mode == "accel":
            raise _bad("action_mode", self.action_mode,
                       f"'thrust' with the finned vehicle {self.vehicle!r} (its actions are "
                       "thrust and rudder command; the hand-point linearisation needs a yaw torque)")
        _finite("accel_max", self.accel_max, 0.0, 100.0, lo_open=True)
        _finite("hand_length", self.hand_length, 0.0, 100.0, lo_open=True)
        self._validate_decision()
        if isinstance(self.delay, str):
            _choice("delay", self.delay, DELAY_MODELS, " or a number of seconds")
        else:
            _finite("delay", self.delay, 0.0, 600.0)
        _finite("delay_time", self.delay_time, 0.0, 600.0)
        _finite("delay_jitter", self.delay_jitter, 0.0, 600.0)
        if self.delay_range is not None:
            r = self.delay_range
            if not isinstance(r, (tuple, list)) or len(r) != 2:
                raise _bad("delay_range", r, "None or a pair (low, high) of seconds")
            _finite("delay_range[0]", r[0], 0.0, 600.0)
            _finite("delay_range[1]", r[1], float(r[0]), 600.0)
            if self.delay_model != "constant":
                raise _bad("delay_range", r, f"None unless delay='constant' (delay={self.delay!r})")
        _finite("sound_speed", self.sound_speed, 0.0, 1e5, lo_open=True)
        _finite("acoustic_max_range", self.acoustic_max_range, 0.0, 1e6, lo_open=True)
        _finite("packet_loss", self.packet_loss, 0.0, 1.0)
        validate_link(self, _bad)  # the link layer's own checks (uuv_env/link.py)
        self._check_delay_ring()
        _choice("topology", self.topology, TOPOLOGIES)
        if self.topology == "given" or self.adjacency is not None:
            if self.adjacency is None:
                raise _bad("adjacency", None, f"a {self.num_vehicles}x{self.num_vehicles} matrix "
                           "for topology='given'")
            _matrix("adjacency", self.adjacency, self.num_vehicles, square=self.topology == "given")
        _finite("comm_range", self.comm_range, 0.0, 1e6, lo_open=True)
        if isinstance(self.pinned, str):
            if self.pinned not in ("all", "leaders"):
                raise _bad("pinned", self.pinned, "'all', 'leaders' or a tuple of vehicle indices")
        elif not isinstance(self.pinned, (tuple, list, np.ndarray)) \
                or any(not _is_int(i) or not 0 <= i < self.num_vehicles for i in self.pinned):
            raise _bad("pinned", self.pinned, f"'all' or a tuple of indices in [0, {self.num_vehicles - 1}]")
        if not isinstance(self.current, (tuple, list, np.ndarray)) or len(self.current) != 2:
            raise _bad("current", self.current, "a pair (cx, cy) in m/s")
        for i, c in enumerate(self.current):
            _finite(f"current[{i}]", c, -10.0, 10.0)
        _finite("current_amplitude", self.current_amplitude, 0.0, 10.0)
        _finite("current_period", self.current_period, 0.0, 1e6, lo_open=True)
        if not isinstance(self.planner, str) and not callable(getattr(self.planner, "plan", None)):
            raise _bad("planner", self.planner, "a planner name (str) or an object with a "
                       "plan(positions, task, rng) method")
        _choice("cost", self.cost, ("distance", "squared"))
        for name in ("w_slot", "w_effort", "w_collision", "w_formed"):
            _finite(name, getattr(self, name), 0.0, 1e6)
        _finite("collision_distance", self.collision_distance, 0.0, 1e3)
        _finite("formed_threshold", self.formed_threshold, 0.0, 1e3, lo_open=True)
        _choice("obs_frame", self.obs_frame, OBS_FRAMES)
        _int("num_obstacles_obs", self.num_obstacles_obs, 0, 64)
        if self.max_neighbours is not None:
            _int("max_neighbours", self.max_neighbours, 1, MAX_VEHICLES - 1,
                 " or None (one block per other vehicle)")
        for name in ("obs_position_limit", "obs_velocity_limit", "obs_age_limit"):
            _finite(name, getattr(self, name), 0.0, 1e7, lo_open=True)
        _choice("render_mode", self.render_mode, RENDER_MODES)
        _int("render_size", self.render_size, MIN_RENDER_SIZE, 4096, " (the renderer needs >= 96 px)")
        _int("trail_length", self.trail_length, 0, 10**6)
        _int("seed_offset", self.seed_offset, -(2**63), 2**63 - 1)
        _choice("backend", self.backend, BACKENDS)
        self._validate_information()

    def _validate_information(self) -> None:
        """Fields of the information structure, navigation and current model."""
        _choice("current_model", self.current_model, CURRENT_MODELS)
        _choice("reference_access", self.reference_access, REFERENCE_ACCESS)
        if not isinstance(self.obs_slot_offset, (bool, np.bool_)):
            raise _bad("obs_slot_offset", self.obs_slot_offset, "True or False")
        _finite("nav_drift", self.nav_drift, 0.0, 10.0)
        _finite("ranging_noise", self.ranging_noise, 0.0, 100.0)
        _choice("plan_source", self.plan_source, PLAN_SOURCES)
        _choice("ranging_time", self.ranging_time, RANGING_TIMES)
        if self.plan_source == "messages" and self.reference_access != "pinned":
            raise _bad("plan_source", self.plan_source, "'current' unless reference_access='pinned' "
                       f"(reference_access={self.reference_access!r}: every vehicle knows the plan)")
        if self.sonar_range is not None:
            _finite("sonar_range", self.sonar_range, 0.0, 1e5, lo_open=True)
        _finite("sonar_fov", self.sonar_fov, 0.0, 2.0 * math.pi, lo_open=True)
        _finite("sonar_range_noise", self.sonar_range_noise, 0.0, 100.0)

    def delay_ring_bytes(self) -> float:
        """Bytes per environment of the channel's delayed-message ring and its copy of held
        messages older than the ring (:func:`uuv_env.channel.ring_bytes` of the deepest delay,
        ``delay_steps_max + 1`` steps, with the send-time positions of send-time ranging). A
        float: inf when the delay in control steps is beyond any array size."""
        if not self.max_delay / float(self.control_period) < 2.0**50:
            return math.inf
        return float(ring_bytes(self.delay_steps_max + 1, int(self.num_vehicles),
                                send_time=self.ranging_time == "send"))

    def batch_bytes(self, num_envs: int) -> float:
        """Upper estimate of the peak memory of ``num_envs`` environments (:mod:`uuv_env.bounds`)."""
        return batch_bytes(self, num_envs)

    def _check_delay_ring(self) -> None:
        need = self.delay_ring_bytes()
        if need <= DELAY_RING_LIMIT_BYTES:
            return
        fields_ = {"delay": self.delay, "delay_time": self.delay_time}
        if self.delay_model == "acoustic":
            fields_.update(delay_jitter=self.delay_jitter)
        if self.delay_model == "acoustic" or self.medium_access != "broadcast":  # travel time
            fields_.update(acoustic_max_range=self.acoustic_max_range, sound_speed=self.sound_speed)
        if self.modem is not None:
            fields_.update(modem=self.modem, message_bits=self.message_bits,
                           medium_access=self.medium_access)
        fields_.update(control_period=self.control_period, num_vehicles=self.num_vehicles)
        shown = ", ".join(f"{k}={v!r}" for k, v in fields_.items())
        raise ValueError(
            f"EnvConfig.{shown}: the delay ring would need {need / 2**30:.3g} GiB per environment "
            f"(largest delay {self.max_delay:.6g} s = {self.max_delay / self.control_period:.6g} "
            f"control periods); expected at most DELAY_RING_LIMIT_BYTES = "
            f"{DELAY_RING_LIMIT_BYTES // 2**20} MiB: shorten the delay or lengthen control_period")

    def _validate_decision(self) -> None:
        """Fields of the decision interface: decision period and reward shaping."""
        if self.decision_period is not None:
            _finite("decision_period", self.decision_period, 0.0, 600.0, lo_open=True)
            ratio = self.decision_period / self.control_period
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise _bad("decision_period", self.decision_period,
                           f"None or a whole multiple of control_period={self.control_period} "
                           f"(ratio is {ratio:.6g})")
            check_step_cost(self)
        if self.shaping not in SHAPINGS:
            raise _bad("shaping", self.shaping, f"one of {SHAPINGS}")
        _finite("shaping_weight", self.shaping_weight, 0.0, 1e6)
        _finite("shaping_horizon", self.shaping_horizon, 0.0, 600.0)
        _finite("shaping_gamma", self.shaping_gamma, 0.0, 1.0)

    # --- derived values ---------------------------------------------------------------------
    @property
    def params(self) -> VehicleParams | FinnedParams:
        """The vehicle parameters (a preset resolved by name): a :class:`FinnedParams` for the
        finned vehicle (``uuv_env/finned.py``), else a :class:`VehicleParams`."""
        if isinstance(self.vehicle, str):
            return FINNED_PRESETS[self.vehicle] if self.vehicle in FINNED_PRESETS else PRESETS[self.vehicle]
        return self.vehicle

    @property
    def finned(self) -> bool:
        """True for the finned vehicle (thrust and rudder; ``uuv_env/finned.py``)."""
        return isinstance(self.params, FinnedParams)

    @property
    def modem_params(self):
        """The :class:`uuv_env.acoustics.ModemParams` of ``modem`` with ``message_bits``, or None."""
        return modem_params(self)

    @property
    def packet_duration(self) -> float:
        """Time on air of one packet (s), 0 without a modem."""
        m = self.modem_params
        return 0.0 if m is None else m.duration

    @property
    def substeps(self) -> int:
        """RK4 steps per env step: ``control_period / dt``."""
        return int(round(self.control_period / self.dt))

    @property
    def decision_steps(self) -> int:
        """Control periods per env step (the action is held for them): ``decision_period /
        control_period``, 1 when ``decision_period`` is None."""
        if self.decision_period is None:
            return 1
        return int(round(self.decision_period / self.control_period))

    @property
    def delay_model(self) -> str:
        """The delay model name (a numeric ``delay`` means ``"constant"``)."""
        return self.delay if isinstance(self.delay, str) else "constant"

    @property
    def delay_seconds(self) -> float:
        """The delay parameter of the model in seconds (tau, tau_max or latency)."""
        return self.delay_time if isinstance(self.delay, str) else float(self.delay)

    @property
    def max_delay(self) -> float:
        """Largest delay any message can have under the configured model (s)."""
        model, tau = self.delay_model, self.delay_seconds
        link = link_max_delay(self)
        if link is not None:  # tdma / slotted_aloha: the schedule sets the delays
            return link
        extra = self.packet_duration if self.modem is not None else 0.0
        if model == "none":
            return extra
        if model == "constant" and self.delay_range is not None:
            return max(tau, float(self.delay_range[1])) + extra
        if model in ("constant", "uniform"):
            return tau + extra
        return tau + self.delay_jitter + self.acoustic_max_range / self.sound_speed + extra

    @property
    def delay_steps_max(self) -> int:
        """Largest delay in control steps (delays are rounded up to whole control periods)."""
        return int(math.ceil(self.max_delay / self.control_period - 1e-9))

    @property
    def knows_reference(self) -> np.ndarray:
        """(N,) float: 1 for vehicles that observe the reference position (slot errors), else 0."""
        out = np.zeros(self.num_vehicles)
        idx = self.pinned_indices if self.reference_access == "pinned" else range(self.num_vehicles)
        out[list(idx)] = 1.0
        return out

    @property
    def pinned_indices(self) -> tuple[int, ...]:
        """Indices of the vehicles pinned to the reference."""
        if self.pinned == "leaders":
            return tuple(i for i in PAPER_LEADERS if i < self.num_vehicles)
        if isinstance(self.pinned, str):
            return tuple(range(self.num_vehicles))
        return tuple(int(i) for i in self.pinned)

    @classmethod
    def field_names(cls) -> list[str]:
        """Names of every configurable field."""
        return [f.name for f in fields(cls) if f.name != "seed_offset"]

    def with_overrides(self, **overrides: Any) -> EnvConfig:
        """A copy with ``overrides`` applied; an unknown key raises ValueError listing known keys
        (and, for a near miss such as ``packet_los``, the key that was probably meant)."""
        import difflib

        known = set(self.field_names())
        unknown = sorted(set(overrides) - known)
        if unknown:
            hints = []
            for key in unknown:
                close = difflib.get_close_matches(key, sorted(known), n=1)
                if close:
                    hints.append(f"{key!r}: did you mean {close[0]!r}?")
            hint = f" ({'; '.join(hints)})" if hints else ""
            raise ValueError(
                f"unknown config key(s) {unknown}{hint}; known keys are: {', '.join(sorted(known))}"
            )
        return replace(self, **overrides)
