"""A separation shield: a safety layer on top of any policy ("+ shield" in tables).

``Shield(policy, radius=...)`` wraps a :class:`baselines.scripted.base.BatchPolicy` (a loaded
model, a scripted law, your own) that acts in ``action_mode="accel"`` (the action is the
hand point's acceleration over ``accel_max``, in the observation frame). Each call it asks the
wrapped policy for its actions and, for every vehicle that has a linked neighbour within
``radius`` metres, adds a repulsive acceleration away from each such neighbour and clips the
result to [-1, 1]. Every other vehicle's action is the wrapped policy's, bit for bit (when no
vehicle is near, the very array the wrapped policy returned).

**Where the neighbour is now.** The observation holds each neighbour's position and velocity
as of its message's send time, ``age`` seconds ago. The shield carries it to now at constant
velocities: with the default ranging (``EnvConfig.ranging_time="receive"``) ``rel_position``
is ``p_j(t - tau) - p_i(t)`` and the neighbour moved on by ``v_j tau``; with send-time ranging
(``ranging_time="send"``, the v2 scenarios) ``rel_position`` is the geometry at the send time,
``p_j(t_s) - p_i(t_s)``, and both moved on, so the shield adds ``(v_j - v_i) tau`` (the own
velocity now stands in for the own velocity over the message's age; the shield keeps no
history). Blocks without a link (``link = 0``, stale or padding) are ignored.

**The repulsion** (m/s^2, per near neighbour at predicted distance ``d < radius``):
``gain * (1 - d / radius)`` away from it plus ``damping`` times the closing speed, the sum
over neighbours saturated at ``max_accel``. It is a last-resort layer, not a planner: it does
not look ahead beyond the message age, and it acts only inside ``radius``.

The shield acts when the wrapped policy is asked: every control period for a scripted law or
a residual model, once per decision (its repulsion held with the action) for a model with a
decision period.

Other action modes: thrust and torque commands have no frame-free repulsion to add, so the
shield refuses them (``ValueError``) rather than pass them through unshielded.
"""

from __future__ import annotations

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.observations import ObservationLayout

from baselines.scripted.base import BatchPolicy, SeedLike, decode_world, to_obs_frame

__all__ = ["Shield"]


class Shield(BatchPolicy):
    """Separation shield around ``policy`` (module docstring).

    Args:
        policy: the wrapped BatchPolicy.
        radius: distance (m, centre to centre, predicted to now) below which it acts.
        gain: repulsion at zero distance (m/s^2), falling linearly to 0 at ``radius``.
        damping: gain (1/s) on the closing speed towards a near neighbour.
        max_accel: saturation of the shield's acceleration (m/s^2).
        config: the EnvConfig it runs on; default ``policy.config``.
        label: its name in tables; default ``"<policy's label or class> + shield"``.

    Attributes:
        last_near: (B, N) bool of the last call: the vehicles whose action it changed.
    """

    def __init__(self, policy: BatchPolicy, radius: float = 6.0, gain: float = 0.5,
                 damping: float = 0.5, max_accel: float = 0.5, config: EnvConfig | None = None,
                 label: str | None = None) -> None:
        config = config if config is not None else getattr(policy, "config", None)
        if not isinstance(config, EnvConfig):
            raise ValueError("Shield: the wrapped policy has no EnvConfig `config`; pass config=")
        for name, value in (("radius", radius), ("gain", gain), ("max_accel", max_accel)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"Shield: {name}={value!r}: expected a finite number > 0")
        if not (np.isfinite(damping) and damping >= 0):
            raise ValueError(f"Shield: damping={damping!r}: expected a finite number >= 0")
        super().__init__(config.num_vehicles)
        self.policy = policy
        self.radius, self.gain, self.damping, self.max_accel = map(float, (radius, gain, damping, max_accel))
        inner = getattr(policy, "label", None) or type(policy).__name__
        self.label = label or f"{inner} + shield"
        self.last_near: np.ndarray | None = None
        self._set_config(config)

    def _set_config(self, config: EnvConfig) -> None:
        if config.action_mode != "accel":
            raise ValueError(f"Shield: action_mode={config.action_mode!r}; the shield adds a "
                             "hand-point acceleration and needs action_mode='accel'")
        self.config = config
        self.layout = ObservationLayout.for_config(config)
        self._send_time = config.ranging_time == "send"

    def bind(self, config: EnvConfig) -> None:
        """Run on ``config`` (called by ``run_batched``); the wrapped policy is told too."""
        bind = getattr(self.policy, "bind", None)
        if callable(bind):
            bind(config)
        self._set_config(config)

    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        self.policy.reset(seed, mask)

    def neighbours_now(self, obs: np.ndarray):
        """``(rel, w)``: each neighbour block's position relative to the vehicle carried to now,
        ``p_j(t) - p_i(t)`` (B, N, k, 2) m, world frame (module docstring), and the decoded
        observation."""
        cfg = self.config
        w = decode_world(obs, self.layout, cfg.obs_frame, ground=cfg.current_model == "relative")
        drift = w.nb_velocity - w.velocity[..., None, :] if self._send_time else w.nb_velocity
        return w.nb_position + drift * w.nb_age[..., None], w

    def repulsion(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(near (B, N) bool, acceleration (B, N, 2) m/s^2 in the observation frame)``."""
        rel, w = self.neighbours_now(obs)
        dist = np.linalg.norm(rel, axis=-1)
        close = (w.nb_link > 0.5) & (dist < self.radius)
        away = -rel / np.maximum(dist, 1e-6)[..., None]
        closing = np.maximum(np.sum((w.nb_velocity - w.velocity[..., None, :]) * away, axis=-1), 0.0)
        size = np.where(close, self.gain * (1.0 - dist / self.radius) + self.damping * closing, 0.0)
        acc = np.sum(size[..., None] * away, axis=-2)
        norm = np.linalg.norm(acc, axis=-1, keepdims=True)
        acc = acc * np.minimum(1.0, self.max_accel / np.maximum(norm, 1e-12))
        return close.any(axis=-1), to_obs_frame(acc, w.heading, self.config.obs_frame)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        actions = self.policy.act_batch(obs)
        near, acc = self.repulsion(obs)
        self.last_near = near
        if not near.any():
            return actions
        out = np.array(actions, dtype=np.float64)
        out[near] = np.clip(out[near] + acc[near] / self.config.accel_max, -1.0, 1.0)
        return out

    def __repr__(self) -> str:
        return f"Shield({self.label!r}, radius={self.radius})"
