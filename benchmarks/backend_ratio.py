"""Same-run speed ratio of the numba backend over the numpy one, for one scenario.

Both cores step the scenario with the same cycled random actions (finished environments are
reset); the two backends are timed in alternation, ``--rounds`` times ``--steps`` core steps
each, and the medians of the rounds are compared, so a load that changes during the run hits
both alike. Equal steps per round keep the two cores at the same point of their episodes (the
reform events' planning makes some phases of an episode far dearer than others). Example::

    NUMBA_CACHE_DIR=.numba_cache python -m benchmarks.backend_ratio obstacle-real-v1 --sizes 64,1024

Prints steps per second (environment steps, B per core step) of each backend and the ratio;
``--stages`` also times the core's stages (mean milliseconds per call over the same steps on
each backend: a mean, because the events stage is cheap on most steps and dear on some).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from uuv_env.core import Core
from uuv_env.env import make_config


def stepper(name: str, b: int, backend: str | None):
    """A zero-argument call that steps a core of ``b`` environments once (resetting ended ones),
    and the core; ``backend=None`` names no backend (the config's default)."""
    core = Core(make_config(name, **({} if backend is None else {"backend": backend})), num_envs=b)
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


#: the core stages timed by ``--stages`` (``Core.STAGES`` but the action check and episode end)
STAGES = ("dynamics", "fire_events", "kinematics", "communicate", "score", "observe")


def time_stages(core: Core, record: dict[str, list[float]]) -> None:
    """Wrap the core's stage methods so that each call's duration (s) goes into ``record``."""
    for name in STAGES:
        fn, out_list = getattr(core, name), record.setdefault(name, [])

        def timed(*args, _fn=fn, _out=out_list, **kwargs):
            t0 = time.perf_counter()
            out = _fn(*args, **kwargs)
            _out.append(time.perf_counter() - t0)
            return out
        setattr(core, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("scenario")
    ap.add_argument("--sizes", default="64,1024", help="comma-separated batch sizes B")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds per backend")
    ap.add_argument("--steps", type=int, default=200, help="core steps per timed round")
    ap.add_argument("--stages", action="store_true", help="also the median time of each stage")
    args = ap.parse_args()
    for b in (int(s) for s in args.sizes.split(",")):
        runs = {be: stepper(args.scenario, b, be) for be in ("numpy", "numba")}
        stages: dict[str, dict[str, list[float]]] = {be: {} for be in runs}
        if args.stages:
            for be, (_, core) in runs.items():
                time_stages(core, stages[be])
        rates: dict[str, list[float]] = {be: [] for be in runs}
        for _ in range(args.rounds):
            for be, (one, _) in runs.items():
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    one()
                rates[be].append(args.steps * b / (time.perf_counter() - t0))
        med = {be: statistics.median(r) for be, r in rates.items()}
        print(f"{args.scenario} B={b}: numpy {med['numpy']:.0f} steps/s, numba {med['numba']:.0f} "
              f"steps/s, ratio {med['numba'] / med['numpy']:.2f} (medians of {args.rounds} rounds; "
              f"numba stages: {runs['numba'][1].stage_backends})", flush=True)
        for name in STAGES if args.stages else ():
            a, c = (1e3 * statistics.fmean(stages[be][name]) for be in ("numpy", "numba"))
            print(f"  {name:12s} numpy {a:8.3f} ms  numba {c:8.3f} ms  ratio {a / c:5.2f}")


if __name__ == "__main__":
    main()
