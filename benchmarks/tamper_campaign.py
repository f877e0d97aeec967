"""Tampered model folders: how many make the loader fail with something other than a clean error.

Usage::

    python -m benchmarks.tamper_campaign [--json PATH] [--timeout 20] [--only CLASS]

Trains two tiny models (PPO with VecNormalize, SAC) into a temporary folder, derives tampered
copies from them in seven classes (``model.json`` structure and sizes, tensor references,
``weights.safetensors``, ``vecnormalize.json``, ``config.json``, the folder itself: symlinks and
manifest entries, SAC specifics) and loads each one in a worker process, the way an evaluation
(``load_trained``) or an in-place resume (``load_model_folder(training=True)``) would. Every
edit is followed by a regenerated manifest, as anyone who edits a folder can do, except in the
cases that tamper with the manifest itself.

Each case ends as one of:

- ``clean``: a ``RunFileError`` whose message names the file;
- ``raw``: any other exception, or a ``RunFileError`` that does not name the file;
- ``resource``: the worker ran past ``--timeout`` seconds or past the memory limit (4 GiB of
  address space beyond what it had after importing torch);
- ``accepted``: the folder loaded although it was tampered with (``predict`` is then tried on
  10 observations and its outcome recorded).

Prints one line per case and the counts per class; ``--json`` writes them.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TINY = ["--scenario", "keep-v0", "--num-envs", "1", "--threads", "1", "--no-progress-bar", "--no-curves",
        "--set", "max_cycles=20", "--net-arch", "16"]
PPO_ARGS = [*TINY, "--algo", "ppo", "--n-steps", "16", "--batch-size", "72", "--n-epochs", "1",
            "--timesteps", "144"]
SAC_ARGS = [*TINY, "--algo", "sac", "--learning-starts", "20", "--buffer-size", "500", "--gradient-steps", "1",
            "--timesteps", "60", "--no-normalize", "--save-replay-buffer"]

from benchmarks.tamper_cases import CASES  # noqa: E402  (after the repository is on the path)


# ------------------------------------------------------------------ worker
def _names_file(message: str, folder: Path) -> bool:
    names = ["model.json", "config.json", "weights.safetensors", "vecnormalize.json", "manifest.json",
             "replay_buffer.safetensors", "sub", "progress.json"]
    return any(n in message for n in names)


def _short(e: BaseException, folder: Path) -> str:
    """The error's type and message with the case folder shown as ``<case>``."""
    return f"{type(e).__name__}: {str(e).replace(str(folder.parent), '<cases>')[:300]}"


def _load_one(folder: Path, mode: str) -> dict[str, Any]:
    import numpy as np

    from baselines.learning.model_io import load_model_folder, predict_rows, sample_observations
    from baselines.learning.run_files import RunFileError
    from baselines.learning.train import load_trained

    try:
        if mode == "resume":
            model, config, stats = load_model_folder(folder, training=True, load_replay_buffer=True)
        else:
            model, config, stats = load_trained(folder)
    except RunFileError as e:
        kind = "clean" if _names_file(str(e), folder) else "raw"
        return {"outcome": kind, "error": _short(e, folder)}
    except BaseException as e:
        return {"outcome": "raw", "error": _short(e, folder)}
    try:
        actions = predict_rows(model, stats, sample_observations(config, 10))
        note = "finite actions" if np.all(np.isfinite(actions)) else "non-finite actions"
    except BaseException as e:
        note = f"predict failed: {type(e).__name__}: {str(e)[:200]}"
    return {"outcome": "accepted", "error": note}


def _worker(conn) -> None:
    import resource

    import torch

    torch.set_num_threads(1)
    import baselines.learning.train  # noqa: F401  (import before measuring the address space)

    with open("/proc/self/status") as f:
        vm = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
    limit = vm + 4 * 2**30
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    conn.send("ready")
    while True:
        job = conn.recv()
        if job is None:
            return
        folder, mode = job
        try:
            conn.send(_load_one(Path(folder), mode))
        except MemoryError:
            conn.send({"outcome": "resource", "error": "MemoryError past the address-space limit"})


class Worker:
    """A spawned process that loads folders one at a time; restarted after a time-out."""

    def __init__(self) -> None:
        self.proc = None
        self.conn = None

    def start(self) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child,), daemon=True)
        self.proc.start()
        if not self.conn.poll(120) or self.conn.recv() != "ready":
            raise RuntimeError("campaign worker did not start")

    def run(self, folder: Path, mode: str, timeout: float) -> dict[str, Any]:
        if self.proc is None or not self.proc.is_alive():
            self.start()
        t0 = time.perf_counter()
        self.conn.send((str(folder), mode))
        if self.conn.poll(timeout):
            try:
                result = self.conn.recv()
            except EOFError:
                result = {"outcome": "resource", "error": "worker died"}
        else:
            result = {"outcome": "resource", "error": f"no answer in {timeout:.0f} s"}
            self.proc.kill()
            self.proc.join()
            self.proc = None
        if self.proc is not None and not self.proc.is_alive():
            self.proc = None
            result.setdefault("error", "worker died")
        result["seconds"] = round(time.perf_counter() - t0, 2)
        return result

    def stop(self) -> None:
        if self.proc is not None and self.proc.is_alive():
            self.conn.send(None)
            self.proc.join(10)


def build_sources(root: Path) -> dict[str, Path]:
    """The two tiny models the tampered folders are copied from."""
    from baselines.learning.train import main as train_main

    sources = {"ppo": root / "src-ppo", "sac": root / "src-sac"}
    train_main([*PPO_ARGS, "--out", str(sources["ppo"])])
    train_main([*SAC_ARGS, "--out", str(sources["sac"])])
    return sources


def make_folder(root: Path, sources: dict[str, Path], case) -> Path:
    from baselines.learning.run_files import write_manifest

    cls, name, source, edit, _, manifest = case
    folder = root / "cases" / f"{cls}-{name}"
    shutil.copytree(sources[source], folder, ignore=shutil.ignore_patterns("checkpoints"))
    edit(folder)
    if manifest:
        write_manifest(folder)
    return folder


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--timeout", type=float, default=20.0)
    p.add_argument("--only", default=None, help="run one class only")
    args = p.parse_args(argv)
    cases = [c for c in CASES if args.only is None or c[0] == args.only]
    worker = Worker()
    rows = []
    with tempfile.TemporaryDirectory(prefix="tamper-") as tmp:
        root = Path(tmp)
        sources = build_sources(root)
        for case in cases:
            folder = make_folder(root, sources, case)
            res = worker.run(folder, case[4], args.timeout)
            rows.append({"class": case[0], "case": case[1], "mode": case[4], **res})
            print(f"{case[0]:>13} {case[1]:<26} {res['outcome']:<9} {res['seconds']:6.2f} s  "
                  f"{res.get('error', '')[:150]}", flush=True)
    worker.stop()
    per_class: dict[str, Counter] = {}
    for r in rows:
        per_class.setdefault(r["class"], Counter())[r["outcome"]] += 1
    total = Counter(r["outcome"] for r in rows)
    print(f"\n{len(rows)} tampered folders")
    for cls, c in per_class.items():
        print(f"  {cls:>13}: {dict(c)}")
    print(f"  {'total':>13}: {dict(total)}")
    out = {"cases": len(rows), "total": dict(total), "per_class": {k: dict(v) for k, v in per_class.items()},
           "rows": rows}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
