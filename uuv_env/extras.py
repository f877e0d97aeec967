"""Optional dependencies: a clear error when the ``rl`` extra is missing.

The environment itself needs numpy, scipy, gymnasium, pettingzoo, matplotlib and numba. Training,
evaluation of learned models and the SB3 vector env need the ``rl`` extra (torch,
Stable-Baselines3, SuperSuit). :func:`require_rl` turns a bare ``ModuleNotFoundError`` deep in
an import chain into one message that says what to install.
"""

from __future__ import annotations

import importlib

__all__ = ["RL_MODULES", "MissingExtraError", "require_rl"]

RL_MODULES: tuple[str, ...] = ("torch", "stable_baselines3")
"""Modules of the ``rl`` extra that the SB3 paths import."""

#: The README's install of the extra: the CPU torch first, pinned (an unpinned torch pulls a
#: multi-gigabyte CUDA build), then the extra, from the project's checkout.
INSTALL_HINT = ("install the rl extra from the uuv-env checkout: "
                'pip install torch==2.13.0 && pip install -e ".[rl]"')


class MissingExtraError(ImportError):
    """An optional dependency group is not installed."""


def require_rl(feature: str, modules: tuple[str, ...] = RL_MODULES) -> None:
    """Raise :class:`MissingExtraError` naming ``feature`` unless every module in ``modules``
    imports (the modules are imported, so the check sees exactly what the feature would)."""
    missing = []
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise MissingExtraError(f"{feature} needs {', '.join(missing)} (the 'rl' extra), which "
                                f"is not installed; {INSTALL_HINT}")
