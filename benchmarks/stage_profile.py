"""Stage profile: the share of the core's step time spent in each stage, per backend.

Each scenario steps a core of B environments with cycled random actions (finished environments
are reset, outside the timing); every stage method of ``Core.STAGES`` is wrapped so that its
calls are timed, and the step itself too. What the stages do not account for (the step's own
Python, the wrappers' calls) is reported as ``python_overhead``. The two backends are timed in
alternation, ``--rounds`` rounds of ``--steps`` core steps each, so a load that changes during
the run hits both alike. Speeds on a shared machine vary from run to run; the shares vary less.

Writes ``benchmarks/results/stage_profile.json`` (with machine info; ``--out`` renames it).
Example::

    NUMBA_CACHE_DIR=.numba_cache python -m benchmarks.stage_profile --scenarios keep-v2,keep-v0 --sizes 1,4096
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import write_json

from uuv_env.core import Core
from uuv_env.env import make_config

BACKENDS = ("numpy", "numba")


class StageTimer:
    """A core whose stage methods and step are timed (seconds summed per name).

    Args:
        scenario: a registered scenario name.
        b: number of environments.
        backend: ``EnvConfig.backend``.
    """

    def __init__(self, scenario: str, b: int, backend: str) -> None:
        self.core = core = Core(make_config(scenario, backend=backend), num_envs=b)
        core.reset(seeds=0)
        self.actions = np.random.default_rng(0).uniform(-1, 1, (8, b, core.n, 2))
        self.seconds: dict[str, float] = dict.fromkeys(Core.STAGES, 0.0)
        self.step_seconds, self.steps, self._k = 0.0, 0, 0
        for name in Core.STAGES:
            setattr(core, name, self._timed(name, getattr(core, name)))
        self.run(1)  # warm-up (and the kernels' compile or cache load)
        self.seconds = dict.fromkeys(Core.STAGES, 0.0)
        self.step_seconds, self.steps = 0.0, 0

    def _timed(self, name: str, fn):
        """``fn`` with its calls' seconds added to ``self.seconds[name]``."""
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            self.seconds[name] += time.perf_counter() - t0
            return out
        return timed

    def run(self, steps: int) -> None:
        """``steps`` timed core steps (the resets of finished environments are not timed)."""
        core = self.core
        for _ in range(steps):
            t0 = time.perf_counter()
            r = core.step(self.actions[self._k % len(self.actions)])
            self.step_seconds += time.perf_counter() - t0
            self.steps += 1
            self._k += 1
            done = r.terminated | r.truncated
            if done.any():
                core.reset(mask=done)

    def profile(self) -> dict[str, Any]:
        """Mean milliseconds per step of each stage and of the step, and each one's share."""
        per = {name: 1e3 * s / self.steps for name, s in self.seconds.items()}
        step_ms = 1e3 * self.step_seconds / self.steps
        per["python_overhead"] = step_ms - sum(per.values())
        return {"step_ms": step_ms, "env_steps_per_s": self.core.num_envs * 1e3 / step_ms,
                "stage_ms": per, "share": {k: v / step_ms for k, v in per.items()},
                "stage_backends": dict(self.core.stage_backends)}


def profile(scenario: str, b: int, rounds: int, steps: int) -> dict[str, Any]:
    """The stage profile of ``scenario`` at B = ``b`` on both backends, timed in alternation."""
    timers = {be: StageTimer(scenario, b, be) for be in BACKENDS}
    for _ in range(rounds):
        for timer in timers.values():
            timer.run(steps)
    return {be: t.profile() for be, t in timers.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenarios", default="keep-v2,keep-v0", help="comma-separated scenario names")
    ap.add_argument("--sizes", default="1,4096", help="comma-separated batch sizes B")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds per backend")
    ap.add_argument("--steps", type=int, default=100, help="core steps per round")
    ap.add_argument("--out", default="stage_profile", help="results file name (no extension)")
    args = ap.parse_args()
    results: dict[str, dict[str, Any]] = {}
    for scenario in args.scenarios.split(","):
        for b in (int(s) for s in args.sizes.split(",")):
            res = results.setdefault(scenario, {})[str(b)] = profile(scenario, b, args.rounds, args.steps)
            for be, p in res.items():
                shares = "  ".join(f"{k} {100 * v:4.1f}%" for k, v in p["share"].items())
                print(f"{scenario} B={b} {be}: {p['step_ms']:.3f} ms/step  {shares}", flush=True)
    path = write_json(args.out, {"rounds": args.rounds, "steps": args.steps, "results": results})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
