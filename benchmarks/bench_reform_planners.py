"""Re-formation planners on states the simulator produced: obstacle-v1's reform event.

Part (a), Table 2 from simulated states. obstacle-v1 is run with the scripted baseline (tuned
consensus + avoidance, leaders-only information) and the exact planner, one episode per seed;
a recording planner keeps what the leader knew at the state-based reform event (every vehicle
past the obstacles): the positions in the formation frame, as its delayed messages gave them.
On each such instance the joint fit (exact planner) gives the target slots; on the 9 x 9
distance cost the solvers run 10 times each with the paper's Table 1 parameters (200
iterations): PSO, ACO, IACO, IACO + 2-opt, greedy, the exact optimum, and keep-slots (every
vehicle back to the slot it held before the column). Reported per solver, over instances and
runs: total straight-line path length (the paper's measure), the ratio to the optimum, the
fraction of optimal runs, the iteration of the best result.

Part (b), the planners in the simulator. obstacle-v1 with each planner (exact, iaco,
iaco-2opt, aco, pso, greedy, fixed = keep-slots), same seeds, the scripted baseline: the reform
path actually sailed from the trigger until formed (``reform_path_length``), time to re-form,
formed at the end, collisions, vehicles reassigned.

Run: ``python benchmarks/bench_reform_planners.py`` (writes results/bench_reform_planners.json
and .md; ``--quick`` for a smoke run to a temporary folder).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine_info, write_json

import baselines.assignment as A
from baselines.scripted.registry import make_policy
from baselines.scripted.base import run_batched
from uuv_env.env import make_config
from uuv_env.planning import cost_matrix, make_planner

SCENARIO = "obstacle-v1"
TABLE1 = dict(ants=10, alpha=1.0, beta=5.0, rho=0.5, q=1.0, iter_max=200, patience=None)
SOLVERS = {
    "pso": ("pso", dict(iter_max=200, patience=None)),
    "aco": ("aco", TABLE1),
    "iaco": ("iaco", dict(TABLE1, theta=0.1)),
    "iaco + 2-opt": ("iaco", dict(TABLE1, theta=0.1, local_search="iteration")),
    "greedy": ("greedy", {}),
    "exact": ("exact", {}),
}
PLANNERS = ("exact", "iaco", "iaco-2opt", "aco", "pso", "greedy", "fixed")
TOL = 1e-9


class RecordingPlanner:
    """Delegates to ``inner`` and keeps every call's positions, task and result."""

    name = "recording"

    def __init__(self, inner: str = "exact") -> None:
        self.inner = make_planner(inner)
        self.calls: list[dict] = []

    def plan(self, positions, task, rng=None):
        res = self.inner.plan(positions, task, rng)
        self.calls.append(dict(positions=np.array(positions), task=task, result=res))
        return res


def simulated_instances(seeds: list[int]) -> list[dict]:
    """The leader's picture at obstacle-v1's final (state-based) reform event, per seed."""
    out = []
    for seed in seeds:
        rec = RecordingPlanner("exact")
        cfg = make_config(SCENARIO, planner=rec)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_batched(make_policy("consensus", cfg), cfg, [seed])
        if len(rec.calls) < 3:
            print(f"  seed {seed}: the reform event did not fire, skipped", file=sys.stderr)
            continue
        reset, final = rec.calls[0], rec.calls[2]
        res = final["result"]
        slots = np.concatenate([a.slots for a in res.alignments])
        P = final["positions"]
        cost = cost_matrix(P, slots, "distance")
        out.append(dict(seed=seed, positions=P, slots=slots, cost=cost,
                        keep=reset["result"].assignment, optimum=A.solve("exact", cost,
                                                                         np.random.default_rng(0)).cost,
                        trigger_time=float(run.summary["reform_trigger_time"][0])))
    return out


def part_a(instances: list[dict], runs: int) -> dict:
    table: dict[str, dict] = {}
    for label, (solver, params) in SOLVERS.items():
        costs, ratios, optimal, iters, ms = [], [], 0, [], []
        for inst in instances:
            for r in range(runs if solver not in ("exact", "greedy") else 1):
                t0 = time.perf_counter()
                res = A.solve(solver, inst["cost"], np.random.default_rng(r), **params)
                ms.append(1e3 * (time.perf_counter() - t0))
                costs.append(res.cost)
                ratios.append(res.cost / inst["optimum"])
                optimal += res.cost <= inst["optimum"] * (1 + TOL)
                iters.append(res.best_iteration)
        table[label] = dict(runs=len(costs), length_mean=float(np.mean(costs)),
                            length_min=float(np.min(costs)), length_max=float(np.max(costs)),
                            ratio_mean=float(np.mean(ratios)), ratio_max=float(np.max(ratios)),
                            optimal_fraction=optimal / len(costs),
                            best_iteration_median=float(np.median(iters)), ms_median=float(np.median(ms)))
    keep = [float(inst["cost"][np.arange(len(inst["keep"])), inst["keep"]].sum()) for inst in instances]
    opt = [inst["optimum"] for inst in instances]
    table["keep-slots"] = dict(runs=len(keep), length_mean=float(np.mean(keep)), length_min=float(np.min(keep)),
                               length_max=float(np.max(keep)),
                               ratio_mean=float(np.mean(np.array(keep) / opt)),
                               ratio_max=float(np.max(np.array(keep) / opt)),
                               optimal_fraction=float(np.mean(np.array(keep) <= np.array(opt) * (1 + TOL))),
                               best_iteration_median=0.0, ms_median=0.0)
    return table


def part_b(seeds: list[int]) -> dict:
    out = {}
    for name in PLANNERS:
        cfg = make_config(SCENARIO, planner=name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_batched(make_policy("consensus", cfg), cfg, seeds)
        s = run.summary
        formed = s["formed"].astype(bool)
        out[name] = dict(
            formed=float(formed.mean()), collisions=float(np.mean(s["collisions"])),
            reform_path_length=float(np.mean(np.asarray(s["reform_path_length"], float)[formed]))
            if formed.any() else None,
            reform_path_rel=float(np.mean(np.asarray(s["reform_path_length_rel"], float)[formed]))
            if formed.any() else None,
            reform_time=float(np.mean(np.asarray(s["reform_time"], float)[formed])) if formed.any() else None,
            reassigned=float(np.mean(s["reassigned"])), error_final=float(np.mean(s["formation_error"])),
            seeds=len(seeds), wall_time=run.wall_time)
        print(f"  {name}: {out[name]}", file=sys.stderr, flush=True)
    return out


def markdown(res: dict) -> str:
    a, b = res["table2"], res["simulator"]
    lines = [f"Table 2 from simulated states ({res['instances']} obstacle-v1 reform events, "
             f"{res['runs']} runs per stochastic solver):", "",
             "| solver | path length, mean (min-max) (m) | / optimum, mean (max) | optimal runs | "
             "best at iteration (median) | ms per solve |", "| --- | --- | --- | --- | --- | --- |"]
    for k, r in a.items():
        lines.append(f"| {k} | {r['length_mean']:.2f} ({r['length_min']:.2f}-{r['length_max']:.2f}) | "
                     f"{r['ratio_mean']:.4f} ({r['ratio_max']:.4f}) | {100 * r['optimal_fraction']:.0f} % | "
                     f"{r['best_iteration_median']:.0f} | {r['ms_median']:.2f} |")
    lines += ["", f"Planners in the simulator (obstacle-v1, scripted baseline, {res['seeds']} seeds):", "",
              "| planner | reform path sailed (m) | in the formation frame (m) | time to re-form (s) | "
              "formed | collisions | reassigned | final error (m) |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for k, r in b.items():
        rp = "-" if r["reform_path_length"] is None else f"{r['reform_path_length']:.0f}"
        rt = "-" if r["reform_time"] is None else f"{r['reform_time']:.1f}"
        rr = "-" if r["reform_path_rel"] is None else f"{r['reform_path_rel']:.0f}"
        lines.append(f"| {k} | {rp} | {rr} | {rt} | {r['formed']:.1f} | {r['collisions']:.1f} | "
                     f"{r['reassigned']:.1f} | {r['error_final']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12, help="episodes (instances) per part")
    ap.add_argument("--runs", type=int, default=10, help="runs per stochastic solver and instance")
    ap.add_argument("--quick", action="store_true", help="smoke run, to a temporary folder")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    seeds = list(range(2 if args.quick else args.seeds))
    runs = 2 if args.quick else args.runs
    out = Path(tempfile.mkdtemp()) if args.quick else (args.out or RESULTS)
    t0 = time.perf_counter()
    print("part (a): simulating the reform events", file=sys.stderr)
    inst = simulated_instances(seeds)
    table2 = part_a(inst, runs)
    print("part (b): planners in the simulator", file=sys.stderr)
    sim = part_b(seeds)
    res = dict(machine=machine_info(), command=" ".join(["python", *sys.argv]), seeds=len(seeds),
               instances=len(inst), runs=runs, table2=table2, simulator=sim,
               instance_data=[dict(seed=i["seed"], trigger_time=i["trigger_time"],
                                   positions=i["positions"].round(3).tolist(),
                                   optimum=i["optimum"]) for i in inst],
               wall_time=time.perf_counter() - t0)
    if args.quick:
        (out / "bench_reform_planners.md").write_text(markdown(res))
    else:
        write_json("bench_reform_planners", res)
        (RESULTS / "bench_reform_planners.md").write_text(markdown(res))
    print(markdown(res))


if __name__ == "__main__":
    main()
