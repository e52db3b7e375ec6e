"""Children that tests interrupt with real signals: one way to start them and wait on them.

Timeouts here only guard against hangs; no test asserts on wall-clock time.
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable, Sequence


def _default_sigint() -> None:
    # The child must take Ctrl-C even when this test run was started with SIGINT ignored
    # (a background job, nohup): an ignored disposition is inherited through exec.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def spawn(
    argv: Sequence[str],
    *,
    new_session: bool = False,
    stdout: int | None = subprocess.PIPE,
    stderr: int | None = subprocess.PIPE,
) -> subprocess.Popen:
    """Start ``argv`` with text pipes and the default SIGINT disposition.

    Args:
        argv: the command line.
        new_session: run it in a session (and process group) of its own, whose id is its
            pid: see :func:`process_group`.
        stdout, stderr: as for :class:`subprocess.Popen` (default: pipes).
    """
    return subprocess.Popen(
        list(argv),
        stdout=stdout,
        stderr=stderr,
        text=True,
        start_new_session=new_session,
        preexec_fn=_default_sigint,
    )


def wait_for(predicate: Callable[[], bool], timeout: float = 120.0, what: str = "condition"):
    """Poll ``predicate`` every 0.1 s; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def process_group(pgid: int) -> list[str]:
    """Live (non-zombie) processes of a process group, as ``ps`` lines "STAT CMD"."""
    done = subprocess.run(
        ["ps", "-o", "stat=,cmd=", "-g", str(pgid)], capture_output=True, text=True
    )
    return [
        line
        for line in done.stdout.splitlines()
        if line.strip() and not line.strip().startswith("Z")
    ]
