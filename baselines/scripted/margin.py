"""Delay margin of the linear consensus network (paper eq. 5-6, the sign inside omega corrected;
docs/model.md, section 5) and a reference simulation of that network.

``M = w L + beta B`` is the network matrix of :class:`baselines.scripted.consensus.ConsensusPolicy`
(``L`` the graph Laplacian, ``B`` the leader pinning). For a uniform delay the network is stable
below ``tau* = min over the eigenvalues of M of tau*(lambda)`` (:func:`tau_star`,
:func:`delay_margin`); :func:`effective_delay` is the delay of an env that this margin bounds
(zero-order hold included) and :func:`constant_delay_for` its inverse;
:func:`simulate_linear_network` integrates the delayed linear network itself (what the margin
predicts, without vehicles).
"""

from __future__ import annotations

import math

import numpy as np

from uuv_env import comms
from uuv_env.config import EnvConfig

__all__ = ["tau_star", "network_matrix", "delay_margin", "effective_delay", "constant_delay_for",
           "simulate_linear_network"]


def tau_star(lam, gamma: float):
    """Delay bound (2) (s) of one mode with eigenvalue ``lam`` >= 0 (scalar or array)."""
    if gamma <= 0:
        raise ValueError(f"gamma={gamma!r}: expected gamma > 0")
    lam = np.asarray(lam, dtype=float)
    if np.any(lam < -1e-9):
        raise ValueError(f"eigenvalues {lam} must be >= 0 (M = wL + beta B is PSD)")
    lam = np.maximum(lam, 0.0)
    g2 = (1.0 + lam) ** 2 * gamma ** 2
    omega = np.sqrt((g2 + np.sqrt(g2 * g2 + 4.0 * lam ** 2)) / 2.0)
    with np.errstate(divide="ignore"):
        phase = np.arctan2((1.0 + lam) * gamma * omega, lam)  # -> pi/2 as lam -> 0
    out = phase / omega
    return float(out) if out.ndim == 0 else out


def network_matrix(adjacency, pinning, coupling: float = 1.0,
                   pinning_gain: float = 1.0) -> np.ndarray:
    """``M = coupling * L(adjacency) + pinning_gain * diag(pinning)`` (N, N)."""
    a = np.asarray(adjacency, dtype=float)
    b = np.asarray(pinning, dtype=float).reshape(-1)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or b.shape != (a.shape[0],):
        raise ValueError(f"adjacency {a.shape} and pinning {b.shape}: expected (N, N) and (N,)")
    return coupling * comms.laplacian(a) + pinning_gain * np.diag(b)


def delay_margin(adjacency, pinning, gamma: float, coupling: float = 1.0,
                 pinning_gain: float = 1.0) -> float:
    """Largest uniform delay (s) for which the delayed network (1) is stable: bound (2).

    The minimum of ``tau*(lambda)`` over the eigenvalues of ``M`` (a zero eigenvalue, e.g. the
    consensus mode of an unpinned graph, contributes its limit ``pi / (2 gamma)``; that mode
    then converges in velocity while its common position offset stays). ``M`` must be
    symmetric (undirected links): (2) is derived for real eigenvalues.
    """
    m = network_matrix(adjacency, pinning, coupling, pinning_gain)
    if not np.allclose(m, m.T, atol=1e-12):
        raise ValueError("delay_margin: the adjacency must be symmetric (undirected links); "
                         "bound (2) assumes real eigenvalues")
    lam = np.linalg.eigvalsh(m)
    return float(np.min(tau_star(lam, gamma)))


def effective_delay(config: EnvConfig) -> float:
    """The delay (s) the continuous-time bound (2) should be compared with for ``config``.

    The env rounds every message delay up to whole control periods ``T``
    (``d = ceil(tau / T)``) and the controller's output is held for one period (zero-order
    hold), which acts like a further delay of about ``T / 2``: ``ceil(tau_max / T) T + T / 2``
    with ``tau_max`` the configured maximum delay (``EnvConfig.max_delay``). With no delay
    it is ``T / 2``. A table labelled "x tau*" by the nominal delay understates it: at
    T = 0.1 s and tau* = 0.5 s a nominal 0.8 tau* runs at 0.9 tau*.
    """
    period = float(config.control_period)
    return config.delay_steps_max * period + 0.5 * period


def constant_delay_for(effective: float, control_period: float) -> float:
    """The constant delay (s, a whole number of control periods) whose effective delay
    (:func:`effective_delay`) is nearest to ``effective``."""
    if not (math.isfinite(effective) and effective >= 0):
        raise ValueError(f"effective={effective!r}: expected a finite delay >= 0 s")
    steps = max(0, int(round((effective - 0.5 * control_period) / control_period)))
    return steps * control_period


def simulate_linear_network(m: np.ndarray, gamma: float, tau: float, e0: np.ndarray,
                            v0: np.ndarray, t_end: float, steps_per_delay: int = 64,
                            own_delayed: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the linear delayed network ``e'' = -M e(t-tau) - gamma (I+M) e'(t-tau)``.

    A history buffer holds every past state; before t = 0 the state is the initial one (the
    env's convention). The step is ``h = tau / steps_per_delay`` so the delayed sample is an
    exact grid point, and the update is the trapezoid rule (second order). With
    ``own_delayed=False`` the diagonal of the feedback uses the current state instead.

    Args:
        m: (N, N) network matrix; gamma: damping gain (1/s); tau: delay (s, > 0).
        e0, v0: (N,) or (N, k) initial errors (m) and rates (m/s).
        t_end: horizon (s).

    Returns:
        times (T,), errors (T, N[, k]) and rates (T, N[, k]) sampled every ``h``.
    """
    h = tau / steps_per_delay
    n_steps = int(math.ceil(t_end / h))
    d = int(steps_per_delay)
    k_pos = -np.asarray(m, dtype=float)
    k_vel = -gamma * (np.eye(len(m)) + np.asarray(m, dtype=float))
    if own_delayed:
        dp, dv = np.zeros_like(k_pos), np.zeros_like(k_vel)
    else:  # move the diagonal (own) part onto the current state
        dp, dv = np.diag(np.diag(k_pos)), np.diag(np.diag(k_vel))
    op, ov = k_pos - dp, k_vel - dv
    e = np.zeros((n_steps + 1,) + np.shape(e0))
    v = np.zeros_like(e)
    e[0], v[0] = e0, v0

    def accel(j: int, e_now: np.ndarray, v_now: np.ndarray) -> np.ndarray:
        j = max(j, 0)
        return op @ e[j] + ov @ v[j] + dp @ e_now + dv @ v_now

    for k in range(n_steps):  # Heun; the delayed part is an exact grid sample
        a_k = accel(k - d, e[k], v[k])
        e_p, v_p = e[k] + h * v[k], v[k] + h * a_k
        a_p = accel(k + 1 - d, e_p, v_p)
        v[k + 1] = v[k] + 0.5 * h * (a_k + a_p)
        e[k + 1] = e[k] + 0.5 * h * (v[k] + v_p)
    return np.arange(n_steps + 1) * h, e, v
