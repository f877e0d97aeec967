"""Evaluate one policy, a loaded model or your own, beside the scripted baselines.

:func:`evaluate_policy` runs a policy on a scenario for a list of seeds and delays and, on the
same episodes (same seeds, same delay, same scenario), the scripted baselines
(``make_policy("consensus" | "pinning" | "predictor")``), and returns one table row per
(delay, policy) with the evaluator's metric names (``baselines.evaluation.plots.METRICS``):
episode-mean and final formation error, the fraction formed at the end, collisions, minimum
separation, control effort and, where the scenario has a reform event, the reform path and
time. Each metric has ``<metric>_mean``, ``<metric>_ci95`` and ``<metric>_n``: the mean and
the 95 % half-width over the episodes with a finite value, and their count, in the one
convention of every table (Student-t, :func:`baselines.evaluation.stats.mean_ci95`, through
:func:`baselines.evaluation.compare.summarise`); ``per_seed`` keeps every episode's value, in
the order of ``seeds``.

**Collecting results.** :func:`to_json` writes the rows' cells in the record format of
``baselines.evaluation.results_page`` (one record per (scenario, delay, policy) with its seeds
and one value per seed for each metric): a file that ``python -m
baselines.evaluation.results_page`` reads, e.g. from ``benchmarks/results/submitted/``.
:func:`per_seed_records` flattens the rows into one record per episode.

**Which policies.** Any :class:`baselines.scripted.base.BatchPolicy` (a model from
``baselines.learning.loaded.load_policy``, a scripted law, a ``Shield`` around either) runs
batched through :func:`baselines.scripted.base.run_batched`. Any other object with
``reset(seed)`` and ``act(observations) -> actions`` on PettingZoo dicts
(``{"uuv_0": obs, ...}`` to ``{"uuv_0": action (2,), ...}``) runs through the PettingZoo env,
one episode per seed. The environment draws the same initial state, noise and delays for a
seed through either path, so the rows compare like with like.

**Which config.** The policy runs on ``config=`` when given, else on its own EnvConfig
``config`` attribute (a loaded model, a scripted law, a shield), else on the scenario's
defaults; the baselines run on the scenario's defaults. The delay setting, packet loss, episode length
(the scenario's full episode) and planner of each cell replace the policy's own, as in
``baselines.evaluation.evaluate``, and ``overrides`` go on top of every config.

**Delays** (``delays``): None or ``"none"``; a number, a constant delay in seconds;
``"default"``, the scenario's own link (v0 and v1: uniform up to 0.3 s); ``"<x>margin"`` as in
the evaluator.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import baselines.assignment  # noqa: F401  (registers the planners a scenario may name)
from uuv_env.config import EnvConfig
from uuv_env.env import UUVFormationEnv, make_config

from baselines.evaluation.compare import summarise
from baselines.evaluation.evaluate import CELL_KEYS, FIRST_SEED, comm_settings
from baselines.evaluation.plots import has_reform_event, to_markdown
from baselines.scripted.base import BatchPolicy, run_batched

__all__ = ["evaluate_policy", "per_seed_records", "cell_records", "to_json", "format_table",
           "DEFAULT_BASELINES", "METRIC_KEYS", "REFORM_KEYS"]

DEFAULT_BASELINES = ("consensus", "pinning", "predictor")
#: metrics of every row (keys of ``baselines.evaluation.plots.METRICS``)
METRIC_KEYS = ("formation_error_mean", "formation_error_final", "formed", "collisions",
               "min_separation", "control_effort")
#: metrics added where the scenario has a reform event
REFORM_KEYS = ("reform_path_length", "reform_path_length_rel", "reform_time")
#: config fields each cell sets on every policy's config
COMM_KEYS = CELL_KEYS + ("delay_range",)


class _Effort(BatchPolicy):
    """Passes a BatchPolicy through and adds up the mean |clip(a)|^2 over vehicles per env."""

    def __init__(self, inner: BatchPolicy, num_envs: int) -> None:
        super().__init__(inner.num_vehicles)
        self.inner, self.total, self.steps = inner, np.zeros(num_envs), 0

    def bind(self, config: EnvConfig) -> None:
        bind = getattr(self.inner, "bind", None)
        if callable(bind):
            bind(config)

    def reset(self, seed=None, mask=None) -> None:
        self.inner.reset(seed, mask)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        a = self.inner.act_batch(obs)
        c = np.clip(a, -1.0, 1.0)
        self.total += np.sum(c * c, axis=(1, 2)) / self.num_vehicles
        self.steps += 1
        return a


def _episode(summary: dict[str, Any], effort: float) -> dict[str, float]:
    """The evaluator's per-episode metrics from a ``Metrics.summary``."""
    return {"formation_error_mean": float(summary["formation_error_mean"]),
            "formation_error_final": float(summary["formation_error"]),
            "formed": float(summary["formed"]), "collisions": float(summary["collisions"]),
            "min_separation": float(summary["min_separation_episode"]), "control_effort": float(effort),
            "reform_path_length": float(summary["reform_path_length"]),
            "reform_path_length_rel": float(summary["reform_path_length_rel"]),
            "reform_time": float(summary["reform_time"])}


def _run_batch(policy: BatchPolicy, config: EnvConfig, seeds: list[int]) -> tuple[list[dict], int]:
    rec = _Effort(policy, len(seeds))
    run = run_batched(rec, config, seeds)
    effort = rec.total / max(rec.steps, 1)
    rows = [_episode({k: v[b] for k, v in run.summary.items()}, effort[b]) for b in range(len(seeds))]
    return rows, int(run.terminated.sum())


def _run_pettingzoo(policy: Any, config: EnvConfig, seeds: list[int]) -> tuple[list[dict], int]:
    """One PettingZoo episode per seed: ``policy.reset(seed)``, then ``policy.act(obs)``."""
    env = UUVFormationEnv(config=config)
    rows, terminated = [], 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        policy.reset(seed)
        total, steps, ended = 0.0, 0, False
        while env.agents:
            actions = policy.act(obs)
            c = np.clip(np.array([actions[a] for a in env.possible_agents], np.float64), -1.0, 1.0)
            total += float(np.sum(c * c)) / len(env.possible_agents)
            steps += 1
            obs, _, term, _, _ = env.step(actions)
            ended = ended or any(term.values())
        terminated += int(ended)
        rows.append(_episode(env.core.state.metrics.summary(0), total / max(steps, 1)))
    return rows, terminated


def _delay_name(delay: Any) -> str:
    if delay is None:
        return "none"
    if isinstance(delay, (int, float)) and not isinstance(delay, bool):
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"delay {delay!r}: expected None, 'none', 'default' or seconds >= 0")
        return "none" if delay == 0 else f"{float(delay):g}s"
    return str(delay)


def _row(scenario: str, comm: Any, label: str, config: EnvConfig, seeds: list[int],
         episodes: list[dict], terminated: int, keys: Sequence[str]) -> dict[str, Any]:
    row: dict[str, Any] = dict(scenario=scenario, comm=comm.name, policy=label,
                               max_delay_s=round(comm.max_delay_s, 4),
                               realised_delay_s=round(config.delay_steps_max * config.control_period, 4),
                               packet_loss=comm.loss, episodes=len(seeds), terminated=terminated,
                               error="")
    for key in keys:
        s = summarise([e[key] for e in episodes])
        row.update({f"{key}_mean": s["mean"], f"{key}_ci95": s["ci95"], f"{key}_n": s["finite"]})
    row["seeds"] = list(seeds)
    row["per_seed"] = {key: [e[key] for e in episodes] for key in keys}
    return row


def _error_row(scenario: str, comm: Any, label: str, seeds: list[int], keys: Sequence[str],
               error: BaseException) -> dict[str, Any]:
    row: dict[str, Any] = dict(scenario=scenario, comm=comm.name, policy=label,
                               max_delay_s=round(comm.max_delay_s, 4), realised_delay_s=math.nan,
                               packet_loss=comm.loss, episodes=0, terminated=0,
                               error=f"{type(error).__name__}: {error}")
    for key in keys:
        row.update({f"{key}_mean": math.nan, f"{key}_ci95": math.nan, f"{key}_n": 0})
    row["seeds"], row["per_seed"] = list(seeds), {key: [] for key in keys}
    return row


def evaluate_policy(policy: Any, scenario: str | None = None,
                    seeds: Sequence[int] = range(FIRST_SEED, FIRST_SEED + 20),
                    delays: Sequence[Any] = ("default",),
                    baselines: Sequence[str] = DEFAULT_BASELINES, loss: float = 0.0,
                    config: EnvConfig | None = None, overrides: dict[str, Any] | None = None,
                    label: str | None = None) -> list[dict[str, Any]]:
    """Rows of ``policy`` and each of ``baselines`` per delay on the same episodes.

    Args:
        policy: a BatchPolicy, or any object with ``reset(seed)`` and ``act(obs_dict)``.
        scenario: a registered scenario; default: that of ``policy.config`` or ``config``.
        seeds: one episode per seed (default 1000-1019, never a training reset seed).
        delays: each a delay setting (module docstring): None, "none", seconds, "default".
        baselines: names for ``make_policy`` (an unknown name raises at once); a baseline
            that fails on the scenario (a ``ValueError`` or ``RuntimeError`` while it runs)
            gives a row with ``error`` set, and the others still run.
        loss: packet loss probability of every cell.
        config: the EnvConfig a policy without a ``config`` attribute runs on.
        overrides: EnvConfig fields for every config (e.g. ``{"max_cycles": 300}``).
        label: the policy's name in the rows (default its ``label`` or its class name).

    Returns:
        Rows (dicts): ``scenario``, ``comm``, ``policy``, ``max_delay_s``,
        ``realised_delay_s``, ``packet_loss``, ``episodes``, ``terminated``, ``error``, the
        metrics' ``_mean`` / ``_ci95`` / ``_n``, ``seeds`` and ``per_seed``.
    """
    seeds = [int(s) for s in seeds]
    overrides = dict(overrides or {})
    original = getattr(policy, "config", None)
    own = config if config is not None else original
    own = own if isinstance(own, EnvConfig) else None
    scenario = scenario or (own.scenario if own is not None else None)
    if scenario is None:
        raise ValueError("evaluate_policy: pass scenario= (the policy has no config to take it from)")
    if own is not None and own.scenario != scenario:
        raise ValueError(f"evaluate_policy: the policy's config is for {own.scenario!r}, not "
                         f"{scenario!r}; pass scenario={own.scenario!r} or another config=")
    from baselines.scripted.registry import POLICY_NAMES

    unknown = [b for b in baselines if b not in POLICY_NAMES]
    if unknown:
        raise ValueError(f"evaluate_policy: baselines {unknown} are not registered; expected "
                         f"names of {list(POLICY_NAMES)}")
    name = label or getattr(policy, "label", None) or type(policy).__name__
    keys = METRIC_KEYS + (REFORM_KEYS if has_reform_event(scenario) else ())
    rows: list[dict[str, Any]] = []
    try:
        for delay in delays:
            rows += _cell_rows(policy, name, scenario, delay, float(loss), own, overrides, seeds,
                               baselines, keys)
    finally:  # run_batched bound the policy to each cell's config: give it its own back
        bind = getattr(policy, "bind", None)
        if callable(bind) and isinstance(original, EnvConfig):
            bind(original)
    return rows


def _cell_rows(policy: Any, name: str, scenario: str, delay: Any, loss: float, own: EnvConfig | None,
               overrides: dict[str, Any], seeds: list[int], baselines: Sequence[str],
               keys: Sequence[str]) -> list[dict[str, Any]]:
    """The rows of one delay setting: the policy's, then each baseline's."""
    from baselines.scripted.registry import make_policy

    comm = comm_settings(scenario, [_delay_name(delay)], [loss], overrides)[0]
    cell = make_config(scenario, **{**dict(comm.overrides), **overrides})
    mine = (own or make_config(scenario)).with_overrides(
        **{**{k: getattr(cell, k) for k in COMM_KEYS}, **overrides})
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. a delay beyond the margin, on purpose
        run = _run_batch if isinstance(policy, BatchPolicy) else _run_pettingzoo
        episodes, terminated = run(policy, mine, seeds)
        rows.append(_row(scenario, comm, name, mine, seeds, episodes, terminated, keys))
        for base in baselines:
            try:
                episodes, terminated = _run_batch(make_policy(base, cell), cell, seeds)
            except (ValueError, RuntimeError) as e:  # a law that does not apply here
                rows.append(_error_row(scenario, comm, base, seeds, keys, e))
                continue
            rows.append(_row(scenario, comm, base, cell, seeds, episodes, terminated, keys))
    return rows


def per_seed_records(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per (row, seed): the row's ``scenario``, ``comm``, ``policy``, the ``seed``
    and every metric of that episode (for collecting results across runs)."""
    out = []
    for r in rows:
        for i, seed in enumerate(r["seeds"][:r["episodes"]]):
            out.append({"scenario": r["scenario"], "comm": r["comm"], "policy": r["policy"],
                        "seed": seed, **{k: v[i] for k, v in r["per_seed"].items()}})
    return out


def _plain(value: Any) -> Any:
    """JSON-safe: NaN and inf become None, numpy scalars Python numbers."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def cell_records(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per row in the format of ``baselines.evaluation.results_page``: ``scenario``,
    ``comm``, ``policy``, ``seeds`` and, per metric, the list of per-seed values (failed rows
    left out)."""
    return [{"scenario": r["scenario"], "comm": r["comm"], "policy": r["policy"],
             "seeds": list(r["seeds"]), **{k: list(v) for k, v in r["per_seed"].items()}}
            for r in rows if not r.get("error")]


def to_json(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write ``{"cells": cell_records(rows), "rows": rows without per_seed, "episodes":
    per_seed_records(rows)}`` to ``path`` as strict JSON (NaN as null; ``results_page`` reads
    the ``cells``); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    summary = [{k: v for k, v in r.items() if k != "per_seed"} for r in rows]
    data = {"cells": _plain(cell_records(rows)), "rows": _plain(summary),
            "episodes": _plain(per_seed_records(rows)),
            "ci": "mean and Student-t 95 % half-width (baselines.evaluation.stats.mean_ci95)",
            "written": time.strftime("%Y-%m-%dT%H:%M:%S")}
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    return path


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A markdown table of ``rows`` (mean ± Student-t 95 % half-width); failed rows are
    listed under it with their error."""
    ok = [r for r in rows if not r.get("error")]
    keys = [k for k in METRIC_KEYS + REFORM_KEYS if ok and f"{k}_mean" in ok[0]]
    text = to_markdown(ok, keys) if ok else ""
    return text + "".join(f"\n\n{r['policy']} ({r['comm']}): {r['error']}" for r in rows if r.get("error"))
