"""The scripted baseline and the shipped learned agents against the link layer's schedule.

``python -m baselines.experiments.evaluate_link [--seeds 20] [--first 10000] [--out benchmarks/results]``
(about 6 minutes on a shared two-core machine; ``--replot`` redraws from the JSON) writes
``eval_link.json``, ``eval_link.md`` and ``eval_link.png``: formation error (mean over
the episode and final), episodes formed, time to re-form and contacts, as means with 95 %
confidence half-widths (t-based, ``baselines.evaluation.stats``) over the seeds, for

- keep-v1 and reform-v1 (default hull, the v1 information structure): the scripted baseline
  (``baselines.scripted.registry.make_policy("consensus", cfg)``, which switches to
  ``baselines.scripted.slow_link.SlowLinkConsensus`` beyond the gains' delay margin) and the shipped PPO
  model of ``models/<scenario>`` (deterministic, at its own decision period and action mode,
  ``baselines.learning.curves.evaluate_deterministic``), on one grid of link settings:

  1. the ideal broadcast (every control period) and a broadcast every ``message_period``;
  2. TDMA frames from the payload: the PSK modem with 256 bits and the FSK modem with 64, 128
     and 256 bits (``message_bits``; frame = 9 slots of packet duration + guard rounded up to
     control periods);
  3. range: TDMA on the PSK modem with the guard and ``acoustic_max_range`` set for ranges of
     150 m, 1.5 km and 4.5 km (guard = range / 1500 m/s), which is how range enters the
     schedule; the packet loss at the vehicles' true distances (tens of metres) stays
     negligible (``docs/model.md``, section 8);

- obstacle-real-v1 at its settings and with the FSK payload of 64 and 128 bits, and with the
  modem's packets broadcast every control period (no schedule); the scripted baseline only (its
  finned vehicle takes thrust and rudder; the shipped models act in ``action_mode="accel"``
  on the default hull, so their observation layout and actions do not carry over);

- the cost of one step under each link relative to the broadcast step, measured in the same
  run (``baselines.experiments.link_measure.step_cost_rows``).

Every case's x value is the interval between two messages of one sender
(``baselines.scripted.slow_link.schedule_interval``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from pathlib import Path
from typing import Any


from uuv_env import make_config

from baselines.evaluation.compare import summarise
from baselines.scripted.registry import make_policy
from baselines.experiments.link_measure import step_cost_rows
from baselines.scripted.base import run_batched
from baselines.scripted.slow_link import schedule_interval

__all__ = ["GRID", "REAL_GRID", "METRICS", "summarise", "run_case", "evaluate", "write_outputs", "replot",
           "main"]

_TDMA = dict(medium_access="tdma", loss_model="physical")
#: (axis, label, overrides) of the keep-v1 / reform-v1 grid.
GRID: tuple[tuple[str, str, dict], ...] = (
    ("message period", "broadcast", {}),
    *(("message period", f"broadcast every {p:g} s", dict(message_period=float(p)))
      for p in (0.5, 1, 2, 5, 10)),
    ("tdma frame", "psk 256 bit", dict(modem="psk_5k", message_bits=256, **_TDMA)),
    *(("tdma frame", f"fsk {b} bit", dict(modem="micromodem_fsk", message_bits=b, **_TDMA))
      for b in (64, 128, 256)),
    *(("range", f"psk, range {r / 1000:g} km", dict(modem="psk_5k", tdma_guard=r / 1500.0,
                                                      acoustic_max_range=float(r), **_TDMA))
      for r in (150, 1500, 4500)),
)
#: (label, overrides) of obstacle-real-v1 (its own link unless overridden).
REAL_GRID: tuple[tuple[str, dict], ...] = (
    ("fsk broadcast (no schedule)", dict(medium_access="broadcast")),
    ("fsk 64 bit", dict(message_bits=64)),
    ("fsk 128 bit", dict(message_bits=128)),
    ("obstacle-real-v1 (fsk 256 bit)", {}),
)
#: The shipped models (``models/<scenario>``), found from the package, not the working directory.
MODELS = Path(__file__).resolve().parents[2] / "models"
#: Team metrics reported per case.
METRICS = ("formation_error_mean", "formation_error", "formed", "reform_time", "collisions")


def run_case(scenario: str, overrides: dict, seeds: list[int], policy: str,
             max_cycles: int | None = None, models: Path = MODELS) -> dict[str, Any] | None:
    """One case: ``policy`` ``"consensus"`` or ``"learned"`` (None when no model is shipped)."""
    extra = {} if max_cycles is None else {"max_cycles": int(max_cycles)}
    if policy == "consensus":
        cfg = make_config(scenario, **overrides, **extra)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pol = make_policy("consensus", cfg)
        per = run_batched(pol, cfg, seeds).summary
        name = type(pol).__name__
    else:
        folder = models / scenario
        if not (folder / "model.json").exists():
            return None
        from baselines.learning.curves import evaluate_deterministic
        from baselines.learning.train import load_trained

        model, cfg, stats = load_trained(folder)
        cfg = cfg.with_overrides(**overrides, **extra)
        per = evaluate_deterministic(model, cfg, seeds, stats)["per_seed"]
        name = f"PPO models/{scenario}"
    return {"policy": name, "interval_s": schedule_interval(cfg),
            **{m: summarise(per[m]) for m in METRICS if m in per}}


def evaluate(seeds: list[int], max_cycles: int | None = None, learned: bool = True,
             scenarios: tuple[str, ...] = ("keep-v1", "reform-v1"), real: bool = True,
             grid: tuple[tuple[str, str, dict], ...] = GRID) -> list[dict[str, Any]]:
    """Every row of ``grid`` on ``scenarios`` and, with ``real``, of :data:`REAL_GRID`."""
    rows = []
    for sc in scenarios:
        for axis, label, over in grid:
            for policy in ("consensus", "learned") if learned else ("consensus",):
                t0 = time.perf_counter()
                res = run_case(sc, over, seeds, policy, max_cycles)
                if res is not None:
                    rows.append({"scenario": sc, "axis": axis, "link": label, "overrides": over,
                                 "wall_s": time.perf_counter() - t0, **res})
    if real:
        for label, over in REAL_GRID:
            t0 = time.perf_counter()
            res = run_case("obstacle-real-v1", over, seeds, "consensus", max_cycles)
            rows.append({"scenario": "obstacle-real-v1", "axis": "tdma frame", "link": label,
                         "overrides": over, "wall_s": time.perf_counter() - t0, **res})
    return rows


def _cell(stat: dict[str, float], digits: int = 2, scale: float = 1.0) -> str:
    if not math.isfinite(stat["mean"]):
        return "-"
    ci = "" if not math.isfinite(stat["ci95"]) else f" ± {stat['ci95'] * scale:.{digits}f}"
    return f"{stat['mean'] * scale:.{digits}f}{ci}"


def markdown(rows: list[dict[str, Any]], cost: list[dict[str, Any]], seeds: list[int]) -> str:
    """The table of ``eval_link.md``."""
    out = [f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} episodes per row); mean ± 95 % half-width. "
           "Interval: seconds between two messages of one sender. Re-form: mean over formed episodes.",
           "", "| scenario | link | interval s | policy | mean error m | final error m | formed % | "
           "re-form s | contacts |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(f"| {r['scenario']} | {r['link']} | {r['interval_s']:.1f} | {r['policy']} | "
                   f"{_cell(r['formation_error_mean'])} | {_cell(r['formation_error'])} | "
                   f"{_cell(r['formed'], 0, 100.0)} | {_cell(r['reform_time'], 1)} | "
                   f"{_cell(r['collisions'], 1)} |")
    if cost:
        out += ["", "Cost of a step (obstacle-v1 after its first event, random actions, best of 3 x 200 steps)",
                "as a ratio to the broadcast step measured in the same run:", "",
                "| link | B | ms per step | ratio |", "| --- | --- | --- | --- |"]
        out += [f"| {c['link']} | {c['batch']} | {c['ms_per_step']:.3f} | {c['ratio']:.2f} |" for c in cost]
    return "\n".join(out) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Mean formation error and time to re-form against the message interval, per axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_names = ("message period", "tdma frame", "range")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex="col")
    series: dict[tuple[str, str], list[dict[str, Any]]] = {}
    colour: dict[str, str] = {}
    for r in rows:
        kind = "learned" if r["policy"].startswith("PPO") else "scripted"
        series.setdefault((r["scenario"], kind), []).append(r)
    for (sc, kind), rs in sorted(series.items()):
        for col, axis in enumerate(axes_names):
            pts = [r for r in rs if r["axis"] == axis
                   or (axis != "message period" and r["link"] == "broadcast")]
            pts.sort(key=lambda r: r["interval_s"])
            if len(pts) < 2:
                continue
            x = [r["interval_s"] for r in pts]
            for row, key in enumerate(("formation_error_mean", "reform_time")):
                y = [r[key]["mean"] for r in pts]
                e = [0.0 if not math.isfinite(r[key]["ci95"]) else r[key]["ci95"] for r in pts]
                axes[row, col].errorbar(x, y, yerr=e, marker="o" if kind == "scripted" else "s",
                                        ls="-" if kind == "scripted" else "--", capsize=3,
                                        color=colour.setdefault(sc, f"C{len(colour)}"),
                                        label=f"{sc} {kind}")
    for col, axis in enumerate(axes_names):
        axes[0, col].set_title(f"{axis} (first point: broadcast)" if col else axis)
        axes[1, col].set_xlabel("interval between messages of a sender (s)")
        axes[0, col].set_yscale("log")
    axes[0, 0].set_ylabel("mean formation error (m)")
    axes[1, 0].set_ylabel("time to re-form, formed episodes (s)")
    handles: dict[str, Any] = {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), loc="upper center", ncol=len(handles), fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(rows: list[dict[str, Any]], cost: list[dict[str, Any]], seeds: list[int],
                  out: Path, stem: str = "eval_link") -> tuple[Path, Path, Path]:
    """``<stem>.json``, ``<stem>.md`` and ``<stem>.png`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = out / f"{stem}.json", out / f"{stem}.md", out / f"{stem}.png"
    paths[0].write_text(json.dumps({"seeds": seeds, "rows": rows, "step_cost": cost}, indent=1) + "\n")
    paths[1].write_text(markdown(rows, cost, seeds))
    plot(rows, paths[2])
    return paths


def replot(out: Path, stem: str = "eval_link") -> Path:
    """Redraw ``<stem>.png`` and ``<stem>.md`` from ``<stem>.json`` (no rollouts)."""
    data = json.loads((out / f"{stem}.json").read_text())
    (out / f"{stem}.md").write_text(markdown(data["rows"], data["step_cost"], data["seeds"]))
    plot(data["rows"], out / f"{stem}.png")
    return out / f"{stem}.png"


def main(argv: list[str] | None = None) -> tuple[Path, Path, Path]:
    ap = argparse.ArgumentParser(prog="python -m baselines.experiments.evaluate_link",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    ap.add_argument("--max-cycles", type=int, default=None, help="shorter episodes (a smoke run)")
    ap.add_argument("--no-learned", action="store_true")
    ap.add_argument("--no-cost", action="store_true")
    ap.add_argument("--replot", action="store_true", help="redraw the table and plot from the JSON")
    args = ap.parse_args(argv)
    if args.replot:
        replot(args.out)
        stem = args.out / "eval_link"
        return stem.with_suffix(".json"), stem.with_suffix(".md"), stem.with_suffix(".png")
    import torch

    torch.set_num_threads(1)
    seeds = list(range(args.first, args.first + args.seeds))
    rows = evaluate(seeds, args.max_cycles, learned=not args.no_learned)
    cost = [] if args.no_cost else [
        {**c, "batch": b} for b in (64, 1) for c in step_cost_rows(b)]
    paths = write_outputs(rows, cost, seeds, args.out)
    print(paths[1].read_text())
    return paths


if __name__ == "__main__":  # pragma: no cover
    main()
