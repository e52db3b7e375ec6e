"""``ringrail info`` on synthetic files (no MuJoCo needed)."""

from __future__ import annotations

import json
import re

import pytest

from ringrail.cli import main
from ringrail.demos import save_demos

from .helpers import make_set


def test_info_text(tmp_path, capsys):
    ds = make_set()
    path = tmp_path / "d.h5"
    save_demos(ds, path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "demonstrations : 3" in out
    assert "failed         : 2 of 3" in out
    assert "30 37 44" in out
    assert "min clearance  : -0.100 mm" in out


def test_info_json(tmp_path, capsys):
    ds = make_set()
    path = tmp_path / "d.h5"
    save_demos(ds, path)
    assert main(["info", "--json", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_demos"] == 3 and out["n_failed"] == 2 and out["lengths"] == [30, 37, 44]
    assert out["contact_fraction"] == ds.summary()["contact_fraction"]


def test_info_bad_file_is_a_clean_error(tmp_path, capsys):
    p = tmp_path / "bad.h5"
    p.write_bytes(b"garbage")
    assert main(["info", str(p)]) == 2
    assert "not a readable HDF5" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args,match",
    [
        (["--n", "0"], "--n must be >= 1"),
        (["--seed", "-1"], "--seed must be >= 0"),
        (["--max-steps", "0"], "--max-steps must be >= 1"),
        (["--out", "{tmp}/no_such_dir/d.h5"], "--out .*no_such_dir.* does not exist"),
        (["--out", "{tmp}"], "--out must be a file, not a directory"),
    ],
)
def test_collect_refuses_bad_arguments_before_collecting(
    tmp_path, capsys, monkeypatch, args, match
):
    import ringrail.demos.collect

    def never(*a, **k):
        raise AssertionError("collect_demos ran despite a bad argument")

    monkeypatch.setattr(ringrail.demos.collect, "collect_demos", never)
    argv = ["collect", "--operator", "expert", "--out", str(tmp_path / "d.h5")]
    argv += [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert not (tmp_path / "d.h5").exists()
