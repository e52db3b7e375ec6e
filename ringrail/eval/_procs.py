"""Child processes that die with their parent, and signal handling around a run.

``kill -9`` of a run cannot clean up, so every child ringrail starts (pool workers, the
ffmpeg encoder) asks the kernel to kill it when its parent dies
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``, Linux). Elsewhere this is a no-op and children
rely on their pipes closing.

:func:`interrupt_handling` makes SIGTERM raise
:class:`~ringrail.errors.TerminationRequested` (a ``KeyboardInterrupt``) in the main thread,
so Ctrl-C and SIGTERM run the same clean-up, and :func:`restore_default_signals` is called
after the first interrupt so that a second one exits at once.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
from collections.abc import Iterator

from ringrail.errors import TerminationRequested

__all__ = [
    "die_with_parent",
    "init_worker",
    "interrupt_handling",
    "release_free_memory",
    "restore_default_signals",
]

_PR_SET_PDEATHSIG = 1
# Loaded once in the parent: a ``preexec_fn`` runs between fork and exec, where loading a
# shared library is not safe.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def die_with_parent(expected_parent: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent exits (Linux only).

    Args:
        expected_parent: the parent's pid; if the parent has already gone (we were
            reparented before the request took effect), exit now.
    """
    if _LIBC is None:
        return
    _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if expected_parent is not None and os.getppid() != expected_parent:
        os._exit(1)


def release_free_memory() -> None:
    """Give the heap's free pages back to the kernel (glibc ``malloc_trim``; else a no-op).

    Compiling a MuJoCo scene frees tens of MB of scratch that glibc would otherwise keep
    in the process for its lifetime (measured: 38 MB of the default rail's 65 MB).
    """
    trim = getattr(_LIBC, "malloc_trim", None) if _LIBC is not None else None
    if trim is not None:
        trim(0)


def init_worker(parent: int | None = None) -> None:
    """Initialiser of every pool worker.

    The worker dies with its parent, ignores SIGINT (a Ctrl-C in a terminal reaches the
    whole process group; the parent alone decides what to cancel, so workers print no
    tracebacks) and uses one BLAS/OpenMP thread: the jobs are the parallelism, and a
    fixed thread count keeps floating-point reductions identical whatever ``jobs`` is.
    """
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _raise_termination(signum, frame):
    raise TerminationRequested(f"signal {signum}")


@contextlib.contextmanager
def interrupt_handling() -> Iterator[None]:
    """Within the block SIGTERM raises ``TerminationRequested``; handlers restored after.

    Outside the main thread (where Python cannot install handlers) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGTERM, _raise_termination)
    if previous[signal.SIGINT] in (signal.SIG_DFL, None):
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def restore_default_signals() -> None:
    """After a first interrupt: a second Ctrl-C or SIGTERM ends the process at once."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
