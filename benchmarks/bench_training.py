"""SB3 training throughput: our batched VecEnv against the SuperSuit PettingZoo path, on this
env and on MPE2, for PPO and SAC.

Three paths, all wrapped alike (``VecNormalize(VecMonitor(venv))``), in the same process,
interleaved (ours, SuperSuit, MPE, ours, ...), the best of the repeats kept:

- ``ours``: :class:`uuv_env.vector.UUVVecEnv` (one batched core, ``num_envs`` x 9 slots);
- ``supersuit``: the same scenario through the PettingZoo env and SuperSuit
  (:func:`uuv_env.supersuit_compat.make_supersuit_vec_env`);
- ``mpe``: MPE2 ``simple_spread_v4`` with N = 9 agents, continuous actions, through the same
  SuperSuit recipe (the usual way a PettingZoo task reaches SB3); skipped, with the reason in
  the JSON, when ``mpe2`` is not installed.

Measured, in SB3 timesteps (one vehicle or agent step = one timestep) per second:

- ``end_to_end``: ``model.learn`` wall time (collection + updates);
- ``collection``: the rollout collection inside ``learn`` (policy forward, env step, buffer
  writes), timed by a callback between ``on_rollout_start`` and ``on_rollout_end`` (for SAC the
  gradient steps run outside those calls, so the split is the same);
- ``env_step``: ``venv.step`` alone with fixed random actions (no policy).

PPO: ``n_steps`` 128 per slot, batch a quarter of the rollout, 5 epochs, [64, 64]. SAC: batch
256, ``train_freq=1`` vector step, ``gradient_steps=1``, [64, 64], ``learning_starts`` one
vector step; ``--sac-steps`` vector steps per measurement.

Usage: ``python -m benchmarks.bench_training [--algos ppo sac] [--num-envs 8,32] [--set KEY=VALUE]``
(from the repository root; for the MPE path run it in an environment with ``mpe2``, e.g.
``PYTHONPATH=. venv-peers/bin/python -m benchmarks.bench_training``); writes
``benchmarks/results/bench_training.json``. ``--set`` passes EnvConfig fields to both paths of
this env (e.g. ``--set backend=numba``).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from benchmarks.common import write_json


def _wrap(venv):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    return VecNormalize(VecMonitor(venv), norm_obs=True, norm_reward=True)


def _mpe_available() -> str | None:
    """None if MPE2 and SuperSuit import, else the reason the MPE path is skipped."""
    try:
        import mpe2  # noqa: F401
        import supersuit  # noqa: F401
    except ImportError as e:
        return f"not installed: {e.name}"
    return None


def _build(path: str, scenario: str, num_envs: int, overrides: dict[str, Any]):
    if path == "mpe":
        import supersuit as ss
        from mpe2 import simple_spread_v4

        from uuv_env.supersuit_compat import SeedableSB3VecEnv

        par = simple_spread_v4.parallel_env(N=9, max_cycles=25, continuous_actions=True)
        concat = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(par), num_envs, num_cpus=0,
                                       base_class="stable_baselines3")
        return SeedableSB3VecEnv(concat.venv)
    if path == "ours":
        from uuv_env.vector import UUVVecEnv

        return UUVVecEnv(scenario, num_envs=num_envs, **overrides)
    from uuv_env.supersuit_compat import make_supersuit_vec_env

    return make_supersuit_vec_env(scenario, num_copies=num_envs, **overrides)


def _timing_callback():
    from stable_baselines3.common.callbacks import BaseCallback

    class RolloutTimer(BaseCallback):
        """Sums the wall time spent collecting rollouts."""

        def __init__(self) -> None:
            super().__init__()
            self.collect = 0.0
            self._t0 = 0.0

        def _on_rollout_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.collect += time.perf_counter() - self._t0

        def _on_step(self) -> bool:
            return True

    return RolloutTimer()


def measure_learn(algo: str, path: str, scenario: str, num_envs: int, length: int,
                  kwargs: dict[str, Any], overrides: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """End-to-end and collection-only timesteps per second of ``algo`` ("ppo": ``length``
    rollouts; "sac": ``length`` vector steps) through ``path``."""
    from stable_baselines3 import PPO, SAC

    venv = _wrap(_build(path, scenario, num_envs, overrides))
    cls = PPO if algo == "ppo" else SAC
    model = cls("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **kwargs)
    per_call = (kwargs["n_steps"] if algo == "ppo" else 1) * venv.num_envs
    timer = _timing_callback()
    t0 = time.perf_counter()
    model.learn(length * per_call, callback=timer)
    wall = time.perf_counter() - t0
    steps = model.num_timesteps
    venv.close()
    return {"timesteps": steps, "wall_s": wall, "collect_s": timer.collect,
            "end_to_end": steps / wall, "collection": steps / timer.collect,
            "train_share": 1.0 - timer.collect / wall}


def measure_env_step(path: str, scenario: str, num_envs: int, overrides: dict[str, Any],
                     min_time: float = 1.0) -> float:
    """``venv.step`` alone (fixed random actions, auto-resets included): timesteps per second."""
    venv = _wrap(_build(path, scenario, num_envs, overrides))
    venv.seed(0)
    venv.reset()
    dim = venv.action_space.shape[0]
    low, high = venv.action_space.low, venv.action_space.high
    actions = np.random.default_rng(0).uniform(low, high, (venv.num_envs, dim)).astype(np.float32)
    venv.step(actions)
    calls, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_time:
        venv.step(actions)
        calls += 1
    rate = calls * venv.num_envs / (time.perf_counter() - t0)
    venv.close()
    return rate


def _settings(algo: str, n_steps: int, slots: int) -> dict[str, Any]:
    if algo == "ppo":
        return dict(n_steps=n_steps, batch_size=n_steps * slots // 4, n_epochs=5, learning_rate=3e-4,
                    policy_kwargs=dict(net_arch=[64, 64]))
    return dict(batch_size=256, train_freq=1, gradient_steps=1, learning_starts=slots,
                buffer_size=200_000, learning_rate=3e-4, policy_kwargs=dict(net_arch=[64, 64]))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from baselines.learning.train import parse_overrides

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="keep-v0")
    p.add_argument("--algos", nargs="+", default=["ppo", "sac"], choices=["ppo", "sac"])
    p.add_argument("--num-envs", default="8,32", help="comma-separated environment counts (SuperSuit copies)")
    p.add_argument("--rollouts", type=int, default=3, help="PPO rollouts per measurement")
    p.add_argument("--sac-steps", type=int, default=300, help="SAC vector steps per measurement")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--n-steps", type=int, default=128)
    p.add_argument("--action-mode", default="accel")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="EnvConfig field for both paths of this env (repeatable)")
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    overrides = {"action_mode": args.action_mode, **parse_overrides(args.overrides)}
    mpe_skip = _mpe_available()
    paths = ("ours", "supersuit") if mpe_skip else ("ours", "supersuit", "mpe")
    results: dict[str, Any] = {}
    runs: list[dict[str, Any]] = []
    for algo in args.algos:
        length = args.rollouts if algo == "ppo" else args.sac_steps
        for num_envs in (int(x) for x in args.num_envs.split(",")):
            slots = num_envs * 9
            kwargs = _settings(algo, args.n_steps, slots)
            best: dict[str, dict[str, float]] = {}
            for rep in range(args.repeats):
                for path in paths:
                    r = measure_learn(algo, path, args.scenario, num_envs, length, kwargs, overrides, seed=rep)
                    r["env_step"] = measure_env_step(path, args.scenario, num_envs, overrides)
                    runs.append({"algo": algo, "path": path, "num_envs": num_envs, "repeat": rep, **r})
                    print(f"{algo} B={num_envs:3d} {path:9s} rep {rep}: end to end {r['end_to_end']:8.0f}/s  "
                          f"collection {r['collection']:8.0f}/s  env step {r['env_step']:8.0f}/s", flush=True)
                    old = best.get(path)
                    best[path] = {k: max(v, old[k]) if old else v for k, v in r.items()
                                  if k in ("end_to_end", "collection", "env_step")}
            ratios = {f"ours_over_{other}": {k: best["ours"][k] / best[other][k] for k in best["ours"]}
                      for other in paths[1:]}
            results.setdefault(algo, {})[str(num_envs)] = {
                "slots": slots, "settings": {k: v for k, v in kwargs.items() if k != "policy_kwargs"},
                "timesteps_per_s": best, **ratios}
            for name, ratio in ratios.items():
                print(f"{algo} B={num_envs}: {name}: " + ", ".join(f"{k} {v:.1f}x" for k, v in ratio.items()))
    payload = {
        "settings": {"scenario": args.scenario, "num_envs": args.num_envs, "rollouts": args.rollouts,
                     "sac_steps": args.sac_steps, "repeats": args.repeats, "torch_threads": args.threads,
                     "overrides": overrides, "net_arch": [64, 64],
                     "wrappers": "VecNormalize(VecMonitor(venv))",
                     "mpe": "MPE2 simple_spread_v4, N=9, continuous, max_cycles 25, SuperSuit"},
        "skipped": {"mpe": mpe_skip} if mpe_skip else {},
        "results": results, "runs": runs,
        "goals": {"collection": 10.0, "end_to_end": 1.5},
    }
    print(f"-> {write_json('bench_training', payload)}")
    return payload


if __name__ == "__main__":
    main()
