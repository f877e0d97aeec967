"""Shared helpers for the benchmarks: machine info, timing, JSON output."""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def machine_info() -> dict[str, Any]:
    """CPU, core count, Python and library versions, BLAS-related environment."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info = {
        "cpu": cpu, "cores": os.cpu_count(), "machine": platform.machine(),
        "python": platform.python_version(), "numpy": np.__version__,
        "platform": platform.platform(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    # installed versions, read from the package metadata (no import: vmas would pull in torch);
    # the peers of the speed comparisons included, None where not installed
    for key, dist in (("scipy", "scipy"), ("gymnasium", "gymnasium"), ("pettingzoo", "pettingzoo"),
                      ("stable_baselines3", "stable-baselines3"), ("torch", "torch"),
                      ("numba", "numba"), ("vmas", "vmas"), ("mpe2", "mpe2")):
        try:
            info[key] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            info[key] = None
    return info


def timed_rate(fn: Callable[[], None], work: float, min_time: float) -> float:
    """Work units per second of ``fn`` (``work`` units per call) over at least ``min_time`` s."""
    calls, t0 = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return calls * work / dt


def cycling(step: Callable[[Any], Any], actions) -> Callable[[], None]:
    """A zero-argument call that steps with ``actions[0], actions[1], ...`` round and round."""
    k = [0]

    def one() -> None:
        step(actions[k[0] % len(actions)])
        k[0] += 1
    return one


def random_plant_state(b: int, n: int = 9, seed: int = 0):
    """A state (6, b, n) and inputs (2, b, n) of the default hull for the bare RK4 loop:
    positions N(0, 10 m), headings U(-3, 3), surge U(0, 2), sway and yaw rate N(0, 0.1),
    thrust U(0, 140 N), torque U(-25, 25 N m)."""
    rng = np.random.default_rng(seed)
    state = np.stack([rng.normal(0, 10, (b, n)), rng.normal(0, 10, (b, n)),
                      rng.uniform(-3, 3, (b, n)), rng.uniform(0, 2, (b, n)),
                      rng.normal(0, 0.1, (b, n)), rng.normal(0, 0.1, (b, n))])
    tau = np.stack([rng.uniform(0, 140, (b, n)), rng.uniform(-25, 25, (b, n))])
    return state, tau


def best_rate(fn: Callable[[], None], work: float, min_time: float = 0.5, repeats: int = 3) -> float:
    """Best-of-``repeats`` rate (work units per second) of ``fn``, each run >= ``min_time`` s."""
    fn()  # warm-up
    best = 0.0
    for _ in range(repeats):
        best = max(best, timed_rate(fn, work, min_time))
    return best


def write_json(name: str, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (with machine info) to ``benchmarks/results/<name>.json``."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    payload = {"machine": machine_info(), **payload}
    path.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    return path
