"""Trajectory digests: a SHA-256 over everything a rollout exposes.

``rollout_digest`` runs one seeded episode prefix through the PettingZoo adapter with a
scripted action sequence drawn from its own generator (so the actions do not depend on the
environment) and hashes the observations, rewards, terminations, truncations, the numeric
infos and the physical state at every step. ``python -m tests.digests`` rewrites
``tests/data/v0_digests.json``; that file pins the v0 scenarios, which must never change.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

DIGEST_FILE = Path(__file__).parent / "data" / "v0_digests.json"
V1_DIGEST_FILE = Path(__file__).parent / "data" / "v1_digests.json"

#: (scenario, overrides) pairs pinned by the digest file.
V0_CASES: dict[str, tuple[str, dict]] = {
    "keep-v0/default": ("keep-v0", {}),
    "keep-v0/acoustic-loss": ("keep-v0", dict(delay="acoustic", delay_time=0.2, delay_jitter=0.1,
                                              packet_loss=0.2, topology="ring")),
    "keep-v0/current-accel": ("keep-v0", dict(current=(0.1, 0.2), current_amplitude=0.05,
                                              action_mode="accel", accel_max=0.1, obs_frame="world")),
    "reform-v0/default": ("reform-v0", {}),
    "reform-v0/range-pinned": ("reform-v0", dict(topology="range", comm_range=40.0, pinned=(0, 3, 8),
                                                 delay="constant", delay_time=0.5)),
    "obstacle-v0/default": ("obstacle-v0", {}),
    "obstacle-v0/late": ("obstacle-v0", dict(packet_loss=0.1)),
}


#: The v1 scenarios as released, with their info keys (pins refactorings of the core).
V1_CASES: dict[str, tuple[str, dict]] = {
    "keep-v1/default": ("keep-v1", {}),
    "keep-v1/current-loss": ("keep-v1", dict(current=(0.1, 0.3), current_amplitude=0.1,
                                             packet_loss=0.3, obs_frame="world")),
    "reform-v1/default": ("reform-v1", {}),
    "obstacle-v1/default": ("obstacle-v1", {}),
    "obstacle-v1/accel": ("obstacle-v1", dict(action_mode="accel", accel_max=0.1, topology="range",
                                              comm_range=60.0, delay="acoustic")),
    "obstacle-real-v1/default": ("obstacle-real-v1", {}),
}


def _feed(h, value) -> None:
    if isinstance(value, dict):
        for k in sorted(value):
            h.update(str(k).encode())
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        for v in value:
            _feed(h, v)
    elif isinstance(value, np.ndarray):
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, bool):
        h.update(b"T" if value else b"F")
    elif isinstance(value, (int, float, np.integer, np.floating)):
        f = float(value)
        h.update(b"nan" if math.isnan(f) else np.float64(f).tobytes())
    elif isinstance(value, str):
        h.update(value.encode())


def rollout_digest(scenario: str, overrides: dict, steps: int = 200, seed: int = 7,
                   start_step: int = 0, keys: tuple[str, ...] | None = None) -> str:
    """Hex digest of ``steps`` steps from ``start_step`` of a seeded episode (see module doc).

    ``keys``: hash only these info keys (default: every key whose value is a number or bool).
    """
    from uuv_env import make_env

    env = make_env(scenario, **overrides)
    rng = np.random.default_rng(seed + 1000)
    obs, infos = env.reset(seed=seed)
    h = hashlib.sha256()
    total = start_step + steps
    for k in range(total):
        if not env.agents:
            break
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * 0.3 for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        if k < start_step:
            continue
        _feed(h, obs)
        _feed(h, rew)
        _feed(h, term)
        _feed(h, trunc)
        for a in sorted(infos):
            info = infos[a]
            sel = keys if keys is not None else sorted(
                q for q, v in info.items() if isinstance(v, (int, float, bool)))
            if not info.get("formed", False):  # the reform figures are a sentinel until formed
                sel = [q for q in sel if q not in _UNTIL_FORMED]
            _feed(h, {q: info[q] for q in sel if q in info})
        _feed(h, env.core.state.phys)
    return h.hexdigest()


#: Info keys of v0 (those that existed before the v1 work): later additions are not hashed.
V0_INFO_KEYS = ("collisions", "formation_error", "formation_error_mean", "formed", "group",
                "min_separation", "min_separation_episode", "path_length", "path_length_rel",
                "path_length_total", "reform_path_length", "reform_path_length_rel", "reform_time",
                "slot_error", "time")


#: Info keys whose value is only meaningful once the formation has formed (NaN or any other
#: sentinel before that is not hashed).
_UNTIL_FORMED = ("reform_time", "reform_path_length", "reform_path_length_rel")


def compute_all() -> dict[str, str]:
    out = {}
    for name, (sc, ov) in V0_CASES.items():
        start = 1050 if name == "obstacle-v0/late" else 0
        out[name] = rollout_digest(sc, ov, steps=200, start_step=start, keys=V0_INFO_KEYS)
    return out


V1_INFO_KEYS = V0_INFO_KEYS + ("reassigned", "reform_trigger_time")


def compute_v1() -> dict[str, str]:
    return {name: rollout_digest(sc, ov, steps=200, keys=V1_INFO_KEYS)
            for name, (sc, ov) in V1_CASES.items()}


if __name__ == "__main__":
    import sys

    if "--v1" in sys.argv:  # only when the v1 scenarios change on purpose
        V1_DIGEST_FILE.write_text(json.dumps(compute_v1(), indent=2) + "\n")
        print(V1_DIGEST_FILE.read_text())
    else:
        DIGEST_FILE.parent.mkdir(parents=True, exist_ok=True)
        DIGEST_FILE.write_text(json.dumps(compute_all(), indent=2) + "\n")
        print(DIGEST_FILE.read_text())
