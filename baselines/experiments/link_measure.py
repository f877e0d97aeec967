"""Figures of the link layer: the scripted baseline against the link, and the cost of a step.

``python -m baselines.experiments.link_measure [--seeds 3] [--batch 64]`` prints two tables:

1. the scripted baseline (``baselines.scripted.registry.make_policy("consensus", cfg)``) on obstacle-v1
   (default hull, charted obstacles) under today's broadcast, a slower broadcast
   (``message_period``), TDMA on the PSK and the FSK modem (frame lengths from
   ``uuv_env.link.slot_length``), TDMA with a 1 s guard (ranges to 1.5 km), and on
   obstacle-real-v1 (FSK TDMA, finned vehicle, sonar): final and mean formation error, the time
   to re-form after the last event, collisions, and the consensus margin of the policy's gains
   beside the schedule's interval between two messages of a sender;
2. the wall time of one step of B environments with random actions under each link (and with
   the sonar), and its ratio to today's broadcast measured in the same run.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.core import Core
from uuv_env.scenarios import get_scenario

from baselines.scripted.consensus import ConsensusPolicy, delay_margin
from baselines.scripted.registry import make_policy
from baselines.scripted.slow_link import SlowLinkConsensus, schedule_interval

__all__ = ["LINKS", "baseline_rows", "step_cost_rows", "main"]

#: Link settings compared (overrides of the scenario's defaults).
LINKS: dict[str, dict] = {
    "broadcast (today)": {},
    "broadcast, period 1 s": dict(message_period=1.0),
    "broadcast, period 5 s": dict(message_period=5.0),
    "tdma psk_5k": dict(modem="psk_5k", medium_access="tdma", loss_model="physical"),
    "tdma micromodem_fsk": dict(modem="micromodem_fsk", medium_access="tdma", loss_model="physical"),
    "tdma fsk, 1 s guard": dict(modem="micromodem_fsk", medium_access="tdma", loss_model="physical",
                                tdma_guard=1.0),
}


def _config(scenario: str, over: dict) -> EnvConfig:
    sc = get_scenario(scenario)
    return EnvConfig(scenario=scenario, **{**sc.defaults, **over})


def _margin(policy) -> float:
    n = policy.config.num_vehicles
    if isinstance(policy, SlowLinkConsensus):  # the tuned gains it was built from
        base = ConsensusPolicy.tuned_gains(policy.config)
        return delay_margin(policy.adjacency, np.ones(n) * policy.pinning, base["gamma"],
                            base["coupling"], base["pinning_gain"])
    return policy.margin


def rollout(cfg: EnvConfig, seeds: list[int]) -> list[dict]:
    """One episode per seed of the scripted baseline; the final metrics of each."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        core = Core(cfg, len(seeds))
        policy = make_policy("consensus", cfg)
    obs = core.reset(seeds=seeds)
    policy.reset(seeds)
    while True:
        res = core.step(policy.act_batch(obs))
        obs = res.obs
        if (res.truncated | res.terminated).all():
            break
    out = [core.state.metrics.summary(b) for b in range(len(seeds))]
    for row in out:
        row["policy"] = type(policy).__name__
        row["margin"] = _margin(policy)
    return out


def baseline_rows(seeds: list[int]) -> list[dict]:
    """Table 1: one row per link (module docstring)."""
    cases = [("obstacle-v1", name, over) for name, over in LINKS.items()]
    cases.append(("obstacle-real-v1", "obstacle-real-v1 (fsk tdma, finned, sonar)", {}))
    rows = []
    for scenario, name, over in cases:
        cfg = _config(scenario, over)
        res = rollout(cfg, seeds)
        reform = [r["reform_time"] for r in res if r["formed"] and math.isfinite(r["reform_time"])]
        rows.append(dict(
            link=name, interval_s=schedule_interval(cfg), margin_s=res[0]["margin"],
            policy=res[0]["policy"],
            error_final=float(np.mean([r["formation_error"] for r in res])),
            error_mean=float(np.mean([r["formation_error_mean"] for r in res])),
            formed=sum(bool(r["formed"]) for r in res), episodes=len(res),
            reform_time=float(np.mean(reform)) if reform else math.nan,
            collisions=int(sum(r["collisions"] for r in res))))
    return rows


def step_cost_rows(batch: int, steps: int = 200, repeats: int = 3) -> list[dict]:
    """Table 2: seconds per step of ``batch`` environments (obstacle-v1 after its first event,
    random actions), the best of ``repeats`` interleaved timings of each case (the machine is
    shared)."""
    cases = {"broadcast (today)": {},
             "broadcast + fsk modem, physical loss": dict(modem="micromodem_fsk", loss_model="physical"),
             "tdma fsk, physical loss": LINKS["tdma micromodem_fsk"],
             "slotted_aloha psk, physical loss": dict(modem="psk_5k", medium_access="slotted_aloha",
                                                      loss_model="physical", aloha_p=0.2),
             "broadcast + sonar": dict(sonar_range=50.0)}
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, batch, 9, 2))
    cores = {}
    for name, over in cases.items():
        cores[name] = core = Core(_config("obstacle-v1", {**over, "max_cycles": 10**6}), batch)
        core.reset(seeds=0)
        for _ in range(250):  # past the timed event at t = 20 s
            core.step(np.zeros((batch, 9, 2)))
    best = {name: math.inf for name in cases}
    for _ in range(repeats):
        for name, core in cores.items():
            t0 = time.perf_counter()
            for a in actions:
                core.step(a)
            best[name] = min(best[name], (time.perf_counter() - t0) / steps)
    base = best["broadcast (today)"]
    return [dict(link=name, ms_per_step=1e3 * per, ratio=per / base) for name, per in best.items()]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--cost-only", action="store_true", help="only the step-cost table")
    args = ap.parse_args(argv)
    if not args.cost_only:
        print("link | interval s | margin s | policy | final err m | mean err m | formed | "
              "re-form s | collisions")
    for r in [] if args.cost_only else baseline_rows(list(range(args.seeds))):
        print(f"{r['link']} | {r['interval_s']:.1f} | {r['margin_s']:.2f} | {r['policy']} | "
              f"{r['error_final']:.2f} | {r['error_mean']:.2f} | {r['formed']}/{r['episodes']} | "
              f"{r['reform_time']:.1f} | {r['collisions']}")
    print(f"\nstep cost, B = {args.batch}, obstacle-v1, best of 3 x 200 steps")
    for r in step_cost_rows(args.batch):
        print(f"{r['link']} | {r['ms_per_step']:.3f} ms | x{r['ratio']:.2f}")


if __name__ == "__main__":  # pragma: no cover
    main()
