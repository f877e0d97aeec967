"""Same-run ratios against the peer environments, interleaved and repeated (medians of rounds).

- the single PettingZoo env (keep-v0, B = 1) vs MPE2 ``simple_spread_v4`` with N = 9 agents,
  continuous actions (both ``ParallelEnv.step`` with a dict of actions);
- the batched core vs VMAS ``simple_spread`` with 9 agents on the CPU, one torch thread, at
  B = 1, 256, 4096 (env-steps/s, each env stepping all 9 agents);
- the bare numpy RK4 loop of the same model (``rk4_reference``) vs the full core step at
  B = 4096 (how many times faster the bare physics is than the whole step);
- each of these for every backend asked for (``--backends numpy,numba``), and the numba core
  over the numpy core at each B.

Every round measures each pair back to back, so a load change on a shared machine hits both
sides of a ratio alike; the reported ratio is the median over rounds. The peers are optional
and heavy (torch): install them in their own venv, e.g. ``python -m venv venv-peers &&
venv-peers/bin/pip install torch vmas mpe2 scipy matplotlib numba`` (numba for
``--backends numpy,numba``) and run
``PYTHONPATH=. venv-peers/bin/python benchmarks/bench_step.py --peers`` from the repository root.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable

import numpy as np

from common import cycling, random_plant_state, timed_rate, write_json

__all__ = ["peers_main", "PEER_SIZES"]

PEER_SIZES = (1, 256, 4096)


def _uuv_pettingzoo(settings: dict):
    from uuv_env import make_env

    env = make_env("keep-v0", **settings)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents} for _ in range(64)]
    return cycling(env.step, acts)


def _mpe_pettingzoo():
    from mpe2 import simple_spread_v4

    env = simple_spread_v4.parallel_env(N=9, max_cycles=10**9, continuous_actions=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    space = env.action_space(env.possible_agents[0])
    acts = [{a: rng.uniform(space.low, space.high).astype(np.float32) for a in env.possible_agents}
            for _ in range(64)]
    return cycling(env.step, acts)


def _uuv_core(settings: dict, b: int):
    from uuv_env.core import Core
    from uuv_env.env import make_config

    core = Core(make_config("keep-v0", **settings), num_envs=b)
    core.reset(seeds=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4, b, 9, 2))
    return cycling(core.step, acts)


def _vmas(b: int):
    import torch
    import vmas

    env = vmas.make_env("simple_spread", num_envs=b, device="cpu", continuous_actions=True,
                        seed=0, n_agents=9)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    acts = [[torch.rand((b, 2), generator=gen) * 2 - 1 for _ in range(9)] for _ in range(4)]
    return cycling(env.step, acts)


def _bare(settings: dict, b: int):
    from uuv_env.dynamics import rk4_reference
    from uuv_env.env import make_config

    cfg = make_config("keep-v0", **settings)
    state, tau = random_plant_state(b)
    box = [state]

    def one():
        box[0] = rk4_reference(box[0], tau, cfg.dt, cfg.substeps, cfg.params)
    return one


def peers_main(settings: dict, rounds: int, min_time: float, write: bool = True,
               backends: tuple[str, ...] = ("numpy",)) -> dict:
    """Run the interleaved comparisons, print the medians, write ``bench_step_peers.json``.

    ``backends``: the core's ``EnvConfig.backend`` values to measure (names of the numba
    comparisons carry ``_numba``; with two backends they are also compared with each other)."""
    import torch

    torch.set_num_threads(1)
    pairs: dict[str, tuple[Callable, Callable, float]] = {}
    big = PEER_SIZES[-1]
    mpe, vm = _mpe_pettingzoo(), {b: _vmas(b) for b in PEER_SIZES}
    for backend in backends:
        opts = {**settings, "backend": backend}
        tag = "" if backend == "numpy" else f"_{backend}"
        pairs[f"pettingzoo_uuv{tag}_over_mpe2_simple_spread_N9"] = (_uuv_pettingzoo(opts), mpe, 1.0)
        for b in PEER_SIZES:
            pairs[f"core{tag}_over_vmas_simple_spread_B{b}"] = (_uuv_core(opts, b), vm[b], float(b))
        # the other way round: how much faster the bare loop is than the full step (goal <= 3)
        pairs[f"bare_rk4_over_core{tag}_B{big}"] = (_bare(settings, big), _uuv_core(opts, big), float(big))
    if len(backends) > 1:  # the backends against each other, same run
        for b in PEER_SIZES:
            pairs[f"core_{backends[1]}_over_{backends[0]}_B{b}"] = (
                _uuv_core({**settings, "backend": backends[1]}, b),
                _uuv_core({**settings, "backend": backends[0]}, b), float(b))
    samples: dict[str, list[tuple[float, float]]] = {name: [] for name in pairs}
    for fa, fb, _ in pairs.values():  # warm-up
        fa(), fb()
    for r in range(rounds):
        for name, (fa, fb, work) in pairs.items():
            ra = timed_rate(fa, work, min_time)
            rb = timed_rate(fb, work, min_time)
            samples[name].append((ra, rb))
        print(f"round {r + 1}/{rounds} done")
    out = {}
    for name, vals in samples.items():
        ratios = [a / b for a, b in vals]
        out[name] = {"median_ratio": statistics.median(ratios), "ratios": ratios,
                     "ours_per_s": [a for a, _ in vals], "peer_per_s": [b for _, b in vals]}
        print(f"{name:48s} median {statistics.median(ratios):6.2f}x  (rounds: "
              + ", ".join(f"{x:.2f}" for x in ratios) + ")")
    import mpe2
    import vmas

    payload = {"settings": settings, "backends": list(backends), "rounds": rounds,
               "seconds_per_measurement": min_time,
               "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
               "vmas": getattr(vmas, "__version__", None), "mpe2": getattr(mpe2, "__version__", None),
               "units": "PettingZoo: steps/s of one env; core/VMAS/bare: env-steps/s (9 agents each)",
               "comparisons": out}
    if write:
        path = write_json("bench_step_peers", payload)
        print(f"wrote {path}")
    return payload
