"""Scripted controllers: the policy base and batched rollout loop (``base``), the paper's delayed
consensus law (``consensus``), leaders-only pinning with dead reckoning (``slow_link``), the
information-structure helpers (``information``), the obstacle and separation field
(``avoidance``), the separation shield over any accel policy (``shield``), the finned hull's
autopilot (``finned_autopilot``) and the registry that names them (``registry``:
:func:`make_policy`).

May import ``uuv_env`` and ``baselines.assignment``; nothing else of ``baselines``.
"""
