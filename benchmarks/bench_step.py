"""Step throughput: PettingZoo env, batched core at several B, and a bare RK4 loop.

All measured in one run on the same machine, with 9 vehicles, uniform delay and packet loss on.
Writes ``benchmarks/results/bench_step.json``. Run: ``python benchmarks/bench_step.py``
(``--quick`` for a short smoke run).

``--scaling``: the team-size table instead (``benchmarks/scaling.py``: N = 9, 27, 81, 243 with
every neighbour observed and with ``max_neighbours=8``, at fixed B * N; env-steps/s,
vehicle-steps/s, memory per environment), written to ``bench_step_scaling.json``.

``--backend numba``: the core and the PettingZoo env on the numba kernels (the ``fast`` extra),
written to ``bench_step_numba.json``.

``--peers``: interleaved same-run ratios against MPE2 and VMAS (``benchmarks/peers.py``; needs
``pip install torch vmas mpe2`` in a separate venv, see there), written to
``bench_step_peers.json``; ``--backends numpy,numba`` measures both backends in the same run.
Only ratios measured in one run are comparable on a shared machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import best_rate, cycling, random_plant_state, write_json

from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.dynamics import rk4, rk4_reference
from uuv_env.env import make_config
from uuv_env.metrics import update_metrics
from uuv_env.reward import RewardContext

SETTINGS = dict(delay="uniform", delay_time=0.5, packet_loss=0.1, max_cycles=100_000)
SIZES = (1, 16, 256, 4096)


def bench_pettingzoo(min_time: float, backend: str = "numpy") -> float:
    env = make_env("keep-v0", **SETTINGS, backend=backend)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}
            for _ in range(256)]
    one = cycling(env.step, acts)
    return best_rate(one, 1.0, min_time)


def bench_core(b: int, min_time: float, backend: str = "numpy") -> tuple[float, Core]:
    core = Core(make_config("keep-v0", **SETTINGS, backend=backend), num_envs=b)
    core.reset(seeds=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (8, b, 9, 2))
    one = cycling(core.step, acts)
    return best_rate(one, float(b), min_time), core


def bench_bare(b: int, min_time: float, fast: bool) -> float:
    cfg = make_config("keep-v0", **SETTINGS)
    state, tau = random_plant_state(b)
    step = rk4 if fast else rk4_reference
    box = [state]

    def one():
        box[0] = step(box[0], tau, cfg.dt, cfg.substeps, cfg.params)
    return best_rate(one, float(b), min_time)


def stage_breakdown(core: Core, repeats: int = 20) -> dict[str, float]:
    """Milliseconds per call of each stage of Core.step, on the core's current state."""
    st, cfg, ch = core.state, core.config, core.channel
    rng = np.random.default_rng(1)
    a = rng.uniform(-1, 1, (core.num_envs, core.n, 2))
    t = core.time()
    kin = core.kinematics()
    dist = kin.distances()
    tau = core.plant.inputs(st.phys, a)
    saved = (ch.stale.copy(), ch.held.copy())
    stages = {
        "check_and_scale_actions": lambda: core.plant.inputs(st.phys, core.check_actions(a)),
        "dynamics_rk4": lambda: rk4(st.phys, tau, cfg.dt, cfg.substeps, core.params),
        "reference_kinematics_messages": lambda: ch.pack(core.kinematics(), st.drift),
        "distances": kin.distances,
        "comms_receive": lambda: ch.deliver(st.step, st.comm_key, st.episode, dist),
        "metrics_rewards": lambda: core.reward(RewardContext(
            cfg, kin, a, update_metrics(st.metrics, cfg, st.phys[:2], kin, dist, core.obstacles, t,
                                        kin.reference), st.metrics, t)),
        "observations": lambda: core.observe(kin),
    }
    out = {}
    for name, fn in stages.items():
        fn()
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        out[name] = (time.perf_counter() - t0) / repeats * 1e3
    ch.stale, ch.held = saved
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--scaling", action="store_true", help="the team-size scaling table")
    ap.add_argument("--peers", action="store_true", help="ratios against MPE2 and VMAS")
    ap.add_argument("--rounds", type=int, default=5, help="--peers: interleaved rounds")
    ap.add_argument("--backend", default="numpy", help="EnvConfig.backend of the core and the "
                    "PettingZoo env (in the stage breakdown only comms_receive and observations)")
    ap.add_argument("--backends", default="numpy", help="--peers: comma-separated EnvConfig.backend "
                    "values to measure, e.g. numpy,numba (numba: the 'fast' extra)")
    args = ap.parse_args()
    min_time = 0.1 if args.quick else 1.0
    if args.scaling:
        return scaling_main(args.quick, args.backend)
    if args.peers:
        from peers import peers_main

        return peers_main(SETTINGS, 3 if args.quick else args.rounds, 0.1 if args.quick else 0.5,
                          write=not args.quick, backends=tuple(args.backends.split(",")))
    sizes = (1, 16) if args.quick else SIZES
    cfg = make_config("keep-v0", **SETTINGS)
    results: dict = {"settings": {**SETTINGS, "num_vehicles": cfg.num_vehicles, "scenario": "keep-v0",
                                  "dt": cfg.dt, "control_period": cfg.control_period,
                                  "substeps": cfg.substeps, "physics_dtype": "float64",
                                  "obs_dtype": "float32"}}
    results["settings"]["backend"] = args.backend
    pz = bench_pettingzoo(min_time, args.backend)
    print(f"PettingZoo ParallelEnv (B=1): {pz:,.0f} steps/s")
    results["pettingzoo_steps_per_s"] = pz
    rows = []
    core = None
    for b in sizes:
        rate, core = bench_core(b, min_time, args.backend)
        bare = bench_bare(b, min_time, fast=False)
        fast = bench_bare(b, min_time, fast=True)
        rows.append({"B": b, "core_env_steps_per_s": rate, "bare_rk4_env_steps_per_s": bare,
                     "fast_rk4_env_steps_per_s": fast, "bare_over_core": bare / rate})
        print(f"B={b:5d}: core {rate:12,.0f} env-steps/s | bare RK4 loop {bare:12,.0f} | "
              f"fast RK4 alone {fast:12,.0f} | bare/core = {bare / rate:5.2f}x")
    results["batched"] = rows
    # comms_receive and observations run on the chosen backend; the other rows time numpy functions
    results["stage_ms_at_largest_B"] = {"B": sizes[-1], "backend": args.backend, **stage_breakdown(core)}
    print(f"stage breakdown (ms per step at B={sizes[-1]}):")
    for k, v in results["stage_ms_at_largest_B"].items():
        if k not in ("B", "backend"):
            print(f"  {k:28s} {v:8.3f}")
    results["goals"] = {
        "pettingzoo_ge_4000": pz >= 4000,
        "core_B4096_ge_200k": bool(rows[-1]["B"] == 4096 and rows[-1]["core_env_steps_per_s"] >= 2e5),
        "core_within_3x_of_bare": bool(rows[-1]["bare_over_core"] <= 3.0),
    }
    if not args.quick:
        path = write_json("bench_step" if args.backend == "numpy" else f"bench_step_{args.backend}", results)
        print(f"wrote {path}")


def scaling_main(quick: bool, backend: str = "numpy") -> None:
    """Print and write the team-size table (``benchmarks/scaling.py``) on ``backend``
    (``bench_step_scaling.json``; ``bench_step_scaling_<backend>.json`` for another backend)."""
    from scaling import scaling_table

    kw = dict(sizes=(9, 27), per_batch=54, min_time=0.05, repeats=1) if quick else {}
    rows = scaling_table({**SETTINGS, "backend": backend}, **kw)
    print(f"{'N':>4} {'k':>4} {'B':>4} {'obs/veh':>8} {'env-steps/s':>12} {'veh-steps/s':>12} "
          f"{'held KiB/env':>12} {'step peak KiB/env':>17}")
    for r in rows:
        print(f"{r['N']:4d} {str(r['max_neighbours']):>4} {r['B']:4d} {r['obs_floats_per_vehicle']:8d} "
              f"{r['env_steps_per_s']:12,.0f} {r['vehicle_steps_per_s']:12,.0f} "
              f"{r['held_bytes_per_env'] / 1024:12,.1f} {r['step_peak_bytes_per_env'] / 1024:17,.1f}")
    if not quick:
        name = "bench_step_scaling" if backend == "numpy" else f"bench_step_scaling_{backend}"
        path = write_json(name, {"settings": {**SETTINGS, "backend": backend}, "scenario": "keep-v0",
                                                 "vehicles_per_batch": rows[0]["B"] * rows[0]["N"],
                                                 "rows": rows})
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
