"""Schema 2: self-describing datasets, masks, checksums, the v1 migration, the documented
schema, and saves that survive faults (kill -9, Ctrl-C, a full disk, corruption)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from ringrail.demos import DemoSet, load_demos, save_demos
from ringrail.demos import io as demos_io
from ringrail.errors import DemoFileError

from .._signals import spawn
from .helpers import digest, make_demo, make_set

DATA = Path(__file__).parent / "data"
DOC = Path(__file__).parents[2] / "docs" / "demos.md"
V1_DIGEST = "f1831baed85c95c045f0e9171fd5e078f72b3953a2adf9aeff2f5667c0571bbd"


def test_every_dataset_describes_itself(saved):
    _, path = saved
    with h5py.File(path, "r") as f:
        for g in f["demos"].values():
            for item in g.values():
                for key in ("units", "columns", "description"):
                    assert isinstance(item.attrs[key], str) and item.attrs[key], (item.name, key)
                width = 1 if item.ndim == 1 else item.shape[1]
                assert len(item.attrs["columns"].split()) == width, item.name
                assert len(item.attrs["units"].split()) == width, item.name
                assert item.fletcher32, item.name
        assert f["demos/00000/pose"].attrs["columns"] == "x y z qw qx qy qz"
        assert f["demos/00000/pose"].attrs["units"] == "m m m 1 1 1 1"
        assert f["demos/00000/clearance"].attrs["units"] == "m"


def test_qpos_columns_are_the_joint_names(tmp_path):
    names = ["psm_yaw", "psm_pitch", "psm_insert", "psm_roll", "psm_wrist_pitch", "psm_wrist_yaw"]
    units = ["rad", "rad", "m", "rad", "rad", "rad"]
    ds = DemoSet(list(make_set()), meta={"joint_names": names, "joint_units": units})
    save_demos(ds, tmp_path / "j.h5")
    with h5py.File(tmp_path / "j.h5", "r") as f:
        assert f["demos/00001/qpos"].attrs["columns"].split() == names
        assert f["demos/00001/qpos"].attrs["units"].split() == units


def test_masks_select_demos_without_reading_them(tmp_path):
    rng = np.random.default_rng(3)
    demos = [make_demo(rng, n=20, contact_at=c) for c in (None, (2, 5), None, (7, 8))]
    save_demos(DemoSet(demos), tmp_path / "m.h5")
    with h5py.File(tmp_path / "m.h5", "r") as f:
        assert [b.decode() for b in f["mask/success"][()]] == ["00000", "00002"]
        assert [b.decode() for b in f["mask/failed"][()]] == ["00001", "00003"]
        assert "observed_failed" not in f["mask"]


def test_masks_must_agree_with_the_labels(saved):
    _, path = saved
    with h5py.File(path, "r+") as f:
        del f["mask/failed"]
        f["mask"].create_dataset("failed", data=np.array([b"00001"], dtype="S5"))
    with pytest.raises(DemoFileError, match=r"mask/failed lists \['00001'\]"):
        load_demos(path)


def test_metadata_checksum_detects_an_edit(saved):
    _, path = saved
    with h5py.File(path, "r+") as f:
        f.attrs["meta"] = f.attrs["meta"].replace('"seed": 0', '"seed": 9')
    with pytest.raises(DemoFileError, match="root fails its SHA-256"):
        load_demos(path)


def test_dataset_checksum_detects_a_flipped_bit(tmp_path):
    # Uncompressible contents so the raw bytes of a chunk can be found in the file.
    rng = np.random.default_rng(0)
    ds = DemoSet([make_demo(rng, n=400)])
    path = tmp_path / "c.h5"
    save_demos(ds, path)
    with h5py.File(path, "r") as f:
        offset = f["demos/00000/t"].id.get_chunk_info(0).byte_offset
    data = bytearray(path.read_bytes())
    data[offset + 10] ^= 0x04
    path.write_bytes(bytes(data))
    with pytest.raises(DemoFileError, match="damaged"):
        load_demos(path)


@pytest.mark.slow
def test_random_corruption_never_loads_different_data(saved, tmp_path):
    ds, path = saved
    clean = path.read_bytes()
    rng = np.random.default_rng(2024)
    outcomes = {"refused": 0, "same": 0}
    for trial in range(60):
        data = bytearray(clean)
        for _ in range(int(rng.integers(1, 9))):
            data[int(rng.integers(len(data)))] = int(rng.integers(256))
        p = tmp_path / f"bad{trial}.h5"
        p.write_bytes(bytes(data))
        try:
            loaded = load_demos(p)
        except DemoFileError:
            outcomes["refused"] += 1
        else:  # only bytes nothing reads (slack space) may go unnoticed
            assert loaded == ds, f"trial {trial} loaded different data silently"
            outcomes["same"] += 1
        p.unlink()
    assert outcomes["refused"] > 0


def test_v1_fixture_loads_and_migrates_to_v2(tmp_path):
    src = DATA / "demos_v1.h5"
    with h5py.File(src, "r") as f:
        assert int(f.attrs["schema_version"]) == 1
    copy = tmp_path / "v1.h5"
    shutil.copy(src, copy)
    before = copy.read_bytes()
    ds = load_demos(copy)
    assert copy.read_bytes() == before  # read-only: the file is not rewritten
    assert len(ds) == 2 and [d.failed for d in ds] == [False, True]
    assert [len(d) for d in ds] == [12, 15]
    assert ds.meta["operator"]["name"] == "novice"
    assert digest(ds) == V1_DIGEST
    save_demos(ds, tmp_path / "v2.h5")
    with h5py.File(tmp_path / "v2.h5", "r") as f:
        assert int(f.attrs["schema_version"]) == 2
    assert load_demos(tmp_path / "v2.h5") == ds


def _doc_table(heading: str) -> list[list[str]]:
    text = DOC.read_text()
    section = text[text.index(heading) :]
    section = section[: section.index("\n## ", 1)] if "\n## " in section[1:] else section
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    return [[c.strip().strip("`") for c in row.strip("|").split("|")] for row in rows]


def test_documented_schema_matches_the_writer(saved):
    _, path = saved
    rows = _doc_table("## HDF5 schema (version 2)")
    datasets = {r[0].removeprefix("…/"): r for r in rows if r[1] == "dataset"}
    assert sorted(datasets) == sorted(demos_io.DATASETS)
    meta = {"action_mode": "pose"}
    for name, spec in demos_io.DATASETS.items():
        _, _, shape, dtype, required, columns, units, description = datasets[name]
        assert shape == ("(T,)" if spec.ndim == 1 else shape) and shape.startswith("(T")
        assert dtype == {"f": "float64", "b": "bool", "i": "int64"}[spec.kind], name
        assert required == ("yes" if spec.required else "no"), name
        width = 7 if name in ("pose", "action") else 6 if name in ("qpos", "external_wrench") else 1
        attrs = demos_io.dataset_attributes(name, width, meta)
        if name != "qpos":  # joint names come from the set's metadata
            assert columns == attrs["columns"] and units == attrs["units"], name
        assert description == attrs["description"], name
    # Every documented attribute is written, and every written one is documented.
    documented = {r[0] for r in rows if r[1] == "attr"}
    with h5py.File(path, "r") as f:
        written = {f"/@{k}" for k in f.attrs} | {
            f"/demos/NNNNN@{k}" for k in f["demos/00000"].attrs
        }
        written |= {f"/mask/{k}" for k in f["mask"]}
    documented |= {r[0] for r in rows if r[1] == "mask"}
    assert written <= documented | {"/mask/observed_success", "/mask/observed_failed"}
    assert documented - written <= {"/mask/observed_success", "/mask/observed_failed"}


def test_stale_temporary_of_a_killed_save_is_removed(tmp_path):
    path = tmp_path / "x.h5"
    # What `kill -9` during a save leaves: our temporary, owned by a process that is gone.
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    stale = tmp_path / f".x.h5.{dead}.deadbeef.tmp.h5"
    stale.write_bytes(b"\x89HDF partial")
    other = tmp_path / ".y.h5.1.deadbeef.tmp.h5"  # another target's: not ours to remove
    other.write_bytes(b"")
    save_demos(make_set(), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "x.h5"]


_SAVER = """
import sys, time
sys.path.insert(0, {tests!r})
import numpy as np
from demos.helpers import make_demo
from ringrail.demos import DemoSet, save_demos
rng = np.random.default_rng(0)
ds = DemoSet([make_demo(rng, n=2000) for _ in range(25)])
print("start", flush=True)
save_demos(ds, sys.argv[1])
print("returned", flush=True)
time.sleep(20)
"""


def _saver(path):
    script = _SAVER.format(tests=str(Path(__file__).parents[1]))
    child = spawn([sys.executable, "-c", script, str(path)])
    assert child.stdout.readline().strip() == "start"
    return child


@pytest.fixture(scope="module")
def save_seconds(tmp_path_factory):
    """How long the child's save takes here and now, to aim the signals inside it."""
    child = _saver(tmp_path_factory.mktemp("probe") / "probe.h5")
    t0 = time.perf_counter()
    assert child.stdout.readline().strip() == "returned"
    seconds = time.perf_counter() - t0
    child.kill()
    child.communicate()
    return seconds


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_ctrl_c_during_save_aborts_it_and_keeps_the_old_file(tmp_path, fraction, save_seconds):
    path = tmp_path / "x.h5"
    old = make_set(seed=1, n_demos=1)
    save_demos(old, path)
    before = path.read_bytes()
    child = _saver(path)
    time.sleep(fraction * save_seconds)
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=120)
    assert child.returncode != 0, "the interrupt was swallowed"
    assert "KeyboardInterrupt" in err
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("."))
    assert leftovers == []
    if "returned" in out:  # the signal came after the save had finished
        assert len(load_demos(path)) == 25
    else:
        assert path.read_bytes() == before


_FULL_DISK = """
import resource, signal, sys
sys.path.insert(0, {tests!r})
import numpy as np
from demos.helpers import make_demo
from ringrail.demos import DemoSet, save_demos
from ringrail.errors import DemoFileError
rng = np.random.default_rng(0)
ds = DemoSet([make_demo(rng, n=2000) for _ in range(10)])
# A file-size limit makes writes fail with EFBIG, as a full disk fails them with ENOSPC.
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
try:
    save_demos(ds, sys.argv[1])
except DemoFileError as exc:
    print("DemoFileError:", exc)
"""


def test_full_disk_gives_one_demofileerror_and_no_temporary(tmp_path):
    path = tmp_path / "x.h5"
    save_demos(make_set(seed=1, n_demos=1), path)
    before = path.read_bytes()
    script = _FULL_DISK.format(tests=str(Path(__file__).parents[1]))
    out = subprocess.run(
        [sys.executable, "-c", script, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert re.match(rf"DemoFileError: cannot write '{re.escape(str(path))}': ", out.stdout)
    assert "Traceback" not in out.stderr
    assert sorted(os.listdir(tmp_path)) == ["x.h5"]
    assert path.read_bytes() == before
