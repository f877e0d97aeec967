"""Evaluate policies x scenarios x seeds x communication settings on identical episodes.

The default invocation is the main comparison of learned and scripted policies (the v2
scenarios; consensus, leaders-only pinning and the predictor, each with IACO reassignment,
against the shipped models, 10 seeds, no delay, 0.5, 1, 2 and 4 s constant delays and the
scenario's own link; ``--seeds 20 --loss 0 0.3`` gives the published grid of
``benchmarks/results/comparison_v2``)::

    python -m baselines.evaluation.evaluate            # or: uuv-env evaluate
    python -m baselines.evaluation.evaluate --scenarios keep-v0 reform-v0 \\
        --policies random consensus consensus:iaco models/keep-v0 --seeds 20 \\
        --delays none default 1.5margin --loss 0 --out out/eval

**Policies**: ``random``; ``consensus`` = the scripted baseline,
``scripted_policy``: ``ConsensusPolicy.tuned`` plus ``ObstacleAvoidance`` (obstacles and the
vehicle-vehicle separation field; the same policy as ``make_policy("consensus")`` and
``uuv-env demo``), with the scenario's default planner (``exact``; keep-v0 never plans);
``consensus:PLANNER`` with the config override ``planner=PLANNER`` (``exact``, ``fixed``, and
from ``baselines.assignment`` ``iaco``, ``iaco-2opt``, ``aco``, ``pso``, ``greedy``; not repeated
where the scenario never plans); ``consensus-bare[:PLANNER]`` = ``ConsensusPolicy.tuned``
alone, without any avoidance term; ``pinning[:PLANNER]`` = leaders-only pinning
(``baselines.scripted.registry.pinning_policy``: no follower-follower coupling, each vehicle tracks its
own estimated slot error); ``scripted[:PLANNER]`` is an alias of ``consensus``;
a path: every ``baselines.learning.train`` model folder under it (``model.json``, ``config.json``, ...;
or an SB3 ``.zip``, with ``--trust-pickle``) on the scenario it was trained on (a ``.zip``
without a ``config.json`` on every scenario of the grid), with its saved config (action
mode, observation frame, ...), observation normalisation and ``predict(deterministic=True)``
on the (B*N, D) observations; ``models`` (default): the runs under ``models/<scenario>/``.

**Identical episodes.** Every cell of a scenario is one batched ``Core`` (B = number of seeds)
reset with the same seeds, so all policies start from the same states (they depend on scenario
and seed only, not on action mode, delay or loss). Seeds start at ``--first-seed`` = 1000,
never a reset seed of ``baselines.learning.train`` (seed S + b). The cell's episode length, comm and
planner settings override those saved with an SB3 model.

**Comm settings** (``--delays`` x ``--loss``): :mod:`baselines.evaluation.comm_grid` (``none``,
``default``, seconds, ``<x>margin``; every label in seconds).

**Metrics** per episode: ``METRICS``, defined in :mod:`baselines.evaluation.plots` (formation error,
reform path length and time, collisions, separation, control effort, planned cost); table:
mean and t-based 95 % CI per (scenario, comm, policy), CSV and markdown with every metric; the
printed table has the headline metrics and fits 120 columns; both tables show ``-`` for the
reform metrics of a scenario without a reform event (``plots.applies``).

**Planner mode** (in the simulator): ``--planners exact iaco ...`` runs
``consensus:<planner>`` for each (default reform-v1 and obstacle-v1, 10 seeds, default comm,
episodes of ``PLANNER_MAX_CYCLES`` = 240 s unless ``--set max_cycles=``; in scenarios that plan
at reset and re-form later (obstacle-v0, obstacle-v1) the reset plan is ``--reset-planner`` =
exact for all, so planners differ only at the reform events) and writes
``OUT/eval_planners.json`` and ``.md`` (``--planner-out`` to choose the path stem; the
published table is ``benchmarks/results/eval_planners``). Nothing is written outside ``--out``
unless ``--planner-out`` says so.

**Model files.** SB3 models load from model folders (:mod:`baselines.learning.model_io`: JSON and
safetensors, manifest checked; nothing unpickled). Legacy ``model.zip`` / ``*.pkl`` files and
any other SB3 ``.zip`` are pickles and load only with ``--trust-pickle``. A model that fails
to load becomes a row whose ``error`` column says why; the other rows complete.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import baselines.assignment  # noqa: F401  (registers the "iaco", "aco", ... planners)
from uuv_env.config import EnvConfig
from uuv_env.decision import make_core
from uuv_env.env import make_config
from uuv_env.extras import require_rl
from uuv_env.planning import make_planner
from uuv_env.scenarios import get_scenario

from baselines.evaluation.comm_grid import CommSetting, comm_settings, consensus_margin
from baselines.evaluation.plots import (METRICS, error_row, has_reform_event, planner_report, terminal_report,
                                       table_rows, write_outputs)
from baselines.evaluation.policy_specs import ALL_PLANNERS, PolicySpec, resolve_policies, with_learned_planners
from baselines.scripted.base import BatchPolicy, RandomPolicy, run_batched
from baselines.learning.sb3_policy import SB3Policy, find_models, learning_budget, load_model
from baselines.learning.command_line import add_debug_argument, run_command
from baselines.learning.threads import add_threads_argument, threads_from_command_line

__all__ = ["METRICS", "CommSetting", "PolicySpec", "CellResult", "EvalResult", "SB3Policy",
           "consensus_margin", "comm_settings", "resolve_policies", "with_learned_planners", "find_models",
           "run_cell",
           "evaluate", "main"]

#: config fields a cell sets on every policy (also on an SB3 model's saved config)
CELL_KEYS = ("max_cycles", "delay", "delay_time", "delay_jitter", "delay_range", "packet_loss", "planner")
DEFAULT_SCENARIOS = ("keep-v2", "reform-v2", "obstacle-v2")
DEFAULT_POLICIES = ("consensus:iaco", "pinning:iaco", "predictor:iaco", "models")
DEFAULT_SEEDS = 10
DEFAULT_DELAYS = ("none", "0.5", "1", "2", "4", "default")
FIRST_SEED = 1000
PLANNER_MAX_CYCLES = 2400
REPO = Path(__file__).resolve().parents[2]


@dataclass
class CellResult:
    """One (scenario, comm setting, policy) cell: per-episode metrics and time series."""

    scenario: str
    comm: CommSetting
    policy: str
    realised_delay_s: float
    episodes: dict[str, np.ndarray]  # metric -> (B,)
    time: np.ndarray  # (T,)
    formation_error: np.ndarray  # (T, B)
    trajectory: np.ndarray | None  # (T + 1, N, 2) of the first seed
    group: np.ndarray | None = None
    slots: np.ndarray | None = None
    obstacles: np.ndarray | None = None
    wall_s: float = 0.0
    terminated: int = 0
    budget: str = ""  # a learned policy's training budget (``learning_budget``)


@dataclass
class EvalResult:
    """Everything :func:`evaluate` produced."""

    cells: list[CellResult]
    rows: list[dict[str, Any]]
    notes: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    wall_s: float = 0.0


# ------------------------------------------------------------------ policies
class _EffortRecorder(BatchPolicy):
    """Wraps a policy and accumulates the per-environment sum of |clip(a)|^2 over vehicles."""

    def __init__(self, inner: BatchPolicy, num_envs: int) -> None:
        super().__init__(inner.num_vehicles)
        self.inner = inner
        self.total, self.steps = np.zeros(num_envs), 0
        self.first_step: Any = None  # called once, before the first action

    def reset(self, seed=None, mask: np.ndarray | None = None) -> None:
        self.inner.reset(seed, mask)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        if self.first_step is not None:
            self.first_step, hook = None, self.first_step
            hook()
        a = self.inner.act_batch(obs)
        c = np.clip(a, -1.0, 1.0)
        self.total += np.sum(c * c, axis=(1, 2)) / self.num_vehicles
        self.steps += 1
        return a


class _PlanRecorder:
    """Wraps the core's planner and records the task cost of every plan, in call order."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.name, self.costs = inner, getattr(inner, "name", "planner"), []

    def plan(self, positions: np.ndarray, task: Any, rng: np.random.Generator) -> Any:
        result = self.inner.plan(positions, task, rng)
        self.costs.append(float(result.cost))
        return result


# ------------------------------------------------------------------ running
def build_cell_policy(spec: PolicySpec, scenario: str, comm: CommSetting,
                      overrides: dict[str, Any], trust: bool = False) -> tuple[BatchPolicy, EnvConfig]:
    """The policy and the env config of one cell (an SB3 model keeps its saved config, with
    the cell's ``CELL_KEYS`` and the user's overrides on top; a bare SB3 ``.zip`` without a
    config runs on the cell's config). ``trust``: allow pickle-based (legacy) model files."""
    cell = dict(comm.overrides)
    cell.update(overrides)
    if spec.planner:
        cell["planner"] = spec.planner
    config = make_config(scenario, **cell)
    if spec.kind == "random":
        return RandomPolicy(config.num_vehicles, seed=0), config
    if spec.kind == "consensus":
        from baselines.scripted.registry import scripted_policy

        return scripted_policy(config, warn=False), config
    if spec.kind == "consensus-bare":
        from baselines.scripted.consensus import ConsensusPolicy

        return ConsensusPolicy.tuned(config, warn=False), config
    if spec.kind == "pinning":
        from baselines.scripted.registry import pinning_policy

        return pinning_policy(config), config
    if spec.kind == "predictor":
        from baselines.scripted.registry import predictor_policy

        return predictor_policy(config), config
    model, saved, stats = load_model(spec.path, trust)
    if saved is not None:
        config = saved.with_overrides(**{**{k: getattr(config, k) for k in CELL_KEYS}, **overrides})
    return SB3Policy(model, stats, config.num_vehicles), config


def run_cell(spec: PolicySpec, scenario: str, comm: CommSetting, seeds: Sequence[int],
             overrides: dict[str, Any] | None = None, record: bool = True,
             reset_planner: str | None = None, trust: bool = False) -> CellResult:
    """Run one cell: ``spec`` on ``scenario`` with ``comm``, one episode per seed, batched.

    ``reset_planner``: in scenarios that plan at reset *and* re-form later (obstacle-v0), plan
    the reset with this planner and only the reform triggers with the cell's, so that every
    planner re-forms from the same pre-trigger episodes.
    """
    policy, config = build_cell_policy(spec, scenario, comm, overrides or {}, trust)
    core = make_core(config, len(seeds))  # a trained model's decision period holds its actions
    if spec.kind == "sb3" and spec.path is not None and spec.path.is_dir():
        from baselines.learning.residual import make_residual_core, residual_of

        residual = residual_of(spec.path)
        if residual is not None:  # PPO residual on consensus: the baseline runs underneath
            core = make_residual_core(config, len(seeds), residual)
    if spec.kind == "sb3":
        shape = getattr(policy.model.observation_space, "shape", None)
        if shape is not None and tuple(shape) != (core.layout.size,):
            raise ValueError(f"{spec.label}: model observations {shape} != env ({core.layout.size},)")
    rec = _EffortRecorder(policy, len(seeds))
    plans = _PlanRecorder(core.planner)
    sc = get_scenario(scenario)
    if reset_planner and sc.plan_at_reset and sc.reform_times:
        core.planner = make_planner(reset_planner)
        rec.first_step = lambda: setattr(core, "planner", plans)  # after the reset plans
    else:
        core.planner = plans
    start = None
    if record:
        core.reset(list(seeds))
        start = core.state.phys[:2, 0].T.copy()
    plans.costs.clear()
    run = run_batched(rec, core, seeds, record_positions=record)
    b = len(seeds)
    # Every environment plans at reset (in index order) and at each reform trigger (all at the
    # same step): the last B plans are each environment's last one, unless one was reset early.
    planned = np.full(b, np.nan)
    if len(plans.costs) >= b and not run.terminated.any():
        planned = np.array(plans.costs[-b:])
    s = run.summary
    episodes = {
        "formation_error_mean": s["formation_error_mean"], "formation_error_final": s["formation_error"],
        "reform_path_length": s["reform_path_length"], "reform_path_length_rel": s["reform_path_length_rel"],
        "reform_time": s["reform_time"], "formed": s["formed"].astype(float),
        "collisions": s["collisions"].astype(float), "min_separation": s["min_separation_episode"],
        "control_effort": rec.total / max(rec.steps, 1), "planned_cost": planned,
    }
    traj = None
    if record:
        traj = np.concatenate([start[None], run.positions[:, 0]], axis=0)
    return CellResult(scenario, comm, spec.label, config.delay_steps_max * config.control_period,
                      episodes, run.time, run.formation_error, traj,
                      group=core.state.group[0].copy(), slots=core.slots_world()[0].copy(),
                      obstacles=core.obstacles.copy(), wall_s=run.wall_time,
                      terminated=int(run.terminated.sum()),
                      budget=learning_budget(spec.path) if spec.kind == "sb3" else "")


# ------------------------------------------------------------------ the grid
def _progress(items: list, enabled: bool):
    """``items`` wrapped in a tqdm progress bar (if enabled and installed)."""
    try:
        from tqdm import tqdm
    except ImportError:
        return items
    return tqdm(items, desc="evaluate", unit="cell") if enabled else items


def _plans(scenario: str) -> bool:
    return has_reform_event(scenario)


def _applies(spec: PolicySpec, scenario: str, specs: Sequence[PolicySpec], notes: list[str]) -> bool:
    """Whether ``spec`` runs in ``scenario``: SB3 runs only where trained; a planner variant
    is skipped (with a note) where the scenario never plans and the same controller without a
    planner override, or with an earlier planner of the list, is in the grid (it would repeat
    that row exactly)."""
    if spec.kind == "sb3" and spec.scenario not in (None, scenario):
        return False
    same = [o for o in specs if o.kind == spec.kind and o.path == spec.path]
    if spec.planner and not _plans(scenario) \
            and (any(not o.planner for o in same) or same[0] is not spec):
        kept = next((o for o in same if not o.planner), same[0])
        note = f"{scenario} never plans: {spec.label} = {kept.label}, not repeated"
        if note not in notes:
            notes.append(note)
        return False
    return True


def evaluate(scenarios: Sequence[str] = DEFAULT_SCENARIOS,
             policies: Sequence[str] = DEFAULT_POLICIES,
             seeds: Sequence[int] = range(FIRST_SEED, FIRST_SEED + 20),
             delays: Sequence[str] = DEFAULT_DELAYS, losses: Sequence[float] = (0.0,),
             overrides: dict[str, Any] | None = None, out: Path | None = Path("out/eval"),
             plots: bool = True, progress: bool = True, reset_planner: str | None = None,
             models_dir: Path = Path("models"), trust_pickle: bool = False,
             learned_planners: Sequence[str] = ()) -> EvalResult:
    """Run the grid, write ``results.csv``, ``results.md``, ``episodes.json`` and plots to
    ``out`` (None: write nothing) and return the cells, table rows and notes.

    An SB3 model that fails to load or run becomes a row with ``error`` set (its metrics NaN,
    ``episodes`` 0) and a note; the other rows still complete. ``trust_pickle``: allow legacy
    (pickle-based) SB3 files, which can run arbitrary code when loaded. ``learned_planners``:
    run every learned model once per planner (:func:`with_learned_planners`)."""
    t0 = time.perf_counter()
    seeds = [int(s) for s in seeds]
    overrides = dict(overrides or {})
    specs, notes = resolve_policies(policies, scenarios, models_dir)
    specs = with_learned_planners(specs, learned_planners)
    grid = [(sc, comm, spec) for sc in scenarios for comm in comm_settings(sc, delays, losses, overrides)
            for spec in specs if _applies(spec, sc, specs, notes)]
    cells, failed = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. delays beyond the margin, on purpose
        for sc, comm, spec in _progress(grid, progress):
            try:
                cells.append(run_cell(spec, sc, comm, seeds, overrides, reset_planner=reset_planner,
                                      trust=trust_pickle))
            except Exception as e:  # a broken model must not abort the grid
                if spec.kind != "sb3":
                    raise
                failed.append(error_row(sc, comm.name, comm.max_delay_s, comm.loss, spec.label, e))
                notes.append(f"{spec.label} on {sc} / {comm.name} failed: {failed[-1]['error']}")
    rows = [{**r, "error": ""} for r in table_rows(cells)] + failed
    res = EvalResult(cells, rows, notes)
    if out is not None:
        res.files += write_outputs(cells, rows, notes, seeds, Path(out), plots)
    res.wall_s = time.perf_counter() - t0
    return res


# ------------------------------------------------------------------ command line
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m baselines.evaluation.evaluate",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=None,
                    help=f"default {' '.join(DEFAULT_SCENARIOS)} (planner mode: reform-v1 obstacle-v1)")
    ap.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES),
                    help="random | consensus[:PLANNER] | pinning[:PLANNER] | predictor[:PLANNER] | models | "
                         "PATH (SB3 runs)")
    ap.add_argument("--planners", nargs="*", default=None,
                    help=f"planner mode: consensus with each planner ({' '.join(ALL_PLANNERS)})")
    ap.add_argument("--learned-planners", nargs="+", default=[], metavar="PLANNER",
                    help="run every learned model once per planner (its slots assigned by it), "
                         "e.g. iaco exact fixed")
    ap.add_argument("--seeds", type=int, default=None,
                    help=f"episodes per cell (default {DEFAULT_SEEDS}; planners 10)")
    ap.add_argument("--first-seed", type=int, default=FIRST_SEED,
                    help=f"seeds first..first+S-1 (default {FIRST_SEED}: never a training reset seed)")
    ap.add_argument("--delays", nargs="+", default=None,
                    help="none | default | <x>margin | seconds (default none 0.5 1 2 4 default; "
                         "planner mode: default)")
    ap.add_argument("--loss", nargs="+", type=float, default=[0.0], help="packet loss values")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="EnvConfig override for every cell (repeatable), e.g. max_cycles=100")
    ap.add_argument("--models-dir", type=Path, default=None,
                    help="where `models` looks for <scenario>/ runs (default ./models, else the repo's)")
    ap.add_argument("--out", type=Path, default=None, help="default out/eval (planners: out/eval_planners)")
    ap.add_argument("--planner-out", type=Path, default=None,
                    help="planner mode: JSON and markdown path stem (default OUT/eval_planners; "
                         "the published table is benchmarks/results/eval_planners)")
    ap.add_argument("--trust-pickle", action="store_true",
                    help="allow legacy SB3 model files (model.zip, *.pkl): they are pickles, and "
                         "loading one can run arbitrary code")
    ap.add_argument("--reset-planner", default="exact",
                    help="planner mode, scenarios with a later reform trigger: the reset plan's "
                         "planner ('' = the compared planner itself)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--no-progress", action="store_true")
    add_threads_argument(ap)
    add_debug_argument(ap)
    return ap


def _default_models_dir() -> Path:
    return Path("models") if Path("models").is_dir() else REPO / "models"


def main(argv: list[str] | None = None) -> EvalResult:
    """Command-line entry point (``uuv-env evaluate`` forwards here)."""
    from baselines.learning.train import parse_overrides

    args = build_parser().parse_args(argv)
    require_rl("baselines.evaluation.evaluate")
    threads_from_command_line(args.threads)
    planner_mode = args.planners is not None
    planners = (args.planners or list(ALL_PLANNERS)) if planner_mode else []
    scenarios = args.scenarios or (["reform-v1", "obstacle-v1"] if planner_mode else list(DEFAULT_SCENARIOS))
    count = args.seeds if args.seeds is not None else (10 if planner_mode else DEFAULT_SEEDS)
    seeds = list(range(args.first_seed, args.first_seed + count))
    delays = args.delays or (["default"] if planner_mode else list(DEFAULT_DELAYS))
    policies = [f"consensus:{p}" for p in planners] if planner_mode else args.policies
    out = args.out or Path("out/eval_planners" if planner_mode else "out/eval")
    overrides = parse_overrides(args.overrides)
    if planner_mode:  # long enough for every consensus episode to re-form (reform-v0: ~180 s)
        overrides.setdefault("max_cycles", PLANNER_MAX_CYCLES)
    res = evaluate(scenarios, policies, seeds, delays, args.loss, overrides,
                   out, plots=not args.no_plots, progress=not args.no_progress,
                   models_dir=args.models_dir or _default_models_dir(),
                   reset_planner=args.reset_planner if planner_mode else None,
                   trust_pickle=args.trust_pickle, learned_planners=args.learned_planners)
    if planner_mode:
        import shlex
        import sys

        cmd = shlex.join(["python", "-m", "baselines.evaluation.evaluate",
                          *(sys.argv[1:] if argv is None else argv)])
        stem = args.planner_out or out / "eval_planners"
        res.files += planner_report(res, stem, seeds, cmd, overrides["max_cycles"])
    full = next((p for p in res.files if p.name == "results.md"), None)
    print(terminal_report(res.rows, res.notes, seeds, full=full))
    folders = ", ".join(dict.fromkeys(str(p.parent) for p in res.files)) or "nothing"
    print(f"\n{len(res.cells)} cells x {len(seeds)} seeds in {res.wall_s:.1f} s; wrote "
          f"{len(res.files)} files to {folders}")
    return res


if __name__ == "__main__":
    raise SystemExit(run_command(main, None, "python -m baselines.evaluation.evaluate"))
