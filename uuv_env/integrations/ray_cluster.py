"""Connecting the RLlib command to a Ray cluster, and its default batch: nothing here imports
Ray, so it is tested without the ``rllib`` extra."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["AUTH_HINT", "ENV_OPTIONS", "connect", "episode_steps"]

ENV_OPTIONS: dict[str, Any] = {"num_envs": None, "scale_observations": False}
"""Options of the RLlib env that are not EnvConfig fields (``uuv_env.integrations.rllib``)."""

#: What to do when a Ray head refuses the driver (Ray 2.60's ``ray start --head`` turns token
#: authentication on by default).
AUTH_HINT = ("the Ray cluster at {address} refused the connection ({error}). `ray start --head` "
             "enables token authentication by default since Ray 2.60: run the driver with "
             "RAY_AUTH_MODE=token (the token is in ~/.ray/auth_token on the head; on a cluster it "
             "must reach every node), e.g. RAY_AUTH_MODE=token python -m uuv_env.integrations.rllib "
             "--address {address} ...")


def connect(ray, address: str | None) -> None:
    """``ray.init`` on ``address`` (None: a local instance); a refused connection to a cluster
    raises ``SystemExit`` with :data:`AUTH_HINT` instead of Ray's traceback."""
    try:
        ray.init(address=address, include_dashboard=False)
    except Exception as e:  # ConnectionError, or Ray's own AuthenticationError
        refused = isinstance(e, ConnectionError) or "auth" in type(e).__name__.lower()
        if address is None or not refused:
            raise
        raise SystemExit(AUTH_HINT.format(address=address, error=f"{type(e).__name__}: {e}")) from None


def episode_steps(scenario: str, fields: dict[str, Any]) -> int:
    """Env steps (decisions) of one episode of ``scenario`` with ``fields`` (EnvConfig fields and
    :data:`ENV_OPTIONS`)."""
    from uuv_env.env import make_config

    cfg = make_config(scenario, **{k: v for k, v in fields.items() if k not in ENV_OPTIONS})
    if not cfg.decision_period:
        return int(cfg.max_cycles)
    per = max(1, int(round(cfg.decision_period / cfg.control_period)))
    return int(math.ceil(cfg.max_cycles / per))


