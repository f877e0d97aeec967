"""Train a Stable-Baselines3 agent (one policy shared by every vehicle) on a uuv-env scenario.

Usage::

    python -m baselines.learning.train --scenario keep-v0 --algo ppo --timesteps 2000000 \\
        --num-envs 8 --seed 0 --out runs/keep_ppo [--tensorboard] [--set delay_time=0.5]
    python -m baselines.learning.train --resume runs/keep_ppo      # continue a stopped run in place

Training runs on :class:`uuv_env.vector.UUVVecEnv` (``num_envs`` environments x N vehicles =
SB3 slots), wrapped in ``VecMonitor`` and, unless ``--no-normalize``, ``VecNormalize``
(observations; rewards too for PPO). ``PPO(seed=S)`` seeds the env: environment b starts
from seed ``S + b``. ``--out`` must be new or empty (``--overwrite`` replaces a run there).
The output directory holds (formats: :mod:`baselines.learning.model_io`; no file is a pickle)::

    config.json                 scenario, overrides and the full EnvConfig
    run.json                    requested total timesteps and settings (written at the start)
    model.json                  algorithm, hyper-parameters, counters, state-dict structure
    weights.safetensors         the tensors (policy, optimisers)
    vecnormalize.json           normalisation statistics (absent with --no-normalize)
    replay_buffer.safetensors   SAC with --save-replay-buffer
    train_info.json             command line, seed, timesteps, wall time, hyper-parameters, versions
    manifest.json               SHA-256 of every file, written last: its absence = unfinished run
    checkpoints/step_K/         periodic checkpoints, and one on SIGINT / SIGTERM (model folders
                                with train_state.json / .safetensors for an exact resume)
    .lock                       the run's lock (fcntl.flock), held while a process trains
    learning_curve.csv / .png   the learning curve (unless --no-curves)
    tb/                         TensorBoard logs (with --tensorboard)

Every file is written under a temporary name and renamed (:mod:`baselines.learning.run_files`).
The folder is locked for the life of the run (a second run into it fails naming the first
one's pid), and ``--overwrite`` deletes run files only (``baselines.learning.checkpoints``).
SIGINT or SIGTERM stops training at the next rollout boundary (the current rollout is collected
and learned first; a second signal quits at once), saves a checkpoint there and exits with
status 130 / 143. Checkpoints are written at rollout boundaries only, each with the train
state (generators, SB3's loop state, the environment mid-episode:
``baselines.learning.train_state``), the newest ``--keep-checkpoints`` of them kept; ``--resume
OUT`` continues in place from the latest complete one, at the run's own checkpoint interval,
and ends on exactly the timesteps, update count and weights of the uninterrupted run.
:func:`load_trained` rebuilds exactly the trained environment config from ``config.json``.

Scenarios with a measured recipe (``baselines/learning/recipes.py``: keep-v1, reform-v1, obstacle-v1)
start from it unless ``--no-recipe``: algorithm, a 0.5 s decision period, potential-based
shaping, ``accel_max=0.08``, network, ``log_std_init``, budget, and observations scaled inside
the policy instead of VecNormalize; explicit flags and ``--set`` override it (obstacle-v1: a PPO
residual on consensus, ``baselines/learning/residual.py``; ``--variant NAME``: ``recipes.VARIANTS``).
Every run also writes ``learning_curve.csv`` / ``learning_curve.png`` (formation error against timesteps and
wall time, with the consensus baseline's level) and evaluates the final model deterministically
(``baselines/learning/curves.py``; ``--no-curves`` skips both).

Why the defaults are what they are (action mode, ``accel_max=0.08`` for the shipped models,
SAC rather than PPO, buffer size) and every experiment behind them: ``baselines/learning/TRAINING_NOTES.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import platform
import shlex
import sys
import time
import warnings
from pathlib import Path
from typing import Any


import baselines.assignment  # noqa: F401  (registers the "iaco", "aco", ... planners)
from uuv_env import __version__ as uuv_env_version
from uuv_env import make_config
from uuv_env.config import EnvConfig
from uuv_env.extras import require_rl

from baselines.learning.algorithms import ALGOS, DEFAULTS
from baselines.learning.algorithms import make_model as _make_model
from baselines.learning.recipes import add_recipe_arguments, resolve_settings
from baselines.learning.residual import ResidualSpec, ResidualVecEnv, zero_action_head
from baselines.learning.checkpoints import (DEFAULT_KEEP, ResumePoint, StopOnSignal, StopTraining,
                                            _episode_metrics_callback, _step_of, checkpoint_callback,
                                            latest_checkpoint, open_run_folder, progress, prune_checkpoints,
                                            resume_point)
from baselines.learning.model_io import save_model_folder, untrusted
from baselines.learning.resume import REPO, load_trained, resolve_path, resume_model, settings_of
from baselines.learning.model_schema import check_config_json
from baselines.learning.run_config import _jsonable, _tuples, config_from_dict, config_to_dict, parse_overrides
from baselines.learning.run_files import atomic_write_json, read_json
from baselines.learning.train_state import has_train_state, load_train_state
from baselines.learning.command_line import add_debug_argument, run_command
from baselines.learning.threads import add_threads_argument, threads_from_command_line

__all__ = ["train", "load_trained", "config_to_dict", "config_from_dict", "parse_overrides",
           "make_training_env", "TrainingInterrupted", "main", "REPO"]

_resolve_path = resolve_path  # the name other modules import from here



# ------------------------------------------------------------------ environment and model
def make_training_env(config: EnvConfig, num_envs: int, normalize: bool, norm_reward: bool,
                      gamma: float = 0.99, residual: ResidualSpec | None = None):
    """``VecNormalize(VecMonitor(UUVVecEnv))`` (or without VecNormalize) for ``config``; with
    ``residual`` the actions are residuals on its scripted baseline (``baselines.learning.residual``)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecMonitor(ResidualVecEnv(config, num_envs, residual))
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, gamma=gamma)
    return venv


def _has_progress_bar_deps() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("tqdm", "rich"))


def _versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {"python": platform.python_version(), "uuv_env": uuv_env_version,
                                  "platform": platform.platform()}
    for mod in ("numpy", "torch", "stable_baselines3", "gymnasium", "pettingzoo", "supersuit"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:
            out[mod] = None
    return out


class TrainingInterrupted(Exception):
    """SIGINT / SIGTERM stopped :func:`train`; a resumable checkpoint was saved first."""

    def __init__(self, signal_name: str, checkpoint: Path, timesteps: int) -> None:
        super().__init__(f"{signal_name}: training stopped at {timesteps} timesteps; checkpoint "
                         f"{checkpoint}; continue with --resume {checkpoint.parent.parent}")
        self.signal_name, self.checkpoint, self.timesteps = signal_name, checkpoint, timesteps


def train(scenario: str = "keep-v0", algo: str = "ppo", timesteps: int = 1_000_000, num_envs: int = 8,
          seed: int = 0, out: str | Path | None = "runs/run", overrides: dict[str, Any] | None = None,
          normalize: bool = True, tensorboard: bool = False, checkpoint_every: int = 0,
          progress_bar: bool = True, hyperparams: dict[str, Any] | None = None,
          command: str | None = None, print_metrics: bool = False,
          time_limit: float | None = None, resume: str | Path | None = None,
          save_replay_buffer: bool = False, overwrite: bool = False, trust: bool = False,
          curves: bool = True, eval_seeds: tuple[int, ...] = tuple(range(1000, 1008)),
          residual: ResidualSpec | None = None, keep_checkpoints: int = 0) -> Path:
    """Train ``algo`` on ``scenario`` and save everything into ``out``; returns ``out``.

    Args:
        out: the run folder. An existing non-empty folder is refused unless ``overwrite``
            (which deletes its run files, and refuses if anything else is there) or it is the
            unfinished run ``resume`` continues.
        overrides: EnvConfig fields (``action_mode`` defaults to ``"accel"`` here).
        checkpoint_every: timesteps between checkpoints (0: the run's own when resuming in
            place, recorded in ``run.json``, else a fifth of ``timesteps``). Checkpoints are
            written at rollout boundaries only, each with the train state of an exact resume.
        keep_checkpoints: keep the newest this many checkpoints, deleting older ones (0: the
            run's own when resuming in place, else :data:`DEFAULT_KEEP`).
        hyperparams: override :data:`DEFAULTS` of the algorithm.
        command: the command line recorded in ``train_info.json`` (default ``sys.argv``).
        print_metrics: print the episode-end metrics once per rollout.
        time_limit: stop training (and save as usual) after this many seconds of ``learn``;
            ``train_info.json`` records the timesteps actually done and ``stopped_by_time_limit``.
        resume: continue from a finished run folder, an unfinished one (its latest complete
            checkpoint), or a ``checkpoints/step_K`` folder, with its config, algorithm,
            hyper-parameters and number of environments (``scenario``, ``algo``,
            ``num_envs``, ``normalize`` and ``hyperparams`` are then ignored; ``overrides``
            must be empty or agree with the saved ones). With ``out`` None or the unfinished
            run itself, training continues in place up to the run's requested total
            timesteps (``timesteps`` ignored). Into a new ``out``, ``timesteps`` are
            *additional* timesteps and ``train_info.json`` records ``parent`` and the totals
            over the chain. ``seed`` reseeds the environments (environment b starts from
            ``seed + b``) and the model's RNGs. SAC reloads the replay buffer if the source
            has one, else restarts from an empty buffer (``replay_buffer_loaded`` false).
        save_replay_buffer: SAC: also save the replay buffer (final model and checkpoints;
            large: about 1 GB for 1 M transitions of keep-v0) so that a resume can load it.
        overwrite: replace an existing run in ``out``.
        trust: allow resuming a legacy (pickle-based) SB3 run; see :mod:`baselines.learning.model_io`.
        curves: write ``learning_curve.csv`` / ``.png`` (``baselines.learning.curves``, with the
            consensus level) and evaluate the final model deterministically on ``eval_seeds``
            (``train_info.json``: ``consensus_formation_error_mean``, ``evaluation``).
        residual: learn a residual on a scripted baseline (``baselines.learning.residual``; "PPO residual
            on consensus"): recorded in ``config.json`` as ``"residual"``, the policy's mean
            action starts at exactly zero. Ignored with ``resume`` (the saved one is used).

    Raises:
        TrainingInterrupted: SIGINT / SIGTERM arrived; a checkpoint was saved first.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: expected one of {ALGOS}")
    if tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise ImportError("--tensorboard needs the tensorboard package: pip install tensorboard")
    point = resume_point(Path(resume)) if resume is not None else None
    if point is not None and point.legacy and not trust:
        raise untrusted(point.source / "model.zip")
    if out is None and point is None:
        raise ValueError("out: a run folder is required (unless resuming in place)")
    out = Path(out) if out is not None else point.run
    in_place = point is not None and out.resolve() == point.run.resolve()
    if in_place and point.finished:
        raise ValueError(f"--resume {resume}: that run finished; write the continuation into a "
                         "new --out directory, not the parent run")
    lock = open_run_folder(out, overwrite, in_place)
    try:
        if in_place:  # the latest checkpoint now that no other run can be writing one
            point = resume_point(Path(resume)) if point.source.parent.name != "checkpoints" else point
        return _train_in(out, point, in_place, dict(
            scenario=scenario, algo=algo, timesteps=timesteps, num_envs=num_envs, seed=seed,
            overrides=overrides, normalize=normalize, tensorboard=tensorboard,
            checkpoint_every=checkpoint_every, keep_checkpoints=keep_checkpoints,
            progress_bar=progress_bar, hyperparams=hyperparams, command=command,
            print_metrics=print_metrics, time_limit=time_limit, resume=resume,
            save_replay_buffer=save_replay_buffer, trust=trust, curves=curves, eval_seeds=eval_seeds,
            residual=residual))
    finally:
        lock.release()


def _train_in(out: Path, point: ResumePoint | None, in_place: bool, a: dict[str, Any]) -> Path:
    """The part of :func:`train` that runs with ``out`` locked."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    scenario, algo, seed, residual = a["scenario"], a["algo"], a["seed"], a["residual"]
    timesteps, overrides = a["timesteps"], a["overrides"]
    parent_info = point.info if point is not None and not in_place else None
    replay_loaded, exact = False, False
    tb = str(out / "tb") if a["tensorboard"] else None
    if point is not None:
        saved = read_json(point.source / "config.json")
        config, residual = check_config_json(saved, point.source / "config.json")
        settings = settings_of(point)
        scenario, algo, hp = saved["scenario"], settings["algo"], settings["hyperparams"]
        num_envs, normalize = settings["num_envs"], settings["normalize"]
        if overrides:
            extra = {k: v for k, v in _jsonable(overrides).items()
                     if _jsonable(getattr(config, k, None)) != v}
            if extra:
                raise ValueError(f"--resume: overrides {extra} differ from {point.source}/config.json")
        overrides = {k: _tuples(v) for k, v in saved["overrides"].items()}
        model, venv, replay_loaded = resume_model(point, algo, config, num_envs, normalize, tb, a["trust"],
                                                  residual)
        exact = in_place and has_train_state(point.source)
        if exact:  # generators, loop state and the environment mid-episode: an exact resume
            venv.reset()
            load_train_state(point.source, model)
        else:
            if in_place:
                warnings.warn(f"{point.source} holds no train state (written by an older version): the "
                              "resumed run reseeds the environments and will not repeat the "
                              "uninterrupted run exactly")
            model.set_random_seed(seed)  # reseeds the env: environment b starts from seed + b
            model._last_obs = None  # the saved last observation belongs to the parent's env: reset
    else:
        num_envs, normalize = a["num_envs"], a["normalize"]
        overrides = {"action_mode": "accel", **(overrides or {})}
        hp = {**DEFAULTS[algo], **(a["hyperparams"] or {})}
        if overrides.get("shaping", "none") != "none" and "shaping_gamma" not in overrides:
            overrides["shaping_gamma"] = float(hp["gamma"])  # Phi's discount = the learner's
        config = make_config(scenario, **overrides)
        saved = {"scenario": scenario, "overrides": _jsonable(overrides), "config": config_to_dict(config)}
        if residual is not None:
            saved["residual"] = residual.to_dict()
        venv = make_training_env(config, num_envs, normalize, norm_reward=(algo == "ppo"), gamma=hp["gamma"],
                                 residual=residual)
        model = _make_model(algo, venv, seed, hp, tb, config)
        if residual is not None:
            zero_action_head(model)  # start as the scripted baseline
    timesteps_before = int(model.num_timesteps)
    run_json = read_json(out / "run.json") if in_place else {}
    target = int(run_json["timesteps_target"]) if in_place else timesteps_before + int(timesteps)
    every = int(a["checkpoint_every"] or run_json.get("checkpoint_every") or max(int(timesteps) // 5, 1))
    keep = int(a["keep_checkpoints"] or run_json.get("keep_checkpoints") or DEFAULT_KEEP)
    last = int(point.info.get("last_periodic", timesteps_before)) if in_place else timesteps_before
    command = a["command"] or shlex.join([Path(sys.executable).name, "-m", "baselines.learning.train",
                                          *sys.argv[1:]])
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    if in_place:
        run_json.setdefault("resumes", []).append(
            {"checkpoint": str(point.source), "timesteps": timesteps_before, "command": command,
             "seed": seed, "exact": exact, "started_utc": started})
    else:
        run_json = {"scenario": scenario, "algo": algo, "seed": seed, "num_envs": num_envs,
                    "normalize": normalize, "hyperparams": hp, "timesteps_target": target,
                    "command": command, "started_utc": started,
                    "save_replay_buffer": bool(a["save_replay_buffer"]), "parent": None if point is None
                    else str(point.source), "resumes": []}
        atomic_write_json(out / "config.json", saved)
    run_json.update(checkpoint_every=every, keep_checkpoints=keep)
    atomic_write_json(out / "run.json", run_json)
    prior_wall = float(point.info.get("total_wall_time_s", point.info.get("wall_time_s", 0.0))) \
        if point is not None else 0.0
    keep_buffer = bool(run_json.get("save_replay_buffer", a["save_replay_buffer"]) and algo == "sac")
    t0 = time.perf_counter()

    def save_checkpoint(reason: str, last_periodic: int) -> Path:
        wall = time.perf_counter() - t0
        folder = out / "checkpoints" / f"step_{int(model.num_timesteps):012d}"
        saved_to = save_model_folder(
            folder, model, algo, hp, saved, num_envs, venv if normalize else None, replay_buffer=keep_buffer,
            train_state=True, extra={"progress.json": progress(model.num_timesteps, wall, prior_wall + wall,
                                                               reason, last_periodic)})
        prune_checkpoints(out, keep)
        return saved_to

    metrics = _episode_metrics_callback(echo=a["print_metrics"])
    progress_bar = a["progress_bar"]
    if progress_bar and not _has_progress_bar_deps():
        warnings.warn("progress bar disabled: SB3's progress bar needs tqdm and rich "
                      '(the rl extra; torch is installed: pip install -e ".[rl]")')
        progress_bar = False
    warnings.filterwarnings("ignore", message="rich is experimental")  # SB3's tqdm.rich bar
    time_limit = a["time_limit"]
    with StopOnSignal() as stop:
        callbacks = CallbackList([checkpoint_callback(save_checkpoint, every, last, stop, time_limit), metrics])
        if target > timesteps_before:
            try:
                model.learn(total_timesteps=target - timesteps_before, callback=callbacks,
                            progress_bar=progress_bar, tb_log_name=algo, reset_num_timesteps=point is None)
            except StopTraining:
                pass  # at a rollout boundary; a signal's checkpoint is written already
        if stop.signal_name is not None:
            ckpt = latest_checkpoint(out)
            if ckpt is None or _step_of(ckpt) != int(model.num_timesteps):
                ckpt = save_checkpoint(stop.signal_name, last)  # the signal came in the last rollout
            venv.close()
            raise TrainingInterrupted(stop.signal_name, ckpt, int(model.num_timesteps))
        # finished: a signal from now on waits until the final files and manifest are written
        wall = time.perf_counter() - t0
        done_now = int(model.num_timesteps) - timesteps_before
        info = {
            "command": command, "scenario": scenario, "algo": algo, "seed": seed,
            "timesteps_requested": timesteps if not in_place else target - timesteps_before,
            "timesteps_target": target, "timesteps": int(model.num_timesteps), "num_envs": num_envs,
            "num_slots": venv.num_envs, "normalize": normalize, "wall_time_s": round(wall, 2),
            "timesteps_per_s": round(done_now / wall, 1) if wall > 0 else None,
            "n_updates": int(model._n_updates),
            "hyperparams": hp, "overrides": _jsonable(overrides), "started_utc": started,
            "residual": None if residual is None else residual.to_dict(),
            "policy_label": algo.upper() if residual is None else residual.label,
            "torch_threads": torch.get_num_threads(), "versions": _versions(),
            "time_limit_s": time_limit,
            "stopped_by_time_limit": bool(time_limit) and int(model.num_timesteps) < target,
            "timesteps_this_run": done_now, "total_timesteps": int(model.num_timesteps),
            "total_wall_time_s": round(wall + prior_wall, 2),
            "resumed_in_place_from": run_json.get("resumes", []),
            "parent": None if parent_info is None else {
                "dir": str(a["resume"]), "command": parent_info.get("command"), "seed": parent_info.get("seed"),
                "timesteps": parent_info.get("total_timesteps", parent_info.get("timesteps")),
                "wall_time_s": parent_info.get("wall_time_s"), "started_utc": parent_info.get("started_utc"),
                "parent": parent_info.get("parent")},
            "replay_buffer_loaded": replay_loaded if point is not None else None,
            "replay_buffer_saved": keep_buffer,
            "episode_metrics": metrics.history[-5:],
            "episode_metrics_history": metrics.history,
        }
        if a["curves"]:
            from baselines.learning.curves import run_figures

            label = algo if residual is None else residual.label
            info.update(run_figures(model, config, venv if normalize else None, metrics.history, out,
                                    f"{scenario} {label}, seed {seed}", a["eval_seeds"], residual))
        save_model_folder(out, model, algo, hp, saved, num_envs, venv if normalize else None,
                          replay_buffer=keep_buffer, extra={"train_info.json": info})
    venv.close()
    return out


# ------------------------------------------------------------------ command line
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m baselines.learning.train", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="keep-v1",
                   help="default keep-v1 (its measured recipe: PPO, 0.5 s decisions, shaping)")
    p.add_argument("--algo", choices=ALGOS, default=None, help="default: the recipe's, else ppo")
    p.add_argument("--timesteps", type=int, default=None,
                   help="total SB3 timesteps (slot decisions); default: the recipe's, else 1 M")
    p.add_argument("--num-envs", type=int, default=None,
                   help="environments (x N vehicles = SB3 slots); default: the recipe's, else 8")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None,
                   help="output directory, new or empty (required unless --resume continues in place)")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    p.add_argument("--action-mode", choices=("accel", "thrust"), default=None,
                   help="default: the recipe's, else accel")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="EnvConfig override (repeatable); VALUE is parsed as JSON if it can be")
    p.add_argument("--no-normalize", action="store_true", help="do not wrap in VecNormalize")
    p.add_argument("--tensorboard", action="store_true", help="log to OUT/tb")
    p.add_argument("--checkpoint-every", type=int, default=0,
                   help="timesteps between checkpoints (0: the run's own on --resume, else timesteps / 5)")
    p.add_argument("--keep-checkpoints", type=int, default=0, metavar="K",
                   help=f"keep the newest K checkpoints (0: the run's own on --resume, else {DEFAULT_KEEP})")
    p.add_argument("--no-progress-bar", action="store_true")
    p.add_argument("--print-metrics", action="store_true",
                   help="print the episode-end metrics once per rollout")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="stop training after this wall time (the model is saved as usual)")
    add_threads_argument(p)
    p.add_argument("--resume", default=None, metavar="DIR",
                   help="continue DIR (a run folder: its final model, or if unfinished its latest "
                        "checkpoint; or a checkpoints/step_K folder) with its config and "
                        "hyper-parameters. Without --out (or --out DIR): in place, to the run's "
                        "requested total timesteps; into a new --out: --timesteps more")
    p.add_argument("--save-replay-buffer", action="store_true",
                   help="SAC: also save the replay buffer (final model and checkpoints)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow --resume from a legacy SB3 run (model.zip / *.pkl are pickles, "
                        "which can run arbitrary code when loaded)")
    for name in ("n_steps", "batch_size", "n_epochs", "gradient_steps", "buffer_size", "learning_starts"):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=None)
    for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "log_std_init"):
        p.add_argument("--" + name.replace("_", "-"), type=float, default=None)
    p.add_argument("--net-arch", type=str, default=None, help="hidden sizes, e.g. 64,64")
    add_recipe_arguments(p)
    add_debug_argument(p)
    return p


def main(argv: list[str] | None = None) -> Path:
    """Command-line entry point; returns the output directory."""
    args = build_parser().parse_args(argv)
    require_rl("baselines.learning.train")
    threads_from_command_line(args.threads)
    st = resolve_settings(args, parse_overrides(args.overrides))
    overrides = dict(st.overrides)
    if args.resume is not None and args.action_mode is None:
        overrides.pop("action_mode", None)  # a resumed run keeps its own
    args.algo, hp = st.algo, st.hyperparams
    for name in ("n_steps", "batch_size", "n_epochs", "gradient_steps", "buffer_size", "learning_starts",
                 "learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "log_std_init"):
        value = getattr(args, name)
        if value is not None:
            if name not in DEFAULTS[args.algo]:
                raise SystemExit(f"--{name.replace('_', '-')} does not apply to {args.algo}")
            hp[name] = value
    if args.net_arch:
        hp["net_arch"] = [int(x) for x in args.net_arch.split(",")]
    argv_list = sys.argv[1:] if argv is None else list(argv)
    command = shlex.join(["python", "-m", "baselines.learning.train", *argv_list])
    if args.out is None and args.resume is None:
        raise SystemExit("--out is required (unless --resume continues a run in place)")
    if st.recipe is not None:
        print(f"recipe for {args.scenario} ({st.recipe.measured}): {st.algo}, {st.timesteps} "
              f"timesteps, time limit {st.time_limit} s, observations {st.observations}, "
              f"overrides {st.overrides}", flush=True)
    try:
        out = train(args.scenario, st.algo, st.timesteps, st.num_envs, args.seed, args.out,
                    overrides, normalize=st.observations == "vecnormalize", tensorboard=args.tensorboard,
                    checkpoint_every=args.checkpoint_every, progress_bar=not args.no_progress_bar,
                    hyperparams=hp, command=command, print_metrics=args.print_metrics,
                    time_limit=st.time_limit, resume=args.resume,
                    save_replay_buffer=args.save_replay_buffer, overwrite=args.overwrite,
                    trust=args.trust_pickle, curves=not args.no_curves, residual=st.residual,
                    keep_checkpoints=args.keep_checkpoints)
    except TrainingInterrupted as stop:
        print(stop, file=sys.stderr, flush=True)
        raise SystemExit(130 if stop.signal_name == "SIGINT" else 143) from None
    info = json.loads((out / "train_info.json").read_text())
    last = info["episode_metrics"][-1] if info["episode_metrics"] else {}
    err = last.get("formation_error_mean", math.nan)
    print(f"saved {out}: {info['timesteps']} timesteps in {info['wall_time_s']} s "
          f"({info['timesteps_per_s']}/s); last episode-mean formation error {err:.3f} m")
    if "evaluation" in info:
        ev = info["evaluation"]["mean"]["formation_error_mean"]
        print(f"deterministic evaluation on seeds {info['evaluation']['seeds']}: episode-mean "
              f"formation error {ev:.3f} m; consensus {info['consensus_formation_error_mean']:.3f} m")
    return out


if __name__ == "__main__":
    raise SystemExit(run_command(main, None, "python -m baselines.learning.train"))
