"""Instant tasks that record which process ran them (imported by pool workers by name).

The runner tests put this directory on ``sys.path`` and import the module as
``_pid_tasks``, so that workers can unpickle the tasks.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ringrail.eval.records import CellResult


@dataclass(frozen=True)
class PidTask:
    """Task ``index``: its record's metrics are the index, the pid and the parent's pid."""

    index: int
    fail: bool = False

    @property
    def key(self) -> str:
        return f"pid{self.index:03d}"

    def run(self) -> CellResult:
        if self.fail:
            raise ArithmeticError(f"task {self.index} failed on purpose")
        return CellResult({"index": self.index, "pid": os.getpid(), "ppid": os.getppid()})
