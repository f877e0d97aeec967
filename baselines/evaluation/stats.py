"""The one confidence-interval convention of every table, figure and note: the mean of the
finite per-seed values and a Student-t 95 % half-width ``t(0.975, n - 1) s / sqrt(n)``.

With 20 seeds the t quantile is 2.093, 7 % wider than the normal approximation's 1.96; with 3
seeds 4.30 against 1.96. NaN values (an episode that never re-formed has no re-form time) are
left out and counted out; fewer than two finite values give a NaN half-width.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["mean_ci95", "t_quantile_975"]


def t_quantile_975(dof: int) -> float:
    """The 97.5 % quantile of Student's t with ``dof`` degrees of freedom."""
    from scipy import stats

    return float(stats.t.ppf(0.975, dof))


def mean_ci95(values: Any) -> tuple[float, float, int]:
    """Mean, t-based 95 % half-width and count of the finite ``values`` (module docstring)."""
    x = np.asarray(values, float).reshape(-1)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, 0
    if x.size == 1:
        return float(x[0]), math.nan, 1
    half = t_quantile_975(x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half), int(x.size)
