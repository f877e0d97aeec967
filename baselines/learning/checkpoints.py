"""Checkpoints, interruption and resumption for ``baselines.learning.train``.

A run folder ``OUT`` gets ``run.json`` (the requested total timesteps and the settings) when
training starts, ``checkpoints/step_<K>/`` model folders (:mod:`baselines.learning.model_io`, each with
its manifest and a ``progress.json``: timesteps, wall time, why it was written) every
``checkpoint_every`` timesteps and when SIGINT or SIGTERM arrives, and the final model files
plus ``manifest.json`` only when training finishes. A folder without ``manifest.json`` is
therefore an unfinished run, resumable from its latest checkpoint. Also the other callbacks
of a run: episode metrics and the wall-time limit.
"""

from __future__ import annotations

import json
import shutil
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.model_io import is_legacy_folder, is_model_folder
from baselines.learning.run_files import MANIFEST, RunFileError, verify_manifest

__all__ = ["StopOnSignal", "checkpoint_callback", "latest_checkpoint", "ResumePoint",
           "resume_point", "prepare_out", "RUN_ENTRIES"]

#: what a run folder may hold: ``--overwrite`` deletes these and refuses to touch anything else
RUN_ENTRIES = ("config.json", "run.json", "train_info.json", "model.json", "weights.safetensors",
               "vecnormalize.json", "replay_buffer.safetensors", MANIFEST, "checkpoints", "tb",
               "model.zip", "vecnormalize.pkl", "replay_buffer.pkl", "learning_curve.csv",
               "learning_curve.png")


class StopOnSignal:
    """Context manager: SIGINT / SIGTERM set :attr:`signal_name` instead of killing the process
    (a second signal of the same kind restores the default behaviour and re-raises it)."""

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signal_name is not None:  # second signal: give up waiting for the checkpoint
            signal.signal(signum, self._old.get(signum, signal.SIG_DFL))
            signal.raise_signal(signum)
            return
        self.signal_name = signal.Signals(signum).name

    def __enter__(self) -> StopOnSignal:
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:  # not the main thread: only the main thread can catch signals
                pass
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


def checkpoint_callback(save: Any, every: int, stop: StopOnSignal):
    """An SB3 callback calling ``save("periodic")`` each ``every`` timesteps and stopping
    ``learn`` (returning False) once ``stop`` has seen a signal."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        def _on_training_start(self) -> None:
            self.last = self.num_timesteps

        def _on_step(self) -> bool:
            if stop.signal_name is not None:
                return False
            if every > 0 and self.num_timesteps - self.last >= every:
                self.last = self.num_timesteps
                save("periodic")
            return True

    return Checkpoints()


def _step_of(folder: Path) -> int:
    try:
        return int(folder.name.removeprefix("step_"))
    except ValueError:
        return -1


def latest_checkpoint(run: Path) -> Path | None:
    """The ``checkpoints/step_K`` folder of ``run`` with the largest K whose manifest checks
    out (a checkpoint cut short by a kill is skipped), or None."""
    folders = sorted((p for p in (Path(run) / "checkpoints").glob("step_*") if p.is_dir()),
                     key=_step_of, reverse=True)
    for folder in folders:
        try:
            verify_manifest(folder)
            return folder
        except RunFileError:
            continue
    return None


class ResumePoint:
    """Where ``--resume PATH`` starts from.

    Attributes:
        source: the model folder (new format) or legacy run folder to load.
        run: the run folder it belongs to.
        finished: whether that run finished (top-level manifest present).
        legacy: the source holds pickles (``model.zip``), loadable only with trust.
        info: the run's ``train_info.json`` (finished) or ``run.json`` merged with the
            checkpoint's ``progress.json`` (unfinished).
    """

    def __init__(self, source: Path, run: Path, finished: bool, legacy: bool, info: dict[str, Any]):
        self.source, self.run, self.finished, self.legacy, self.info = source, run, finished, legacy, info


def _json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RunFileError(f"{path} is missing") from None
    except ValueError as e:
        raise RunFileError(f"{path}: not valid JSON ({e})") from None


def resume_point(path: Path) -> ResumePoint:
    """Resolve ``--resume PATH``: a finished run folder, an unfinished one (its latest valid
    checkpoint), a ``checkpoints/step_K`` folder, or a legacy SB3 run folder."""
    path = Path(path)
    if not path.is_dir():
        raise RunFileError(f"--resume {path}: not a directory")
    if path.parent.name == "checkpoints" and is_model_folder(path):
        run = path.parent.parent
        return ResumePoint(path, run, (run / MANIFEST).is_file(), False,
                           {**_json(run / "run.json"), **_json(path / "progress.json")})
    if is_model_folder(path) and (path / MANIFEST).is_file():
        return ResumePoint(path, path, True, False, _json(path / "train_info.json"))
    if is_legacy_folder(path) and (path / "train_info.json").is_file():
        return ResumePoint(path, path, True, True, _json(path / "train_info.json"))
    ckpt = latest_checkpoint(path)
    if ckpt is None:
        raise RunFileError(f"--resume {path}: neither a finished run (manifest.json) nor a run "
                           "with a complete checkpoint (checkpoints/step_*/manifest.json)")
    return ResumePoint(ckpt, path, False, False, {**_json(path / "run.json"), **_json(ckpt / "progress.json")})


def prepare_out(out: Path, overwrite: bool) -> None:
    """Refuse an existing non-empty ``out`` unless ``overwrite``; with it, delete the run
    files (:data:`RUN_ENTRIES`) and refuse if anything else is there."""
    if out.is_symlink():
        raise RunFileError(f"--out {out} is a symlink: refusing to write through it")
    if not out.exists():
        return
    if not out.is_dir():
        raise RunFileError(f"--out {out} exists and is not a directory")
    entries = sorted(p.name for p in out.iterdir())
    if not entries:
        return
    if not overwrite:
        raise RunFileError(f"--out {out} is not empty ({', '.join(entries[:5])}"
                           f"{', ...' if len(entries) > 5 else ''}): pass --overwrite to replace "
                           "the run there, or --resume to continue it")
    foreign = [e for e in entries if e not in RUN_ENTRIES and not e.startswith(".")]
    if foreign:
        raise RunFileError(f"--overwrite {out}: it holds files that are not run files ({foreign}); "
                           "refusing to delete them")
    for e in entries:
        p = out / e
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def progress(timesteps: int, wall_s: float, total_wall_s: float, reason: str) -> dict[str, Any]:
    """The ``progress.json`` of a checkpoint."""
    return {"timesteps": int(timesteps), "wall_time_s": round(wall_s, 2),
            "total_wall_time_s": round(total_wall_s, 2), "reason": reason,
            "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def _episode_metrics_callback(echo: bool = False):
    """Logs the episode-end team metrics (``rollout/formation_error_mean`` ...) per rollout.

    ``echo``: also print one line per rollout with finished episodes (timesteps, wall time,
    the metrics), so a run can be followed without TensorBoard.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeMetrics(BaseCallback):
        KEYS = ("formation_error_mean", "formation_error", "collisions", "min_separation_episode")

        def __init__(self) -> None:
            super().__init__()
            self.t0 = time.perf_counter()
            self.values: dict[str, list[float]] = {k: [] for k in self.KEYS}
            self.history: list[dict[str, float]] = []

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done and "formation_error_mean" in info:
                    for k in self.KEYS:
                        self.values[k].append(float(info[k]))
            return True

        def _on_rollout_end(self) -> None:
            if self.values["formation_error_mean"]:
                means = {k: float(np.mean(v)) for k, v in self.values.items()}
                for k, v in means.items():
                    self.logger.record(f"rollout/{k}", v)
                self.history.append({"timesteps": int(self.num_timesteps),
                                     "wall_time_s": round(time.perf_counter() - self.t0, 2), **means})
                if echo:
                    print(f"[{time.perf_counter() - self.t0:7.1f} s] {self.num_timesteps:>9d} steps  "
                          + "  ".join(f"{k} {v:.3f}" for k, v in means.items()), flush=True)
                self.values = {k: [] for k in self.KEYS}

    return EpisodeMetrics()


def _time_limit_callback(seconds: float):
    """Stops ``learn`` once ``seconds`` of wall time have passed since training started."""
    from stable_baselines3.common.callbacks import BaseCallback

    class TimeLimit(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return time.perf_counter() - self.t0 < seconds

    return TimeLimit()
