"""One error path for the command-line tools.

A user error (a bad argument; a missing, corrupt or mismatched file; an unavailable device; an
unwritable output) is a :class:`UserError` whose message reads ``<what is wrong>; <what is allowed
or what to do>`` and names the argument and the file. :func:`tool_main` prints it as the single
line ``error: <message>`` on stderr and exits with status 2, argparse's own status for a bad
command line. ``--debug`` (or ``WARP_HUMANOID_DEBUG=1``) re-raises it with its traceback instead.
Any other exception is a programming error and keeps its traceback.

Light on purpose: the deployment example imports it without Warp or torch.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
from typing import Callable, Iterator, NoReturn

USER_ERROR_STATUS = 2
"""Exit status of every refused input (argparse's usage errors use it too)."""

DEBUG_ENV = "WARP_HUMANOID_DEBUG"
"""Environment variable that, set to 1, shows user errors with their traceback (as ``--debug``)."""


class UserError(Exception):
    """A mistake in the command line or in the files it names; ``str(e)`` is the one-line message."""


def debug_requested(argv: list[str] | None) -> bool:
    """True if ``--debug`` is among ``argv`` (default: ``sys.argv[1:]``) or ``WARP_HUMANOID_DEBUG=1``."""
    args = sys.argv[1:] if argv is None else [str(a) for a in argv]
    return "--debug" in args or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def one_line(message: str) -> str:
    """``message`` with its line breaks folded, so the refusal stays one line."""
    return " ".join(str(message).split())


def add_debug_option(ap: argparse.ArgumentParser) -> None:
    """``--debug``: show a refused input's traceback (read by :func:`tool_main` from argv)."""
    ap.add_argument("--debug", action="store_true",
                    help=f"show the traceback of a refused input too (or set {DEBUG_ENV}=1)")


def refuse(message: str) -> NoReturn:
    """Print ``error: <message>`` on stderr and exit with status 2."""
    print(f"error: {one_line(message)}", file=sys.stderr)
    raise SystemExit(USER_ERROR_STATUS)


def tool_main(main: Callable[..., int]) -> Callable[..., int]:
    """Decorate a tool's ``main(argv=None)``: a :class:`UserError` becomes one line and status 2."""

    @functools.wraps(main)
    def run(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except UserError as e:
            if debug_requested(argv):
                raise
            refuse(str(e))

    return run


@contextlib.contextmanager
def user_input(prefix: str = "", suffix: str = "",
               kinds: tuple[type[BaseException], ...] = (ValueError, OSError)) -> Iterator[None]:
    """Turn the ``kinds`` exceptions raised inside the block (validation of the command line and
    of the files it names) into :class:`UserError`, their message between ``prefix`` and ``suffix``.
    Use it only around checks of input, so that errors of the work itself keep their traceback."""
    try:
        yield
    except kinds as e:
        text = str(e) if not isinstance(e, OSError) or not e.filename else f"{e.filename}: {e.strerror}"
        raise UserError(f"{prefix}{text}{suffix}") from e


__all__ = ["USER_ERROR_STATUS", "DEBUG_ENV", "UserError", "debug_requested", "one_line", "add_debug_option",
           "refuse", "tool_main", "user_input"]
