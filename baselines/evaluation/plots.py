"""Output of :mod:`baselines.evaluation.evaluate`: statistics, tables (CSV, markdown) and plots.

**Metrics per episode** (``METRICS``): formation error (RMS slot error; episode mean, final);
reform path length (total over vehicles; world and formation frame) and time to re-form, from
the last reform trigger (reset in keep-v0 and reform-v0, t = 115 s in obstacle-v0) until the
error last fell below ``formed_threshold``, NaN if not formed at the end (averaged over formed
episodes; ``formed`` = fraction); collisions; minimum separation; control effort = mean over
steps and vehicles of |clip(a)|^2 (normalised action, in [0, 2]); ``planned_cost`` = task cost
(m) of the last plan (the straight-line assignment the planner chose from what the leader
knew).

Statistics: mean and t-based 95 % confidence interval of the finite per-episode values
(:func:`summarize`); one table row per (scenario, comm setting, policy) (:func:`table_rows`).
Tables: ``results.md`` has every metric (:func:`report`); the printed table (:func:`terminal_report`)
has the headline ones and fits 120 columns. Both show ``-`` where a metric does not apply (the
reform metrics in a scenario without a reform event, :func:`applies`); the CSV keeps every value.

Plots (matplotlib Agg on private figures; pyplot is never used), per scenario:

- ``trajectories_<scenario>.png``: the first seed's trajectories of every policy at one comm
  setting (``default`` if evaluated), drawn with :func:`uuv_env.render.plot_trajectories` like
  the paper's Fig. 5 and 7 (colour = sub-formation, circle = start, triangle = end, squares =
  final slots);
- ``formation_error_<scenario>.png``: formation error over time per policy (median over seeds,
  25-75 % band shaded), one panel per comm setting, log scale, the formed threshold dashed;
- ``metrics_vs_delay_<scenario>.png``: every metric against the configured maximum delay,
  mean with the 95 % CI as error bars, one line per policy (and packet loss, if several).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uuv_env.render import plot_trajectories

from baselines.evaluation.stats import mean_ci95

__all__ = ["METRICS", "error_row", "summarize", "table_rows", "to_markdown", "write_csv", "report",
           "applies", "compact_table", "terminal_report", "write_outputs",
           "planner_report", "write_plots", "has_reform_event", "plot_metrics", "plot_trajectory_grid",
           "plot_error_over_time",
           "plot_metrics_vs_delay"]

#: metric key -> column title (units)
METRICS: dict[str, str] = {
    "formation_error_mean": "formation error, mean (m)",
    "formation_error_final": "formation error, final (m)",
    "reform_path_length": "reform path, world (m)",
    "reform_path_length_rel": "reform path, formation frame (m)",
    "reform_time": "time to re-form (s)",
    "formed": "formed at end (fraction)",
    "collisions": "collisions",
    "min_separation": "min separation (m)",
    "control_effort": "control effort (mean squared normalised action)",
    "planned_cost": "planned assignment cost (m)",
}


# ------------------------------------------------------------------ statistics and tables
def error_row(scenario: str, comm: str, max_delay_s: float, loss: float, policy: str,
              error: BaseException) -> dict[str, Any]:
    """An evaluation table row for a policy that failed: identifiers, NaN metrics (n = 0) and
    ``error`` (the exception's type and message)."""
    row: dict[str, Any] = dict(scenario=scenario, comm=comm, policy=policy,
                               max_delay_s=round(max_delay_s, 4), realised_delay_s=math.nan,
                               packet_loss=loss, episodes=0, terminated=0, learning_budget="")
    for key in METRICS:
        row.update({f"{key}_mean": math.nan, f"{key}_ci95": math.nan, f"{key}_n": 0})
    row["error"] = f"{type(error).__name__}: {error}"
    return row


def summarize(values: np.ndarray) -> tuple[float, float, int]:
    """Mean, t-based 95 % CI half-width and count of the finite ``values`` (NaN if none): the
    one convention, :func:`baselines.evaluation.stats.mean_ci95`."""
    return mean_ci95(values)


def table_rows(cells: Sequence[Any]) -> list[dict[str, Any]]:
    """One row per cell: identifiers, then ``<metric>_mean``, ``_ci95`` and ``_n``."""
    rows = []
    for c in cells:
        row: dict[str, Any] = dict(scenario=c.scenario, comm=c.comm.name, policy=c.policy,
                                   max_delay_s=round(c.comm.max_delay_s, 4),
                                   realised_delay_s=round(c.realised_delay_s, 4),
                                   packet_loss=c.comm.loss, episodes=len(c.episodes["formed"]),
                                   terminated=c.terminated, learning_budget=getattr(c, "budget", ""))
        for key in METRICS:
            m, h, n = summarize(c.episodes[key])
            row.update({f"{key}_mean": m, f"{key}_ci95": h, f"{key}_n": n})
        rows.append(row)
    return rows


#: metrics measured from a reform trigger: they apply only where the scenario has a reform event
REFORM_METRICS = ("reform_path_length", "reform_path_length_rel", "reform_time")


def applies(row: dict[str, Any], key: str) -> bool:
    """Whether metric ``key`` means anything in ``row``'s scenario: the reform metrics only in
    a scenario with a reform event (:func:`has_reform_event`; keep-v1 never re-forms, and its
    "reform path" would be the path sailed until the error first settled)."""
    return key not in REFORM_METRICS or has_reform_event(row["scenario"])


def _cell(row: dict[str, Any], key: str) -> str:
    m, h, n = row[f"{key}_mean"], row[f"{key}_ci95"], row[f"{key}_n"]
    if n == 0 or not applies(row, key):
        return "-"
    digits = 2 if abs(m) < 100 else 1
    txt = f"{m:.{digits}f}" + (f" ± {h:.{digits}f}" if math.isfinite(h) else "")
    return txt + (f" ({n}/{row['episodes']})" if n < row["episodes"] else "")


def to_markdown(rows: Sequence[dict[str, Any]], metrics: Sequence[str] = tuple(METRICS)) -> str:
    """A markdown table: mean ± 95 % CI (k/n = episodes with a finite value when not all), and
    a last column with each learned policy's training budget when any row has one."""
    budget = any(r.get("learning_budget") for r in rows)
    head = ["scenario", "comm", "policy"] + [METRICS[k] for k in metrics]
    head += ["learning budget"] if budget else []
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        extra = [r.get("learning_budget") or "-"] if budget else []
        lines.append("| " + " | ".join([r["scenario"], r["comm"], f"`{r['policy']}`"]
                                       + [_cell(r, k) for k in metrics] + extra) + " |")
    return "\n".join(lines)


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Rows as CSV (header = the keys of the first row)."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def report(rows: Sequence[dict[str, Any]], notes: Sequence[str], seeds: Sequence[int]) -> str:
    """The ``results.md`` report: a header line, the table of every metric, the notes."""
    text = (f"Mean ± 95 % CI (t) over {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}); "
            "(k/n): episodes with a finite value (reform metrics need a formed end); -: no value, "
            "or a metric that does not apply (the reform metrics where the scenario has no reform "
            "event).\n\n")
    return text + to_markdown(rows) + "".join(f"\n\nNote: {n}" for n in notes)


#: The printed table's columns: (title, metric, with the 95 % CI).
COMPACT_COLUMNS: tuple[tuple[str, str, bool], ...] = (
    ("error (m)", "formation_error_mean", True), ("final (m)", "formation_error_final", False),
    ("formed", "formed", False), ("path (m)", "reform_path_length", True),
    ("time (s)", "reform_time", True), ("coll.", "collisions", False))

COMPACT_LEGEND = ("error: episode-mean formation error; final: at the end; formed: episodes formed at the "
                  "end; path, time: reform path (world) and time to re-form, over the formed episodes; "
                  "coll.: collisions per episode; -: does not apply or no value.")


def _number(value: float, ci: float | None = None) -> str:
    """``value`` (and `` ± ci``) with 2 decimals below 10, 1 below 100, none above."""
    digits = 2 if abs(value) < 10 else 1 if abs(value) < 100 else 0
    text = f"{value:.{digits}f}"
    return text + (f" ± {ci:.{digits}f}" if ci is not None and math.isfinite(ci) else "")


def _compact_cell(row: dict[str, Any], key: str, ci: bool) -> str:
    m, h, n = row[f"{key}_mean"], row[f"{key}_ci95"], row[f"{key}_n"]
    if n == 0 or not applies(row, key) or not math.isfinite(m):
        return "-"
    if key == "formed":
        return f"{round(m * n)}/{row['episodes']}"
    return _number(m, h if ci else None)


def _elide(text: str, width: int) -> str:
    """``text`` shortened to ``width`` characters by an ellipsis in the middle."""
    if len(text) <= width:
        return text
    tail = (width - 1) * 2 // 3
    return text[:width - 1 - tail] + "…" + text[len(text) - tail:]


def compact_table(rows: Sequence[dict[str, Any]], width: int = 120) -> str:
    """The headline metrics (:data:`COMPACT_COLUMNS`) as plain text, one block per scenario,
    at most ``width`` columns wide: a policy label too long for the rest is shortened in the
    middle (``results.md`` has it whole). A row whose policy failed says so in the first column."""
    titles = ["comm", "policy"] + [t for t, _, _ in COMPACT_COLUMNS]
    body = {}
    for i, r in enumerate(rows):
        cells = [_compact_cell(r, key, ci) for _, key, ci in COMPACT_COLUMNS]
        if r.get("error"):
            cells[0] = "failed"
        body[i] = [r["comm"], r["policy"], *cells]
    widths = [max([len(t)] + [len(c[k]) for c in body.values()]) for k, t in enumerate(titles)]
    gap = 2
    spare = width - (sum(widths) + gap * (len(widths) - 1))
    if spare < 0:
        widths[1] = max(len(titles[1]), widths[1] + spare, 12)
    right = [False, False] + [True] * len(COMPACT_COLUMNS)

    def line(cells: Sequence[str]) -> str:
        out = [(c.rjust(w) if r else c.ljust(w)) for c, w, r in zip(cells, widths, right)]
        return (" " * gap).join(out).rstrip()

    lines: list[str] = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        if lines:
            lines.append("")
        note = "" if has_reform_event(sc) else " (no reform event: no reform path or time)"
        lines += [sc + note, line(titles), line(["-" * w for w in widths])]
        for i, r in enumerate(rows):
            if r["scenario"] == sc:
                cells = list(body[i])
                cells[1] = _elide(cells[1], widths[1])
                lines.append(line(cells))
    return "\n".join(lines)


def terminal_report(rows: Sequence[dict[str, Any]], notes: Sequence[str], seeds: Sequence[int],
                 width: int = 120, full: Path | None = None) -> str:
    """The report printed by ``baselines.evaluation.evaluate``: a header, :func:`compact_table`,
    its legend and the notes, every line at most ``width`` columns (``full``: the file with
    the wide table of every metric, named in the header)."""
    import textwrap

    def wrap(text: str) -> str:
        return textwrap.fill(text, width, subsequent_indent="  ", break_on_hyphens=False,
                             break_long_words=False)

    head = f"Mean ± 95 % CI (t) over {len(seeds)} seeds ({seeds[0]}..{seeds[-1]})"
    head += f"; every metric: {full}." if full is not None else "."
    parts = [wrap(head), "", compact_table(rows, width), "", wrap(COMPACT_LEGEND)]
    parts += [wrap(f"Note: {n}") for n in notes]
    return "\n".join(parts)


def write_outputs(cells: Sequence[Any], rows: Sequence[dict[str, Any]], notes: Sequence[str],
                  seeds: Sequence[int], out: Path, plots: bool = True) -> list[Path]:
    """``results.csv``, ``results.md``, ``episodes.json`` (every per-episode value) and, with
    ``plots``, the plots of :func:`write_plots` into ``out``; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "results.csv")
    (out / "results.md").write_text(report(rows, notes, seeds) + "\n")
    episodes = [dict(scenario=c.scenario, comm=c.comm.name, policy=c.policy, seeds=list(seeds),
                     **{k: v.tolist() for k, v in c.episodes.items()}) for c in cells]
    (out / "episodes.json").write_text(json.dumps(episodes, default=float) + "\n")
    files = [out / "results.csv", out / "results.md", out / "episodes.json"]
    return files + (write_plots(cells, rows, out, seed=seeds[0]) if plots else [])


def planner_report(res: Any, path: Path, seeds: Sequence[int], command: str = "",
                   max_cycles: int | None = None) -> list[Path]:
    """benchmarks/results/eval_planners.json and .md (planner mode, in the simulator)."""
    keys = ("planned_cost", "reform_path_length_rel", "reform_path_length", "reform_time",
            "formed", "formation_error_final", "collisions", "min_separation")
    info: dict[str, Any] = {}
    try:
        import sys

        sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
        from common import machine_info
        info = machine_info()
    except ImportError:
        pass
    data = dict(machine=info, command=command, seeds=list(seeds), max_cycles=max_cycles,
                wall_s=res.wall_s, notes=res.notes, rows=res.rows,
                per_episode=[dict(scenario=c.scenario, comm=c.comm.name, policy=c.policy,
                                  **{k: c.episodes[k].tolist() for k in keys}) for c in res.cells])
    path.parent.mkdir(parents=True, exist_ok=True)
    jpath, mpath = path.with_suffix(".json"), path.with_suffix(".md")
    jpath.write_text(json.dumps(data, indent=1, default=float) + "\n")
    mpath.write_text(
        "# Consensus controller with each planner, in the simulator\n\n"
        f"`{command}`: seeds {seeds[0]}..{seeds[-1]}, the default comm setting, episodes of "
        f"{max_cycles} steps (0.1 s). Planned cost: the task cost (sum of straight-line "
        "distances, m) of the assignment the planner chose from what the leader knew. Reform "
        "path: total distance the vehicles travelled from the reform trigger (reset in "
        "reform-v0; t = 115 s in obstacle-v0, where every planner shares the reset plan of "
        "`--reset-planner`, exact by default) until the formation error last fell below "
        "`formed_threshold`, in the formation frame (what the assignment minimises) and in the "
        "world (includes the formation's own motion); time to re-form over the same interval; "
        "averaged over the episodes formed at the end (k/n if not all). Mean ± 95 % CI (t). "
        f"Wall time {res.wall_s:.0f} s.\n\n"
        + to_markdown(res.rows, keys) + "\n")
    return [jpath, mpath]





def new_figure(w: float, h: float) -> Figure:
    """A private (non-pyplot) Agg figure of w x h inches."""
    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _grid(k: int, cols: int) -> tuple[int, int]:
    cols = max(1, min(cols, k))
    return math.ceil(k / cols), cols


def plot_trajectory_grid(cells: Sequence[Any], path: Path, comm: str | None = None,
                         seed: int | None = None) -> Path:
    """Trajectories of the first seed (``seed``, named in the title), one panel per policy, for
    comm setting ``comm``."""
    names = [c.comm.name for c in cells]
    comm = comm or ("default" if "default" in names else names[0])
    chosen = [c for c in cells if c.comm.name == comm and c.trajectory is not None]
    rows, cols = _grid(len(chosen), 3)
    fig = new_figure(5.2 * cols, 4.4 * rows)
    for k, c in enumerate(chosen):
        ax = fig.add_subplot(rows, cols, k + 1)
        plot_trajectories(ax, c.trajectory, group=c.group, obstacles=c.obstacles,
                          slots_final=c.slots)
        ax.set_title(f"{c.policy}\nfinal error {c.episodes['formation_error_final'][0]:.2f} m",
                     fontsize=9)
    which = "first seed" if seed is None else f"seed {seed}"
    fig.suptitle(f"{chosen[0].scenario}: trajectories, {which}, comm {comm}")
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_error_over_time(cells: Sequence[Any], path: Path, threshold: float = 1.0) -> Path:
    """Formation error over time: median over seeds per policy, one panel per comm setting."""
    comms = list(dict.fromkeys(c.comm.name for c in cells))
    rows, cols = _grid(len(comms), 3)
    fig = new_figure(5.0 * cols, 3.6 * rows)
    for k, name in enumerate(comms):
        ax = fig.add_subplot(rows, cols, k + 1)
        for c in (c for c in cells if c.comm.name == name):
            err = np.where(np.isfinite(c.formation_error), c.formation_error, np.nan)
            med = np.nanmedian(err, axis=1)
            lo, hi = np.nanpercentile(err, 25, axis=1), np.nanpercentile(err, 75, axis=1)
            line, = ax.plot(c.time, med, lw=1.2, label=c.policy)
            ax.fill_between(c.time, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
        ax.axhline(threshold, ls="--", c="grey", lw=0.8)
        ax.set_yscale("log")
        ax.set(title=f"comm {name}", xlabel="time (s)", ylabel="formation error (m RMS)")
        ax.grid(True, lw=0.4, alpha=0.4)
        ax.legend(fontsize=7)
    fig.suptitle(f"{cells[0].scenario}: formation error (median, 25-75 % band)")
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_metrics_vs_delay(rows: Sequence[dict[str, Any]], path: Path,
                          metrics: dict[str, str]) -> Path:
    """Every metric against the configured maximum delay (s), mean ± 95 % CI per policy.

    Metrics without a finite value in any row (e.g. the planned cost where nothing plans) are
    left out rather than drawn as empty panels."""
    metrics = {k: t for k, t in metrics.items()
               if any(np.isfinite(r.get(f"{k}_mean", np.nan)) for r in rows)}
    r_rows, cols = _grid(len(metrics), 3)
    fig = new_figure(4.6 * cols, 3.3 * r_rows)
    losses = sorted({r["packet_loss"] for r in rows})
    series = list(dict.fromkeys((r["policy"], r["packet_loss"]) for r in rows))
    ticks = sorted({(r["max_delay_s"], r["comm"].split("+")[0]) for r in rows})
    for k, (key, title) in enumerate(metrics.items()):
        ax = fig.add_subplot(r_rows, cols, k + 1)
        for pol, loss in series:
            sel = sorted((r for r in rows if r["policy"] == pol and r["packet_loss"] == loss),
                         key=lambda r: r["max_delay_s"])
            x = [r["max_delay_s"] for r in sel]
            y = [r[f"{key}_mean"] for r in sel]
            e = [r[f"{key}_ci95"] if np.isfinite(r[f"{key}_ci95"]) else 0.0 for r in sel]
            label = pol if len(losses) == 1 else f"{pol}, loss {loss:g}"
            ax.errorbar(x, y, yerr=e, marker="o", ms=3, capsize=2, lw=1, label=label)
        ax.set_xticks([t[0] for t in ticks], [f"{t[0]:.2f}\n{t[1]}" for t in ticks], fontsize=7)
        ax.set(title=title, xlabel="max delay (s)")
        if key.startswith("formation_error"):
            ax.set_yscale("log")  # random is two orders of magnitude above the controllers
        ax.grid(True, lw=0.4, alpha=0.4)
        if k == 0:
            ax.legend(fontsize=6)
    fig.suptitle(f"{rows[0]['scenario']}: metrics against delay (mean ± 95 % CI)")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path)
    return path


def has_reform_event(scenario: str) -> bool:
    """Whether ``scenario`` (re)assigns slots at all: a plan at reset, a reform time or a reform
    event (:class:`uuv_env.scenarios.Event`). A scenario without one (keep-v0, keep-v1) has no
    reform to measure, so it gets no "reform" panels and ``-`` for the reform metrics."""
    from uuv_env.scenarios import get_scenario

    sc = get_scenario(scenario)
    return bool(sc.plan_at_reset or sc.reform_times or sc.events)


def plot_metrics(scenario: str) -> dict[str, str]:
    """The metrics plotted for ``scenario``: :data:`METRICS` without the reform ones when the
    scenario has no reform event."""
    if has_reform_event(scenario):
        return dict(METRICS)
    return {k: t for k, t in METRICS.items() if not k.startswith("reform_")}


def write_plots(cells: Sequence[Any], rows: Sequence[dict[str, Any]], out: Path,
                seed: int | None = None) -> list[Path]:
    """All plots of the module docstring into ``out`` (``seed``: the first seed, for the
    trajectory title); returns the files written."""
    from uuv_env.env import make_config

    files = []
    for sc in dict.fromkeys(c.scenario for c in cells):
        mine = [c for c in cells if c.scenario == sc]
        files.append(plot_trajectory_grid(mine, out / f"trajectories_{sc}.png", seed=seed))
        files.append(plot_error_over_time(mine, out / f"formation_error_{sc}.png",
                                          make_config(sc).formed_threshold))
        files.append(plot_metrics_vs_delay([r for r in rows if r["scenario"] == sc],
                                           out / f"metrics_vs_delay_{sc}.png", plot_metrics(sc)))
    return files
