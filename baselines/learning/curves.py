"""Learning curves of a training run: CSV and PNG, with the consensus baseline level drawn.

``baselines.learning.train`` records, after every rollout with finished episodes, the timesteps, the wall
time since training started and the mean episode-end metrics of the episodes finished in it
(``formation_error_mean`` is the episode-mean RMS formation error, m, of the *training*
episodes, i.e. with exploration noise). :func:`write_curves` writes them as
``learning_curve.csv`` and ``learning_curve.png`` (formation error vs timesteps and vs wall
time) with the consensus baseline's deterministic level on the same scenario, and
:func:`evaluate_deterministic` gives the trained policy's deterministic figure on fixed seeds.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig

__all__ = ["consensus_level", "evaluate_deterministic", "write_curves", "run_figures"]

CSV_KEYS = ("timesteps", "wall_time_s", "formation_error_mean", "formation_error", "collisions",
            "min_separation_episode")


#: EnvConfig fields of the communication setting that the consensus level is measured with
#: (a run trained at a long delay is drawn against consensus at that delay).
COMM_KEYS = ("delay", "delay_time", "delay_jitter", "packet_loss")


def consensus_level(config: EnvConfig, seeds: Sequence[int] = tuple(range(8))) -> float:
    """Mean episode-mean formation error (m) of ``make_policy("consensus")`` on ``config``'s
    scenario with its shipped defaults (every control period, no shaping; ``max_cycles`` and
    the communication setting :data:`COMM_KEYS` as in ``config``), over ``seeds``."""
    import warnings

    from baselines.scripted.registry import make_policy
    from baselines.scripted.base import run_batched
    from uuv_env import make_config

    comm = {k: getattr(config, k) for k in COMM_KEYS}
    base = make_config(config.scenario, max_cycles=config.max_cycles, **comm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # beyond the delay margin the baseline warns, as it should
        run = run_batched(make_policy("consensus", base), base, list(seeds))
    return float(np.mean(run.summary["formation_error_mean"]))


def evaluate_deterministic(model: Any, config: EnvConfig, seeds: Sequence[int],
                           vecnormalize: Any = None, residual: Any = None) -> dict[str, Any]:
    """Run ``model.predict(deterministic=True)`` on ``config`` (with its decision period), one
    episode per seed, batched; returns the per-seed and mean team metrics. ``residual`` (a
    :class:`baselines.learning.residual.ResidualSpec`): the actions are residuals on its baseline."""
    from uuv_env.decision import make_core

    if residual is None:
        core = make_core(config, len(seeds))
    else:
        from baselines.learning.residual import make_residual_core

        core = make_residual_core(config, len(seeds), residual)
    obs = core.reset(list(seeds))
    b, n = core.num_envs, core.n
    done = np.zeros(b, bool)
    final: list[dict[str, float] | None] = [None] * b
    while not done.all():
        flat = obs.reshape(b * n, -1)
        if vecnormalize is not None:
            flat = vecnormalize.normalize_obs(flat)
        action, _ = model.predict(flat, deterministic=True)
        res = core.step(np.asarray(action, np.float64).reshape(b, n, 2))
        ended = (res.terminated | res.truncated) & ~done
        for i in np.flatnonzero(ended):
            final[i] = core.state.metrics.summary(int(i))
        done |= ended
        if done.all():
            break
        if (res.terminated | res.truncated).any():
            obs = core.reset([None] * b, mask=res.terminated | res.truncated)
        else:
            obs = res.obs
    keys = ("formation_error_mean", "formation_error", "formed", "collisions", "reform_time",
            "reform_path_length")
    per = {k: [float(f[k]) for f in final] for k in keys if k in final[0]}
    return {"seeds": list(seeds), "per_seed": per,
            "mean": {k: float(np.mean(v)) for k, v in per.items()}}


def write_curves(history: list[dict[str, float]], out: Path, baseline: float | None,
                 title: str = "") -> tuple[Path, Path]:
    """``out/learning_curve.csv`` and ``out/learning_curve.png`` from the rollout ``history``;
    ``baseline`` (m) is drawn as the consensus level (and twice it, dashed)."""
    out = Path(out)
    csv_path, png_path = out / "learning_curve.csv", out / "learning_curve.png"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*CSV_KEYS, "consensus_formation_error_mean"])
        for row in history:
            w.writerow([row.get(k, "") for k in CSV_KEYS] + ["" if baseline is None else baseline])
    plot_error_curves(history, png_path, [("formation_error_mean", "learned (training episodes)", {})],
                      baseline, title, ylabel="episode-mean formation error (m)", doubled=True)
    return csv_path, png_path


def plot_error_curves(rows: Sequence[dict[str, float]], png_path: Path,
                      series: Sequence[tuple[str, str, dict[str, Any]]], baseline: float | None,
                      title: str = "", ylabel: str = "formation error (m)",
                      timesteps_label: str = "timesteps", doubled: bool = False) -> Path:
    """Formation error against timesteps (left) and wall time (right), log scale, written to
    ``png_path``: one line per ``(row key, legend label, plot keyword arguments)`` of
    ``series``; ``baseline`` (m) as the consensus level (with ``doubled``, also twice it,
    dashed). Shared by the SB3 runs and the MARL-library runs."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    for ax_i, (key, label) in enumerate((("timesteps", timesteps_label), ("wall_time_s", "wall time (s)"))):
        ax = fig.add_subplot(1, 2, ax_i + 1)
        x = [r[key] for r in rows]
        for y_key, y_label, kwargs in series:
            ax.plot(x, [r[y_key] for r in rows], label=y_label, **{"lw": 1.2, **kwargs})
        if baseline is not None:
            ax.axhline(baseline, color="k", lw=1.0, label=f"consensus {baseline:.2f} m")
            if doubled:
                ax.axhline(2 * baseline, color="k", lw=0.8, ls="--", label="2 x consensus")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        if ax_i == 0:
            ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    return png_path


def run_figures(model, config: EnvConfig, vecnormalize, history: list[dict[str, float]], out: Path,
                title: str, eval_seeds: tuple[int, ...], residual: Any = None) -> dict[str, Any]:
    """Write the learning curves with the consensus level (on ``eval_seeds``) and evaluate the
    final model deterministically; returns the ``train_info.json`` entries."""
    level = consensus_level(config, eval_seeds)
    write_curves(history, out, level, title)
    if vecnormalize is not None:
        vecnormalize.training = False
    t0 = time.perf_counter()
    ev = evaluate_deterministic(model, config, eval_seeds, vecnormalize, residual)
    ev["wall_time_s"] = round(time.perf_counter() - t0, 2)
    mean = ev["mean"]["formation_error_mean"]
    return {"consensus_formation_error_mean": level, "evaluation": ev,
            "ratio_to_consensus": mean / level if level > 0 else None}
