"""ringrail._atomic: the old file survives every failure, and no temporary is left behind."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ringrail import _atomic
from ringrail._atomic import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    remove_stale_temporaries,
    remove_stale_temporaries_under,
)
from ringrail.errors import InvalidParameterError, OutputPathError, RingRailError


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".tmp" in p.name)


def test_write_replaces_and_keeps_suffix(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".json" and tmp != target
        assert tmp.exists() and target.read_text() == "old"  # old file untouched meanwhile
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert _leftovers(tmp_path) == []


def test_write_bytes_and_text_create_missing_parents(tmp_path):
    p = atomic_write_bytes(tmp_path / "a" / "b" / "x.bin", b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    t = atomic_write_text(str(tmp_path / "y.txt"), "grüße\n")
    assert t.read_bytes() == "grüße\n".encode()


def test_mode_is_that_of_an_ordinary_open(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "x")
    (tmp_path / "b.txt").write_text("x")
    assert (tmp_path / "a.txt").stat().st_mode == (tmp_path / "b.txt").stat().st_mode


@pytest.mark.parametrize("exc_type", [RuntimeError, KeyboardInterrupt])
def test_exception_in_the_block_leaves_the_old_file(tmp_path, exc_type):
    target = tmp_path / "res.csv"
    target.write_text("old")
    with pytest.raises(exc_type):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise exc_type("stop")
    assert target.read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_full_disk_while_writing_is_an_output_path_error(tmp_path):
    target = tmp_path / "demos.h5"
    target.write_text("old")
    with pytest.raises(OutputPathError) as info:
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            # What a writer sees when the device fills (h5py gives no file name).
            raise OSError(errno.ENOSPC, "No space left on device")
    err = info.value
    assert isinstance(err, RingRailError) and isinstance(err, OSError)
    assert str(err) == f"cannot write {str(target)!r}: no space left on the device"
    assert err.errno == errno.ENOSPC and err.filename == str(target)
    assert target.read_text() == "old" and _leftovers(tmp_path) == []


def test_full_disk_at_fsync(tmp_path, monkeypatch):
    target = tmp_path / "x.txt"

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_atomic.os, "fsync", full)
    with pytest.raises(OutputPathError, match="no space left on the device") as info:
        atomic_write_text(target, "data")
    assert info.value.errno == errno.ENOSPC
    assert not target.exists() and _leftovers(tmp_path) == []


def test_an_error_about_another_file_is_not_relabelled(tmp_path):
    missing = tmp_path / "input.json"
    with pytest.raises(FileNotFoundError) as info:
        with atomic_path(tmp_path / "out.json"):
            missing.read_text()
    assert not isinstance(info.value, OutputPathError)
    assert _leftovers(tmp_path) == []


def test_directory_target_is_refused_before_anything_is_written(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputPathError, match=r"cannot write '.*d': is a directory") as info:
        with atomic_path(tmp_path / "d"):
            pytest.fail("the block must not run")
    assert info.value.errno == errno.EISDIR
    assert _leftovers(tmp_path) == []


def test_parent_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match=r"cannot write '.*f/out.txt': a parent is not a"):
        atomic_write_text(tmp_path / "f" / "out.txt", "data")


def test_read_only_directory(tmp_path, monkeypatch):
    # Simulated: tests run as root in CI, where chmod does not stop writes.
    real_open = os.open

    def read_only(path, flags, mode=0o777):
        if str(path).startswith(str(tmp_path)) and flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, mode)

    monkeypatch.setattr(_atomic.os, "open", read_only)
    with pytest.raises(OutputPathError, match="read-only file system") as info:
        atomic_write_text(tmp_path / "x.txt", "data")
    assert info.value.errno == errno.EROFS


def test_bad_arguments_are_refused_before_writing(tmp_path):
    with pytest.raises(InvalidParameterError, match="data must be bytes, got str"):
        atomic_write_bytes(tmp_path / "x", "text")
    with pytest.raises(InvalidParameterError, match="text must be a str, got bytes"):
        atomic_write_text(tmp_path / "x", b"bytes")
    for bad in (None, "", 3):
        with pytest.raises(InvalidParameterError, match="path must be a non-empty str"):
            atomic_write_text(bad, "x")
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_a_dead_pid_are_removed_and_of_a_live_pid_kept(tmp_path):
    target = tmp_path / "report.md"
    dead = tmp_path / f".report.md.{_dead_pid()}.0badc0de.tmp.md"
    live = tmp_path / f".report.md.{os.getppid()}.0badc0de.tmp.md"
    mine = tmp_path / f".report.md.{os.getpid()}.0badc0de.tmp.md"
    other_target = tmp_path / f".results.csv.{_dead_pid()}.0badc0de.tmp.csv"
    huge_pid = tmp_path / f".report.md.{2**80}.0badc0de.tmp.md"
    for p in (dead, live, mine, other_target, huge_pid):
        p.write_text("x")
    assert sorted(remove_stale_temporaries(target)) == sorted([dead, huge_pid])
    assert live.exists() and mine.exists() and other_target.exists()
    # Every write cleans up after its dead predecessors.
    dead2 = tmp_path / f".report.md.{_dead_pid()}.1234abcd.tmp.md"
    dead2.write_text("x")
    atomic_write_text(target, "done")
    assert not dead2.exists() and live.exists()


def test_a_killed_but_unreaped_writer_counts_as_gone(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        child.kill()
        os.waitid(os.P_PID, child.pid, os.WEXITED | os.WNOWAIT)  # dead, left a zombie
        stale = tmp_path / f".report.md.{child.pid}.0badc0de.tmp.md"
        stale.write_text("x")
        assert remove_stale_temporaries(tmp_path / "report.md") == [stale]
    finally:
        child.wait()


def test_stale_temporaries_under_a_tree_are_removed_whatever_their_target(tmp_path):
    (tmp_path / "videos").mkdir()
    dead = tmp_path / "videos" / f".gmm.mp4.{_dead_pid()}.0badc0de.tmp.mp4"
    live = tmp_path / f".results.json.{os.getpid()}.0badc0de.tmp.json"
    ours_not = tmp_path / "videos" / ".hidden.mp4"  # not of our naming: kept
    for p in (dead, live, ours_not):
        p.write_text("x")
    assert remove_stale_temporaries_under(tmp_path) == [dead]
    assert live.exists() and ours_not.exists() and not dead.exists()


def test_killed_writer_leaves_a_temporary_that_the_next_write_removes(tmp_path):
    target = tmp_path / "big.bin"
    code = (
        "import os, sys\n"
        "from ringrail._atomic import atomic_path\n"
        f"with atomic_path({str(target)!r}) as tmp:\n"
        "    open(tmp, 'wb').write(b'half')\n"
        "    os._exit(9)\n"  # as kill -9: no clean-up runs
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert res.returncode == 9, res.stderr
    assert len(_leftovers(tmp_path)) == 1 and not target.exists()
    atomic_write_bytes(target, b"whole")
    assert _leftovers(tmp_path) == [] and target.read_bytes() == b"whole"
