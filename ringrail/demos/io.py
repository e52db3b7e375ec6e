"""HDF5 storage of a :class:`~ringrail.demos.data.DemoSet` (schema version 2, reads 1).

The layout is documented for users in ``docs/demos.md`` (a test checks that the document
and :data:`DATASETS` agree). Every dataset describes itself (attributes ``units``,
``columns``, ``description``) and carries HDF5's Fletcher32 checksum, verified by HDF5 on
every read; the JSON metadata carries a SHA-256 attribute verified on load. ``/mask``
lists successful and failed demonstrations by group name, as robomimic's ``mask/`` does,
so tools can select them without reading the demonstrations.

The file is built in memory (HDF5's core driver) and then written through
:func:`ringrail._atomic.atomic_path`: a temporary beside the target, renamed over it only
when complete, removed on any failure; temporaries left by killed processes are removed
on the next save. So HDF5 itself never meets a full disk (its clean-up after a failed
write raised a cascade of errors and could end in a segmentation fault), and a failure
to write is one :class:`~ringrail.errors.DemoFileError` naming the path. SIGINT and
SIGTERM are held while HDF5 builds the file (an exception raised inside h5py's clean-up is
swallowed, so a Ctrl-C could be lost and the file replaced anyway) and delivered between
demonstrations or at the end: an interrupted save raises ``KeyboardInterrupt`` and leaves
the old file.

Version 1 files (no attributes, no checksums, no masks) are read by the same loader; the
migration is read-only: the file is left as it is, and saving the loaded set writes v2.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ringrail._atomic import atomic_path
from ringrail.demos.data import Demonstration, DemoSet
from ringrail.errors import DemoFileError, InvalidParameterError, OutputPathError

__all__ = [
    "SCHEMA_VERSION",
    "READABLE_VERSIONS",
    "FORMAT_NAME",
    "DATASETS",
    "save_demos",
    "load_demos",
    "dataset_attributes",
]

FORMAT_NAME = "ringrail-demos"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)

_POSE_COLUMNS = "x y z qw qx qy qz"
_POSE_UNITS = "m m m 1 1 1 1"


@dataclass(frozen=True)
class DatasetSpec:
    """What one per-demonstration dataset holds.

    Attributes:
        kind: numpy dtype kind ("f" float64, "b" bool, "i" int64).
        ndim: 1 for (T,), 2 for (T, k).
        required: False for optional datasets.
        columns: Space-separated column names (2-D), or the quantity's name (1-D); None if
            it depends on the set (``qpos``: joint names; ``action``: the action mode).
        units: Space-separated unit per column ("1" for dimensionless), like ``columns``.
        description: One line.
    """

    kind: str
    ndim: int
    required: bool
    columns: str | None
    units: str | None
    description: str


DATASETS: dict[str, DatasetSpec] = {
    "t": DatasetSpec("f", 1, True, "t", "s", "time at the end of each control step"),
    "pose": DatasetSpec(
        "f",
        2,
        True,
        _POSE_COLUMNS,
        _POSE_UNITS,
        "ring-centre pose in the world frame, unit quaternion",
    ),
    "qpos": DatasetSpec("f", 2, True, None, None, "PSM joint positions"),
    "action": DatasetSpec("f", 2, True, None, None, "action sent to the environment"),
    "contact": DatasetSpec(
        "b", 1, True, "contact", "1", "physics failure label: ring touched the wire during the step"
    ),
    "clearance": DatasetSpec(
        "f", 1, True, "clearance", "m", "ring-to-wire surface distance, <= 0 in contact"
    ),
    "progress": DatasetSpec(
        "f", 1, True, "progress", "1", "fraction of the task segment passed, in [0, 1]"
    ),
    "n_contacts": DatasetSpec(
        "i", 1, False, "n_contacts", "1", "ring-wire contacts at the end of the step"
    ),
    "external_wrench": DatasetSpec(
        "f",
        2,
        False,
        "fx fy fz tx ty tz",
        "N N N N*m N*m N*m",
        "external wrench applied to the instrument, world frame",
    ),
    "observed_contact": DatasetSpec(
        "b", 1, False, "observed_contact", "1", "failure label as the label model observed it"
    ),
}

_DELTA_COLUMNS = "dx dy dz rx ry rz"


def dataset_attributes(name: str, width: int, set_meta: dict[str, Any]) -> dict[str, str]:
    """The ``units``, ``columns`` and ``description`` attributes written on a dataset.

    Args:
        name: A key of :data:`DATASETS`.
        width: Number of columns (1 for a 1-D dataset).
        set_meta: The DemoSet's metadata (``joint_names``, ``joint_units``,
            ``action_mode``), for the datasets whose columns depend on the set.
    """
    spec = DATASETS[name]
    # Only qpos and action have no fixed columns, and they are filled in below.
    columns, units = spec.columns or "", spec.units or ""
    if name == "qpos":
        names, junits = set_meta.get("joint_names"), set_meta.get("joint_units")
        if (
            isinstance(names, list)
            and isinstance(junits, list)
            and len(names) == len(junits) == width
        ):
            columns, units = " ".join(map(str, names)), " ".join(map(str, junits))
        else:
            columns = " ".join(f"q{j}" for j in range(width))
            units = " ".join(["rad|m"] * width)
    elif name == "action":
        if set_meta.get("action_mode", "pose") == "pose" and width == 7:
            columns, units = _POSE_COLUMNS, _POSE_UNITS
        elif width == 6:
            # Normalised change of the env's target pose, in [-1, 1] per component.
            columns, units = _DELTA_COLUMNS, " ".join(["1"] * 6)
        else:
            columns = " ".join(f"a{j}" for j in range(width))
            units = " ".join(["1"] * width)
    return {"columns": columns, "units": units, "description": spec.description}


def _int_attr(value: Any) -> int | None:
    """``value`` as an int if it is a scalar integer attribute, else None.

    Strings, floats and booleans are refused: ``int("1")`` or ``int(1.5)`` would let a
    hand-edited or foreign file pass as a valid version.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        return None
    return int(value)


def _group_name(i: int) -> str:
    return f"{i:05d}"


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# -- writing -------------------------------------------------------------------------------


class _HeldSignals:
    """Hold SIGINT/SIGTERM in the main thread; deliver them at points of our choosing.

    Delivering means calling the handler that was installed before (Python's default
    SIGINT handler raises ``KeyboardInterrupt``; a SIGTERM with the default action raises
    :class:`~ringrail.errors.TerminationRequested`, so the temporary is still removed).
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.pending: list[int] = []
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _HeldSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in self._SIGNALS:
                self._old[sig] = signal.signal(
                    sig, lambda signum, frame: self.pending.append(signum)
                )
        return self

    def deliver(self) -> None:
        """Act on the first held signal, if any (normally by raising)."""
        if not self.pending:
            return
        sig = self.pending.pop(0)
        self.pending.clear()
        handler = self._old.get(sig, signal.SIG_DFL)
        if callable(handler):
            handler(sig, None)
        elif handler == signal.SIG_DFL:
            from ringrail.errors import TerminationRequested

            if sig == signal.SIGTERM:
                raise TerminationRequested("SIGTERM during save_demos")
            raise KeyboardInterrupt

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def _create_dataset(group: h5py.Group, name: str, data: np.ndarray, attrs: dict[str, str]) -> None:
    # gzip + shuffle are lossless; Fletcher32 is a checksum of every chunk, checked by
    # HDF5 on read.
    ds = group.create_dataset(
        name, data=data, compression="gzip", compression_opts=4, shuffle=True, fletcher32=True
    )
    for key, value in attrs.items():
        ds.attrs[key] = value


def _write_meta(obj: h5py.HLObject, meta: dict[str, Any]) -> None:
    text = json.dumps(meta, sort_keys=True)
    obj.attrs["meta"] = text
    obj.attrs["meta_sha256"] = _sha256(text)


def _write_mask(masks: h5py.Group, key: str, names: list[str], description: str) -> None:
    data = np.array(names, dtype="S5")
    if len(data):
        ds = masks.create_dataset(key, data=data, fletcher32=True, chunks=(len(data),))
    else:  # HDF5 cannot chunk (or checksum) an empty dataset; there is nothing to protect
        ds = masks.create_dataset(key, shape=(0,), dtype="S5")
    ds.attrs["description"] = description


def _file_image(demo_set: DemoSet, held: _HeldSignals, version: str) -> bytes:
    """The complete HDF5 file, built in memory.

    HDF5 never touches the disk: a write failure inside HDF5 (a full disk) leaves its
    caches in a state from which closing the file raises again and again, and can end
    the process with a segmentation fault. The image is written with plain Python I/O.
    """
    # libver v108+: object headers and B-trees carry checksums too (attributes included).
    with h5py.File(
        f"ringrail-demos-{id(demo_set)}.h5",
        "w",
        driver="core",
        backing_store=False,
        libver=("v108", "v110"),
    ) as f:
        f.attrs["format"] = FORMAT_NAME
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["ringrail_version"] = version
        f.attrs["n_demos"] = len(demo_set)
        f.attrs["description"] = (
            "ringrail demonstrations of the ring-and-rail task; see docs/demos.md"
        )
        _write_meta(f, demo_set.meta)
        demos = f.create_group("demos")
        for i, demo in enumerate(demo_set):
            g = demos.create_group(_group_name(i))
            g.attrs["index"] = i
            g.attrs["n_steps"] = len(demo)
            g.attrs["failed"] = demo.failed
            _write_meta(g, demo.meta)
            for name, arr in demo.arrays().items():
                width = 1 if arr.ndim == 1 else arr.shape[1]
                _create_dataset(g, name, arr, dataset_attributes(name, width, demo_set.meta))
            held.deliver()
        masks = f.create_group("mask")
        names = [_group_name(i) for i in range(len(demo_set))]
        _write_mask(
            masks,
            "success",
            [n for n, d in zip(names, demo_set) if not d.failed],
            "demonstrations without contact (physics label)",
        )
        _write_mask(
            masks,
            "failed",
            [n for n, d in zip(names, demo_set) if d.failed],
            "demonstrations with a contact step (physics label)",
        )
        if any(d.observed_contact is not None for d in demo_set):
            seen = [(n, d) for n, d in zip(names, demo_set) if d.observed_contact is not None]
            _write_mask(
                masks,
                "observed_success",
                [n for n, d in seen if not d.observed_contact.any()],
                "demonstrations without contact (observed label)",
            )
            _write_mask(
                masks,
                "observed_failed",
                [n for n, d in seen if d.observed_contact.any()],
                "demonstrations with a contact step (observed label)",
            )
        f.flush()
        return f.id.get_file_image()


def save_demos(demo_set: DemoSet, path: str | os.PathLike) -> Path:
    """Write ``demo_set`` to ``path`` (schema v2) atomically; the old file survives any failure.

    Args:
        demo_set: The demonstrations to store.
        path: Destination ``.h5`` file; missing parent directories are created. An
            existing file is replaced only once the new one is completely written.

    Returns:
        The destination path.

    Raises:
        InvalidParameterError: if ``demo_set`` is not a DemoSet.
        DemoFileError: if the file cannot be written (a directory, no permission, a full
            disk...), naming the path; no temporary is left behind.
        KeyboardInterrupt: on Ctrl-C during the save (the old file is left as it was).
    """
    from ringrail import __version__

    if not isinstance(demo_set, DemoSet):
        raise InvalidParameterError(f"demo_set must be a DemoSet, got {demo_set!r}")
    path = Path(path)
    with _HeldSignals() as held:
        image = _file_image(demo_set, held, __version__)
        held.deliver()
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(image)
    except OutputPathError as exc:  # the disk is full, the path a directory...
        raise DemoFileError(str(exc)) from exc
    return path


# -- reading -------------------------------------------------------------------------------


def _parse_meta(obj: h5py.HLObject, where: str, path: Path, version: int) -> dict[str, Any]:
    text = obj.attrs.get("meta", "{}")
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if not isinstance(text, str):
        raise DemoFileError(
            f"{str(path)!r}: attribute 'meta' of {where} must be a JSON string, got {text!r}"
        )
    if version >= 2:
        digest = obj.attrs.get("meta_sha256")
        if isinstance(digest, bytes):
            digest = digest.decode("ascii", errors="replace")
        if digest != _sha256(text):
            raise DemoFileError(
                f"{str(path)!r}: attribute 'meta' of {where} fails its SHA-256 "
                f"checksum (corrupted file)"
            )
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DemoFileError(
            f"{str(path)!r}: attribute 'meta' of {where} is not valid JSON ({exc})"
        ) from None
    if not isinstance(meta, dict):
        raise DemoFileError(
            f"{str(path)!r}: attribute 'meta' of {where} must be a JSON object, got {meta!r}"
        )
    return meta


def _read_demo(group: h5py.Group, path: Path, version: int) -> Demonstration:
    where = f"group {group.name!r}"
    known = (
        DATASETS if version >= 2 else {k: v for k, v in DATASETS.items() if k != "observed_contact"}
    )
    arrays: dict[str, np.ndarray] = {}
    unknown = sorted(set(group.keys()) - set(known))
    if unknown:
        raise DemoFileError(f"{str(path)!r}: {where} has unknown datasets {unknown!r}")
    for name, spec in known.items():
        if name not in group:
            if spec.required:
                raise DemoFileError(f"{str(path)!r}: {where} is missing dataset {name!r}")
            continue
        item = group[name]
        if not isinstance(item, h5py.Dataset):
            raise DemoFileError(f"{str(path)!r}: {item.name!r} is not a dataset")
        if item.dtype.kind != spec.kind or item.ndim != spec.ndim:
            raise DemoFileError(
                f"{str(path)!r}: dataset {item.name!r} must be {spec.ndim}-D of dtype kind "
                f"{spec.kind!r}, got shape {item.shape!r} dtype {str(item.dtype)!r}"
            )
        if version >= 2 and not item.fletcher32:
            raise DemoFileError(f"{str(path)!r}: dataset {item.name!r} has no Fletcher32 checksum")
        arr = item[()]
        if spec.kind == "f" and not np.all(np.isfinite(arr)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise DemoFileError(
                f"{str(path)!r}: dataset {item.name!r} contains NaN or infinite values "
                f"(first at index {bad!r}: {arr[bad]!r})"
            )
        arrays[name] = arr
    meta = _parse_meta(group, where, path, version)
    try:
        return Demonstration(**arrays, meta=meta)
    except ValueError as exc:
        raise DemoFileError(f"{str(path)!r}: {where} is invalid: {exc}") from None


def _check_masks(f: h5py.File, demos: list[Demonstration], path: Path) -> None:
    """The v2 masks must agree with the labels they summarise."""
    if "mask" not in f or not isinstance(f["mask"], h5py.Group):
        raise DemoFileError(f"{str(path)!r} has no 'mask' group")
    names = [_group_name(i) for i in range(len(demos))]
    expect: dict[str, list[str]] = {
        "success": [n for n, d in zip(names, demos) if not d.failed],
        "failed": [n for n, d in zip(names, demos) if d.failed],
    }
    seen = [(n, d) for n, d in zip(names, demos) if d.observed_contact is not None]
    if seen:
        expect["observed_success"] = [n for n, d in seen if not d.observed_contact.any()]
        expect["observed_failed"] = [n for n, d in seen if d.observed_contact.any()]
    masks = f["mask"]
    if sorted(masks.keys()) != sorted(expect):
        raise DemoFileError(
            f"{str(path)!r}: mask keys {sorted(masks.keys())!r}, expected {sorted(expect)!r}"
        )
    for key, want in expect.items():
        got = [bytes(b).decode("ascii", errors="replace") for b in masks[key][()]]
        if got != want:
            raise DemoFileError(
                f"{str(path)!r}: mask/{key} lists {got!r} but the labels give {want!r}"
            )


def load_demos(path: str | os.PathLike) -> DemoSet:
    """Read a DemoSet written by :func:`save_demos` (schema 2, or 1), validating everything.

    Args:
        path: An HDF5 file of schema version 1 or 2.

    Returns:
        The DemoSet, equal (``==``) to the one that was saved.

    Raises:
        DemoFileError: if the file is missing, not HDF5, corrupt or truncated (a checksum
            fails), of another format or schema version, or holds arrays of the wrong
            shape/dtype, NaN, inconsistent lengths or masks that disagree with the labels.
            The message names the file and the offending item.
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
            f"{str(path)!r} is not a readable HDF5 file (corrupt or truncated?): {exc}"
        ) from None
    try:
        with f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode(errors="replace")
            if fmt != FORMAT_NAME:
                raise DemoFileError(
                    f"{str(path)!r} is not a ringrail demonstration file (format={fmt!r})"
                )
            raw_version = f.attrs.get("schema_version")
            version = _int_attr(raw_version)
            if version not in READABLE_VERSIONS:
                raise DemoFileError(
                    f"{str(path)!r} has schema_version={raw_version!r}; this ringrail reads "
                    "versions "
                    f"{list(READABLE_VERSIONS)!r} (an integer attribute)"
                )
            meta = _parse_meta(f, "the root", path, version)
            if "demos" not in f or not isinstance(f["demos"], h5py.Group):
                raise DemoFileError(f"{str(path)!r} has no 'demos' group")
            groups = f["demos"]
            n_expected = f.attrs.get("n_demos")
            names = sorted(groups.keys())
            if _int_attr(n_expected) is None:
                raise DemoFileError(
                    f"{str(path)!r}: attribute n_demos must be an integer, got {n_expected!r}"
                )
            if _int_attr(n_expected) != len(names):
                raise DemoFileError(
                    f"{str(path)!r} declares n_demos={n_expected!r} but holds {len(names)} "
                    "demonstrations"
                )
            if names != [_group_name(i) for i in range(len(names))]:
                raise DemoFileError(
                    f"{str(path)!r}: demonstration groups must be 00000..; got {names!r}"
                )
            demos = [_read_demo(groups[name], path, version) for name in names]
            if version >= 2:
                _check_masks(f, demos, path)
    except DemoFileError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
        # h5py reports damaged chunks (a failed Fletcher32 check) and headers as these.
        raise DemoFileError(f"{str(path)!r} is damaged or truncated: {exc}") from None
    try:
        return DemoSet(demos, meta=meta)
    except ValueError as exc:
        raise DemoFileError(f"{str(path)!r}: {exc}") from None
