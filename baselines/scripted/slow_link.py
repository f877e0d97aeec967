"""The scripted baseline on a link far slower than any consensus delay margin.

Under TDMA on the low-rate modem (``obstacle-real-v1``: a 34.2 s frame) a neighbour's message is
up to a frame old when used. The consensus law of ``baselines/scripted/consensus.py`` is stable only for
delays below its margin ``tau*`` (about 1 s for the tuned gains), so coupling followers to
each other through such messages cannot work. What still works is what the messages carry
exactly whatever their age, in straight motion: a pinned leader's slot error at its send time,
plus the relative position measured by acoustic ranging and the formation design, gives a
follower its own slot error now (``baselines/scripted/information.py``: first order in the age, exact
while slots move at constant velocity). :class:`SlowLinkConsensus` therefore

- drops the follower-follower coupling (``coupling = 0``): **leaders-only pinning**: every
  vehicle tracks its own (estimated) slot error with the pinning term ``-beta (e_i + gamma
  e_i')`` and the damping ``-gamma e_i'``, the undelayed (``"current"``) form;
- uses a leader's message only if it was sent after the vehicle last saw the formation design
  change (a reform event moves every slot; an older message's error refers to the old slots).
  Until a fresh leader message arrives a follower has no estimate of its error and holds its
  slot velocity: **dead reckoning** between updates (its own error rate is measured);
- saturates the tracked error in an ellipse, ``approach_error_along`` (3 m) along the slot's
  track and ``approach_error`` (2.5 m) across it, so a vehicle closes on its slot at no more than
  0.67 m/s along the track and 0.56 m/s across it, relative to the formation;
- passes obstacles on the side of its slot (``ObstacleAvoidance(side="slot")``), so a vehicle
  still re-ordering when the sonar first shows an obstacle does not sail round its far side;
- keeps the separation field, fed only with messages at most ``separation_age`` seconds old (an
  old position predicted with the velocity of its send time puts phantom vehicles in the way).

Delay against margin: the tuned gains' consensus margin is 0.34 s (leaders pinned), the TDMA
frame 34.2 s, and the env's effective delay (``baselines.scripted.consensus.effective_delay``: the age
at delivery, 4.8 s, plus half a period) 4.85 s, so no gain makes the coupled law stable. The
pinning law has no delayed term in its loop: the own state is current, and the estimate of the
own error from a leader's message is exact in straight motion whatever the age.

Why these options, and how each version of the baseline fared on obstacle-real-v1 (``python -m
baselines.experiments.evaluate_link``; ``tests/test_realism_baseline.py`` runs seeds 0-5):
``docs/experiments.md``, "The slow-link baseline on obstacle-real-v1".
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from baselines.scripted.consensus import ConsensusPolicy
from baselines.scripted.information import fill_relative
from baselines.scripted.base import decode_world

__all__ = ["SlowLinkConsensus", "schedule_interval", "APPROACH_ERROR", "APPROACH_ERROR_ALONG", "FAR_AWAY"]

#: Saturation (m) of the tracked slot error: 2.5 m gives a closing speed of 0.56 m/s with the
#: tuned gains (gamma 1.5, pinning 0.5); the sweep that chose it: docs/experiments.md.
APPROACH_ERROR = 2.5

#: Saturation (m) of the tracked slot error along the slot's track (``APPROACH_ERROR`` applies
#: across it): 3.0 m closes along the track at 0.67 m/s; the sweep: docs/experiments.md.
APPROACH_ERROR_ALONG = 3.0

#: m: where a neighbour whose message is too old is put for the separation field
FAR_AWAY = 1e4


def schedule_interval(config) -> float:
    """Seconds between two messages of one sender under the configured link: the TDMA frame,
    the mean ALOHA interval ``slot / p`` or the broadcast ``message_period``."""
    from uuv_env.link import slot_length

    if config.medium_access == "tdma":
        return config.num_vehicles * slot_length(config)
    if config.medium_access == "slotted_aloha":
        return slot_length(config) / config.aloha_p
    return float(config.message_period or config.control_period)


class SlowLinkConsensus(ConsensusPolicy):
    """Leaders-only pinning with dead reckoning (module docstring); arguments as
    :class:`baselines.scripted.consensus.ConsensusPolicy` (``coupling`` is forced to 0), plus:

    Args:
        separation_age: messages older than this (s) do not feed the separation field; None
            = every message does (its position carried to now with its velocity).
        approach_error: saturation (m) of the tracked slot error across the slot's track in
            the pinning and damping terms, so that the steady approach speed towards the slot
            is at most ``approach_speed`` (see :meth:`approach_speed`); None = no saturation.
        approach_error_along: the saturation (m) along the slot's track (an ellipse with
            ``approach_error`` across); None = a round saturation at ``approach_error``.
    """

    def __init__(self, config, separation_age: float | None = 4.0,
                 approach_error: float | None = APPROACH_ERROR,
                 approach_error_along: float | None = APPROACH_ERROR_ALONG, **kwargs) -> None:
        kwargs.update(coupling=0.0, variant="current", warn=False)
        super().__init__(config, **kwargs)
        if approach_error is not None and not approach_error > 0:
            raise ValueError(f"approach_error={approach_error!r}: expected None or a positive "
                             "slot error (m)")
        if approach_error_along is not None and not approach_error_along > 0:
            raise ValueError(f"approach_error_along={approach_error_along!r}: expected None or a "
                             "positive slot error (m)")
        self.separation_age = separation_age
        self.approach_error = approach_error
        self.approach_error_along = approach_error if approach_error_along is None else approach_error_along
        self._offset: np.ndarray | None = None  # last design seen (B, N, N-1, 2)
        self._since: np.ndarray | None = None  # (B, N) s since the design last changed

    @property
    def approach_speed(self) -> float:
        """Steady closing speed (m/s) on the slot across its track under the saturated pinning
        law: with ``e' = -beta e_sat / (gamma (1 + beta))`` at the saturation (inf without one)."""
        return self._closing(self.approach_error)

    @property
    def approach_speed_along(self) -> float:
        """Steady closing speed (m/s) on the slot along its track (as :attr:`approach_speed`)."""
        return self._closing(self.approach_error_along)

    def _closing(self, saturation: float | None) -> float:
        if saturation is None:
            return float("inf")
        b, g = self.pinning_gain, self.gamma
        return b * saturation / (g * (1.0 + b))

    def reset(self, seed=None, mask: np.ndarray | None = None) -> None:
        super().reset(seed, mask)
        if self._since is None or mask is None:
            self._offset = self._since = None
        else:
            self._since[np.asarray(mask, bool)] = np.inf
            self._offset[np.asarray(mask, bool)] = np.nan

    def feedback(self, w, eh: np.ndarray, ehd: np.ndarray) -> np.ndarray:
        """The pinning law on the error saturated in the ellipse of semi-axes
        ``approach_error_along`` (along the slot's track) and ``approach_error`` (across it),
        its direction kept."""
        if self.approach_error is not None:
            sv = w.slot_velocity
            speed = np.sqrt(np.sum(sv * sv, axis=-1, keepdims=True))
            t_hat = np.where(speed > 1e-6, sv / np.maximum(speed, 1e-6), w.heading)
            along = np.sum(eh * t_hat, axis=-1, keepdims=True)
            across = eh - along * t_hat
            size = np.sqrt((along / self.approach_error_along) ** 2
                           + np.sum(across * across, axis=-1, keepdims=True) / self.approach_error ** 2)
            eh = eh * np.minimum(1.0, 1.0 / np.maximum(size, 1e-12))
        return super().feedback(w, eh, ehd)

    def _fresh_leaders(self, w) -> np.ndarray:
        """``nb_pinned`` (B, N, k) with the leader messages sent before the design last changed
        masked out (a new assignment makes the old slot errors meaningless)."""
        off = w.nb_slot_offset
        if off is None:
            return w.nb_pinned
        if self._since is None or self._since.shape != off.shape[:2]:
            self._offset, self._since = off.copy(), np.full(off.shape[:2], np.inf)
        # A new design changes pair distances; a rotating formation only turns the vectors
        # (by ~omega T |delta| per step), which must not discard the leaders' messages.
        changed = np.any(np.abs(np.hypot(off[..., 0], off[..., 1])
                                - np.hypot(self._offset[..., 0], self._offset[..., 1])) > 1e-3, axis=-1)
        self._since = np.where(changed, 0.0, self._since + self.period)
        self._since = np.where(np.isnan(self._offset).all(axis=(-1, -2)), np.inf, self._since)
        self._offset = off.copy()
        fresh = w.nb_age <= self._since[..., None] + 1e-6
        return np.where(fresh, w.nb_pinned, 0.0)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        w = decode_world(obs, self.layout, self.config.obs_frame,
                         ground=self.config.current_model == "relative")
        w = replace(w, nb_pinned=self._fresh_leaders(w))
        if self.relative:
            w = fill_relative(w)
        w = replace(w, pinned=np.ones_like(w.pinned))  # every vehicle tracks its own estimate
        if self.separation_age is not None:  # an old position is no guide to where j is now
            stale = (w.nb_age > self.separation_age)[..., None]
            w = replace(w, nb_position=np.where(stale, FAR_AWAY, w.nb_position),
                        nb_velocity=np.where(stale, w.velocity[..., None, :], w.nb_velocity))
        return self.to_action(w, self.desired_acceleration(w))
