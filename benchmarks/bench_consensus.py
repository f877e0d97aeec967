"""Speed of the batched consensus baseline: episodes per second of policy + core.

For B = 1, 16, 128 environments of keep-v0 (900 steps, default uniform delay) it times full
episodes of the tuned ``ConsensusPolicy`` (both variants) through ``run_batched``, and, in the
same process, the core stepped with constant actions, so the policy's share is a ratio
against a reference measured on the same machine at the same moment. Also the PettingZoo
dict path (B = 1) in steps per second, and obstacle-v0 with the avoidance.

Writes ``benchmarks/results/bench_consensus.json``. Run:
``.venv/bin/python benchmarks/bench_consensus.py`` (``--quick``: B up to 16, shorter episodes).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from common import write_json

from baselines.scripted.registry import scripted_policy
from baselines.scripted.consensus import ConsensusPolicy
from baselines.scripted.base import run_batched
from uuv_env import make_env
from uuv_env.core import Core
from uuv_env.env import make_config


def core_only(cfg, b: int) -> float:
    """Seconds for one episode batch of the core alone (constant actions)."""
    core = Core(cfg, b)
    core.reset(list(range(b)))
    act = np.full((b, cfg.num_vehicles, 2), [0.6, 0.0])
    t0 = time.perf_counter()
    for _ in range(cfg.max_cycles):
        core.step(act)
    return time.perf_counter() - t0


def policy_episodes(cfg, b: int, variant: str, scripted: bool = False) -> dict[str, float]:
    pol = scripted_policy(cfg, variant=variant) if scripted else \
        ConsensusPolicy.tuned(cfg, variant=variant)
    run = run_batched(pol, cfg, list(range(b)))
    return dict(wall_s=run.wall_time, episodes_per_second=run.episodes_per_second,
                steps_per_second=b * run.steps / run.wall_time,
                formation_error_mean=float(np.mean(run.summary["formation_error_mean"])))


def pettingzoo_steps(steps: int) -> float:
    env = make_env("keep-v0", max_cycles=steps + 1)
    obs, _ = env.reset(seed=0)
    pol = ConsensusPolicy.tuned(env.config)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(pol.act(obs))
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    sizes = (1, 16) if args.quick else (1, 16, 128)
    cycles = 300 if args.quick else 900
    cfg = make_config("keep-v0", max_cycles=cycles)
    rows = []
    for b in sizes:
        ref = core_only(cfg, b)
        for variant in ("delayed", "current"):
            r = policy_episodes(cfg, b, variant)
            r.update(B=b, variant=variant, core_only_wall_s=ref,
                     policy_plus_core_over_core=r["wall_s"] / ref)
            rows.append(r)
            print(f"keep-v0 B={b:4d} {variant:8s} {r['episodes_per_second']:8.2f} episodes/s "
                  f"({r['steps_per_second']:9.0f} env-steps/s; x{r['policy_plus_core_over_core']:.2f}"
                  " of the core alone)")
    ob_cfg = make_config("obstacle-v0", max_cycles=600 if args.quick else 1800)
    ob = policy_episodes(ob_cfg, 16, "delayed", scripted=True)
    ob.update(B=16, scenario="obstacle-v0")
    print(f"obstacle-v0 B=16 scripted: {ob['episodes_per_second']:.2f} episodes/s")
    pz = pettingzoo_steps(200 if args.quick else 600)
    print(f"PettingZoo dict path (B=1): {pz:.0f} steps/s")
    path = write_json("bench_consensus", dict(
        episode_steps=cycles, keep_v0=rows, obstacle_v0=ob, pettingzoo_steps_per_second=pz,
        note="episodes/s of the tuned ConsensusPolicy + Core via run_batched; ratios against "
             "the core alone with constant actions, measured in the same process"))
    print("wrote", path)


if __name__ == "__main__":
    main()
