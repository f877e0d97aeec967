"""Copy a training run's learning curve and the essentials of its record into
``benchmarks/results/learning/NAME.csv`` / ``.png`` / ``.json``.

``python -m baselines.learning.record RUN NAME [--into DIR]``: ``learning_curve.csv`` and
``learning_curve.png`` of the run folder are copied as ``NAME.csv`` / ``NAME.png``, and
``NAME.json`` holds the entries of ``train_info.json`` listed in :data:`KEYS` (command, seed,
timesteps, wall time, hyper-parameters, overrides, residual, versions, evaluation) that the run
has.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

__all__ = ["KEYS", "record", "main"]

#: The ``train_info.json`` entries kept in ``NAME.json``, in this order.
KEYS = ("command", "scenario", "algo", "policy_label", "residual", "seed", "timesteps", "wall_time_s",
        "total_timesteps", "total_wall_time_s", "hyperparams", "overrides", "torch_threads",
        "started_utc", "consensus_formation_error_mean", "evaluation", "ratio_to_consensus",
        "versions")

OUT = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "learning"


def record(run: str | Path, name: str, into: str | Path = OUT) -> dict[str, Any]:
    """Copy the curve of ``run`` as ``into/name.csv`` / ``.png`` and write ``into/name.json``.

    Raises:
        FileNotFoundError: the run has no ``train_info.json`` or no learning curve (naming it).
        ValueError: ``name`` is empty or holds a path separator.
    """
    run, into = Path(run), Path(into)
    if not name or "/" in name or "\\" in name:
        raise ValueError(f"name={name!r}: expected a file stem without a path separator")
    needed = [run / "train_info.json", run / "learning_curve.csv", run / "learning_curve.png"]
    for path in needed:
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: not a finished baselines.learning.train run "
                                    "with curves")
    info = json.loads(needed[0].read_text())
    kept = {k: info[k] for k in KEYS if k in info}
    into.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(needed[1], into / f"{name}.csv")
    shutil.copyfile(needed[2], into / f"{name}.png")
    (into / f"{name}.json").write_text(json.dumps(kept, indent=1) + "\n")
    return kept


def main(argv: list[str] | None = None) -> None:
    """Command line: ``RUN NAME [--into DIR]``."""
    p = argparse.ArgumentParser(prog="python -m baselines.learning.record", description=__doc__.split("\n")[0])
    p.add_argument("run")
    p.add_argument("name")
    p.add_argument("--into", default=str(OUT))
    a = p.parse_args(argv)
    kept = record(a.run, a.name, a.into)
    print(f"{a.into}/{a.name}.csv/.png/.json ({len(kept)} entries)")


if __name__ == "__main__":
    main()
