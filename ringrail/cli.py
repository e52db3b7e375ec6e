"""The ``ringrail`` command.

Each subsystem contributes its subcommands through a ``register(subparsers)`` function
in its own commands module, so that this file stays a thin dispatcher and heavy imports
(MuJoCo, scikit-learn, matplotlib) happen only when a command runs. A commands module
must import none of them at module level (tests/test_imports.py checks): every ``ringrail``
invocation builds the parser.

Errors and exit status (documented in the README):

- ``0``: success.
- ``1``: the run failed: a :class:`~ringrail.errors.RingRailError` other than those
  below (a rail that cannot be built, a learner that cannot fit), a full disk, an I/O
  error.
- ``2``: the command line cannot work as given: argparse's usage errors,
  :class:`~ringrail.errors.InvalidParameterError`, a demonstration file that cannot be
  read (:class:`~ringrail.errors.DemoFileError`), a path that is missing, a directory
  where a file is wanted (or the reverse), not writable or on a read-only file system
  (an :class:`~ringrail.errors.OutputPathError` without an OS error behind it too).
- ``130``: interrupted (Ctrl-C); ``143``: terminated (SIGTERM, raised as
  :class:`~ringrail.errors.TerminationRequested` so the same clean-up runs as for Ctrl-C).

Errors 1 and 2 print one line, ``ringrail COMMAND: error: ...``, naming the option or
path. Any other exception, a plain ``ValueError`` included, is a bug in ringrail and
shows its traceback: every deliberate check raises a class of :mod:`ringrail.errors`.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from ringrail import __version__
from ringrail.errors import (
    DemoFileError,
    InvalidParameterError,
    OutputPathError,
    RingRailError,
    TerminationRequested,
)

# Modules providing ``register(subparsers)``; each adds its commands with
# ``parser.set_defaults(func=handler)`` where ``handler(args) -> int``.
COMMAND_MODULES = (
    "ringrail.envs.commands",  # render
    "ringrail.demos.commands",  # collect, info
    "ringrail.eval.commands",  # evaluate, sweep
    "ringrail.eval.study2d_commands",  # study2d
    "ringrail.geometry.commands",  # rails
)

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130, as a shell reports Ctrl-C
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143

# OS errors that mean "the path on the command line is wrong", not "the run failed".
_PATH_ERRNOS = frozenset(
    {
        errno.ENOENT,
        errno.EISDIR,
        errno.ENOTDIR,
        errno.EEXIST,
        errno.EACCES,
        errno.EPERM,
        errno.EROFS,
        errno.ENAMETOOLONG,
    }
)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="ringrail",
        description="Ring-and-rail testbed for learning from imperfect demonstrations.",
    )
    parser.add_argument("--version", action="version", version=f"ringrail {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


_PATH_ERRORS = (
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    FileExistsError,
    PermissionError,
)


def exit_status(exc: BaseException) -> int:
    """The exit status for an error a command raised (see the module docstring)."""
    if isinstance(exc, (InvalidParameterError, DemoFileError, _PATH_ERRORS)):
        return EXIT_USAGE
    if isinstance(exc, OutputPathError) and exc.errno is None:
        return EXIT_USAGE  # raised by a command about its output option, no OS error behind
    if isinstance(exc, OSError):
        return EXIT_USAGE if exc.errno in _PATH_ERRNOS else EXIT_FAILURE
    return EXIT_FAILURE


def _one_line(exc: BaseException) -> str:
    """The error as one line that names the path (OSError's own text may not)."""
    if isinstance(exc, OSError) and not isinstance(exc, RingRailError):
        if exc.filename is not None and exc.strerror:
            text = f"{exc.strerror}: {exc.filename!r}"
            if exc.filename2 is not None:
                text += f" -> {exc.filename2!r}"
            return text
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _raise_termination(signum: int, frame: object) -> None:
    raise TerminationRequested(f"received signal {signum}")


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the command runs, SIGTERM raises :class:`TerminationRequested` (main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be installed from the main thread
        return
    previous = signal.signal(signal.SIGTERM, _raise_termination)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _wants_version(argv: Sequence[str]) -> bool:
    # Options before the command word are the top-level ones; answer --version without
    # importing any commands module.
    for token in argv:
        if token == "--version":
            return True
        if not token.startswith("-"):
            return False
    return False


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code (never raises SystemExit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if _wants_version(argv):
        print(f"ringrail {__version__}")
        return 0
    command = "ringrail"
    try:
        with _sigterm_raises():
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, or a usage error argparse has printed
                return exc.code if isinstance(exc.code, int) else EXIT_USAGE
            if not getattr(args, "func", None):
                parser.print_help(sys.stderr)
                return EXIT_USAGE
            command = f"ringrail {args.command}"
            try:
                return int(args.func(args) or 0)
            except (RingRailError, OSError) as exc:
                print(f"{command}: error: {_one_line(exc)}", file=sys.stderr)
                return exit_status(exc)
    except TerminationRequested as exc:
        if not getattr(exc, "reported", False):  # the runner's own line says more
            print(f"{command}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt as exc:
        if not getattr(exc, "reported", False):
            print(f"{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
