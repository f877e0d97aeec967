"""The speed goals, measured in one run: every ratio against a reference timed in the same run.

For each scenario (default: the default ``make_env()`` scenario, with no backend named, so the
default ``"auto"`` backend), interleaved over ``--rounds`` rounds (medians of the rounds):

- ``pettingzoo_over_mpe2``: steps/s of the PettingZoo env (``make_env(scenario)``, episodes reset
  when they end) over MPE2 ``simple_spread_v4`` with N = 9 continuous agents (needs ``mpe2``);
- ``core_over_vmas_B<b>``: env-steps/s of the batched core over VMAS ``simple_spread`` (9 agents,
  CPU, one torch thread; needs ``torch`` and ``vmas``);
- ``bare_rk4_over_core_B<b>``: env-steps/s of a bare numpy RK4 loop of the scenario's hull
  (``uuv_env.dynamics.rk4_reference`` on B x 9 vehicles, nothing else) over the full core step:
  how many times faster the bare physics is than the whole step;
- ``limit_fraction_B<b>``: the core's vehicle-steps/s over a machine-limit estimate, a roofline
  of this machine measured in the same round: float64 matmul GFLOP/s (1024 x 1024 ``@``) and
  memcpy GB/s (``np.copyto`` of 64 MiB, counting the bytes read plus written), with
  ``--flops`` flop-equivalents and ``--bytes`` bytes per vehicle-step; the limit is
  ``1 / max(flops / FLOP/s, bytes / (B/s))`` vehicle-steps/s;
- ``cold_start_s``: wall seconds of ``python -c "import uuv_env; make_env().reset()"`` in a new
  process with a warm cache (one unmeasured run first; median of ``--cold`` runs), and of
  ``python -c pass`` for reference.

Peers that are not installed are skipped (reported as ``null``). Writes
``benchmarks/results/goals.json`` (with machine info; ``--out`` renames it, ``--quick`` writes
nothing). Example, from the repository root with the peers installed::

    NUMBA_CACHE_DIR=.numba_cache PYTHONPATH=. python -m benchmarks.goals --scenarios default,keep-v0
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from backend_ratio import stepper
from common import random_plant_state, timed_rate, write_json

from uuv_env import make_env
from uuv_env.dynamics import rk4_reference
from uuv_env.env import DEFAULT_SCENARIO, make_config

#: the goals (ratios: at least, but ``bare_rk4_over_core``: at most; cold start: seconds)
GOALS = {"pettingzoo_over_mpe2": 8.0, "core_over_vmas": 3.0, "bare_rk4_over_core": 2.5,
         "limit_fraction": 0.15, "cold_start_s": 1.0}


def _installed(*names: str) -> bool:
    """Whether every module in ``names`` can be imported."""
    return all(importlib.util.find_spec(n) is not None for n in names)


def pettingzoo_stepper(scenario: str | None) -> Callable[[], None]:
    """One step of ``make_env(scenario)`` (``make_env()`` for ``None``), reset when it ends."""
    env = make_env() if scenario is None else make_env(scenario)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents} for _ in range(64)]
    k = [0]

    def one() -> None:
        env.step(acts[k[0] % len(acts)])
        k[0] += 1
        if not env.agents:
            env.reset()
    one()
    return one


def bare_stepper(scenario: str, b: int) -> Callable[[], None]:
    """One bare numpy RK4 control step of ``scenario``'s hull on B x 9 vehicles."""
    cfg = make_config(scenario)
    state, tau = random_plant_state(b, cfg.num_vehicles)
    box = [state]

    def one() -> None:
        box[0] = rk4_reference(box[0], tau, cfg.dt, cfg.substeps, cfg.params)
    return one


def matmul_flops(n: int = 1024, min_time: float = 0.3) -> float:
    """float64 matmul flop/s of this machine (``2 n^3`` per ``n x n`` product)."""
    a = np.random.default_rng(0).standard_normal((n, n))
    out = np.empty_like(a)
    np.matmul(a, a, out=out)
    return timed_rate(lambda: np.matmul(a, a, out=out), 2.0 * n ** 3, min_time)


def memcpy_bytes(nbytes: int = 64 << 20, min_time: float = 0.3) -> float:
    """memcpy bytes/s of this machine (bytes read plus written by ``np.copyto``)."""
    src = np.ones(nbytes // 8)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    return timed_rate(lambda: np.copyto(dst, src), 2.0 * nbytes, min_time)


def cold_start(runs: int) -> dict[str, Any]:
    """Wall seconds of a new process importing uuv_env and resetting ``make_env()`` (warm cache)."""
    code = {"import_make_env_reset": "import uuv_env; uuv_env.make_env().reset()", "python_pass": "pass"}
    out: dict[str, Any] = {}
    for name, src in code.items():
        subprocess.run([sys.executable, "-c", src], check=True, env=os.environ.copy())  # warm-up
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", src], check=True, env=os.environ.copy())
            times.append(time.perf_counter() - t0)
        out[name] = {"median_s": statistics.median(times), "runs_s": times}
    return out


def measure(scenario: str | None, sizes: tuple[int, ...], rounds: int, min_time: float,
            flops: float, nbytes: float) -> dict[str, Any]:
    """The interleaved same-run ratios of one scenario (``None``: ``make_env()``'s default)."""
    name = scenario or DEFAULT_SCENARIO
    n = make_config(name).num_vehicles
    pairs: dict[str, tuple[Callable[[], None], Callable[[], None], float, float]] = {}
    if _installed("mpe2"):
        from peers import _mpe_pettingzoo

        pairs["pettingzoo_over_mpe2"] = (pettingzoo_stepper(scenario), _mpe_pettingzoo(), 1.0, 1.0)
    vmas = _installed("torch", "vmas")
    if vmas:
        import torch
        from peers import _vmas

        torch.set_num_threads(1)
    cores = {b: stepper(name, b, None)[0] for b in sizes}
    for b in sizes:
        if vmas:
            pairs[f"core_over_vmas_B{b}"] = (cores[b], _vmas(b), b, b)
        pairs[f"bare_rk4_over_core_B{b}"] = (bare_stepper(name, b), cores[b], b, b)
    samples: dict[str, list[float]] = {k: [] for k in pairs}
    limits: dict[str, list[float]] = {f"limit_fraction_B{b}": [] for b in sizes}
    machine: dict[str, list[float]] = {"matmul_gflop_s": [], "memcpy_gb_s": []}
    for _ in range(rounds):
        for key, (fa, fb, wa, wb) in pairs.items():
            samples[key].append(timed_rate(fa, wa, min_time) / timed_rate(fb, wb, min_time))
        fl, bw = matmul_flops(min_time=min_time), memcpy_bytes(min_time=min_time)
        machine["matmul_gflop_s"].append(fl / 1e9)
        machine["memcpy_gb_s"].append(bw / 1e9)
        limit = 1.0 / max(flops / fl, nbytes / bw)  # vehicle-steps/s
        for b in sizes:
            limits[f"limit_fraction_B{b}"].append(timed_rate(cores[b], b * n, min_time) / limit)
    out: dict[str, Any] = {"scenario": name, "make_env_default": scenario is None}
    for key, vals in {**samples, **limits, **machine}.items():
        out[key] = {"median": statistics.median(vals), "rounds": vals}
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", default="default", help="comma-separated; 'default': make_env()'s")
    ap.add_argument("--sizes", default="1,4096", help="comma-separated batch sizes B of the core")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    ap.add_argument("--seconds", type=float, default=0.5, help="seconds per measurement")
    ap.add_argument("--flops", type=float, default=2800.0, help="flop-equivalents per vehicle-step")
    ap.add_argument("--bytes", type=float, default=2300.0, help="bytes moved per vehicle-step")
    ap.add_argument("--cold", type=int, default=5, help="cold-start runs (0: skip)")
    ap.add_argument("--out", default="goals", help="results file name (no extension)")
    ap.add_argument("--quick", action="store_true", help="tiny smoke run (B = 1, 2), writes nothing")
    args = ap.parse_args(argv)
    sizes = (1, 2) if args.quick else tuple(int(s) for s in args.sizes.split(","))
    rounds, seconds = (1, 0.01) if args.quick else (args.rounds, args.seconds)
    results: dict[str, Any] = {}
    for sc in args.scenarios.split(","):
        res = measure(None if sc == "default" else sc, sizes, rounds, seconds, args.flops, args.bytes)
        results[res["scenario"] + (" (make_env default)" if res["make_env_default"] else "")] = res
        for key, val in res.items():
            if isinstance(val, dict):
                print(f"{res['scenario']:10s} {key:28s} median {val['median']:10.4g}  rounds "
                      + ", ".join(f"{x:.3g}" for x in val["rounds"]), flush=True)
    payload: dict[str, Any] = {"goals": GOALS, "rounds": rounds, "seconds_per_measurement": seconds,
                               "sizes": list(sizes), "flops_per_vehicle_step": args.flops,
                               "bytes_per_vehicle_step": args.bytes, "results": results}
    if args.cold:
        payload["cold_start_s"] = cold_start(1 if args.quick else args.cold)
        print("cold start:", {k: round(v["median_s"], 3) for k, v in payload["cold_start_s"].items()})
    if not args.quick:
        print(f"wrote {write_json(args.out, payload)}")
    return payload


if __name__ == "__main__":
    main()
