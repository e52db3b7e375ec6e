"""HDF5 round trip, validation on load, and atomicity of writes."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest

from ringrail.demos import DemoSet, load_demos, save_demos
from ringrail.demos import io as demos_io
from ringrail.errors import DemoFileError

from .helpers import make_set


def test_round_trip_is_exact(saved):
    ds, path = saved
    loaded = load_demos(path)
    assert loaded == ds
    assert loaded is not ds
    for a, b in zip(ds, loaded):
        for name, arr in a.arrays().items():
            other = getattr(b, name)
            assert other.dtype == arr.dtype
            np.testing.assert_array_equal(other, arr)
    assert loaded[1].n_contacts is None and loaded[0].n_contacts is not None
    assert loaded.meta["tuple"] == [1, 2.5]
    assert loaded[0].meta["x"] == float(np.float32(0.1))


def test_saved_file_has_ordinary_permissions(saved, tmp_path):
    _, path = saved
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert (path.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)


def test_empty_set_round_trip(tmp_path):
    ds = DemoSet([], meta={"seed": 1})
    save_demos(ds, tmp_path / "e.h5")
    assert load_demos(tmp_path / "e.h5") == ds


def test_schema_attributes(saved):
    _, path = saved
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "ringrail-demos"
        assert int(f.attrs["schema_version"]) == demos_io.SCHEMA_VERSION == 2
        assert sorted(f["demos"]) == ["00000", "00001", "00002"]
        assert f["demos/00000/pose"].shape == (30, 7)
        assert f["demos/00000/contact"].dtype == bool


def test_missing_file(tmp_path):
    with pytest.raises(DemoFileError, match="does not exist"):
        load_demos(tmp_path / "nope.h5")
    with pytest.raises(DemoFileError, match="is a directory"):
        load_demos(tmp_path)


def test_not_hdf5(tmp_path):
    p = tmp_path / "junk.h5"
    p.write_bytes(b"this is not an HDF5 file" * 10)
    with pytest.raises(DemoFileError, match="not a readable HDF5"):
        load_demos(p)


@pytest.mark.parametrize("keep", [0.2, 0.5, 0.9])
def test_truncated(saved, tmp_path, keep):
    _, path = saved
    data = path.read_bytes()
    p = tmp_path / "trunc.h5"
    p.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(DemoFileError):
        load_demos(p)


def test_corrupted_bytes(saved, tmp_path):
    _, path = saved
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(0)
    # Overwrite a stretch in the middle (chunk data and/or B-tree nodes).
    start = len(data) // 3
    data[start : start + 2048] = rng.integers(0, 256, 2048, dtype=np.uint8).tobytes()
    p = tmp_path / "bad.h5"
    p.write_bytes(bytes(data))
    try:
        loaded = load_demos(p)
    except DemoFileError:
        return
    # If the damaged bytes happened to be slack space, the content must still be intact.
    assert loaded == load_demos(path)


def _edit(path, fn):
    with h5py.File(path, "r+") as f:
        fn(f)


def test_wrong_schema_version(saved):
    _, path = saved
    _edit(path, lambda f: f.attrs.__setitem__("schema_version", 3))
    with pytest.raises(DemoFileError, match=r"schema_version=.*3.*reads versions \[1, 2\]"):
        load_demos(path)


@pytest.mark.parametrize("version", ["1", "abc", 1.5, True, b"1"])
def test_schema_version_must_be_an_integer(saved, version):
    # int("1") or int(1.5) would have let these pass as version 1 (or leak a bare ValueError).
    _, path = saved
    _edit(path, lambda f: f.attrs.__setitem__("schema_version", version))
    with pytest.raises(DemoFileError, match=r"demos.h5' has schema_version=.*reads versions"):
        load_demos(path)


@pytest.mark.parametrize("count", ["3", "x", 3.0])
def test_n_demos_must_be_an_integer(saved, count):
    _, path = saved
    _edit(path, lambda f: f.attrs.__setitem__("n_demos", count))
    with pytest.raises(DemoFileError, match="n_demos must be an integer"):
        load_demos(path)


def test_wrong_format(saved):
    _, path = saved
    _edit(path, lambda f: f.attrs.__setitem__("format", "something-else"))
    with pytest.raises(DemoFileError, match="not a ringrail demonstration file"):
        load_demos(path)


def test_nan_rejected(saved):
    _, path = saved

    def put_nan(f):
        f["demos/00001/clearance"][3] = np.nan

    _edit(path, put_nan)
    with pytest.raises(DemoFileError, match=r"demos.h5'.*00001/clearance.*NaN.*index \(3,\)"):
        load_demos(path)


def test_wrong_shape_rejected(saved):
    _, path = saved

    def reshape(f):
        del f["demos/00000/pose"]
        f["demos/00000"].create_dataset("pose", data=np.zeros((30, 6)), fletcher32=True)

    _edit(path, reshape)
    with pytest.raises(DemoFileError, match=r"00000.*pose must have shape"):
        load_demos(path)


def test_wrong_dtype_rejected(saved):
    _, path = saved

    def retype(f):
        arr = f["demos/00002/contact"][()]
        del f["demos/00002/contact"]
        f["demos/00002"].create_dataset("contact", data=arr.astype(np.float64), fletcher32=True)

    _edit(path, retype)
    with pytest.raises(DemoFileError, match=r"contact' must be 1-D of dtype kind 'b'"):
        load_demos(path)


def test_length_mismatch_rejected(saved):
    _, path = saved

    def shorten(f):
        arr = f["demos/00000/progress"][()]
        del f["demos/00000/progress"]
        f["demos/00000"].create_dataset("progress", data=arr[:-1], fletcher32=True)

    _edit(path, shorten)
    with pytest.raises(DemoFileError, match="progress has 29 rows but t has 30"):
        load_demos(path)


def test_missing_dataset_and_count(saved):
    _, path = saved
    _edit(path, lambda f: f.__delitem__("demos/00002"))
    with pytest.raises(DemoFileError, match="n_demos=.*3.*holds 2"):
        load_demos(path)


def _fail_on_call(monkeypatch, n_call, exc):
    """Make the n-th dataset written raise ``exc`` (mid-file)."""
    calls = {"n": 0}
    real = demos_io._create_dataset

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n_call:
            raise exc
        real(*args, **kwargs)

    monkeypatch.setattr(demos_io, "_create_dataset", failing)


def test_interrupted_save_keeps_existing_file(tmp_path, monkeypatch):
    old = make_set(seed=1, n_demos=2)
    path = tmp_path / "out.h5"
    save_demos(old, path)
    before = path.read_bytes()
    _fail_on_call(monkeypatch, 3, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        save_demos(make_set(seed=2), path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["out.h5"]
    assert load_demos(path) == old


def test_save_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="demo_set must be a DemoSet"):
        save_demos([1, 2], tmp_path / "x.h5")
    with pytest.raises(DemoFileError, match="is a directory"):
        save_demos(make_set(), tmp_path)
    # Missing parent directories are created, as for every file ringrail writes.
    save_demos(make_set(), tmp_path / "new_dir" / "x.h5")
    assert load_demos(tmp_path / "new_dir" / "x.h5") == make_set()
