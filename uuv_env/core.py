"""The batched simulator: B environments x N vehicles, numpy only.

``Core`` wires the stages, each owned by its own object, and imports neither PettingZoo nor
Stable-Baselines3. ``UUVFormationEnv`` (PettingZoo) is its B = 1 adapter and ``UUVVecEnv``
(SB3) its B x N adapter, so the two cannot drift apart.

One step (``Core.step``; the stage methods are listed in ``Core.STAGES``, docs/design.md,
section "Data flow"):

1. ``check_actions``: NaN/inf -> ValueError and nothing enters the state;
2. ``dynamics``: :class:`uuv_env.plant.Plant` scales and saturates the actions and integrates
   one control period (a non-finite result ends that environment);
3. ``fire_events``: :class:`uuv_env.events.ReformEvents`, the planner assigns new slots from
   what the leader knows;
4. ``kinematics``: the :class:`uuv_env.kinematics.Kinematics` record every later stage reads;
5. ``communicate``: :class:`uuv_env.channel.AcousticChannel` broadcast, delay, loss, receive;
6. ``score``: metrics (:mod:`uuv_env.metrics`) and the named reward terms (:mod:`uuv_env.reward`);
7. ``observe``: :class:`uuv_env.observations.ObservationBuilder` (fresh float32 arrays);
8. ``episode_end``: termination on a blow-up, truncation at exactly ``max_cycles`` steps.

Episode data live in ``CoreState`` (arrays with a leading batch axis) and in the channel's
buffers; the ``Core`` object holds the stage objects and the per-environment random generators.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import kernels, navigation
from .bounds import check_num_envs, check_seed
from .config import EnvConfig
from .events import ReformEvents
from .infos import UNSET, reason_code
from .kinematics import Kinematics
from .manoeuvres import make_references
from .metrics import Metrics, new_metrics
from .numeric import REAL_KINDS, describe, is_real_numeric
from .planning import formation_error_free, make_planner
from .reward import DEFAULT_TERMS, Reward, RewardContext, RewardTerm
from .rng import spawn_streams, stream_key
from .scenarios import Scenario, get_scenario
from .sonar import Sonar

if TYPE_CHECKING:
    from .render import RenderView

__all__ = ["Core", "CoreState", "StepResult", "check_num_envs", "check_seed"]


@dataclass
class CoreState:
    """Arrays of one batch of episodes (leading axis B); the message buffers are the channel's."""

    phys: np.ndarray  # (6, B, N) x, y, psi, u, v, r
    step: np.ndarray  # (B,) int32 control steps taken
    episode: np.ndarray  # (B,) int64 episodes started (feeds the counter-based RNG)
    comm_key: np.ndarray  # (B,) uint64
    delta: np.ndarray  # (B, N, 2) target slot of each vehicle, formation frame
    group: np.ndarray  # (B, N) int sub-formation of each vehicle
    reform_index: np.ndarray  # (B,) int next reform event
    current_phase: np.ndarray  # (B, 2) direction and phase of the varying current
    drift: np.ndarray  # (B, N, 2) navigation drift of each vehicle's own position fix (m)
    task_index: np.ndarray  # (B,) int formation being flown (index into Core.tasks)
    assignment: np.ndarray  # (B, N) int slot index of each vehicle in that formation
    last_assignment: np.ndarray  # (B, T, N) int slot last held in each formation (-1: never)
    last_action: np.ndarray  # (B, N, 2)
    done: np.ndarray  # (B,) bool episode over (terminated or truncated)
    metrics: Metrics


@dataclass
class StepResult:
    """What ``Core.step`` returns (arrays are fresh)."""

    obs: np.ndarray  # (B, N, obs) float32
    reward: np.ndarray  # (B, N) float64
    terms: dict[str, np.ndarray]  # name -> (B, N) reward term
    terminated: np.ndarray  # (B,) bool
    truncated: np.ndarray  # (B,) bool
    reason: list[str]  # per env: "" or why it terminated


class Core:
    """Batched UUV formation simulator.

    Args:
        config: the environment configuration.
        num_envs: batch size B.
        scenario: a Scenario (default: looked up by ``config.scenario``).
        reward_terms: the reward terms (default: the scenario's, else ``DEFAULT_TERMS``).
    """

    #: The stage methods ``step`` calls, in order.
    STAGES = ("check_actions", "dynamics", "fire_events", "kinematics", "communicate", "score",
              "observe", "episode_end")

    def __init__(self, config: EnvConfig, num_envs: int = 1, scenario: Scenario | None = None,
                 reward_terms: Sequence[RewardTerm] | None = None):
        check_num_envs(config, num_envs)
        self.config = config
        self.scenario = scenario or get_scenario(config.scenario)
        self.num_envs = int(num_envs)
        self.n = n = config.num_vehicles
        self.params = config.params
        self.tasks = self.scenario.tasks(config)
        self.task = self.tasks[0]
        for task in self.tasks:
            if task.num_slots != n:
                raise ValueError(f"scenario {self.scenario.name} built {task.num_slots} slots "
                                 f"for num_vehicles={n}")
        self.planner = make_planner(config.planner)
        #: the reference of every environment (:mod:`uuv_env.manoeuvres`): a bank of plans
        #: drawn per episode, or the scenario's one fixed path
        self.references = make_references(self.scenario, config, self.num_envs)
        self.obstacles = np.asarray(self.scenario.obstacles, dtype=float).reshape(-1, 3)
        self.leader = int(config.pinned_indices[0]) if config.pinned_indices else 0
        stages = kernels.build_stages(config, self.num_envs, self.obstacles)
        #: where each kernelised stage runs, "numba" or "numpy" (``EnvConfig.backend``,
        #: :func:`uuv_env.kernels.plan`); every other stage runs on numpy
        self.stage_backends = stages.backends
        self.backend = "numba" if "numba" in self.stage_backends.values() else "numpy"
        self.plant, self.channel, self.observations = stages.plant, stages.channel, stages.observations
        self._kinematics, self._update_metrics = stages.kinematics, stages.update_metrics
        self._drift_step, self._references_now = stages.drift_step, stages.references_now
        self.static_adjacency, self.pinning = self.channel.static_adjacency, self.channel.pinning
        #: 1 for vehicles that observe the reference position (their slot error), else 0
        self.access = self.channel.access
        self.depth, self.ring = self.channel.depth, self.channel.ring
        self.layout = self.observations.layout
        self.obs_low, self.obs_high = self.observations.low, self.observations.high
        self.sonar = None if config.sonar_range is None else \
            Sonar(config, self.num_envs, self.obstacles)
        self.observations.sonar = self.sonar
        self.observations.references = self.references
        self.reform_events = ReformEvents(self.scenario, self.tasks, self.planner, self.leader,
                                          self.references)
        terms = reward_terms if reward_terms is not None else \
            getattr(self.scenario, "reward_terms", None) or DEFAULT_TERMS
        self.reward = Reward(terms)
        self._free = 1.0 - self.pinning  # vehicles whose position fix drifts
        self._navigating = config.nav_drift > 0.0
        self._nominal = self.task.nominal_slots()
        self._init_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._planner_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._current_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._manoeuvre_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._link_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        #: (B,) the constant delay (s) each environment drew for its episode (``delay_range``)
        self.episode_delay = np.full(self.num_envs, np.nan)
        self.state: CoreState | None = None
        self._kin: Kinematics | None = None  # cache: kinematics of the last step

    # ------------------------------------------------------------------ reset
    def reset(self, seeds=None, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset the environments in ``mask`` (default all) and return the full obs (B, N, obs).

        ``seeds``: None (continue each environment's streams; fresh entropy the first time),
        an int (environment b gets ``seed + b``), or a sequence of B ints/None.
        """
        b_all = self.num_envs
        mask = np.ones(b_all, bool) if mask is None else np.asarray(mask, bool)
        if seeds is None or isinstance(seeds, (int, np.integer)):
            seeds = [None if seeds is None else int(seeds) + b for b in range(b_all)]
        seeds = list(seeds)
        if len(seeds) != b_all:
            raise ValueError(f"seeds has {len(seeds)} entries: expected {b_all}")
        for b, s in enumerate(seeds):
            check_seed(s, "seed" if b_all == 1 else f"seed of environment {b}")
        if self.state is None:
            self.state = self._empty_state()
        for b in np.flatnonzero(mask):
            self._reset_one(self.state, int(b), seeds[b])
        self._kin = self.kinematics()
        return self.observe(self._kin)

    def _empty_state(self) -> CoreState:
        b, n = self.num_envs, self.n
        return CoreState(
            phys=np.zeros((6, b, n)), step=np.zeros(b, np.int32), episode=np.zeros(b, np.int64),
            comm_key=np.zeros(b, np.uint64), delta=np.zeros((b, n, 2)), group=np.zeros((b, n), np.int64),
            reform_index=np.zeros(b, np.int64), current_phase=np.zeros((b, 2)),
            drift=np.zeros((b, n, 2)), task_index=np.zeros(b, np.int64),
            assignment=np.zeros((b, n), np.int64),
            last_assignment=np.full((b, len(self.tasks), n), -1, np.int64),
            last_action=np.zeros((b, n, 2)), done=np.zeros(b, bool),
            metrics=new_metrics(b, n, len(self.obstacles)),
        )

    def _reset_one(self, st: CoreState, b: int, seed: int | None) -> None:
        if seed is not None or self._init_rngs[b] is None:
            streams = spawn_streams(seed)
            self._init_rngs[b] = np.random.default_rng(streams["init"])
            self._planner_rngs[b] = np.random.default_rng(streams["planner"])
            self._current_rngs[b] = np.random.default_rng(streams["currents"])
            self._manoeuvre_rngs[b] = np.random.default_rng(streams["manoeuvres"])
            self._link_rngs[b] = np.random.default_rng(streams["links"])
            st.comm_key[b] = stream_key(streams["comms"])
            st.episode[b] = 0
        else:
            st.episode[b] += 1
        self.references.redraw(b, self._manoeuvre_rngs[b])
        ref0 = self.references.at(np.array([b]), np.zeros(1))
        nominal_world = ref0.slots(self._nominal[None])[0][0]
        x0 = self.scenario.initial_state(self._init_rngs[b], self.config, nominal_world)
        pf = ref0.to_formation_frame(x0[:2].T[None])[0]
        st.phys[:, b] = x0
        self.plant.reset(b)
        if self.sonar is not None:
            self.sonar.reset(b)
        st.current_phase[b] = self._current_rngs[b].uniform(0.0, 2 * np.pi, size=2)
        st.step[b] = 0
        st.done[b] = False
        st.reform_index[b] = 0
        st.last_action[b] = 0.0
        st.drift[b] = 0.0
        st.task_index[b] = 0
        st.last_assignment[b] = -1
        if self.scenario.plan_at_reset:
            plan = self.planner.plan(pf, self.task, self._planner_rngs[b])
            st.delta[b], st.group[b] = plan.slots, plan.group
            st.assignment[b] = plan.assignment
        else:
            st.delta[b] = self._nominal
            st.group[b] = self.task.slot_group
            st.assignment[b] = np.arange(self.n)
        st.last_assignment[b, 0] = st.assignment[b]
        cur = self.plant.ground_current(st.current_phase[b:b + 1], np.zeros(1))
        k0 = Kinematics.from_state(st.phys[:, b:b + 1], ref0, st.delta[b:b + 1], cur)
        self.channel.reset(b, self.channel.pack(k0, st.drift[b:b + 1])[0], x0[0], x0[1])
        if self.channel.episode_delay is not None:
            self.episode_delay[b] = self.channel.draw_delay(b, self._link_rngs[b])
        new_metrics(1, self.n, len(self.obstacles), into=st.metrics, at=b, positions=x0[:2].T, rel=pf,
                    slot_error=np.stack([k0.ex[0], k0.ey[0]], axis=-1))

    # ------------------------------------------------------------------ step
    def step(self, actions) -> StepResult:
        """Advance every environment by one control period (the stages of ``STAGES``)."""
        st = self.state
        if st is None:
            raise RuntimeError("step() called before reset()")
        if np.any(st.done):
            raise RuntimeError(f"step() called on finished episodes {np.flatnonzero(st.done).tolist()};"
                               " reset them first")
        a = self.check_actions(actions)
        prev_xy, reason = self.dynamics(a)
        self.fire_events()
        kin = self._kin = self.kinematics()
        dist = self.communicate(kin)
        reward, terms = self.score(kin, prev_xy, dist)
        obs = self.observe(kin)
        terminated, truncated = self.episode_end(reason)
        return StepResult(obs, reward, terms, terminated, truncated, reason)

    def check_actions(self, actions) -> np.ndarray:
        """Validate actions (B, N, 2): real numbers (not bool, complex, str, bytes, datetime),
        right shape, finite. Returns a float64 copy."""
        if not (actions.dtype.kind in REAL_KINDS if isinstance(actions, np.ndarray)
                else is_real_numeric(actions)):
            raise TypeError(f"actions: expected real numbers (int or float) of shape "
                            f"({self.num_envs}, {self.n}, 2), got {describe(actions)}")
        try:
            a = np.array(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"actions: expected a numeric array of shape ({self.num_envs}, "
                            f"{self.n}, 2), got {type(actions).__name__}") from None
        if a.shape != (self.num_envs, self.n, 2):
            raise ValueError(f"actions has shape {a.shape}: expected ({self.num_envs}, {self.n}, 2)")
        if not np.all(np.isfinite(a)):
            b, i, k = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"actions[{b}, {i}, {k}] = {a[b, i, k]!r}: expected a finite value "
                             "in [-1, 1] (NaN/inf never enter the state)")
        return a

    def dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """One control period of the plant under checked ``actions``; the clock and the
        navigation drift advance. Returns the positions before (2, B, N) and the blow-up
        reason of each environment (``""`` if none)."""
        st, cfg = self.state, self.config
        phys, reason = self.plant.advance(st.phys, actions, self.time(st), st.current_phase)
        prev_xy = st.phys[:2].copy()
        st.phys = phys
        st.last_action = np.clip(actions, -1.0, 1.0)
        st.step = st.step + np.int32(1)
        if self._navigating:
            # the stage's drift (numpy or its kernel); a core saved before it had one: numpy's
            drift_step = getattr(self, "_drift_step", navigation.drift_step)
            drift_step(st.drift, st.comm_key, st.episode, st.step, cfg.nav_drift, cfg.control_period,
                       self._free)
        return prev_xy, reason

    def fire_events(self) -> None:
        """Reform events due now: new target slots from the leader's delayed picture."""
        sent = self.channel.held if self.channel.link_layer is not None else None
        self.reform_events.apply(self.state, self.time(), self.known, self._planner_rngs, sent,
                                 self.config.control_period)

    def kinematics(self) -> Kinematics:
        """The :class:`Kinematics` of the whole batch now."""
        st = self.state
        t = self.time(st)
        cur = self.plant.ground_current(st.current_phase, t)
        now = getattr(self, "_references_now", kernels.references_now)  # saved before it existed
        return self._kinematics(st.phys, now(self.references, t), st.delta, cur)

    def communicate(self, kin: Kinematics) -> np.ndarray:
        """Broadcast this step's messages and deliver what arrives; returns the distances
        (B, N, N) between the vehicles."""
        st = self.state
        self.channel.send(st.step, kin, st.drift)
        dist = self.channel.distances(kin)
        self.channel.deliver(st.step, st.comm_key, st.episode, dist)
        return dist

    def score(self, kin: Kinematics, prev_xy: np.ndarray,
              dist: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Update the episode metrics; the reward (B, N) and its terms by name."""
        st = self.state
        t = self.time(st)
        step = self._update_metrics(st.metrics, self.config, prev_xy, kin, dist, self.obstacles, t,
                                    kin.reference)
        return self.reward(RewardContext(self.config, kin, st.last_action, step, st.metrics, t))

    def observe(self, kin: Kinematics | None = None) -> np.ndarray:
        """Observations (B, N, D) float32, a fresh array (layout: :mod:`uuv_env.observations`)."""
        st = self.state
        kin = kin if kin is not None else self.kinematics()
        if self.sonar is not None:
            self.sonar.update(kin.x, kin.y, kin.c, kin.s, st.drift if self._navigating else None,
                              st.comm_key, st.episode, st.step)
        return self.observations.build(kin, self.channel, st.step, st.drift, st.comm_key, st.episode,
                                       delta=st.delta)

    def episode_end(self, reason: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Terminated (a blow-up, ``reason`` not empty) and truncated (``max_cycles`` steps),
        each (B,) bool; both end the episode."""
        st = self.state
        terminated = np.array([bool(r) for r in reason])
        truncated = (st.step >= self.config.max_cycles) & ~terminated
        st.done = terminated | truncated
        return terminated, truncated

    # ------------------------------------------------------------------ reads
    @property
    def started(self) -> bool:
        """True once ``reset()`` has been called."""
        return self.state is not None

    def time(self, st: CoreState | None = None) -> np.ndarray:
        """Simulation time (B,) in seconds."""
        st = st or self.state
        return st.step * self.config.control_period

    def current_task(self, b: int = 0):
        """The formation (:class:`uuv_env.task.FormationTask`) environment ``b`` is flying."""
        return self.tasks[int(self.state.task_index[b])] if self.state is not None else self.task

    def known(self, st: CoreState | None = None) -> np.ndarray:
        """Message (B, N, N, 12) float32 that each receiver i holds of each sender j, fields
        ``uuv_env.channel.MESSAGE_FIELDS`` (world frame)."""
        return self.channel.known((st or self.state).step)

    def positions(self) -> np.ndarray:
        """Positions (B, N, 2) of every vehicle, world frame (m), a fresh array."""
        return self.state.phys[:2].transpose(1, 2, 0).copy()

    def headings(self) -> np.ndarray:
        """Headings psi (B, N), rad, a fresh array."""
        return self.state.phys[2].copy()

    def global_state(self) -> np.ndarray:
        """Centralised-critic state (B, 9N + 2) float32: per vehicle slot error (2), world
        velocity (2), cos psi, sin psi, u, v, r; then the reference velocity (2). World frame."""
        ref = self.references(self.time())
        k = self._kin if self._kin is not None else self.kinematics()
        per = np.stack([k.ex, k.ey, k.vx, k.vy, k.c, k.s, k.u, k.v, k.r], -1)
        out = np.concatenate([per.reshape(self.num_envs, -1), ref.velocity], -1).astype(np.float32)
        lim = self.config.obs_position_limit
        return np.clip(out, -lim, lim)

    def slots_world(self, b: int | None = None) -> np.ndarray:
        """Target slot of every vehicle (B, N, 2) in the world frame, now; of environment ``b``
        alone (N, 2) when given (the same numbers as ``slots_world()[b]``)."""
        kin = self._kin
        if kin is None or kin.num_envs != self.num_envs:
            slots = self.references(self.time()).slots(self.state.delta)[0]
            return slots if b is None else slots[b]
        return kin.slots(b)

    @property
    def last_kinematics(self) -> Kinematics | None:
        """The :class:`uuv_env.kinematics.Kinematics` of the last reset or step (None before)."""
        return self._kin

    def reward_term_names(self) -> tuple[str, ...]:
        """Names of the reward terms a step reports (one ``reward_<term>`` info key each)."""
        return self.reward.names

    def episode_info(self, b: int, final: bool = False, terms: dict[str, np.ndarray] | None = None,
                     truncated: bool = False, reason: str = "") -> list[dict[str, Any]]:
        """One fresh info dict per vehicle of environment ``b``, with the flat key set of
        :mod:`uuv_env.infos` (the same keys at reset and at every step, numbers only, no NaN):
        the team metrics (``Metrics.summary``), ``time``, the vehicle's ``slot_error``,
        ``path_length`` and ``group``, one ``reward_<term>`` per reward term (``terms``: the
        step's terms, name -> (B, N); None at reset: 0.0), ``TimeLimit.truncated``, the numeric
        ``reason``, ``episode_end`` (= ``final``) and ``formation_error_free`` (computed when
        ``final``, else ``UNSET``)."""
        st = self.state
        team: dict[str, Any] = st.metrics.summary(b, missing=UNSET)
        team["time"] = float(self.time()[b])
        names = self.reward_term_names()
        if terms is None:
            per_term = {f"reward_{k}": [0.0] * self.n for k in names}
        else:
            if set(terms) != set(names):
                raise ValueError(f"reward terms {sorted(terms)}: expected the core's terms {sorted(names)}")
            per_term = {f"reward_{k}": terms[k][b].tolist() for k in names}
        team["TimeLimit.truncated"] = bool(truncated)
        team["reason"] = reason_code(reason)
        team["episode_end"] = bool(final)
        pos = st.phys[:2, b].T
        team["formation_error_free"] = float(formation_error_free(pos, self.task)) if final else UNSET
        err = pos - self.slots_world(b)
        slot_error = np.hypot(err[:, 0], err[:, 1]).tolist()
        path = st.metrics.path[b].tolist()
        group = st.group[b].tolist()
        columns = list(per_term.items())
        rows = []
        for i in range(self.n):  # one dict per vehicle, keys in the order of uuv_env.infos
            row = team.copy()
            row["slot_error"] = slot_error[i]
            row["path_length"] = path[i]
            row["group"] = int(group[i])
            for key, column in columns:
                row[key] = float(column[i])
            rows.append(row)
        return rows

    def render_view(self, b: int = 0, trails: np.ndarray | None = None) -> RenderView:
        """Snapshot (:class:`uuv_env.render.RenderView`) of environment ``b`` for the renderer;
        ``trails`` (T, N, 2) recent positions, if any."""
        from .render import RenderView

        st, t = self.state, self.time()
        return RenderView(
            positions=st.phys[:2, b].T.copy(), headings=st.phys[2, b].copy(),
            slots=self.slots_world(b), trails=trails, obstacles=self.obstacles,
            known=self.known()[b, :, :, :2].astype(np.float64), known_of=self.leader,
            group=st.group[b].copy(), reference=self.references(t).position[b],
            time=float(t[b]), formation_error=float(st.metrics.error[b]),
            title=self.config.scenario, vehicle_length=self.config.params.length)
