"""Cost bounds of a step and of a batch, and the check of a reset seed.

:data:`MAX_STEP_SUBSTEPS` bounds the RK4 substeps one env step may cost, ``decision_steps x
substeps`` (a decision holds the action for ``decision_period / control_period`` control
periods of ``control_period / dt`` substeps each): the same budget as
``uuv_env.config.MAX_SUBSTEPS``, one step at most about 1000x the default step.
:data:`MAX_BATCH_BYTES` bounds the memory of a batch of environments, estimated by
:func:`batch_bytes`; ``uuv_env.core.Core`` refuses a larger ``num_envs`` before allocating
anything. Each check takes microseconds and names the fields involved (``docs/design.md``,
section "Bad input").
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MAX_STEP_SUBSTEPS", "MAX_BATCH_BYTES", "batch_bytes", "check_step_cost", "check_num_envs",
           "check_seed"]

MAX_STEP_SUBSTEPS = 1000
MAX_BATCH_BYTES = 8 * 2**30


def batch_bytes(config: Any, num_envs: int) -> float:
    """Upper estimate of the peak memory (bytes) of ``num_envs`` environments of ``config`` in
    ``uuv_env.core.Core``: per environment twice the delay ring and its held copy
    (``delay_ring_bytes()``), 600 bytes per vehicle pair (link, observation and plan-view
    arrays, with the step's temporaries) and 8000 bytes per vehicle, plus 1 MiB for the batch.
    Traced peaks of a reset and three steps per environment at B = 8 (estimate in brackets):
    keep-v0 41 KiB (267), obstacle-real-v2 194 KiB (307), keep-large-v1 (N = 100) 1.4 MiB
    (7.7), keep-v2 at N = 60 1.9 MiB (3.1)."""
    n = int(config.num_vehicles)
    per_env = 2.0 * config.delay_ring_bytes() + 600.0 * n * n + 8000.0 * n
    return float(num_envs) * per_env + 2.0**20


def check_step_cost(config: Any) -> None:
    """Refuse a config whose env step would cost more than :data:`MAX_STEP_SUBSTEPS` substeps."""
    cost = config.decision_steps * config.substeps
    if cost > MAX_STEP_SUBSTEPS:
        raise ValueError(
            f"EnvConfig.decision_period={config.decision_period!r}, control_period={config.control_period!r}, "
            f"dt={config.dt!r}: one step would be {config.decision_steps} control periods x "
            f"{config.substeps} RK4 substeps = {cost} substeps; expected at most MAX_STEP_SUBSTEPS = "
            f"{MAX_STEP_SUBSTEPS} (decision_period <= "
            f"{MAX_STEP_SUBSTEPS // config.substeps * config.control_period:.6g} s here)")


def check_num_envs(config: Any, num_envs: Any) -> None:
    """Refuse a batch size that is not a positive integer or whose estimated memory
    (:func:`batch_bytes`) exceeds :data:`MAX_BATCH_BYTES`."""
    if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, (bool, np.bool_)) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r}: expected an integer >= 1")
    need = batch_bytes(config, int(num_envs))
    if need > MAX_BATCH_BYTES:
        most = int((MAX_BATCH_BYTES - 2**20) // (batch_bytes(config, 1) - 2**20))
        raise ValueError(f"num_envs={num_envs!r}: {num_envs} environments x {config.num_vehicles} vehicles "
                         f"would need about {need / 2**30:.3g} GiB (EnvConfig.batch_bytes); expected at most "
                         f"MAX_BATCH_BYTES = {MAX_BATCH_BYTES // 2**30} GiB, i.e. num_envs <= {most} "
                         "for this config")


def check_seed(seed: Any, name: str = "seed") -> None:
    """Refuse a reset seed that is neither None nor a non-negative integer, naming it."""
    if seed is None:
        return
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, (bool, np.bool_)):
        raise TypeError(f"{name}={seed!r}: expected None or a non-negative integer")
    if seed < 0:
        raise ValueError(f"{name}={seed!r}: expected None or a non-negative integer "
                         "(numpy's SeedSequence takes no negative seeds)")
