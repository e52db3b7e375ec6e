"""The one atomic writer: every file ringrail writes goes through here.

A temporary file in the target's directory (so ``os.replace`` is atomic), flushed and
fsynced, renamed over the target, and the directory fsynced; on any failure — an
exception, Ctrl-C, a full disk — the temporary is removed and the old target is left as
it was. Temporaries are named ``.{target name}.{pid}.{random}.tmp{suffix}``; a process
killed with ``kill -9`` cannot clean up, so :func:`remove_stale_temporaries` (called on
every write) removes temporaries of the same target whose writing process is gone.

Errors writing are raised as :class:`~ringrail.errors.OutputPathError` naming the path
(it is also an ``OSError``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
from collections.abc import Iterator
from pathlib import Path

from ringrail.errors import OutputPathError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "remove_stale_temporaries"]


def _tmp_pattern(target: Path) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(target.name)}\.(\d+)\.[0-9a-f]+\.tmp")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove our temporaries for ``path`` left by processes that no longer run.

    Returns:
        The removed paths.
    """
    target = Path(path)
    pattern = _tmp_pattern(target)
    removed = []
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent if str(target.parent) else "."):
            m = pattern.match(entry.name)
            if m and not _pid_alive(int(m.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _describe(exc: OSError, target: Path) -> str:
    reason = {
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "disk quota exceeded",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EISDIR: "is a directory",
        errno.ENOTDIR: "a parent is not a directory",
    }.get(exc.errno or -1, exc.strerror or str(exc))
    return f"cannot write {str(target)!r}: {reason}"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); move it over ``path`` on success.

    For writers that want a file name (h5py, imageio, matplotlib). The writer must close
    the file before the block ends; it is then fsynced and renamed. Missing parent
    directories are created.

    Raises:
        OutputPathError: ``path`` is a directory, its parent cannot be made or written,
            or the disk is full (the temporary is removed; the old file is untouched).
    """
    target = Path(path)
    if target.is_dir():
        raise OutputPathError(f"cannot write {str(target)!r}: is a directory")
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(_describe(exc, parent)) from exc
    remove_stale_temporaries(target)
    tmp = parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{target.suffix}"
    try:
        try:
            # Create it (exclusive), with the mode an ordinary open() would give.
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except OSError as exc:
            raise OutputPathError(_describe(exc, target)) from exc
        yield tmp
        try:
            _fsync_path(tmp)
            os.replace(tmp, target)
            with contextlib.suppress(OSError):  # not every file system can fsync a directory
                _fsync_path(parent)
        except OSError as exc:
            raise OutputPathError(_describe(exc, target)) from exc
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputPathError):
            raise OutputPathError(_describe(exc, target)) from exc
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))
