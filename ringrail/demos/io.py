"""HDF5 storage of a :class:`~ringrail.demos.data.DemoSet` (schema version 1).

Layout (documented for users in ``docs/demos.md``)::

    /                          attrs: format="ringrail-demos", schema_version=1,
                                      ringrail_version, n_demos, meta (JSON string)
    /demos/<00000..>           one group per demonstration, attrs: index, meta (JSON)
        t            (T,)    float64  s
        pose         (T, 7)  float64  m, unit quaternion (w x y z)
        qpos         (T, J)  float64  rad / m
        action       (T, A)  float64  env action units
        contact      (T,)    bool     per-step failure label
        clearance    (T,)    float64  m
        progress     (T,)    float64  fraction of arc length
        n_contacts   (T,)    int64    optional
        external_wrench (T, 6) float64 N, N·m, optional

Writes go to a temporary file in the destination directory and are moved into place
with :func:`os.replace`, so a crash or an exception mid-write never leaves a partial file
and never clobbers an existing one. Loading validates everything and raises
:class:`ringrail.errors.DemoFileError` with the file and the offending item named.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ringrail.demos.data import Demonstration, DemoSet
from ringrail.errors import DemoFileError

__all__ = ["SCHEMA_VERSION", "FORMAT_NAME", "save_demos", "load_demos"]

FORMAT_NAME = "ringrail-demos"
SCHEMA_VERSION = 1

# Expected dtype kind and number of dimensions of each dataset.
_DATASETS: dict[str, tuple[str, int, bool]] = {
    # name: (numpy dtype kind, ndim, required)
    "t": ("f", 1, True),
    "pose": ("f", 2, True),
    "qpos": ("f", 2, True),
    "action": ("f", 2, True),
    "contact": ("b", 1, True),
    "clearance": ("f", 1, True),
    "progress": ("f", 1, True),
    "n_contacts": ("i", 1, False),
    "external_wrench": ("f", 2, False),
}


def _int_attr(value: Any) -> int | None:
    """``value`` as an int if it is a scalar integer attribute, else None.

    Strings, floats and booleans are refused: ``int("1")`` or ``int(1.5)`` would let a
    hand-edited or foreign file pass as schema version 1.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        return None
    return int(value)


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _group_name(i: int) -> str:
    return f"{i:05d}"


def _write_demo(group: h5py.Group, index: int, demo: Demonstration) -> None:
    group.attrs["index"] = index
    group.attrs["meta"] = json.dumps(demo.meta, sort_keys=True)
    for name, arr in demo.arrays().items():
        # Lossless compression keeps files small without changing a single bit.
        group.create_dataset(name, data=arr, compression="gzip", compression_opts=4, shuffle=True)


def save_demos(demo_set: DemoSet, path: str | os.PathLike) -> Path:
    """Write ``demo_set`` to ``path`` atomically (temporary file + ``os.replace``).

    Args:
        demo_set: The demonstrations to store.
        path: Destination ``.h5`` file; its directory must exist. An existing file is
            replaced only once the new one is completely written.

    Returns:
        The destination path.

    Raises:
        ValueError: if ``demo_set`` is not a DemoSet or ``path`` is a directory.
        FileNotFoundError: if the destination directory does not exist.
    """
    from ringrail import __version__

    if not isinstance(demo_set, DemoSet):
        raise ValueError(f"demo_set must be a DemoSet, got {demo_set!r}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"path must be a file, not a directory: {str(path)!r}")
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"directory of path {str(path)!r} does not exist")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    try:
        with h5py.File(tmp_name, "w") as f:
            f.attrs["format"] = FORMAT_NAME
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["ringrail_version"] = __version__
            f.attrs["n_demos"] = len(demo_set)
            f.attrs["meta"] = json.dumps(demo_set.meta, sort_keys=True)
            demos = f.create_group("demos")
            for i, demo in enumerate(demo_set):
                _write_demo(demos.create_group(_group_name(i)), i, demo)
            f.flush()
        # Durability before the rename: otherwise a power cut could leave the new name
        # pointing at an empty file.
        with open(tmp_name, "rb") as fh:
            os.fsync(fh.fileno())
        # mkstemp creates the file private (0600); give it the permissions an ordinary
        # new file would get, so datasets stay shareable.
        os.chmod(tmp_name, 0o666 & ~_current_umask())
        os.replace(tmp_name, path)
    except BaseException:
        # Interrupted (exception, KeyboardInterrupt): leave the old file, if any, untouched.
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return path


def _parse_meta(text: Any, where: str, path: Path) -> dict[str, Any]:
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if not isinstance(text, str):
        raise DemoFileError(f"{str(path)!r}: attribute 'meta' of {where} must be a JSON string, got {text!r}")
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DemoFileError(f"{str(path)!r}: attribute 'meta' of {where} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise DemoFileError(f"{str(path)!r}: attribute 'meta' of {where} must be a JSON object, got {meta!r}")
    return meta


def _read_demo(group: h5py.Group, path: Path) -> Demonstration:
    where = f"group {group.name!r}"
    arrays: dict[str, np.ndarray] = {}
    unknown = sorted(set(group.keys()) - set(_DATASETS))
    if unknown:
        raise DemoFileError(f"{str(path)!r}: {where} has unknown datasets {unknown!r}")
    for name, (kind, ndim, required) in _DATASETS.items():
        if name not in group:
            if required:
                raise DemoFileError(f"{str(path)!r}: {where} is missing dataset {name!r}")
            continue
        item = group[name]
        if not isinstance(item, h5py.Dataset):
            raise DemoFileError(f"{str(path)!r}: {item.name!r} is not a dataset")
        if item.dtype.kind != kind or item.ndim != ndim:
            raise DemoFileError(
                f"{str(path)!r}: dataset {item.name!r} must be {ndim}-D of dtype kind {kind!r}, "
                f"got shape {item.shape!r} dtype {str(item.dtype)!r}")
        arr = item[()]
        if kind == "f" and not np.all(np.isfinite(arr)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise DemoFileError(f"{str(path)!r}: dataset {item.name!r} contains NaN or infinite values "
                                f"(first at index {bad!r}: {arr[bad]!r})")
        arrays[name] = arr
    meta = _parse_meta(group.attrs.get("meta", "{}"), where, path)
    try:
        return Demonstration(**arrays, meta=meta)
    except ValueError as exc:
        raise DemoFileError(f"{str(path)!r}: {where} is invalid: {exc}") from None


def load_demos(path: str | os.PathLike) -> DemoSet:
    """Read a DemoSet written by :func:`save_demos`, validating everything.

    Args:
        path: An HDF5 file of schema version 1.

    Returns:
        The DemoSet, equal (``==``) to the one that was saved.

    Raises:
        DemoFileError: if the file is missing, not HDF5, corrupt or truncated, of another
            format or schema version, or holds arrays of the wrong shape/dtype, NaN, or
            inconsistent lengths. The message names the file and the offending item.
    """
    path = Path(path)
    if path.is_dir():
        raise DemoFileError(f"demonstration file {str(path)!r} is a directory, not a file")
    if not path.is_file():
        raise DemoFileError(f"demonstration file {str(path)!r} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DemoFileError(
            f"{str(path)!r} is not a readable HDF5 file (corrupt or truncated?): {exc}") from None
    try:
        with f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if fmt != FORMAT_NAME:
                raise DemoFileError(f"{str(path)!r} is not a ringrail demonstration file (format={fmt!r})")
            version = f.attrs.get("schema_version")
            if _int_attr(version) != SCHEMA_VERSION:
                raise DemoFileError(
                    f"{str(path)!r} has schema_version={version!r}; this ringrail reads version {SCHEMA_VERSION} (an integer attribute)")
            meta = _parse_meta(f.attrs.get("meta", "{}"), "the root", path)
            if "demos" not in f or not isinstance(f["demos"], h5py.Group):
                raise DemoFileError(f"{str(path)!r} has no 'demos' group")
            groups = f["demos"]
            n_expected = f.attrs.get("n_demos")
            names = sorted(groups.keys())
            if _int_attr(n_expected) is None:
                raise DemoFileError(f"{str(path)!r}: attribute n_demos must be an integer, got {n_expected!r}")
            if _int_attr(n_expected) != len(names):
                raise DemoFileError(
                    f"{str(path)!r} declares n_demos={n_expected!r} but holds {len(names)} demonstrations")
            if names != [_group_name(i) for i in range(len(names))]:
                raise DemoFileError(f"{str(path)!r}: demonstration groups must be 00000..; got {names!r}")
            demos = [_read_demo(groups[name], path) for name in names]
    except DemoFileError:
        raise
    except (OSError, KeyError, RuntimeError) as exc:
        # h5py reports truncated or damaged chunks as OSError/KeyError while reading.
        raise DemoFileError(f"{str(path)!r} is damaged or truncated: {exc}") from None
    try:
        return DemoSet(demos, meta=meta)
    except ValueError as exc:
        raise DemoFileError(f"{str(path)!r}: {exc}") from None
