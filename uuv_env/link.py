"""The channel's link layer: who sends when, how long a packet is on air, and which packets are lost.

:class:`uuv_env.channel.AcousticChannel` keeps the ring of sent states and, per link, the send
step of the message a receiver holds. With the defaults (``medium_access="broadcast"``, no
``modem``, ``loss_model="iid"``, no ``message_period``) the channel does what docs/model.md,
section 2 describes and this module is not used. Otherwise :class:`LinkLayer` decides, each
control step, which message every receiver newly holds (docs/model.md, section 8):

- ``broadcast``: every vehicle sends every ``message_period`` (a whole number of control
  periods, default one), the configured delay model plus the packet's time on air
  (``EnvConfig.packet_duration``) gives the delay, and nothing collides (an idealised channel);
- ``tdma``: vehicle j owns slot j of a frame of N slots, each ``packet duration + tdma_guard``
  rounded *up* to whole control periods (so every packet starts on a control step and carries
  the state of that step). Per step the newest packet of each sender complete at each receiver is
  found with :func:`uuv_env.medium_access.tdma_newest_packet`; a packet is decided once
  (``decided`` holds the newest index decided per link, apart from the held message), spoiled when
  :func:`uuv_env.medium_access.tdma_blocked` says it overlaps the receiver's own transmission
  (``half_duplex``) or a third vehicle's packet, and otherwise lost with the loss model's
  probability. A delivered packet becomes the held message with send step ``start / T``, so the
  observed age is ``now - start`` exactly. The configured ``delay`` model is not used;
- ``slotted_aloha``: slots as for TDMA; in every slot every vehicle transmits with probability
  ``aloha_p`` (one draw per vehicle and slot, the same for every receiver), and a packet gets
  through when no other audible vehicle transmitted in that slot
  (:func:`uuv_env.medium_access.slotted_aloha_success`) and the loss model spares it.

Loss models: ``iid`` (probability ``packet_loss`` per packet, independent of range),
``physical`` (:func:`uuv_env.acoustics.modem_packet_error_rate` of the modem at the link's
range) and ``logistic`` (:func:`uuv_env.acoustics.logistic_packet_error_rate` calibrated to the
physical curve with :func:`uuv_env.acoustics.calibrate_logistic`). Timing uses the distance
capped at ``acoustic_max_range`` (as the acoustic delay model does: the ring is finite); loss
uses the true distance.

Memory: a message is delivered at most ``packet duration + acoustic_max_range / c`` plus one
control period after it was sent, which sizes the ring (``EnvConfig.max_delay``); a held
message older than the ring (a TDMA frame is usually longer) is served from the channel's copy
of held messages, so the frame length costs no ring memory.

Every random draw is the counter-based hash of ``uuv_env/rng.py`` keyed on the environment's
link key, episode and step (or slot), with purpose ids of their own, so environments in a batch
draw independently of each other and of the batch size.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from functools import partial
from typing import Any
from collections.abc import Callable

import numpy as np

from . import acoustics, medium_access
from .rng import hash_uniform_pair

__all__ = ["MEDIUM_ACCESS", "LOSS_MODELS", "LinkLayer", "validate_link", "modem_params", "link_max_delay",
           "slot_length", "loss_probability_fn", "link_counter"]

#: Link layers of the channel: every period (today), TDMA, slotted ALOHA.
MEDIUM_ACCESS = ("broadcast", "tdma", "slotted_aloha")
#: Packet-loss models: i.i.d. ``packet_loss``, the modem's SNR chain, its calibrated logistic.
LOSS_MODELS = ("iid", "physical", "logistic")

_PURPOSE_LINK_LOSS = 4
_PURPOSE_ALOHA = 5
_EPS = 1e-9
#: Largest payload accepted (bits): 10^6 bits at the FSK preset's 80 bit/s are 3.5 h on air.
MAX_MESSAGE_BITS = 10**6


def link_counter(episode: np.ndarray, index: np.ndarray, purpose: int) -> np.ndarray:
    """Counter (B,) uint64 of the hash for (episode, step or slot index, purpose)."""
    return (episode.astype(np.uint64) << np.uint64(32)) \
        + np.asarray(index).astype(np.int64).clip(0).astype(np.uint64) * np.uint64(8) \
        + np.uint64(purpose)


def modem_params(cfg) -> acoustics.ModemParams | None:
    """The modem preset of ``cfg.modem`` with ``cfg.message_bits`` as its payload, or None."""
    if cfg.modem is None:
        return None
    m = acoustics.MODEM_PRESETS[cfg.modem]
    return m if cfg.message_bits is None else replace(m, payload_bits=int(cfg.message_bits))


def slot_length(cfg) -> float:
    """TDMA / ALOHA slot (s): ``packet duration + tdma_guard`` rounded up to control periods."""
    period = float(cfg.control_period)
    steps = max(1, int(math.ceil((cfg.packet_duration + cfg.tdma_guard) / period - _EPS)))
    return steps * period


def link_max_delay(cfg) -> float | None:
    """Largest age (s) at delivery under ``tdma`` / ``slotted_aloha`` (None for broadcast):
    the packet's time on air, the longest (capped) travel time and one control period."""
    if cfg.medium_access == "broadcast":
        return None
    return cfg.packet_duration + cfg.acoustic_max_range / cfg.sound_speed + float(cfg.control_period)


def validate_link(cfg, bad: Callable[[str, Any, str], ValueError]) -> None:
    """Check the link-layer fields of an ``EnvConfig`` (``bad`` builds its ValueError)."""
    def finite(name, value, lo, hi, lo_open=False):
        ok = isinstance(value, (int, float, np.integer, np.floating)) \
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(float(value))
        if not ok or not lo <= float(value) <= hi or (lo_open and float(value) == lo):
            raise bad(name, value, f"a finite number in {'(' if lo_open else '['}{lo}, {hi}]")

    if not isinstance(cfg.medium_access, str) or cfg.medium_access not in MEDIUM_ACCESS:
        raise bad("medium_access", cfg.medium_access, f"one of {MEDIUM_ACCESS}")
    if cfg.modem is not None and (not isinstance(cfg.modem, str)
                                  or cfg.modem not in acoustics.MODEM_PRESETS):
        raise bad("modem", cfg.modem, f"None or one of {sorted(acoustics.MODEM_PRESETS)}")
    if cfg.message_bits is not None and (
            not isinstance(cfg.message_bits, (int, np.integer)) or isinstance(cfg.message_bits, bool)
            or not 1 <= cfg.message_bits <= MAX_MESSAGE_BITS):
        raise bad("message_bits", cfg.message_bits, f"None or an integer in [1, {MAX_MESSAGE_BITS}]")
    if cfg.message_bits is not None and cfg.modem is None:
        raise bad("message_bits", cfg.message_bits, "None without a modem (set modem=...)")
    if not isinstance(cfg.loss_model, str) or cfg.loss_model not in LOSS_MODELS:
        raise bad("loss_model", cfg.loss_model, f"one of {LOSS_MODELS}")
    if cfg.loss_model != "iid" and cfg.modem is None:
        raise bad("loss_model", cfg.loss_model, f"'iid' without a modem (modem=None); one of "
                  f"{sorted(acoustics.MODEM_PRESETS)} is needed for the {cfg.loss_model} model")
    if cfg.loss_model != "iid" and isinstance(cfg.packet_loss, (int, float)) and cfg.packet_loss > 0:
        warnings.warn(f"EnvConfig.packet_loss={cfg.packet_loss!r} has no effect with "
                      f"loss_model={cfg.loss_model!r}: the losses come from the modem's "
                      f"{'SNR chain' if cfg.loss_model == 'physical' else 'calibrated logistic'}; "
                      "packet_loss is the probability of the 'iid' model only", UserWarning, stacklevel=4)
    if cfg.medium_access != "broadcast" and cfg.modem is None:
        raise bad("medium_access", cfg.medium_access, "'broadcast' without a modem (the slots "
                  f"need a packet duration: set modem to one of {sorted(acoustics.MODEM_PRESETS)})")
    if not isinstance(cfg.half_duplex, (bool, np.bool_)):
        raise bad("half_duplex", cfg.half_duplex, "True or False")
    finite("tdma_guard", cfg.tdma_guard, 0.0, 600.0)
    finite("aloha_p", cfg.aloha_p, 0.0, 1.0, lo_open=True)
    if cfg.message_period is not None:
        finite("message_period", cfg.message_period, 0.0, 3600.0, lo_open=True)
        ratio = float(cfg.message_period) / float(cfg.control_period)
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise bad("message_period", cfg.message_period,
                      f"a whole multiple of control_period={cfg.control_period} (ratio {ratio:.6g})")
        if cfg.medium_access != "broadcast":
            raise bad("message_period", cfg.message_period,
                      f"None with medium_access={cfg.medium_access!r} (the slots set the period)")


def active(cfg) -> bool:
    """Whether ``cfg`` needs the link layer (anything but today's ideal broadcast)."""
    return cfg.medium_access != "broadcast" or cfg.modem is not None or cfg.loss_model != "iid" \
        or cfg.message_period is not None


def loss_probability_fn(cfg) -> Callable[[np.ndarray], np.ndarray]:
    """Packet-loss probability as a function of the link distance (m) for ``cfg.loss_model``."""
    if cfg.loss_model == "iid":
        return partial(_constant_loss, float(cfg.packet_loss))
    modem = modem_params(cfg)
    if cfg.loss_model == "physical":
        return partial(_physical_loss, modem)
    grid = np.linspace(1.0, 50000.0, 50000)
    r50, width = acoustics.calibrate_logistic(grid, acoustics.modem_packet_error_rate(grid, modem))
    return partial(_logistic_loss, r50, width)


# Module-level curves bound with functools.partial (not lambdas), so that a LinkLayer, and with
# it every environment, can be pickled (subprocess vector envs, multiprocessing, Ray workers).
def _constant_loss(p: float, dist: np.ndarray) -> np.ndarray:
    return np.full(np.shape(dist), p)


def _physical_loss(modem: acoustics.ModemParams, dist: np.ndarray) -> np.ndarray:
    return acoustics.modem_packet_error_rate(dist, modem)


def _logistic_loss(r50: float, width: float, dist: np.ndarray) -> np.ndarray:
    return acoustics.logistic_packet_error_rate(dist, r50, width)


class LinkLayer:
    """Per-link delivery decisions of B environments x N vehicles (module docstring).

    Args:
        config: the :class:`uuv_env.config.EnvConfig`.
        num_envs: B.
    """

    def __init__(self, config, num_envs: int) -> None:
        self.config = cfg = config
        self.num_envs, self.n = int(num_envs), config.num_vehicles
        self.period = float(cfg.control_period)
        self.mode = cfg.medium_access
        self.duration = cfg.packet_duration
        self.loss = loss_probability_fn(cfg)
        self.slot = slot_length(cfg)
        self.slot_steps = int(round(self.slot / self.period))
        self.slot_of = np.arange(self.n)
        self.frame = medium_access.tdma_frame_length(self.n, self.slot)
        self.message_steps = 1 if cfg.message_period is None else \
            int(round(cfg.message_period / self.period))
        #: newest packet (TDMA index k / ALOHA slot m) decided on each link, -1 = none yet
        self.decided = np.full((self.num_envs, self.n, self.n), -1, np.int64)

    def reset(self, b: int) -> None:
        """Environment ``b`` starts: no packet decided yet."""
        self.decided[b] = -1

    def _lost(self, key, episode, step, dist) -> np.ndarray:
        """Loss decisions (B, N, N) of packets decided at ``step`` (one draw per link)."""
        u, _ = hash_uniform_pair(key, link_counter(episode, step, _PURPOSE_LINK_LOSS), (self.n, self.n))
        return acoustics.packet_lost(u, self.loss(dist))

    def deliver(self, held: np.ndarray, link: np.ndarray, step: np.ndarray, key: np.ndarray,
                episode: np.ndarray, dist: np.ndarray, u_delay: np.ndarray | None = None,
                u_loss: np.ndarray | None = None) -> np.ndarray:
        """New held send steps (B, N, N) after this ``step``; ``link`` (B, N, N) adjacency.

        ``u_delay``, ``u_loss``: the broadcast path's draws (``comms.draw_link_randomness``)."""
        if self.mode == "broadcast":
            return self._broadcast(held, link, step, dist, u_delay, u_loss)
        cfg = self.config
        t = step * self.period
        timing = np.minimum(dist, cfg.acoustic_max_range)
        if self.mode == "tdma":
            k, start, _ = medium_access.tdma_newest_packet(
                t, self.slot_of, timing, self.slot, self.duration, self.n, cfg.sound_speed)
        else:
            flight = self.duration + timing / cfg.sound_speed
            k = np.floor((t[:, None, None] - flight) / self.slot + _EPS).astype(np.int64)
            start = k * self.slot
        new = k > self.decided
        new[:, np.arange(self.n), np.arange(self.n)] = False
        if not new.any():
            return held
        self.decided = np.where(new, k, self.decided)
        if self.mode == "tdma":
            ok = ~medium_access.tdma_blocked(start, timing, self.slot_of, self.slot, self.duration,
                                             self.n, cfg.sound_speed, half_duplex=cfg.half_duplex)
        else:
            ok = self._aloha_success(k, new, link, key, episode)
        delivered = new & (link > 0) & ok & ~self._lost(key, episode, step, dist)
        sent = np.rint(start / self.period).astype(np.int64)
        return np.where(delivered & (sent > held), sent, held).astype(np.int32)

    def aloha_transmit(self, key: np.ndarray, episode: np.ndarray, slot: np.ndarray) -> np.ndarray:
        """Who transmits (B, N) in ALOHA slot ``slot`` (B,): one draw per vehicle and slot."""
        u, _ = hash_uniform_pair(key, link_counter(episode, slot, _PURPOSE_ALOHA), (self.n,))
        return medium_access.slotted_aloha_transmit(u, self.config.aloha_p)

    def _aloha_success(self, m, new, link, key, episode) -> np.ndarray:
        """Collision-free packets of the slots ``m`` (B, N, N) being decided (``new``)."""
        top = np.where(new, m, -1).max(axis=(1, 2))  # (B,) newest slot being decided
        ok = np.zeros(m.shape, bool)
        for back in np.unique((top[:, None, None] - m)[new]):
            slot = top - back
            tx = self.aloha_transmit(key, episode, slot)
            got = medium_access.slotted_aloha_success(tx, self.config.half_duplex, audible=link > 0)
            ok |= new & (m == slot[:, None, None]) & got
        return ok

    def _broadcast(self, held, link, step, dist, u_delay, u_loss) -> np.ndarray:
        """Broadcast every ``message_period`` with the configured delay plus the time on air."""
        cfg = self.config
        model, tau = cfg.delay_model, cfg.delay_seconds
        if model == "none":
            seconds = np.zeros(dist.shape)
        elif model == "constant":
            seconds = np.full(dist.shape, tau)
        elif model == "uniform":
            seconds = u_delay * tau
        else:
            seconds = np.minimum(dist, cfg.acoustic_max_range) / cfg.sound_speed + tau
            if cfg.delay_jitter > 0.0:
                seconds = seconds + u_delay * cfg.delay_jitter
        depth = cfg.delay_steps_max + 1
        d = np.minimum(np.ceil((seconds + self.duration) / self.period - _EPS).astype(np.int64), depth - 1)
        candidate = step[:, None, None] - d
        delivered = (link > 0) & (candidate % self.message_steps == 0) & (candidate >= 0)
        if u_loss is not None:  # None: no loss configured, so no draws were made
            delivered &= ~acoustics.packet_lost(u_loss, self.loss(dist))
        return np.where(delivered & (candidate > held), candidate, held).astype(np.int32)
