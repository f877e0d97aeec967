"""The grid loop and run description shared by the sweeps of this package
(``evaluate_information``, ``yaw_damping``): :func:`run_cells` runs one cell per grid entry with a
progress line each, :func:`run_meta` records the command, the machine and the wall time."""

from __future__ import annotations

import platform
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["run_cells", "run_meta"]


def run_cells(grid: Sequence[tuple], cell: Callable[..., dict[str, Any]],
              describe: Callable[[tuple, dict[str, Any]], str]) -> tuple[list[dict[str, Any]], float]:
    """``cell(*entry)`` for every entry of ``grid``, printing ``[k/K] describe(entry, row) (t s)``
    after each; returns the rows and the wall time (s)."""
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for k, entry in enumerate(grid, 1):
        rows.append(cell(*entry))
        print(f"[{k}/{len(grid)}] {describe(entry, rows[-1])} ({time.perf_counter() - t0:.0f} s)", flush=True)
    return rows, time.perf_counter() - t0


def run_meta(module: str, argv: Sequence[str] | None, wall_time: float, **extra: Any) -> dict[str, Any]:
    """The run's description: its command (``argv``, or the process's own arguments when None),
    ``extra`` fields, the machine and the wall time."""
    args = sys.argv[1:] if argv is None else list(argv)
    return dict(command=f"python -m {module} " + " ".join(args), **extra,
                machine=dict(platform=platform.platform(), processor=platform.processor(),
                             python=platform.python_version()),
                wall_time=wall_time)
