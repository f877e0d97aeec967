"""The policy protocol shared by every baseline, a random policy, and a batched evaluation loop.

A policy maps observations to actions in either of the two shapes the environment speaks:

- PettingZoo (B = 1): ``{"uuv_0": obs (D,), ...}`` -> ``{"uuv_0": action (2,), ...}``;
- batched core: an array ``(B, N, D)`` -> ``(B, N, 2)`` (also ``(N, D)`` -> ``(N, 2)``).

:class:`BatchPolicy` does the shape bookkeeping once: a subclass implements ``act_batch`` on
``(B, N, D)`` float arrays and gets both forms. Policies that keep per-episode memory (the
delayed consensus controller keeps a history of its own observations) are told about new
episodes through ``reset(seed, mask)``.

:func:`decode_world` turns observation vectors into world-frame arrays through the published
:class:`uuv_env.observations.ObservationLayout` (never by hard-coded indices), so every
scripted policy sees exactly what a learned agent sees.

:func:`run_batched` runs a policy on a :class:`uuv_env.core.Core` over B seeds at once and
collects the environment's metrics (``uuv_env.metrics``) per episode and per step.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.core import Core
from uuv_env.decision import make_core
from uuv_env.observations import ObservationLayout

__all__ = ["Policy", "BatchPolicy", "RandomPolicy", "WorldObservation", "decode_world",
           "to_obs_frame", "BatchRun", "run_batched", "agent_name", "rotate", "perp"]

SeedLike = int | Sequence[int | None] | None


@runtime_checkable
class Policy(Protocol):
    """What every baseline (scripted, random, SB3-backed) provides."""

    def reset(self, seed: SeedLike = None) -> None:
        """Start new episodes (forget per-episode memory); ``seed`` seeds any randomness."""

    def act(self, observations: Any) -> Any:
        """Actions for ``observations``: dict -> dict (PettingZoo) or (B, N, D) -> (B, N, 2)."""


def agent_name(i: int) -> str:
    """PettingZoo agent name of vehicle ``i``."""
    return f"uuv_{i}"


class BatchPolicy:
    """Base class: implement ``act_batch(obs (B, N, D)) -> (B, N, 2)``; get dict and array forms.

    Args:
        num_vehicles: N (the fixed agent set ``uuv_0 ... uuv_{N-1}``).
    """

    def __init__(self, num_vehicles: int) -> None:
        self.num_vehicles = int(num_vehicles)

    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        """Forget per-episode memory of the environments in ``mask`` (default all)."""

    def act_batch(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def act(self, observations: Any) -> Any:
        """Dict in, dict out (float32 actions of shape (2,)); or arrays (B, N, D) / (N, D)."""
        if isinstance(observations, dict):
            if not observations:
                return {}
            n = self.num_vehicles
            missing = [agent_name(i) for i in range(n) if agent_name(i) not in observations]
            if missing:
                raise ValueError(f"observations lack agent(s) {missing}: the agent set is fixed")
            obs = np.stack([np.asarray(observations[agent_name(i)], np.float64) for i in range(n)])
            act = self.act_batch(obs[None])[0].astype(np.float32)
            return {agent_name(i): act[i].copy() for i in range(n)}
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim == 2:
            return self.act_batch(obs[None])[0]
        if obs.ndim != 3 or obs.shape[1] != self.num_vehicles:
            raise ValueError(f"observations have shape {obs.shape}: expected (B, "
                             f"{self.num_vehicles}, D), ({self.num_vehicles}, D) or a dict")
        return self.act_batch(obs)


class RandomPolicy(BatchPolicy):
    """Uniform random actions in [-1, 1]^2, from its own seeded generator (no global RNG)."""

    def __init__(self, num_vehicles: int, seed: int | None = None) -> None:
        super().__init__(num_vehicles)
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        """Reseed when ``seed`` is an int (a sequence: its first entry); None continues."""
        if isinstance(seed, (int, np.integer)):
            self._rng = np.random.default_rng(int(seed))
        elif seed is not None and len(seed) and seed[0] is not None:
            self._rng = np.random.default_rng(int(seed[0]))

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return self._rng.uniform(-1.0, 1.0, size=obs.shape[:2] + (2,))


# ------------------------------------------------------------------ decoding
@dataclass
class WorldObservation:
    """Observations decoded into world-frame float64 arrays (B batch, N vehicles, K obstacles).

    Own quantities (B, N[, 2]): ``heading`` (cos psi, sin psi); ``u, v, r`` body velocities
    (m/s, m/s, rad/s); ``velocity`` world velocity (m/s); ``error`` e_i = p_i - slot_i (m);
    ``error_rate`` (m/s); ``slot_velocity`` (m/s); ``slot_acceleration`` (m/s^2); ``pinned``.
    Neighbour quantities (B, N, k[, 2]), one per neighbour block (k = N - 1 in index order, or
    the layout's ``max_neighbours`` nearest); ``nb_index`` (B, N, k) int is the vehicle each
    block is (index the adjacency and per-vehicle tables by it; padding blocks have
    ``nb_link = 0``): ``nb_position`` relative
    position p_j(t - tau) - p_i(t) (m); ``nb_velocity`` v_j(t - tau) in the world (m/s, the
    relative velocity plus the own velocity); ``nb_error`` e_j(t - tau) (m); ``nb_error_rate``
    (m/s); ``nb_age`` tau (s); ``nb_link`` a_ij flag; ``nb_heading`` (cos, sin) of
    psi_j(t - tau) in the world; ``nb_yaw_rate`` r_j(t - tau) (rad/s); ``nb_pinned`` b_j.
    Obstacles (B, N, K[, 2]): ``ob_position`` centre relative to p_i (m), ``ob_radius`` (m),
    ``ob_present``. The three late neighbour fields default to None (hand-built observations);
    the consensus law then falls back to the neighbours' centre errors. ``nb_slot_offset``
    (slot_j - slot_i, world, m) is set when the layout carries the design field. With the plan
    through the messages (``EnvConfig.plan_source="messages"``, v2) the broadcast reference
    state of each block is set too: ``nb_plan_heading`` (cos, sin of the plan heading, world),
    ``nb_plan_speed`` (m/s), ``nb_plan_turn_rate`` (rad/s), ``nb_plan_accel`` (m/s^2) and
    ``nb_plan_valid`` (1 for a leader's block), all as of the block's send time.
    """

    heading: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    velocity: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    slot_velocity: np.ndarray
    slot_acceleration: np.ndarray
    pinned: np.ndarray
    nb_position: np.ndarray
    nb_velocity: np.ndarray
    nb_error: np.ndarray
    nb_error_rate: np.ndarray
    nb_age: np.ndarray
    nb_link: np.ndarray
    ob_position: np.ndarray
    ob_radius: np.ndarray
    ob_present: np.ndarray
    nb_heading: np.ndarray | None = None
    nb_yaw_rate: np.ndarray | None = None
    nb_pinned: np.ndarray | None = None
    nb_slot_offset: np.ndarray | None = None
    nb_index: np.ndarray | None = None
    nb_plan_heading: np.ndarray | None = None
    nb_plan_speed: np.ndarray | None = None
    nb_plan_turn_rate: np.ndarray | None = None
    nb_plan_accel: np.ndarray | None = None
    nb_plan_valid: np.ndarray | None = None


def rotate(vec: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rotate 2-vectors ``vec`` (..., 2) by the angle with cosine ``c`` and sine ``s`` (...)."""
    x, y = vec[..., 0], vec[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def perp(vec: np.ndarray) -> np.ndarray:
    """Rotate 2-vectors (..., 2) by +90 degrees."""
    return np.stack([-vec[..., 1], vec[..., 0]], axis=-1)


def decode_world(obs: np.ndarray, layout: ObservationLayout, frame: str,
                 ground: bool = False) -> WorldObservation:
    """Decode observations (B, N, D) into world-frame arrays using ``layout``.

    ``frame`` is the configured ``obs_frame``: ``"body"`` vectors are rotated back to the world
    with the vehicle's own (cos psi, sin psi); ``"world"`` vectors are used as they are.
    ``ground``: the own world ``velocity`` is the ground velocity, slot velocity + slot error
    rate (``current_model="relative"``, where ``body_velocity`` is water-relative); otherwise
    it is ``body_velocity`` rotated to the world (the v0 convention).
    """
    obs = np.asarray(obs, dtype=np.float64)
    heading = layout.own_field(obs, "heading")
    c, s = heading[..., 0], heading[..., 1]
    body = frame == "body"

    def world(vec: np.ndarray, cc=c, ss=s) -> np.ndarray:
        return rotate(vec, cc, ss) if body else vec

    u, v, r = np.moveaxis(layout.own_field(obs, "body_velocity"), -1, 0)
    if ground:
        velocity = world(layout.own_field(obs, "slot_error_rate")) \
            + world(layout.own_field(obs, "slot_velocity"))
    else:
        velocity = rotate(np.stack([u, v], -1), c, s)
    cn, sn = c[..., None], s[..., None]
    nb_vel = world(layout.neighbours(obs, "rel_velocity"), cn, sn) + velocity[..., None, :]
    if layout.num_obstacles:
        ob_pos = world(layout.obstacles(obs, "rel_position"), cn, sn)
        ob_rad = layout.obstacles(obs, "radius")[..., 0]
        ob_pre = layout.obstacles(obs, "present")[..., 0]
    else:
        ob_pos = np.zeros(obs.shape[:2] + (0, 2))
        ob_rad = ob_pre = np.zeros(obs.shape[:2] + (0,))
    plan = {}
    if layout.plan:
        plan = dict(nb_plan_heading=world(layout.neighbours(obs, "plan_heading"), cn, sn),
                    **{f"nb_{name}": layout.neighbours(obs, name)[..., 0]
                       for name in ("plan_speed", "plan_turn_rate", "plan_accel", "plan_valid")})
    return WorldObservation(
        heading=heading, u=u, v=v, r=r, velocity=velocity,
        error=world(layout.own_field(obs, "slot_error")),
        error_rate=world(layout.own_field(obs, "slot_error_rate")),
        slot_velocity=world(layout.own_field(obs, "slot_velocity")),
        slot_acceleration=world(layout.own_field(obs, "slot_acceleration")),
        pinned=layout.own_field(obs, "pinned")[..., 0],
        nb_position=world(layout.neighbours(obs, "rel_position"), cn, sn),
        nb_velocity=nb_vel,
        nb_error=world(layout.neighbours(obs, "error"), cn, sn),
        nb_error_rate=world(layout.neighbours(obs, "error_rate"), cn, sn),
        nb_age=layout.neighbours(obs, "age")[..., 0],
        nb_link=layout.neighbours(obs, "link")[..., 0],
        ob_position=ob_pos, ob_radius=ob_rad, ob_present=ob_pre,
        nb_heading=world(layout.neighbours(obs, "heading"), cn, sn),  # body: relative heading
        nb_yaw_rate=layout.neighbours(obs, "yaw_rate")[..., 0],
        nb_pinned=layout.neighbours(obs, "pinned")[..., 0],
        nb_slot_offset=world(layout.neighbours(obs, "slot_offset"), cn, sn)
        if layout.slot_offset else None,
        nb_index=layout.neighbour_ids(obs),
        **plan,
    )


def to_obs_frame(vec_world: np.ndarray, heading: np.ndarray, frame: str) -> np.ndarray:
    """World 2-vectors (B, N, 2) -> the observation frame (body: rotate by -psi)."""
    if frame != "body":
        return vec_world
    return rotate(vec_world, heading[..., 0], -heading[..., 1])


# ------------------------------------------------------------------ batched evaluation
@dataclass
class BatchRun:
    """Result of :func:`run_batched` (B episodes).

    Attributes:
        summary: metric name -> (B,) array: every ``Metrics.summary`` field at the episode's
            last step (``formation_error`` final, ``formation_error_mean``, ``collisions``,
            ``formed``, ``reform_time``, ``path_length_total``, ``min_separation_episode``...).
        time: (T,) time after each step (s).
        formation_error: (T, B) RMS slot error after each step (m).
        min_separation: (T, B) smallest vehicle-vehicle distance after each step (m).
        terminated: (B,) bool: the episode ended early (non-finite physics).
        positions: (T, B, N, 2) centre positions if requested, else None.
        wall_time: seconds spent (policy + core).
        steps: control steps taken per episode.
    """

    summary: dict[str, np.ndarray]
    time: np.ndarray
    formation_error: np.ndarray
    min_separation: np.ndarray
    terminated: np.ndarray
    positions: np.ndarray | None
    wall_time: float
    steps: int

    @property
    def episodes_per_second(self) -> float:
        return len(self.terminated) / self.wall_time if self.wall_time > 0 else float("inf")


def run_batched(policy: BatchPolicy, config: EnvConfig | Core, seeds: Sequence[int],
                scenario=None, max_steps: int | None = None,
                record_positions: bool = False) -> BatchRun:
    """Run ``policy`` on a batched core, one episode per seed, all in lock step.

    Args:
        policy: a :class:`BatchPolicy` for this config (``reset`` is called with the seeds). A
            policy that depends on the config it runs on (a loaded residual model rebuilds its
            scripted base for it) may define ``bind(config)``: it is called first, with the
            core's config.
        config: an :class:`EnvConfig` (a core with B = len(seeds) is built by
            ``uuv_env.decision.make_core``: one policy call per decision) or a ``Core``.
        seeds: one reset seed per environment.
        scenario: optional unregistered :class:`uuv_env.scenarios.Scenario` for the core.
        max_steps: stop after this many steps (default: the episode length ``max_cycles``).
        record_positions: also keep every centre position (memory T x B x N x 2).

    An episode that terminates early (non-finite state) keeps its last metrics; its
    environment is reset and stepped on, ignored, until the batch is done.
    """
    seeds = [int(s) for s in seeds]
    core = config if isinstance(config, Core) else make_core(config, len(seeds), scenario=scenario)
    if core.num_envs != len(seeds):
        raise ValueError(f"core has B={core.num_envs} environments but {len(seeds)} seeds given")
    steps = int(max_steps or core.config.max_cycles)
    bind = getattr(policy, "bind", None)
    if callable(bind):
        bind(core.config)
    t0 = time.perf_counter()
    obs = core.reset(seeds)
    policy.reset(seeds)
    b = core.num_envs
    err, sep, times = np.full((steps, b), np.nan), np.full((steps, b), np.nan), np.zeros(steps)
    pos = np.zeros((steps, b, core.n, 2)) if record_positions else None
    finished = np.zeros(b, bool)
    terminated = np.zeros(b, bool)
    final: list[dict[str, float] | None] = [None] * b
    taken = 0
    for k in range(steps):
        res = core.step(policy.act_batch(obs))
        m = core.state.metrics
        live = ~finished
        err[k, live], sep[k, live] = m.error[live], m.min_sep[live]
        times[k] = (k + 1) * core.config.control_period * getattr(core, "decision_steps", 1)
        if pos is not None:
            pos[k] = core.state.phys[:2].transpose(1, 2, 0)
        taken = k + 1
        ended = (res.terminated | res.truncated) & ~finished
        for i in np.flatnonzero(ended):
            final[i] = m.summary(int(i))
        terminated |= res.terminated & ~finished
        finished |= ended
        if finished.all():
            break
        obs = res.obs
        if np.any(res.terminated | res.truncated):
            again = res.terminated | res.truncated
            obs = core.reset([None] * b, mask=again)
            policy.reset(None, mask=again)
    for i in range(b):
        if final[i] is None:
            final[i] = core.state.metrics.summary(i)
    wall = time.perf_counter() - t0
    summary = {key: np.array([f[key] for f in final]) for key in final[0]}
    return BatchRun(summary, times[:taken], err[:taken], sep[:taken], terminated,
                    None if pos is None else pos[:taken], wall, taken)
