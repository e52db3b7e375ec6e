"""One progress display over all tasks of a run, on stderr.

On a terminal it is a tqdm bar (``\\r`` frames, rate and ETA). Elsewhere (a log file, CI,
a pipe) ``\\r`` frames would pile up into one huge line, so it prints a plain line with
the count, elapsed time and ETA at most every ``interval`` seconds, and at the end.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


def _fmt(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}" if seconds >= 60 else f"{seconds} s"


class Progress:
    """Counts finished tasks.

    Args:
        total: number of tasks.
        desc: label.
        enabled: show anything at all (``--progress/--no-progress``).
        initial: tasks already finished (restored from the result store).
        interval: seconds between plain lines when stderr is not a terminal.
        stream: where to write (default ``sys.stderr``).
    """

    def __init__(
        self,
        total: int,
        desc: str = "tasks",
        enabled: bool = True,
        initial: int = 0,
        interval: float = 10.0,
        stream=None,
    ):
        self.total, self.desc, self.n = int(total), desc, int(initial)
        self.stream = stream or sys.stderr
        self.enabled = bool(enabled) and self.total > 0
        self.interval = interval
        self._bar = None
        self._start = time.monotonic()
        self._last = -float("inf")
        self._initial = self.n
        self._closed = False
        if not self.enabled:
            return
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                initial=self.n,
                desc=desc,
                unit="task",
                file=self.stream,
                dynamic_ncols=True,
                smoothing=0.1,
            )
        else:
            self._line(force=True)

    def update(self, n: int = 1) -> None:
        """``n`` more tasks finished."""
        self.n += n
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
        else:
            self._line(force=self.n >= self.total)

    def _line(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        elapsed = now - self._start
        ran = self.n - self._initial
        eta = ""
        if ran > 0 and self.n < self.total:
            eta = f", ETA {_fmt(elapsed / ran * (self.total - self.n))}"
        print(
            f"{self.desc}: {self.n}/{self.total} tasks, {_fmt(elapsed)} elapsed{eta}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """Finish the display (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
