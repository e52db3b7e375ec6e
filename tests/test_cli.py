"""The ``ringrail`` dispatcher: fast start, one-line errors, exit statuses, signals."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import subprocess
import sys
import textwrap
import types

import pytest

from ringrail import __version__, cli
from ringrail._cli_types import (
    existing_file,
    float_range,
    int_range,
    nonnegative_int,
    output_dir,
    output_file,
    output_file_with_suffix,
    positive_int,
)
from ringrail.errors import (
    DemoFileError,
    InvalidParameterError,
    OutputPathError,
    SceneError,
    TerminationRequested,
)

from ._signals import spawn

HEAVY = ("scipy", "matplotlib", "trimesh", "mujoco", "sklearn", "h5py")


def _imported_modules(code_or_args: list[str], expected: str) -> set[str]:
    res = subprocess.run(
        [sys.executable, "-X", "importtime", *code_or_args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    names = set()
    for line in res.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            names.add(line.rsplit("|", 1)[1].strip())
    assert expected in names  # the parse of -X importtime's report worked
    return names


def _heavy(names: set[str]) -> list[str]:
    return sorted(n for n in names if n.split(".")[0] in HEAVY)


def test_version_imports_no_heavy_module():
    # --help and every command module are checked in tests/test_imports.py.
    assert _heavy(_imported_modules(["-m", "ringrail", "--version"], "ringrail.cli")) == []


def test_version_and_help_in_process(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out == f"ringrail {__version__}\n"
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "usage: ringrail" in out and "render" in out and "collect" in out


def test_no_command_and_unknown_command_are_usage_errors(capsys):
    assert cli.main([]) == 2
    assert "usage: ringrail" in capsys.readouterr().err
    assert cli.main(["no-such-command"]) == 2
    assert "invalid choice: 'no-such-command'" in capsys.readouterr().err


# A stand-in command module: ``ringrail boom KIND`` raises the error named KIND.
_ERRORS = {
    "invalid": InvalidParameterError("--alpha must be positive, got -1.0"),
    "demofile": DemoFileError("'x.h5' is not a readable HDF5 file"),
    "scene": SceneError("rail self-intersects at s=0.3"),
    "full": OutputPathError("cannot write 'out.h5': no space left on the device"),
    "outopt": OutputPathError("--out 'f' exists and is not a directory"),
    "missing": FileNotFoundError(errno.ENOENT, "No such file or directory", "in.json"),
    "isdir": IsADirectoryError(errno.EISDIR, "Is a directory", "runs"),
    "perm": PermissionError(errno.EACCES, "Permission denied", "/root/x"),
    "rename": OSError(errno.EXDEV, "Invalid cross-device link", "a.tmp", None, "b"),
    "eio": OSError(errno.EIO, "Input/output error"),
    "multiline": InvalidParameterError("first line\n   second line"),
}
_ERRORS["full"].errno = errno.ENOSPC
# A plain ``raise ValueError`` as if in a ringrail module: every deliberate check raises a
# RingRailError, so this is a bug too.
_PLAIN_IN_RINGRAIL = {"__name__": "ringrail._plain_example"}
exec("def check():\n    raise ValueError('--n must be >= 1, got 0')", _PLAIN_IN_RINGRAIL)


def _boom_module(events: list) -> types.ModuleType:
    mod = types.ModuleType("_ringrail_test_commands")

    def handler(args):
        events.append(signal.getsignal(signal.SIGTERM))
        if args.kind == "ok":
            return 0
        if args.kind == "bug":
            raise RuntimeError("a bug")
        if args.kind == "plainvalue":
            raise ValueError("a plain ValueError is a bug too")
        if args.kind == "plain-in-ringrail":
            _PLAIN_IN_RINGRAIL["check"]()
        if args.kind == "ctrl-c":
            raise KeyboardInterrupt
        if args.kind == "sigterm":
            raise TerminationRequested("received signal 15")
        raise _ERRORS[args.kind]

    def register(subparsers):
        p = subparsers.add_parser("boom")
        p.add_argument("kind")
        p.set_defaults(func=handler)

    mod.register = register
    return mod


@pytest.fixture
def boom(monkeypatch):
    events: list = []
    monkeypatch.setitem(sys.modules, "_ringrail_test_commands", _boom_module(events))
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("_ringrail_test_commands",))
    return events


@pytest.mark.parametrize(
    "kind,status,message",
    [
        ("invalid", 2, "--alpha must be positive, got -1.0"),
        ("demofile", 2, "'x.h5' is not a readable HDF5 file"),
        ("scene", 1, "rail self-intersects at s=0.3"),
        ("full", 1, "cannot write 'out.h5': no space left on the device"),
        ("outopt", 2, "--out 'f' exists and is not a directory"),
        ("missing", 2, "No such file or directory: 'in.json'"),
        ("isdir", 2, "Is a directory: 'runs'"),
        ("perm", 2, "Permission denied: '/root/x'"),
        ("rename", 1, "Invalid cross-device link: 'a.tmp' -> 'b'"),
        ("eio", 1, "[Errno 5] Input/output error"),
        ("multiline", 2, "first line second line"),
        ("ctrl-c", 130, "interrupted"),
        ("sigterm", 143, "terminated (SIGTERM)"),
    ],
)
def test_errors_are_one_line_with_their_exit_status(boom, capsys, kind, status, message):
    assert cli.main(["boom", kind]) == status
    captured = capsys.readouterr()
    prefix = "ringrail boom: error: " if status in (1, 2) else "ringrail boom: "
    assert captured.err == f"{prefix}{message}\n"
    assert captured.out == ""


@pytest.mark.parametrize(
    "kind,exc",
    [("bug", RuntimeError), ("plainvalue", ValueError), ("plain-in-ringrail", ValueError)],
)
def test_anything_else_is_a_bug_with_a_traceback(boom, kind, exc):
    with pytest.raises(exc):
        cli.main(["boom", kind])


def test_a_value_error_from_numpy_is_a_failed_run_not_a_usage_error():
    import numpy as np

    with pytest.raises(ValueError) as info:
        np.reshape(np.zeros(3), (2, 2))
    assert cli.exit_status(info.value) == 1


def test_sigterm_handler_is_installed_while_running_and_restored(boom):
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["boom", "ok"]) == 0
    assert boom[0] is cli._raise_termination
    assert signal.getsignal(signal.SIGTERM) is before


def test_real_sigterm_exits_143_with_one_line(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent("""
        import sys, time, types
        from ringrail import cli

        def handler(args):
            try:
                print("ready", flush=True)
                time.sleep(60)
            finally:
                print("cleaned up", flush=True)

        def register(subparsers):
            subparsers.add_parser("wait").set_defaults(func=handler)

        sys.modules["waitcmd"] = types.SimpleNamespace(register=register)
        cli.COMMAND_MODULES = ("waitcmd",)
        sys.exit(cli.main(["wait"]))
    """)
    )
    proc = spawn([sys.executable, str(script)])
    try:
        assert proc.stdout.readline() == "ready\n"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143
    assert out == "cleaned up\n"
    assert err == "ringrail wait: terminated (SIGTERM)\n"


@pytest.mark.parametrize(
    "argv,option",
    [
        (["render", "--out", "{tmp}/v.mp4", "--seed", "-1"], "--seed"),
        (["render", "--out", "{tmp}/v.mp4", "--rail-seed", "-1"], "--rail-seed"),
        (["render", "--out", "{tmp}/v.mp4", "--seconds", "1e9"], "--seconds"),
        (["render", "--out", "{tmp}/v.mp4", "--seconds", "nan"], "--seconds"),
        (["render", "--out", "{tmp}"], "--out"),
        (["render", "--out", "{tmp}/v.gif"], "--out"),
        (["collect", "--out", "{tmp}/d.h5", "--rail-seed", "-1"], "--rail-seed"),
        (["info", "{tmp}/d.h5", "--plot", "{tmp}"], "--plot"),
    ],
)
def test_bad_options_of_real_commands_name_the_option(tmp_path, capsys, argv, option):
    assert cli.main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert f"error: argument {option}: " in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# --- the argparse types -------------------------------------------------------------


def _refused(parse, text: str) -> str:
    with pytest.raises(argparse.ArgumentTypeError) as info:
        parse(text)
    return str(info.value)


def test_integer_types():
    assert positive_int("3") == 3 and nonnegative_int("0") == 0
    assert _refused(positive_int, "0") == "expected a positive integer, got '0'"
    assert _refused(positive_int, "1.5") == "expected a positive integer, got '1.5'"
    assert _refused(nonnegative_int, "-1") == "expected a non-negative integer, got '-1'"
    assert int_range(16, 64)("16") == 16
    assert _refused(int_range(16, 64), "65") == "expected an integer in [16, 64], got '65'"


def test_float_range():
    seconds = float_range(0, 3600, low_inclusive=False)
    assert seconds("0.4") == 0.4 and seconds("3600") == 3600.0
    for bad in ("0", "-1", "1e9", "nan", "inf", "abc"):
        assert _refused(seconds, bad) == f"expected a number in (0, 3600], got {bad!r}"
    assert float_range(0, 1)("0") == 0.0


def test_path_types(tmp_path):
    f = tmp_path / "f.h5"
    f.write_bytes(b"x")
    assert existing_file(str(f)) == str(f)
    assert "is a directory, not a file" in _refused(existing_file, str(tmp_path))
    assert "does not exist" in _refused(existing_file, str(tmp_path / "nope.h5"))

    assert output_file(str(tmp_path / "new" / "deeper" / "o.png")) == str(
        tmp_path / "new" / "deeper" / "o.png"
    )
    assert "is a directory, expected a file" in _refused(output_file, str(tmp_path))
    assert f"{str(f)!r} is a file" in _refused(output_file, str(f / "o.png"))
    assert _refused(output_file, "") == "expected a file path, got ''"
    mp4 = output_file_with_suffix(".mp4")
    assert mp4(str(tmp_path / "a.MP4")) == str(tmp_path / "a.MP4")
    assert _refused(mp4, "a.gif") == "expected a .mp4 file, got 'a.gif'"

    assert output_dir(str(tmp_path)) == str(tmp_path)
    assert output_dir(str(tmp_path / "runs" / "a")) == str(tmp_path / "runs" / "a")
    assert "is a file, expected a directory" in _refused(output_dir, str(f))
    assert f"{str(f)!r} is a file" in _refused(output_dir, str(f / "sub"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_output_types_refuse_a_read_only_directory(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert "is not writable" in _refused(output_file, str(ro / "x.png"))
        assert "is not writable" in _refused(output_dir, str(ro))
    finally:
        ro.chmod(0o700)
