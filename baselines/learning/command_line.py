"""How every command line of the project reports an error.

``uuv-env`` and its subcommands, ``python -m baselines.evaluation.evaluate`` and ``python -m
baselines.learning.train`` run their ``main`` through :func:`run_command`. An expected user
error (:data:`USER_ERRORS`: a bad value, an unknown name in a registry, an unknown or invalid
config key, a missing file, a run folder that fails its checks, a missing optional extra, or a
``SystemExit`` with a message) ends the command with one line on stderr, ``PROG: error:
MESSAGE``, and exit status 2, the status argparse gives a bad argument. ``--debug`` anywhere
before a ``--`` re-raises the error with its traceback. Any other exception is a bug and keeps
its traceback.

The ``main`` functions themselves still raise, so code and tests that call them get the
exception. This module sits in ``learning``, the lowest trade with a command line, so that
``learning``, ``evaluation`` and ``cli`` can share it (``docs/design.md``, import rules).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from uuv_env.extras import MissingExtraError

__all__ = ["USER_ERRORS", "EXIT_USER_ERROR", "add_debug_argument", "split_debug", "error_line",
           "run_command"]

#: Exceptions that mean "the command was given something wrong", reported in one line. ValueError
#: covers the registries' unknown names, EnvConfig's unknown or invalid keys and
#: baselines.learning.run_files.RunFileError (and the untrusted-model error derived from it).
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, KeyError, FileNotFoundError,
                                                NotADirectoryError, IsADirectoryError,
                                                MissingExtraError)

#: Exit status of a user error (argparse uses 2 for a bad argument).
EXIT_USER_ERROR = 2


def add_debug_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--debug`` to ``parser`` (so that ``--help`` lists it; :func:`run_command` acts on it)."""
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show the full traceback instead of one line")


def split_debug(argv: Sequence[str]) -> tuple[list[str], bool]:
    """``argv`` without its ``--debug`` flags (those before a ``--``) and whether it had one."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    kept = [a for a in argv[:end] if a != "--debug"] + argv[end:]
    return kept, len(kept) != len(argv)


def error_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (a KeyError's message without its quotes)."""
    if isinstance(exc, KeyError) and len(exc.args) == 1:
        text = str(exc.args[0])
    else:
        text = str(exc)
    return " ".join(text.split()) or type(exc).__name__


def run_command(main: Callable[[list[str]], Any], argv: Sequence[str] | None, prog: str | Callable[
        [list[str]], str]) -> int:
    """Run ``main(argv)`` (``argv`` without ``--debug``; None: ``sys.argv[1:]``) and return the exit
    status: ``main``'s own if it returns an int, else 0; 2 after printing a user error as one line
    ``PROG: error: MESSAGE`` to stderr. ``prog`` is the program's name, or a function of the
    argument list that gives it (``uuv-env`` names its subcommand)."""
    argv, debug = split_debug(sys.argv[1:] if argv is None else argv)
    name = prog(argv) if callable(prog) else prog
    try:
        result = main(argv)
    except USER_ERRORS as exc:
        if debug:
            raise
        message = error_line(exc)
    except SystemExit as exc:  # raise SystemExit("message"): a user error said by the code
        if debug or exc.code is None or isinstance(exc.code, int):
            raise
        message = error_line(Exception(exc.code))
    else:
        return result if isinstance(result, int) and not isinstance(result, bool) else 0
    print(f"{name}: error: {message}", file=sys.stderr, flush=True)
    return EXIT_USER_ERROR
