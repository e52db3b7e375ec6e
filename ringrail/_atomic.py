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

from ringrail.errors import InvalidParameterError, OutputPathError

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "remove_stale_temporaries",
    "remove_stale_temporaries_under",
]


def _tmp_pattern(target: Path) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(target.name)}\.(\d+)\.[0-9a-f]+\.tmp")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if pid <= 0:  # os.kill(0, ...) would signal our own process group
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except OverflowError:  # beyond pid_t: no such process can exist
        return False
    return not _is_zombie(pid)


def _is_zombie(pid: int) -> bool:
    # A killed process that nobody has reaped yet (an orphaned worker whose new parent is
    # slow to wait) still answers os.kill, but it will never write again.
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:  # no /proc (not Linux) or already gone
        return False
    end = stat.rfind(b")")  # the command name may itself contain ")"
    return stat[end + 2 : end + 3] == b"Z"


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove our temporaries for ``path`` left by processes that no longer run.

    Returns:
        The removed paths.
    """
    target = _as_path(path)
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


# Any of our temporaries, whatever its target: ".{name}.{pid}.{hex}.tmp{suffix}".
_ANY_TMP = re.compile(r"^\..+\.(\d+)\.[0-9a-f]+\.tmp")


def remove_stale_temporaries_under(root: str | os.PathLike) -> list[Path]:
    """Remove our temporaries anywhere below ``root`` left by processes that no longer run.

    For a directory that is reused after a crash (e.g. a run resumed after ``kill -9``),
    where some targets are never written again and so never clean up after themselves.

    Returns:
        The removed paths.
    """
    removed = []
    for folder, _dirs, files in os.walk(_as_path(root)):
        for name in files:
            m = _ANY_TMP.match(name)
            if m and not _pid_alive(int(m.group(1))):
                path = Path(folder) / name
                with contextlib.suppress(OSError):
                    os.unlink(path)
                    removed.append(path)
    return removed


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_REASONS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EISDIR: "is a directory",
    errno.ENOTDIR: "a parent is not a directory",
    errno.EEXIST: "a parent is not a directory",  # mkdir over an existing file
}


def _output_error(exc: OSError, target: Path) -> OutputPathError:
    """An :class:`OutputPathError` naming ``target``, keeping ``exc``'s errno."""
    reason = _REASONS.get(exc.errno or -1, exc.strerror or str(exc))
    err = OutputPathError(f"cannot write {str(target)!r}: {reason}")
    # str(err) stays the one-line message; errno and filename let callers tell a full
    # disk from a bad path (the CLI's exit status does).
    err.errno, err.filename = exc.errno, str(target)
    return err


def _concerns(exc: OSError, tmp: Path) -> bool:
    """Whether an OSError raised inside the block is about writing the temporary.

    A writer's own errors name the temporary (or nothing, as h5py's and ENOSPC's often
    do); an error naming another file (an input read inside the block) is left as is.
    """
    return exc.filename is None or os.fspath(exc.filename) == os.fspath(tmp)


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
    target = _as_path(path)
    if target.is_dir():
        raise _output_error(OSError(errno.EISDIR, "is a directory"), target)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _output_error(exc, target) from exc
    remove_stale_temporaries(target)
    tmp = parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{target.suffix}"
    try:
        try:
            # Create it (exclusive), with the mode an ordinary open() would give.
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except OSError as exc:
            raise _output_error(exc, target) from exc
        yield tmp
        try:
            _fsync_path(tmp)
            os.replace(tmp, target)
            with contextlib.suppress(OSError):  # not every file system can fsync a directory
                _fsync_path(parent)
        except OSError as exc:
            raise _output_error(exc, target) from exc
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if (
            isinstance(exc, OSError)
            and not isinstance(exc, OutputPathError)
            and _concerns(exc, tmp)
        ):
            raise _output_error(exc, target) from exc
        raise


def _as_path(path: object) -> Path:
    if isinstance(path, (str, os.PathLike)) and os.fspath(path) != "":
        return Path(path)
    raise InvalidParameterError(f"path must be a non-empty str or os.PathLike, got {path!r}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    Raises:
        InvalidParameterError: ``data`` is not bytes-like (checked before anything is
            written) or ``path`` is not a path.
        OutputPathError: as :func:`atomic_path`.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise InvalidParameterError(f"data must be bytes, got {type(data).__name__}")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path.

    Raises:
        InvalidParameterError: ``text`` is not a str.
        OutputPathError: as :func:`atomic_path`.
    """
    if not isinstance(text, str):
        raise InvalidParameterError(f"text must be a str, got {type(text).__name__}")
    return atomic_write_bytes(path, text.encode("utf-8"))
