"""Same-run speed ratio of the numba backend over the numpy one, for one scenario.

Both cores step the scenario with the same cycled random actions (finished environments are
reset); the two backends are timed in alternation, ``--rounds`` times each, and the medians of
the rounds are compared, so a load that changes during the run hits both alike. Example::

    NUMBA_CACHE_DIR=.numba_cache python -m benchmarks.backend_ratio obstacle-real-v1 --sizes 64,1024

Prints steps per second (environment steps, B per core step) of each backend and the ratio.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from benchmarks.common import timed_rate
from uuv_env.core import Core
from uuv_env.env import make_config


def stepper(name: str, b: int, backend: str):
    """A zero-argument call that steps a core of ``b`` environments once (resetting ended ones)."""
    core = Core(make_config(name, backend=backend), num_envs=b)
    core.reset(seeds=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (8, b, core.n, 2))
    k = [0]

    def one() -> None:
        r = core.step(acts[k[0] % len(acts)])
        k[0] += 1
        done = r.terminated | r.truncated
        if done.any():
            core.reset(mask=done)
    one()  # warm-up (and the kernels' compile or cache load)
    return one, core


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("scenario")
    ap.add_argument("--sizes", default="64,1024", help="comma-separated batch sizes B")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds per backend")
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds per timed round")
    args = ap.parse_args()
    for b in (int(s) for s in args.sizes.split(",")):
        runs = {be: stepper(args.scenario, b, be) for be in ("numpy", "numba")}
        rates: dict[str, list[float]] = {be: [] for be in runs}
        for _ in range(args.rounds):
            for be, (one, _) in runs.items():
                rates[be].append(timed_rate(one, float(b), args.min_time))
        med = {be: statistics.median(r) for be, r in rates.items()}
        print(f"{args.scenario} B={b}: numpy {med['numpy']:.0f} steps/s, numba {med['numba']:.0f} "
              f"steps/s, ratio {med['numba'] / med['numpy']:.2f} (medians of {args.rounds} rounds; "
              f"numba stages: {runs['numba'][1].stage_backends})", flush=True)


if __name__ == "__main__":
    main()
