"""Optional numba kernels of the batched core's hot stages (``EnvConfig.backend``).

The numpy stages of :mod:`uuv_env.core` are the reference implementation. With
``backend="numba"``, or ``"auto"`` (the default) when numba imports (it is a dependency of
uuv-env), the core builds these stage objects instead, each a subclass of its numpy stage with
one method replaced by a fused loop that performs the same floating-point operations in the
same order:

- ``dynamics``: :class:`uuv_env.kernels.dynamics.KernelPlant` (both action modes, every
  current model; the finned vehicle's RK4 is :class:`uuv_env.kernels.finned.FinnedKernel`,
  with numpy's ``exp`` and its BLAS product kept as numpy calls), and the navigation drift,
  :func:`uuv_env.kernels.noise.drift_step` (where numpy's ``log1p`` is the C library's);
- ``kinematics``: :func:`uuv_env.kernels.plan_bank.bank_now` (a reference bank evaluated in
  one loop) and :func:`uuv_env.kernels.kinematics.kinematics` (slots, velocities and slot
  errors);
- ``communicate``: :class:`uuv_env.kernels.channel.KernelChannel` (distances, every delay model
  and topology, per-episode delays, i.i.d. packet loss, the message written straight into the
  ring, the receivers' own send-time positions) and the TDMA
  link layer, :class:`uuv_env.kernels.link.KernelLinkLayer` (any modem and loss model; slotted
  ALOHA and the broadcast link layer keep numpy);
- ``score``: the episode metrics, :func:`uuv_env.kernels.metrics.update_metrics` (the reward
  terms that read them stay numpy);
- ``observe``: :class:`uuv_env.kernels.observe.KernelObservations` (both frames, pinned
  reference access, navigation drift, ranging noise (drawn in the loop where numpy's ``log1p``
  is the C library's), ``max_neighbours``, ``obs_slot_offset``,
  charted obstacles, the sonar's obstacle blocks, send-time ranging, the plan through messages
  read from the reference bank by :mod:`uuv_env.kernels.plan_bank`; the sonar's memory update
  stays numpy; the plan through messages with ``max_neighbours`` keeps the numpy stage).

A configuration outside a kernel's cover runs that stage on numpy; :func:`plan` says which
stage runs where, :func:`build_stages` builds the stage objects accordingly (the core names no
stage class) and ``Core.stage_backends`` records the plan. Results are bit-identical to the
numpy path (``tests/test_kernels.py``). numba is imported only when a kernel is built; the machine
code is cached in :func:`cache_dir`.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

__all__ = ["BACKENDS", "available", "resolve_backend", "plan", "Stages", "build_stages", "cache_dir"]

#: Values of ``EnvConfig.backend``.
BACKENDS = ("numpy", "numba", "auto")
#: Core stages that have a kernel.
KERNEL_STAGES = ("dynamics", "kinematics", "communicate", "score", "observe")


@cache
def _numba_imports() -> bool:
    if importlib.util.find_spec("numba") is None:
        return False
    try:
        import numba  # noqa: F401
    except Exception:  # installed but broken (say, an llvmlite that does not match)
        return False
    return True


def available() -> bool:
    """Whether numba can be imported."""
    return _numba_imports()


def cache_dir() -> str:
    """Where the kernels' machine code is cached: ``$UUV_ENV_CACHE_DIR``, else
    ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/uuv-env/numba`` (``~/.cache/uuv-env/numba``)."""
    for var in ("UUV_ENV_CACHE_DIR", "NUMBA_CACHE_DIR"):
        if os.environ.get(var):
            return os.environ[var]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "uuv-env", "numba")


def resolve_backend(name: str) -> str:
    """``"numpy"`` or ``"numba"`` for an ``EnvConfig.backend`` value: ``"auto"`` is numba when
    it imports, else numpy; ``"numba"`` without numba raises ``ImportError`` saying so."""
    if name not in BACKENDS:
        raise ValueError(f"backend={name!r}: expected one of {BACKENDS}")
    if name == "auto":
        return "numba" if available() else "numpy"
    if name == "numba" and not available():
        raise ImportError("backend='numba': numba does not import (it is a dependency of uuv-env: "
                          "pip install 'numba>=0.60'), or use backend='numpy' or 'auto'")
    return name


def plan(config) -> dict[str, str]:
    """Stage name -> ``"numba"`` or ``"numpy"``: where each kernelised stage of the core runs
    for ``config`` (every other stage of ``Core.STAGES`` runs on numpy)."""
    if resolve_backend(config.backend) == "numpy":
        return dict.fromkeys(KERNEL_STAGES, "numpy")
    from .channel import supports_link
    from .observe import supports
    from .probe import complex_rounding, libm_matches

    libm = libm_matches()
    covered = {"dynamics": libm, "kinematics": libm,
               "communicate": supports_link(config),
               "score": config.num_vehicles <= 512 and libm,
               "observe": supports(config) and complex_rounding() is not None and libm}
    return {k: "numba" if ok else "numpy" for k, ok in covered.items()}


@dataclass
class Stages:
    """The stage objects of one core, each the numpy stage or its kernel (:func:`build_stages`).

    Attributes:
        plant: the ``dynamics`` stage (:class:`uuv_env.plant.Plant` or its kernel).
        channel: the ``communicate`` stage (:class:`uuv_env.channel.AcousticChannel` or its kernel).
        observations: the ``observe`` stage (:class:`uuv_env.observations.ObservationBuilder` or
            its kernel); its ``layout`` is the configuration's observation layout.
        kinematics: ``(phys, reference, delta, current) -> Kinematics`` of the ``kinematics`` stage.
        update_metrics: the episode metrics update of the ``score`` stage
            (:func:`uuv_env.metrics.update_metrics` or its kernel).
        drift_step: the navigation drift of the ``dynamics`` stage
            (:func:`uuv_env.navigation.drift_step` or its kernel, :mod:`uuv_env.kernels.noise`).
        references_now: ``(references, t) -> ReferenceSample`` of the ``kinematics`` stage
            (:func:`references_now`, or :func:`uuv_env.kernels.plan_bank.bank_now`).
        backends: :func:`plan` for the configuration: stage name -> ``"numba"`` or ``"numpy"``.
    """

    plant: Any
    channel: Any
    observations: Any
    kinematics: Callable[..., Any]
    update_metrics: Callable[..., Any]
    backends: dict[str, str]
    drift_step: Callable[..., None]
    references_now: Callable[..., Any]


def references_now(references, t):
    """``references(t)``: the reference of every environment at its own time (numpy)."""
    return references(t)


def build_stages(config, num_envs: int, obstacles) -> Stages:
    """The stage objects of ``num_envs`` environments of ``config`` with the charted
    ``obstacles`` (K, 3): each kernelised stage on the backend :func:`plan` chooses for it."""
    from ..channel import AcousticChannel
    from ..kinematics import Kinematics
    from ..metrics import update_metrics
    from ..navigation import drift_step
    from ..observations import ObservationBuilder, ObservationLayout
    from ..plant import Plant

    backends = plan(config)
    fast = {k for k, v in backends.items() if v == "numba"}
    kinematics, metrics, plant_cls, channel_cls = Kinematics.from_state, update_metrics, Plant, AcousticChannel
    now = references_now
    if "kinematics" in fast:
        from .kinematics import kinematics
        from .plan_bank import bank_now as now
    if "score" in fast:
        from .metrics import update_metrics as metrics
    if "dynamics" in fast:
        from .dynamics import KernelPlant as plant_cls
        from .probe import log1p_matches

        if log1p_matches():  # the drift's Box-Muller in the kernel (cos and sin: libm_matches)
            from .noise import drift_step
    if "communicate" in fast:
        from .channel import KernelChannel as channel_cls
    plant = plant_cls(config, num_envs)
    channel = channel_cls(config, num_envs)
    layout = ObservationLayout.for_config(config)
    args = (layout, config, num_envs, obstacles, channel.pinning, channel.access)
    link = max(1.0, float(channel.static_adjacency.max()))
    if "observe" in fast:
        from .observe import KernelObservations
        from .probe import complex_rounding, log1p_matches

        observations = KernelObservations(*args, link=link, fused=complex_rounding() == "fused",
                                          draws=log1p_matches())
    else:
        observations = ObservationBuilder(*args, link=link)
    return Stages(plant, channel, observations, kinematics, metrics, backends, drift_step, now)
