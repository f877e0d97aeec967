"""Evaluate the delayed consensus baseline: keep-v0 delay / packet-loss sweep and obstacle-v0.

Run (both parts, 10 seeds, every delay x loss pair)::

    python -m baselines.experiments.evaluate_consensus --seeds 10 --pinned both --grid full \
        --out benchmarks/results/eval_consensus.json

Every cell is one batched ``Core`` with B = number of seeds (``baselines.scripted.base.run_batched``).

**keep-v0** (defaults except the communication settings): formation error (RMS slot error of
the centres, m) averaged over the episode and at its end, for constant delays of
``0, 0.25, 0.5, 0.75, 1, 1.5 x tau*`` (tau* = ``delay_margin`` of the tuned gains on the
scenario's graph) and packet loss 0, 0.1, 0.3, 0.5, for both controller variants. The env
rounds a delay up to whole control periods (0.1 s), so the realised delay is also reported.
``--grid cross`` (default) runs the delays at zero loss and the losses at 0.5 tau*;
``--grid full`` runs every pair. ``--pinned leader`` (or ``both``) repeats the sweep with only
vehicle 0 pinned, where the formation is held by the delayed links.

The sweeps that chose ``ConsensusPolicy.TUNED`` with this module, and their figures, are in
``docs/experiments.md`` ("Consensus gains on the default vehicle").

**obstacle-v0** (defaults, scripted policy = tuned consensus + ``ObstacleAvoidance``):
collisions, whether the formation is formed at the end, ``reform_time`` from the env's reform
trigger (t = 115 s), the time from *obstacles cleared* (every hull past the obstacles' far
side; measured from the true positions, by the evaluator only) until the formation error last
fell below the ``formed_threshold``, path length, minimum separation, minimum obstacle
clearance (vehicle centre to obstacle surface).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.env import make_config

from baselines.scripted.registry import scripted_policy
from baselines.scripted.consensus import VARIANTS, ConsensusPolicy
from baselines.scripted.base import run_batched

DELAY_FACTORS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5)
LOSSES = (0.0, 0.1, 0.3, 0.5)


#: Gains for the leader-only pinning sweep (``--pinned leader``): there the formation is held
#: by the links (how they were chosen: docs/experiments.md).
LEADER_GAINS = dict(gamma=1.0, coupling=0.1, pinning_gain=2.0)


def keep_cell(factor: float, loss: float, variant: str, seeds: list[int],
              tau_star: float, gains: dict[str, Any] | None = None,
              **overrides: Any) -> dict[str, Any]:
    """One keep-v0 cell: constant delay ``factor * tau_star`` (0 = none) and loss ``loss``."""
    comm = dict(delay="none") if factor == 0 else dict(delay="constant",
                                                        delay_time=factor * tau_star)
    cfg = make_config("keep-v0", packet_loss=loss, **comm, **overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # 1.5 tau* is beyond the margin on purpose
        pol = ConsensusPolicy.tuned(cfg, variant=variant, **(gains or {}))
    run = run_batched(pol, cfg, seeds)
    s = run.summary
    last = run.time > run.time[-1] - 10.0
    return dict(
        delay_factor=factor, delay_s=factor * tau_star,
        realised_delay_s=cfg.delay_steps_max * cfg.control_period, packet_loss=loss,
        variant=variant, seeds=len(seeds),
        error_mean=float(np.mean(s["formation_error_mean"])),
        error_mean_std=float(np.std(s["formation_error_mean"])),
        error_final=float(np.mean(s["formation_error"])),
        error_final_max=float(np.max(s["formation_error"])),
        error_last10s_rms=float(np.sqrt(np.mean(run.formation_error[last] ** 2))),
        terminated=int(np.sum(run.terminated)), wall_s=run.wall_time,
    )


def keep_sweep(seeds: list[int], grid: str = "cross", pinned: str = "all",
               **overrides: Any) -> dict[str, Any]:
    """The keep-v0 table (see the module docstring). ``pinned="leader"``: only vehicle 0 is
    pinned to the reference (positions), with :data:`LEADER_GAINS`."""
    gains: dict[str, Any] = {}
    if pinned == "leader":
        overrides, gains = {**overrides, "pinned": (0,)}, dict(LEADER_GAINS)
    cfg = make_config("keep-v0", **overrides)
    tau_star = ConsensusPolicy.tuned(cfg, warn=False, **gains).margin
    pairs = [(f, lo) for f in DELAY_FACTORS for lo in LOSSES] if grid == "full" else \
        [(f, 0.0) for f in DELAY_FACTORS] + [(0.5, lo) for lo in LOSSES if lo > 0]
    rows = [keep_cell(f, lo, v, seeds, tau_star, gains, **overrides)
            for v in VARIANTS for f, lo in pairs]
    return dict(tau_star=tau_star, pinned=pinned, gains={**ConsensusPolicy.TUNED, **gains},
                rows=rows)


def obstacle_eval(seeds: list[int], **overrides: Any) -> dict[str, Any]:
    """obstacle-v0 with the scripted policy (see the module docstring)."""
    cfg = make_config("obstacle-v0", **overrides)
    pol = scripted_policy(cfg)
    run = run_batched(pol, cfg, seeds, record_positions=True)
    s, pos, t = run.summary, run.positions, run.time
    from uuv_env.scenarios import get_scenario
    ob = np.asarray(get_scenario("obstacle-v0").obstacles, float)
    hull = 0.5 * cfg.params.length
    far_side = float(np.max(ob[:, 0] + ob[:, 2])) + hull
    cleared_step = np.argmax(np.all(pos[..., 0] > far_side, axis=-1), axis=0)  # (B,)
    above = run.formation_error >= cfg.formed_threshold  # (T, B)
    last_above = np.array([np.flatnonzero(above[:, b]).max() if above[:, b].any() else -1
                           for b in range(above.shape[1])])
    formed_at = t[np.minimum(last_above + 1, len(t) - 1)]
    after_clear = np.maximum(formed_at - t[cleared_step], 0.0)
    after_clear = np.where(s["formed"], after_clear, np.nan)
    clear = np.hypot(pos[..., None, 0] - ob[:, 0], pos[..., None, 1] - ob[:, 1]) - ob[:, 2]
    per = dict(
        collisions=s["collisions"].tolist(), formed=s["formed"].tolist(),
        reform_time_after_trigger_s=s["reform_time"].tolist(),
        reform_time_after_cleared_s=after_clear.tolist(),
        obstacles_cleared_at_s=t[cleared_step].tolist(),
        path_length_total_m=s["path_length_total"].tolist(),
        reform_path_length_m=s["reform_path_length"].tolist(),
        min_separation_m=s["min_separation_episode"].tolist(),
        min_centre_to_obstacle_surface_m=clear.min(axis=(0, 2, 3)).tolist(),
        final_error_m=s["formation_error"].tolist(),
    )

    def stat(key: str) -> dict[str, float]:
        x = np.asarray(per[key], float)
        return dict(mean=float(np.nanmean(x)), min=float(np.nanmin(x)), max=float(np.nanmax(x)))

    summary = {k: stat(k) for k in per if k not in ("collisions", "formed")}
    summary["collisions_total"] = int(np.sum(per["collisions"]))
    summary["formed_fraction"] = float(np.mean(per["formed"]))
    return dict(seeds=len(seeds), per_episode=per, summary=summary, wall_s=run.wall_time,
                episodes_per_second=run.episodes_per_second)


def _print_keep(res: dict[str, Any]) -> None:
    print(f"keep-v0 (pinned {res['pinned']}): tau* = {res['tau_star']:.3f} s, "
          f"gains {res['gains']}")
    print(f"{'variant':8} {'x tau*':>6} {'delay s':>8} {'loss':>5} {'mean m':>8} {'final m':>8} "
          f"{'last10s':>8}")
    for r in res["rows"]:
        print(f"{r['variant']:8} {r['delay_factor']:6.2f} {r['realised_delay_s']:8.2f} "
              f"{r['packet_loss']:5.2f} {r['error_mean']:8.3f} {r['error_final']:8.3f} "
              f"{r['error_last10s_rms']:8.3f}")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--grid", choices=("cross", "full"), default="cross")
    ap.add_argument("--part", choices=("all", "keep", "obstacle"), default="all")
    ap.add_argument("--pinned", choices=("all", "leader", "both"), default="all",
                    help="keep-v0 pinning: the scenario default (all) or the leader only")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    out: dict[str, Any] = {}
    t0 = time.perf_counter()
    if args.part in ("all", "keep"):
        for pinned in (("all", "leader") if args.pinned == "both" else (args.pinned,)):
            key = "keep" if pinned == "all" else "keep_leader"
            out[key] = keep_sweep(seeds, args.grid, pinned)
            _print_keep(out[key])
    if args.part in ("all", "obstacle"):
        out["obstacle"] = obstacle_eval(seeds)
        print("obstacle-v0:", json.dumps(out["obstacle"]["summary"], indent=1))
    out["wall_s"] = time.perf_counter() - t0
    if args.out is not None:
        import sys
        sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
        try:
            from common import machine_info
            out = {"machine": machine_info(), **out}
        except ImportError:
            pass
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1, default=float) + "\n")
        print("wrote", args.out)
    return out


if __name__ == "__main__":
    main()
