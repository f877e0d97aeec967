"""Run folders under crashes, kills and careless commands: which cases lose data.

Usage::

    python -m benchmarks.run_folder_campaign [--json PATH]

Each case drives ``python -m baselines.learning.train`` in subprocesses on a tiny PPO run
(keep-v0, one environment, 16 steps per rollout) inside a temporary folder and reports:

- ``data_loss``: a file that is not a run file was deleted, a run that exited 0 and printed
  "saved" is gone or was overwritten by another, or the training of a resumed segment that had
  run past a checkpoint interval was lost to a kill;
- ``litter``: an incomplete checkpoint folder or a temporary file still there after the next
  start;
- ``unbounded``: more checkpoints kept than the retention limit (every one without a limit).

Prints one line per case and the totals; ``--json`` writes them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
BASE = [sys.executable, "-m", "baselines.learning.train", "--scenario", "keep-v0", "--algo", "ppo",
        "--num-envs", "1", "--n-steps", "16", "--batch-size", "72", "--n-epochs", "1", "--net-arch", "16",
        "--threads", "1", "--no-progress-bar", "--no-curves", "--set", "max_cycles=20"]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([*BASE, *args], cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _run(args: list[str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*BASE, *args], cwd=REPO, env=ENV, capture_output=True, text=True, timeout=timeout)


def _wait_for(pred, timeout: float) -> bool:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.05)
    return True


def _checkpoints(out: Path) -> list[Path]:
    return sorted(p for p in (out / "checkpoints").glob("step_*") if (p / "manifest.json").is_file())


def _litter(out: Path) -> list[str]:
    found = [p for p in out.rglob("*") if ".tmp-" in p.name]
    found += [p for p in (out / "checkpoints").glob("step_*") if not (p / "manifest.json").is_file()]
    return sorted(str(p.relative_to(out)) for p in found)


def _finished(out: Path) -> dict[str, Any] | None:
    try:
        return json.loads((out / "train_info.json").read_text())
    except (OSError, ValueError):
        return None


def _small_run(out: Path) -> None:
    res = _run(["--timesteps", "300", "--out", str(out)])
    assert res.returncode == 0, res.stderr[-2000:]


def case_overwrite_keeps(root: Path, name: str, make) -> dict[str, Any]:
    """--overwrite on a finished run that also holds ``name`` (made by ``make``)."""
    out = root / f"ow-{name.strip('./').replace('/', '-')}"
    _small_run(out)
    make(out / name)
    res = _run(["--timesteps", "300", "--out", str(out), "--overwrite"])
    lost = not (out / name).exists()
    return {"data_loss": lost, "detail": f"exit {res.returncode}; {name} {'deleted' if lost else 'kept'}; "
            + (res.stderr.strip().splitlines() or [""])[-1][:160]}


def _dir_with_file(p: Path) -> None:
    p.mkdir(parents=True, exist_ok=True)
    (p / "HEAD").write_text("ref: refs/heads/main\n")


def _file(p: Path) -> None:
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("mine\n")


def case_two_at_once(root: Path, second: list[str], label: str) -> dict[str, Any]:
    """Two trainings into one --out, the second started while the first runs."""
    out = root / f"two-{label}"
    first = _start(["--timesteps", "20000", "--checkpoint-every", "2000", "--out", str(out), "--seed", "1"])
    _wait_for(lambda: (out / "run.json").is_file() or first.poll() is not None, 60)
    extra = ["--out", str(out)] if "--resume" not in second else []
    other = _start([*second, *extra])
    o2, e2 = other.communicate(timeout=300)
    o1, e1 = first.communicate(timeout=300)
    info = _finished(out)
    both_saved = first.returncode == 0 and other.returncode == 0
    winner = None if info is None else info.get("seed")
    lost = both_saved or (first.returncode == 0 and winner != 1)
    return {"data_loss": lost, "detail": f"exits {first.returncode}/{other.returncode}; "
            f"final run seed {winner}; second said: {(e2.strip().splitlines() or [o2.strip()])[-1][:160]}"}


def case_started_together(root: Path) -> dict[str, Any]:
    """Two trainings started at the same moment into one new --out."""
    out = root / "together"
    a = _start(["--timesteps", "3000", "--out", str(out), "--seed", "1"])
    b = _start(["--timesteps", "3000", "--out", str(out), "--seed", "2"])
    oa, ea = a.communicate(timeout=300)
    ob, eb = b.communicate(timeout=300)
    saved = ["saved" in oa, "saved" in ob]
    lost = a.returncode == 0 and b.returncode == 0
    return {"data_loss": lost, "detail": f"exits {a.returncode}/{b.returncode}, 'saved' printed {saved}; "
            f"{((ea + eb).strip().splitlines() or [''])[-1][:160]}"}


def case_kill_resume_kill(root: Path) -> dict[str, Any]:
    """kill -9 mid-run, resume in place, kill -9 again after the resumed segment has run past
    two checkpoint intervals: is any checkpoint newer than the first kill's there?"""
    out = root / "kill-twice"
    every = 1440
    p = _start(["--timesteps", "60000", "--checkpoint-every", str(every), "--out", str(out)])
    _wait_for(lambda: len(_checkpoints(out)) >= 1 or p.poll() is not None, 120)
    t1 = time.monotonic()
    _wait_for(lambda: len(_checkpoints(out)) >= 3 or p.poll() is not None, 120)
    per_interval = (time.monotonic() - t1) / 2
    p.kill()
    p.wait()
    first = _checkpoints(out)[-1]
    step0 = int(first.name.removeprefix("step_"))
    r = subprocess.Popen([*BASE[:3], "--resume", str(out), "--threads", "1", "--no-progress-bar"], cwd=REPO,
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait until the resumed segment has started training (its entry in run.json), then give
    # it the time the first segment needed for two checkpoint intervals, plus a margin

    def resumed() -> bool:
        try:
            return len(json.loads((out / "run.json").read_text()).get("resumes", [])) > 0
        except (OSError, ValueError):
            return False

    _wait_for(lambda: resumed() or r.poll() is not None, 120)
    time.sleep(2 * per_interval + 2.0)
    r.kill()
    r.wait()
    newest = _checkpoints(out)[-1]
    step1 = int(newest.name.removeprefix("step_"))
    lost = step1 <= step0
    return {"data_loss": lost, "detail": f"checkpoint at first kill {step0}, newest after second kill {step1} "
            f"(resumed segment ran {2 * per_interval + 2.0:.1f} s, {per_interval:.1f} s per interval before)"}


def case_incomplete_checkpoint(root: Path) -> dict[str, Any]:
    """A kill mid-checkpoint (simulated: a checkpoint folder without its manifest, temporary
    files in it and in the run folder), then --resume: is the litter removed?"""
    out = root / "mid-checkpoint"
    p = _start(["--timesteps", "60000", "--checkpoint-every", "1440", "--out", str(out)])
    _wait_for(lambda: len(_checkpoints(out)) >= 1 or p.poll() is not None, 120)
    p.kill()
    p.wait()
    last = _checkpoints(out)[-1]
    broken = last.with_name("step_999999999999")
    shutil.copytree(last, broken)
    (broken / "manifest.json").unlink()
    (broken / f".weights.safetensors.tmp-{p.pid}-0badc0de").write_bytes(b"partial")
    (out / f".run.json.tmp-{p.pid}-0badc0de").write_text("{")
    r = subprocess.Popen([*BASE[:3], "--resume", str(out), "--threads", "1", "--no-progress-bar"], cwd=REPO,
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8.0)
    r.kill()
    r.wait()
    left = _litter(out)
    return {"data_loss": False, "litter": bool(left), "detail": f"left after the next start: {left[:4]}"}


def case_retention(root: Path) -> dict[str, Any]:
    """--checkpoint-every 1: how many checkpoints are kept?"""
    out = root / "every-1"
    res = _run(["--timesteps", "3000", "--checkpoint-every", "1", "--out", str(out)])
    kept = len(_checkpoints(out))
    return {"data_loss": False, "unbounded": kept > 10,
            "detail": f"exit {res.returncode}; {kept} checkpoints kept"}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--only", default=None, help="run the cases whose name contains this")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="runfolders-") as tmp:
        root = Path(tmp)
        cases = [
            ("overwrite keeps .git/", lambda: case_overwrite_keeps(root, ".git", _dir_with_file)),
            ("overwrite keeps .notes", lambda: case_overwrite_keeps(root, ".notes", _file)),
            ("overwrite keeps notes.txt", lambda: case_overwrite_keeps(root, "notes.txt", _file)),
            ("overwrite keeps checkpoints/notes.txt",
             lambda: case_overwrite_keeps(root, "checkpoints/notes.txt", _file)),
            ("overwrite keeps tb/notes.txt", lambda: case_overwrite_keeps(root, "tb/notes.txt", _file)),
            ("two trainings started together", lambda: case_started_together(root)),
            ("--overwrite into a running run",
             lambda: case_two_at_once(root, ["--timesteps", "300", "--seed", "2", "--overwrite"], "overwrite")),
            ("--resume of a running run", lambda: case_two_at_once(root, ["--resume", str(root / "two-resume"),
                                                                           "--threads", "1"], "resume")),
            ("kill -9, resume, kill -9", lambda: case_kill_resume_kill(root)),
            ("kill mid-checkpoint, resume", lambda: case_incomplete_checkpoint(root)),
            ("--checkpoint-every 1", lambda: case_retention(root)),
        ]
        for name, fn in cases:
            if args.only is not None and args.only not in name:
                continue
            t0 = time.perf_counter()
            try:
                res = fn()
            except Exception as e:
                res = {"data_loss": None, "detail": f"case failed: {type(e).__name__}: {e}"}
            res = {"case": name, "seconds": round(time.perf_counter() - t0, 1), **res}
            res["detail"] = res["detail"].replace(str(root), "<root>")
            rows.append(res)
            flags = [k for k in ("data_loss", "litter", "unbounded") if res.get(k)]
            print(f"{name:<40} {','.join(flags) or 'ok':<20} {res['detail'][:170]}", flush=True)
    totals = {k: sum(bool(r.get(k)) for r in rows) for k in ("data_loss", "litter", "unbounded")}
    print(f"\n{len(rows)} cases: {totals}")
    out = {"cases": len(rows), "totals": totals, "rows": rows}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    main()
