"""Where the numbers were measured: one description of the machine for every report."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["machine_description", "machine_info", "usable_cores"]


def usable_cores() -> int:
    """CPUs this process may run on (its affinity mask, which containers and ``taskset``
    restrict), falling back to ``os.cpu_count()`` where affinity is unknown."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def machine_info() -> dict[str, Any]:
    """Machine, library versions and the source commit, as a JSON-able dict."""
    import numpy
    import scipy
    import sklearn

    import ringrail

    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:  # pragma: no cover - mujoco is a dependency
        mj = None
    return {
        "ringrail": ringrail.__version__,
        "git_commit": _git_commit(),
        "git_dirty": _git_dirty(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "usable_cores": usable_cores(),
        "system": platform.system(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "mujoco": mj,
    }


def machine_description(info: dict[str, Any] | None = None) -> str:
    """One line naming the machine, for reports (from ``info`` or :func:`machine_info`)."""
    i = machine_info() if info is None else info
    return (
        f"{i.get('cpu_count')}-core {i.get('machine')}, {i.get('system', platform.system())}, "
        f"Python {i.get('python')}, mujoco {i.get('mujoco') or '?'}"
    )


def _git(*args: str, cwd: Path) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


def _git_commit() -> str | None:
    """Commit of the source tree the package runs from, if it is a git checkout."""
    out = _git("rev-parse", "HEAD", cwd=Path(__file__).parent)
    return out.strip() or None if out is not None else None


def _git_dirty() -> bool | None:
    """Whether the learners or the evaluation code differ from the commit (None if unknown)."""
    out = _git("status", "--porcelain", "--", "learners", "eval", cwd=Path(__file__).parent.parent)
    return bool(out.strip()) if out is not None else None
