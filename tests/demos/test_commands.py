"""``ringrail info`` on synthetic files (no MuJoCo needed)."""

from __future__ import annotations

import json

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
