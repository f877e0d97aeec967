"""The scripted baseline against the effective delay and packet loss, v0 beside v1.

Run (10 seeds per cell; JSON, markdown and a plot in ``benchmarks/results/``)::

    python -m baselines.experiments.evaluate_information --seeds 10

For every scenario (keep, reform, obstacle; v0 and v1), every effective delay factor
``0, 0.5, 1, 1.5`` of the baseline's delay margin tau* (eq. 5-6 on the scenario's graph and
pinning with the gains :meth:`ConsensusPolicy.tuned` uses there) and every packet-loss rate
``0, 0.3``, one batched episode per seed with the scripted baseline (tuned consensus +
avoidance, ``baselines.scripted.registry.make_policy("consensus")``). Delays are constant and chosen by
:func:`baselines.scripted.consensus.constant_delay_for` so that the *effective* delay (rounded up to
control periods plus half a period of zero-order hold, :func:`effective_delay`) is nearest to
the factor; factor 0 means no delay (effective T/2). Reported per cell: the effective delay and
its ratio to tau*, episode-mean and final formation error, the fraction formed at the end,
time to re-form and reform path length (mean over the episodes that formed), collisions, and
``reassigned`` (obstacle scenarios).

In v0 every vehicle observes its own slot error, so the error barely depends on the links; in
v1 only the leaders do, and the followers' error follows the delay.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.env import make_config

from baselines.experiments.cells import run_cells, run_meta
from baselines.scripted.consensus import ConsensusPolicy, constant_delay_for, effective_delay
from baselines.scripted.registry import make_policy
from baselines.scripted.base import run_batched

SCENARIOS = ("keep-v0", "keep-v1", "reform-v0", "reform-v1", "obstacle-v0", "obstacle-v1")
FACTORS = (0.0, 0.5, 1.0, 1.5)
LOSSES = (0.0, 0.3)
OUT = Path("benchmarks/results")


def margin_of(scenario: str) -> float:
    """tau* (s) of the scripted baseline's gains on ``scenario``'s graph and pinning."""
    cfg = make_config(scenario)
    return ConsensusPolicy.tuned(cfg, warn=False).margin


def cell(scenario: str, factor: float, loss: float, seeds: list[int]) -> dict[str, Any]:
    """One grid cell: the baseline on ``scenario`` at ``factor`` x tau* effective, ``loss``."""
    tau = margin_of(scenario)
    base = make_config(scenario)
    if factor == 0.0:
        comm: dict[str, Any] = dict(delay="none")
    else:
        comm = dict(delay="constant", delay_time=constant_delay_for(factor * tau, base.control_period))
    cfg = make_config(scenario, packet_loss=loss, **comm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the margin the controller warns, as it should
        run = run_batched(make_policy("consensus", cfg), cfg, seeds)
    s = run.summary
    formed = s["formed"].astype(bool)

    def mean_formed(key: str) -> float | None:
        vals = np.asarray(s[key], float)[formed]
        return float(np.mean(vals)) if vals.size else None

    eff = effective_delay(cfg)
    return dict(scenario=scenario, factor=factor, loss=loss, delay=cfg.delay_seconds if factor else 0.0,
                effective_delay=eff, effective_ratio=eff / tau, tau_star=tau,
                error_mean=float(np.mean(s["formation_error_mean"])),
                error_mean_std=float(np.std(s["formation_error_mean"])),
                error_final=float(np.mean(s["formation_error"])),
                formed=float(np.mean(formed)), reform_time=mean_formed("reform_time"),
                reform_path_length=mean_formed("reform_path_length"),
                collisions=float(np.mean(s["collisions"])),
                reassigned=float(np.mean(s["reassigned"])), seeds=len(seeds),
                wall_time=run.wall_time)


def _fmt(v, digits=2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| scenario | effective delay (x tau*) | loss | error mean (m) | final (m) | formed | "
             "time to re-form (s) | reform path (m) | collisions | reassigned |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['effective_delay']:.2f} s ({r['effective_ratio']:.2f}) | "
            f"{r['loss']:.1f} | {r['error_mean']:.3f} ± {r['error_mean_std']:.3f} | "
            f"{r['error_final']:.3f} | {r['formed']:.1f} | {_fmt(r['reform_time'], 1)} | "
            f"{_fmt(r['reform_path_length'], 0)} | {r['collisions']:.1f} | {r['reassigned']:.1f} |")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = ("keep", "reform", "obstacle")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, kind in zip(axes, kinds):
        for ver, style in (("v0", "--"), ("v1", "-")):
            for loss, marker in zip(LOSSES, ("o", "s")):
                sel = [r for r in rows if r["scenario"] == f"{kind}-{ver}" and r["loss"] == loss]
                if not sel:
                    continue
                ax.plot([r["effective_ratio"] for r in sel], [r["error_mean"] for r in sel],
                        style, marker=marker, label=f"{kind}-{ver}, loss {loss}")
        ax.set_title(kind)
        ax.set_xlabel("effective delay / tau*")
        ax.set_ylabel("episode-mean formation error (m)")
        ax.axvline(1.0, color="grey", lw=0.8)
        ax.legend(fontsize=7)
    fig.suptitle("scripted baseline: formation error vs effective delay (10 seeds per point)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--factors", nargs="+", type=float, default=list(FACTORS))
    ap.add_argument("--losses", nargs="+", type=float, default=list(LOSSES))
    ap.add_argument("--out", type=Path, default=OUT, help="output folder (default benchmarks/results)")
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    grid = [(sc, f, lo) for sc in args.scenarios for f in args.factors for lo in args.losses]
    rows, wall = run_cells(grid, lambda sc, f, lo: cell(sc, f, lo, seeds), lambda e, r: (
        f"{e[0]} x{e[1]} loss {e[2]}: error {r['error_mean']:.3f} m, formed {r['formed']:.1f}, "
        f"collisions {r['collisions']:.1f}"))
    args.out.mkdir(parents=True, exist_ok=True)
    meta = run_meta("baselines.experiments.evaluate_information", argv, wall)
    (args.out / "eval_information.json").write_text(json.dumps(dict(meta=meta, rows=rows), indent=1))
    (args.out / "eval_information.md").write_text(markdown(rows))
    plot(rows, args.out / "eval_information.png")
    print(markdown(rows))


if __name__ == "__main__":
    main()
