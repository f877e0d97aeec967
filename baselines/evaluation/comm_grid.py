"""The communication grid of an evaluation: delay names in seconds, packet loss, and the
consensus delay margin they may be given in.

Delay names (``--delays``): ``none``; ``default`` (the scenario's own link); a number of
seconds (a constant delay, labelled ``"2s"``); ``<x>margin``, the constant delay whose
*effective* value ``ceil(tau / T) T + T / 2`` is nearest x times the delay margin tau* of the
consensus gains the baseline uses in that scenario (labelled with that effective delay, e.g.
``"1.5margin=0.550s"``). A loss other than 0, or several losses, add ``"+loss<p>"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from uuv_env.config import EnvConfig
from uuv_env.env import make_config

from baselines.scripted.consensus import constant_delay_for

__all__ = ["CommSetting", "comm_settings", "consensus_margin"]


@dataclass(frozen=True)
class CommSetting:
    """A communication setting: its label, config overrides and nominal values."""

    name: str
    overrides: tuple[tuple[str, Any], ...]
    max_delay_s: float  # largest configured delay (s), before rounding to control periods
    loss: float



def consensus_margin(config: EnvConfig) -> float:
    """Delay margin tau* (s) of the tuned consensus gains on ``config``'s graph and pinning (the
    gains ``ConsensusPolicy.tuned`` picks for the config's information structure)."""
    from baselines.scripted.consensus import ConsensusPolicy

    return ConsensusPolicy.tuned(config, warn=False).margin


def comm_settings(scenario: str, delays: Sequence[str], losses: Sequence[float],
                  overrides: dict[str, Any] | None = None) -> list[CommSetting]:
    """The delay x loss grid of ``scenario`` (see the module docstring for the delay names)."""
    base = make_config(scenario, **(overrides or {}))
    out = []
    for d in delays:
        d = str(d)
        if d in ("none", "0", "0.0"):
            ov: dict[str, Any] = dict(delay="none")
        elif d == "default":
            dflt = make_config(scenario)
            ov = dict(delay=dflt.delay, delay_time=dflt.delay_time, delay_jitter=dflt.delay_jitter)
        elif d.endswith("margin"):
            target = float(d[:-6] or 1.0) * consensus_margin(base)  # an *effective* delay
            ov = dict(delay="constant", delay_time=constant_delay_for(target, base.control_period))
        else:
            ov = dict(delay="constant", delay_time=float(d.rstrip("s")))
        for loss in losses:
            cfg = base.with_overrides(**ov, packet_loss=float(loss))
            name = d if d not in ("0", "0.0") else "none"
            if d.endswith("margin"):  # say what it is in seconds: the effective delay
                from baselines.scripted.consensus import effective_delay

                name = f"{d}={effective_delay(cfg):.3f}s"
            elif name not in ("none", "default"):
                name = f"{float(d.rstrip('s')):g}s"
            name += f"+loss{float(loss):g}" if len(losses) > 1 or loss else ""
            out.append(CommSetting(name, tuple(sorted({**ov, "packet_loss": float(loss)}.items())),
                                   cfg.max_delay, float(loss)))
    return out
