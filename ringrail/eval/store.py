"""The result store and the run directory: what a run writes, and when it becomes visible.

Layout of an output directory ``OUT`` (``--out``)::

    OUT/run.json            what ran: the command, its configuration, the ordered task keys
    OUT/tasks/<key>.json    one finished task's record (the source of truth)
    OUT/tasks/<key>.npz     per-step arrays kept for figures (first seed only)
    OUT/results.json ...    tables, figures, videos, report.md/html: built from the above

**One file per task**, each written atomically (temporary + fsync + rename) by the parent
process the moment the task finishes: a crash, Ctrl-C or ``kill -9`` loses only the
tasks still running, and a file is either complete or absent. An append-only JSONL log
would need a torn-last-line rule; one file per task needs none, and the count stays small
(10⁴ tasks are 10⁴ small files).

**Staging and commit.** A run writes into the hidden sibling ``.OUT.partial`` and only
when everything, report included, is written, swaps it with ``OUT`` in one
``renameat2(RENAME_EXCHANGE)`` (Linux; elsewhere two renames). A killed or failed run
therefore never mixes its files with a complete earlier ``OUT``: ``OUT`` keeps describing
the earlier run, and ``.OUT.partial`` holds the finished tasks for ``--resume``.

The task key is a label plus a hash of everything the task's result depends on (its
scenario and seed), so ``--resume`` reuses a stored result only for the identical task.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ringrail._atomic import atomic_path, atomic_write_text, remove_stale_temporaries_under
from ringrail.errors import OutputPathError

__all__ = ["ResultStore", "RunDirectory", "task_key", "write_run_json"]

RUN_SCHEMA = "ringrail.run/1"
# Names that mark a directory as one of ours (older versions wrote no run.json).
_OUR_FILES = ("run.json", "results.json", "sweep.json", "table.md")


def task_key(label: str, spec: Mapping[str, Any]) -> str:
    """A file-name-safe key: ``label`` plus a hash of the JSON form of ``spec``."""
    text = json.dumps(spec, sort_keys=True, default=str, allow_nan=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label)[:60]
    return f"{safe}-{digest}"


class ResultStore:
    """Finished tasks under ``root/tasks``: one JSON record (+ optional ``.npz``) per key."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.tasks = self.root / "tasks"

    def _json(self, key: str) -> Path:
        return self.tasks / f"{key}.json"

    def __contains__(self, key: str) -> bool:
        return self._json(key).is_file()

    def save(self, key: str, record) -> None:
        """Write ``record.to_dict()`` (and ``record.arrays`` if any) atomically.

        The arrays are written first: the JSON file's presence means the task is done.
        """
        from ringrail.eval.records import flatten_arrays

        arrays = getattr(record, "arrays", None)
        if arrays is not None:
            with atomic_path(self.tasks / f"{key}.npz") as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **flatten_arrays(arrays))
        atomic_write_text(self._json(key), json.dumps(record.to_dict(), allow_nan=True) + "\n")

    def load(self, key: str):
        """The stored record of ``key`` (with its arrays), or None if it is not stored."""
        from ringrail.eval.records import record_from_dict, unflatten_arrays

        path = self._json(key)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:  # cannot happen with atomic writes; say so if it does
            raise OutputPathError(
                f"{os.fspath(path)!r} is not a valid task record: {exc}"
            ) from None
        arrays = None
        npz = self.tasks / f"{key}.npz"
        if npz.is_file():
            with np.load(npz, allow_pickle=False) as z:
                arrays = unflatten_arrays({k: z[k] for k in z.files})
        return record_from_dict(data, arrays)

    def read_run(self) -> dict[str, Any]:
        """The ``run.json`` of this directory."""
        path = self.root / "run.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise OutputPathError(
                f"{os.fspath(self.root)!r} holds no run.json: not a ringrail run "
                "directory (or written by an older version)"
            ) from None
        except json.JSONDecodeError as exc:
            raise OutputPathError(f"{os.fspath(path)!r} is not valid JSON: {exc}") from None
        if data.get("schema") != RUN_SCHEMA:
            raise OutputPathError(
                f"{os.fspath(path)!r} has schema {data.get('schema')!r}, expected {RUN_SCHEMA!r}"
            )
        return data


class RunDirectory:
    """A run's output directory, written in a staging sibling and committed at the end.

    Args:
        out: the output directory (``--out``).
        resume: keep the finished tasks of an interrupted run (its staging directory) or
            of the committed run in ``out``; otherwise start from an empty store.

    Use :meth:`open` before any task runs (it checks that ``out`` can be written), write
    through :attr:`store` and :attr:`path`, then :meth:`commit`.
    """

    def __init__(self, out: str | os.PathLike, resume: bool = False):
        self.final = Path(out).absolute()
        self.resume = bool(resume)
        self.staging = self.final.parent / f".{self.final.name}.partial"
        self.store = ResultStore(self.staging)
        self._lock = None

    @property
    def path(self) -> Path:
        """Where this run's files go until :meth:`commit`."""
        return self.staging

    def open(self, run: Mapping[str, Any]) -> RunDirectory:
        """Check ``out``, prepare the staging directory and write ``run.json`` there.

        Raises:
            OutputPathError: ``out`` is a file, a non-empty directory that is not a
                ringrail run, cannot be created or written, or another run holds it.
        """
        final = self.final
        if final.exists() and not final.is_dir():
            raise OutputPathError(f"--out {os.fspath(final)!r} exists and is not a directory")
        if (
            final.is_dir()
            and any(final.iterdir())
            and not any((final / n).exists() for n in _OUR_FILES)
        ):
            raise OutputPathError(
                f"--out {os.fspath(final)!r} is a non-empty directory that is not a "
                "ringrail run; a run replaces its output directory, so choose a new one"
            )
        self._acquire_lock()
        try:
            if not self.resume:
                self._remove(self.staging)
            self.staging.mkdir(parents=True, exist_ok=True)
            if self.resume and not self.store.tasks.is_dir() and (final / "tasks").is_dir():
                # Resuming after a committed run: start from a copy of it (its tasks and
                # the first seed's videos), which stays untouched until the commit.
                shutil.copytree(final, self.staging, dirs_exist_ok=True)
            # A killed run's writers (a half-encoded video, say) left temporaries that a
            # resumed run may never overwrite.
            remove_stale_temporaries_under(self.staging)
            self.store.tasks.mkdir(exist_ok=True)
            write_run_json(self.staging, run)
        except OSError as exc:
            self.close()
            if isinstance(exc, OutputPathError):
                raise
            raise OutputPathError(
                f"--out {os.fspath(final)!r} cannot be written ({exc.strerror or exc})"
            ) from None
        return self

    def commit(self, keys: Sequence[str] | None = None) -> Path:
        """Make the staged run the content of ``out`` (atomically where the OS allows).

        Args:
            keys: the run's task keys; stored tasks of other runs (left by a ``--resume``
                with different settings) are removed first.

        Returns:
            ``out``.
        """
        final, staging = self.final, self.staging
        if keys is not None:
            wanted = set(keys)
            for path in self.store.tasks.glob("*"):
                if path.name.split(".")[0] not in wanted:
                    path.unlink()
        try:
            if final.exists():
                if not _exchange(staging, final):
                    old = final.parent / f".{final.name}.old"
                    self._remove(old)
                    os.rename(final, old)
                    os.rename(staging, final)
                    staging = old
                self._remove(staging)  # now the previous run's files
            else:
                os.rename(staging, final)
        except OSError as exc:
            raise OutputPathError(
                f"--out {os.fspath(final)!r}: cannot commit the run "
                f"({exc.strerror or exc}); its files are in {os.fspath(self.staging)!r}"
            ) from None
        finally:
            self.close()
        return final

    def close(self) -> None:
        """Release the lock (the staging directory stays for ``--resume``)."""
        if self._lock is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._lock.name)  # others take the lock without waiting: no race
                self._lock.close()
            self._lock = None

    def _acquire_lock(self) -> None:
        import fcntl

        path = self.final.parent / f".{self.final.name}.lock"
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fh = open(path, "a+")  # noqa: SIM115 - held open for the run's lifetime
        except OSError as exc:
            raise OutputPathError(
                f"--out {os.fspath(self.final)!r} cannot be created ({exc.strerror or exc})"
            ) from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise OutputPathError(
                f"--out {os.fspath(self.final)!r} is being written by another ringrail run"
            ) from None
        self._lock = fh

    @staticmethod
    def _remove(path: Path) -> None:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


def write_run_json(root: str | os.PathLike, run: Mapping[str, Any]) -> Path:
    """Write ``root/run.json`` (the run's specification) atomically."""
    return atomic_write_text(
        Path(root) / "run.json",
        json.dumps({**run, "schema": RUN_SCHEMA}, indent=1, allow_nan=True, default=str) + "\n",
    )


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with ``renameat2``; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is None:
        return False
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False  # e.g. a file system without RENAME_EXCHANGE
    raise OSError(err, os.strerror(err), os.fspath(a))
