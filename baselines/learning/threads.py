"""One torch thread count for training, evaluation and the demo, set once at start-up.

torch's default (one thread per core, plus inter-op threads) ran PPO 5-10x slower on a shared
2-core machine than one thread (baselines/learning/TRAINING_NOTES.md): the policies are small MLPs, so
the thread pool costs more than it gains. Every command line therefore takes ``--threads``
(default 1; 0 keeps torch's own default) and calls :func:`set_torch_threads` before any model
is built or loaded.
"""

from __future__ import annotations

import argparse

__all__ = ["DEFAULT_THREADS", "add_threads_argument", "set_torch_threads", "threads_from_command_line"]

DEFAULT_THREADS = 1


def add_threads_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--threads N`` (default :data:`DEFAULT_THREADS`) to ``parser``."""
    parser.add_argument("--threads", type=int, default=DEFAULT_THREADS,
                        help=f"torch threads (default {DEFAULT_THREADS}; 0: torch's own default, "
                             "which ran PPO 5-10x slower on a shared 2-core machine)")


def set_torch_threads(threads: int) -> int | None:
    """Set torch's intra-op thread count to ``threads`` (0: leave torch's default).

    Returns the thread count torch now uses, or None when torch is not installed (nothing to
    set: the scripted baselines do not need it). A negative or non-integer count raises
    ValueError naming ``threads``."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ValueError(f"threads={threads!r}: expected 0 (torch's default) or a positive integer")
    try:
        import torch
    except ImportError:
        return None
    if threads:
        torch.set_num_threads(threads)
    return torch.get_num_threads()


def threads_from_command_line(threads: int) -> int | None:
    """:func:`set_torch_threads` for a ``--threads`` value: a bad count exits with a message."""
    try:
        return set_torch_threads(threads)
    except ValueError as exc:
        raise SystemExit(f"--threads: {exc}") from None
