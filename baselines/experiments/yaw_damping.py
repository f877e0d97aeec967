"""The predictor's yaw damping gain against the formation error, per v2 scenario and delay.

Run (20 seeds per cell from 1000; JSON and markdown in ``benchmarks/results/``)::

    python -m baselines.experiments.yaw_damping --seeds 20

For every scenario, gain ``k`` (``baselines.scripted.predictor.PredictorPinning``'s
``yaw_damping``, m/s per rad/s; 0 is the law without it) and constant delay, one batched episode
per seed with ``make_policy("predictor", config, yaw_damping=k)`` (IACO assigns the slots where a
scenario re-forms, as in the evaluation grid). Reported per cell: the episode-mean formation
error with its Student-t 95 % half-width, the fraction formed at the end, the reform path over
the formed episodes and the collisions per episode. The chosen default is
:data:`baselines.scripted.predictor.YAW_DAMPING`.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.env import make_config

from baselines.evaluation.stats import mean_ci95
from baselines.experiments.cells import run_cells, run_meta
from baselines.scripted.base import run_batched
from baselines.scripted.registry import make_policy

SCENARIOS = ("keep-v2", "reform-v2", "obstacle-v2")
GAINS = (0.0, 0.25, 0.5, 1.0)
DELAYS = (0.0, 1.0, 2.0, 4.0)
OUT = Path("benchmarks/results")


def cell(scenario: str, gain: float, delay: float, seeds: list[int]) -> dict[str, Any]:
    """The predictor with ``yaw_damping=gain`` on ``scenario`` at a constant ``delay`` (s; 0: none)."""
    comm: dict[str, Any] = (dict(delay="none") if delay == 0.0
                            else dict(delay="constant", delay_time=float(delay)))
    if scenario.startswith(("reform", "obstacle")):
        import baselines.assignment  # noqa: F401  (registers the "iaco" planner)

        comm["planner"] = "iaco"
    cfg = make_config(scenario, **comm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the consensus margin the gains warn
        law = make_policy("predictor", cfg, yaw_damping=gain)
    s = run_batched(law, cfg, seeds).summary
    err, half, _ = mean_ci95(s["formation_error_mean"])
    path = s["reform_path_length"][np.isfinite(s["reform_path_length"])]
    return dict(scenario=scenario, yaw_damping=gain, delay_s=delay, seeds=len(seeds),
                error_mean=err, error_ci95=half, formed=float(np.mean(s["formed"])),
                reform_path=float(path.mean()) if path.size else None,
                collisions=float(np.mean(s["collisions"])))


def markdown(rows: list[dict[str, Any]]) -> str:
    """One table per scenario: a row per gain, a column per delay (error ± CI, formed)."""
    out = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        sel = [r for r in rows if r["scenario"] == sc]
        delays = list(dict.fromkeys(r["delay_s"] for r in sel))
        head = " | ".join("none" if d == 0 else f"{d:g} s" for d in delays)
        out += [f"### {sc}", "", f"| yaw damping (m/s per rad/s) | {head} |",
                "| --- |" + " --- |" * len(delays)]
        for g in dict.fromkeys(r["yaw_damping"] for r in sel):
            cells = []
            for d in delays:
                r = next(x for x in sel if x["yaw_damping"] == g and x["delay_s"] == d)
                path = "" if r["reform_path"] is None else f", path {r['reform_path']:.0f} m"
                cells.append(f"{r['error_mean']:.3f} ± {r['error_ci95']:.3f} m, formed "
                             f"{r['formed']:.2f}{path}")
            out.append(f"| {g:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="episodes per cell (seeds 1000, 1001, ...)")
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--gains", nargs="+", type=float, default=list(GAINS))
    ap.add_argument("--delays", nargs="+", type=float, default=list(DELAYS), help="seconds; 0: none")
    ap.add_argument("--out", type=Path, default=OUT, help="output folder (default benchmarks/results)")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds={args.seeds}: expected at least 1 episode per cell")
    bad = [g for g in args.gains if not (np.isfinite(g) and g >= 0)]
    if bad:
        ap.error(f"--gains {bad}: expected finite gains >= 0 (m/s per rad/s)")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    grid = [(sc, g, d) for sc in args.scenarios for g in args.gains for d in args.delays]
    rows, wall = run_cells(grid, lambda sc, g, d: cell(sc, g, d, seeds), lambda e, r: (
        f"{e[0]} k={e[1]:g} delay {e[2]:g} s: error {r['error_mean']:.3f} m, formed {r['formed']:.2f}"))
    args.out.mkdir(parents=True, exist_ok=True)
    meta = run_meta("baselines.experiments.yaw_damping", argv, wall, seeds=seeds)
    (args.out / "yaw_damping.json").write_text(json.dumps(dict(meta=meta, rows=rows), indent=1))
    (args.out / "yaw_damping.md").write_text(markdown(rows))
    print(markdown(rows))


if __name__ == "__main__":
    main()
