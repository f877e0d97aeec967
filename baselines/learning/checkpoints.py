"""Run folders, checkpoints, interruption and resumption for ``baselines.learning.train``.

A run folder ``OUT`` is locked for the life of the run (:func:`open_run_folder`,
:class:`~baselines.learning.run_files.RunLock`). It gets ``run.json`` (the requested total
timesteps, the settings, the checkpoint interval and retention) when training starts,
``checkpoints/step_<K>/`` model folders (:mod:`baselines.learning.model_io`, each with its
manifest, a ``progress.json``: timesteps, wall time, why it was written, the last periodic
position; and the train state of an exact resume, :mod:`baselines.learning.train_state`) at the
first rollout boundary after every ``checkpoint_every`` timesteps and at the boundary after a
SIGINT or SIGTERM, the newest ``keep`` of them kept (:func:`prune_checkpoints`), and the final
model files plus ``manifest.json`` only when training finishes. A folder without
``manifest.json`` is therefore an unfinished run, resumable from its latest checkpoint; the
next start deletes what a kill left half written (:func:`clean_incomplete`). ``--overwrite``
deletes run files only (:data:`RUN_ENTRIES`, :data:`CHECKPOINT_ENTRIES`, TensorBoard event
files) and refuses, by name, anything else. Also the episode-metrics callback.
"""

from __future__ import annotations

import re
import shutil
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.model_io import is_legacy_folder, is_model_folder
from baselines.learning.run_files import (LOCK, MANIFEST, TEMP_PATTERN, RunFileError, RunLock, read_json,
                                          safe_dir, verify_manifest)
from baselines.learning.train_state import STATE_JSON, STATE_TENSORS

__all__ = ["StopOnSignal", "StopTraining", "checkpoint_callback", "latest_checkpoint", "ResumePoint",
           "resume_point", "check_out", "prepare_out", "open_run_folder", "clean_incomplete",
           "prune_checkpoints", "RUN_ENTRIES", "CHECKPOINT_ENTRIES", "DEFAULT_KEEP"]

#: what a run folder may hold: ``--overwrite`` deletes these (and refuses if anything else is there)
RUN_ENTRIES = ("config.json", "run.json", "train_info.json", "model.json", "weights.safetensors",
               "vecnormalize.json", "replay_buffer.safetensors", MANIFEST, "checkpoints", "tb",
               "model.zip", "vecnormalize.pkl", "replay_buffer.pkl", "learning_curve.csv",
               "learning_curve.png", "README.md", LOCK)
#: what a ``checkpoints/step_K`` folder may hold
CHECKPOINT_ENTRIES = ("config.json", "model.json", "weights.safetensors", "vecnormalize.json",
                      "replay_buffer.safetensors", "progress.json", STATE_JSON, STATE_TENSORS, MANIFEST)
#: checkpoints kept by default (``--keep-checkpoints``): the newest few, so that one damaged
#: checkpoint still leaves an older one to resume from, without filling the disk
DEFAULT_KEEP = 3
_STEP = re.compile(r"^step_\d+$")
_TB_FILE = re.compile(r"^events\.out\.tfevents\.")


class StopTraining(Exception):
    """Raised by the checkpoint callback at a rollout boundary to end ``learn`` there."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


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


def checkpoint_callback(save: Any, every: int, last: int, stop: StopOnSignal, time_limit: float | None = None):
    """An SB3 callback that acts only at rollout boundaries (the start of a rollout, after the
    previous rollout's update): ``save("periodic", position)`` once ``every`` timesteps have
    passed since the periodic checkpoint at ``last``; on a signal seen by ``stop``,
    ``save(signal_name, last)`` and :class:`StopTraining`; past ``time_limit`` seconds,
    :class:`StopTraining` alone. A stop therefore never leaves a partly collected, unlearned
    rollout counted in ``num_timesteps``, and the checkpoints of a resumed run fall where the
    uninterrupted run's do."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        def _on_training_start(self) -> None:
            self.start, self.last, self.t0 = self.num_timesteps, last, time.perf_counter()

        def _on_rollout_start(self) -> None:
            n = self.num_timesteps
            if n == self.start:  # the state this learn() started from is saved already
                return
            periodic = every > 0 and n - self.last >= every
            if periodic:
                self.last = n
            if stop.signal_name is not None:
                save(stop.signal_name, self.last)
                raise StopTraining(stop.signal_name)
            if periodic:
                save("periodic", self.last)
            if time_limit is not None and time.perf_counter() - self.t0 >= time_limit:
                raise StopTraining("time limit")

        def _on_step(self) -> bool:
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
    data = read_json(path)
    if not isinstance(data, dict):
        raise RunFileError(f"{path}: expected a JSON object")
    return data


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


def _foreign(out: Path) -> list[str]:
    """Entries of the run folder ``out`` (relative paths, dot-entries included) that are not
    run files: what ``--overwrite`` must not delete."""
    bad: list[str] = []
    for p in sorted(out.iterdir()):
        if TEMP_PATTERN.match(p.name) and not p.is_dir():
            continue
        if p.name not in RUN_ENTRIES:
            bad.append(p.name)
        elif p.name == "checkpoints" and p.is_dir() and not p.is_symlink():
            for step in sorted(p.iterdir()):
                if not _STEP.match(step.name) or step.is_symlink() or not step.is_dir():
                    bad.append(f"checkpoints/{step.name}")
                    continue
                bad += [f"checkpoints/{step.name}/{f.name}" for f in sorted(step.iterdir())
                        if not ((f.name in CHECKPOINT_ENTRIES or TEMP_PATTERN.match(f.name))
                                and f.is_file() and not f.is_symlink())]
        elif p.name == "tb" and p.is_dir() and not p.is_symlink():
            for sub in sorted(p.iterdir()):
                if sub.is_symlink() or not sub.is_dir():
                    bad.append(f"tb/{sub.name}")
                    continue
                bad += [f"tb/{sub.name}/{f.name}" for f in sorted(sub.iterdir())
                        if not (_TB_FILE.match(f.name) and f.is_file() and not f.is_symlink())]
    return bad


def check_out(out: Path, overwrite: bool) -> None:
    """Refuse ``--out`` when it is a symlink or a file, or holds anything without
    ``overwrite``, or holds anything but run files (dot-entries included) with it. Reads only."""
    if out.is_symlink():
        raise RunFileError(f"--out {out} is a symlink: refusing to write through it")
    if not out.exists():
        return
    if not out.is_dir():
        raise RunFileError(f"--out {out} exists and is not a directory")
    entries = sorted(p.name for p in out.iterdir() if p.name != LOCK)
    if not entries:
        return
    if not overwrite:
        raise RunFileError(f"--out {out} is not empty ({', '.join(entries[:5])}"
                           f"{', ...' if len(entries) > 5 else ''}): pass --overwrite to replace "
                           "the run there, or --resume to continue it")
    foreign = _foreign(out)
    if foreign:
        raise RunFileError(f"--overwrite {out}: it holds files that are not run files "
                           f"({', '.join(foreign[:8])}{', ...' if len(foreign) > 8 else ''}); "
                           "refusing to delete them: move them away first")


def prepare_out(out: Path, overwrite: bool) -> None:
    """:func:`check_out`, then (with ``overwrite``) delete the run files, keeping the lock."""
    check_out(out, overwrite)
    if not out.exists():
        return
    for p in sorted(out.iterdir()):
        if p.name == LOCK:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def clean_incomplete(run: Path) -> list[str]:
    """Delete what a killed run left half written: temporary files of the atomic writes (in the
    run folder and its checkpoints) and checkpoint folders without a manifest that hold only
    checkpoint files. Only under the run's lock (no live writer). Returns what was deleted."""
    run, gone = Path(run), []
    folders = [run, *(p for p in (run / "checkpoints").glob("step_*") if p.is_dir() and not p.is_symlink())]
    for folder in folders:
        for f in folder.iterdir():
            if TEMP_PATTERN.match(f.name) and (f.is_file() or f.is_symlink()):
                f.unlink()
                gone.append(str(f.relative_to(run)))
    for folder in folders[1:]:
        if not (folder / MANIFEST).exists() and all(
                f.name in CHECKPOINT_ENTRIES and f.is_file() and not f.is_symlink() for f in folder.iterdir()):
            shutil.rmtree(folder)
            gone.append(str(folder.relative_to(run)))
    return gone


def prune_checkpoints(run: Path, keep: int) -> list[str]:
    """Keep the newest ``keep`` complete checkpoints of ``run`` and delete the older ones
    (only folders that hold checkpoint files alone). Returns the deleted names."""
    done = sorted((p for p in (Path(run) / "checkpoints").glob("step_*")
                   if p.is_dir() and not p.is_symlink() and (p / MANIFEST).is_file()), key=_step_of)
    gone = []
    for folder in done[:max(len(done) - max(int(keep), 1), 0)]:
        if all(f.name in CHECKPOINT_ENTRIES and f.is_file() and not f.is_symlink() for f in folder.iterdir()):
            shutil.rmtree(folder)
            gone.append(folder.name)
    return gone


def open_run_folder(out: Path, overwrite: bool, in_place: bool) -> RunLock:
    """Lock ``out`` for a run and make it ready: refused as :func:`check_out` says (before the
    lock file is created, so a refused folder is left untouched), locked (a second run into it
    fails naming the holder's pid), then, under the lock, checked again and cleared
    (``overwrite``) or, for an in-place resume, cleaned of a killed run's leftovers. The
    caller releases the returned lock when the run ends."""
    out = Path(out)
    if not in_place and not (out / LOCK).exists():
        check_out(out, overwrite)
    safe_dir(out)
    lock = RunLock(out).acquire()
    try:
        if in_place:
            clean_incomplete(out)
        else:
            prepare_out(out, overwrite)
    except BaseException:
        lock.release()
        raise
    return lock


def progress(timesteps: int, wall_s: float, total_wall_s: float, reason: str,
             last_periodic: int | None = None) -> dict[str, Any]:
    """The ``progress.json`` of a checkpoint (``last_periodic``: the position of the newest
    periodic checkpoint, from which a resumed run counts its checkpoint interval)."""
    return {"timesteps": int(timesteps), "wall_time_s": round(wall_s, 2),
            "total_wall_time_s": round(total_wall_s, 2), "reason": reason,
            "last_periodic": int(timesteps if last_periodic is None else last_periodic),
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
