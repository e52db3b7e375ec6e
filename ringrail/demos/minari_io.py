"""Export demonstrations to Minari (the Gymnasium ecosystem's offline-data format) and back.

A DemoSet records poses, actions and labels but not the env's observations or rewards, so
the export replays every demonstration through the env that recorded it (rebuilt from
the set's metadata; replay is bit-exact, and is checked against the recorded poses and
labels). Each Minari episode then holds, in Minari's conventions:

- ``observations`` (T + 1, obs_dim): the reset observation, then one per step;
- ``actions`` (T, A), ``rewards`` (T,), ``terminations`` (T,), ``truncations`` (T,) — an
  episode the collector cut at its own step budget ends truncated;
- ``infos`` (T + 1 rows, the reset first): ``contact`` (the per-step physics label),
  ``n_contacts``, ``clearance``, ``progress``, ``tip_pose``, ``qpos``, ``external_wrench``
  and, when recorded, ``observed_contact``.

The env spec is stored, so ``minari.load_dataset(id).recover_environment()`` makes a
working ``ringrail/RingRail-v0`` on the same rail; the DemoSet's and each demonstration's
metadata are stored as JSON in the dataset metadata (``ringrail_meta``,
``ringrail_demo_meta``), so :func:`import_minari` gives back the same DemoSet.

Minari is an optional dependency (``pip install "ringrail[minari]"``); datasets are read
and written under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``) and never
downloaded.
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np

from ringrail.demos.collect import make_env_from_meta
from ringrail.demos.data import Demonstration, DemoSet
from ringrail.errors import DemoFileError, InvalidParameterError

__all__ = ["export_minari", "import_minari"]

_INFO_ARRAYS = (
    "contact",
    "n_contacts",
    "clearance",
    "progress",
    "tip_pose",
    "qpos",
    "external_wrench",
    "observed_contact",
)


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise InvalidParameterError(
            "the Minari export needs the 'minari' package: pip install \"ringrail[minari]\""
        ) from None
    return minari


def _episode(env: Any, demo: Demonstration, index: int) -> dict[str, Any]:
    """Replay ``demo`` in ``env`` and return the episode's arrays in Minari's layout."""
    from minari.data_collector import EpisodeBuffer

    u = env.unwrapped
    options = demo.meta.get("reset_options") or None
    obs0, info0 = env.reset(seed=int(demo.meta["env_seed"]), options=options)
    n = len(demo)
    obs = [np.asarray(obs0)]
    rewards, terms, truncs = [], [], []
    wrench = demo.external_wrench if demo.external_wrench is not None else np.zeros((n, 6))
    for k in range(n):
        u.set_external_wrench(wrench[k])
        o, r, terminated, truncated, info = env.step(demo.action[k])
        if not np.array_equal(np.asarray(info["tip_pose"], dtype=float), demo.pose[k]) or (
            bool(info["contact"]) != bool(demo.contact[k])
        ):
            raise DemoFileError(
                f"demonstration {index} does not replay in the env rebuilt from its metadata "
                f"(diverges at step {k}); was it recorded with another ringrail or MuJoCo?"
            )
        obs.append(np.asarray(o))
        rewards.append(float(r))
        terms.append(bool(terminated))
        truncs.append(bool(truncated))
        if (terminated or truncated) and k < n - 1:
            raise DemoFileError(
                f"demonstration {index} ends at step {k} on replay but has {n} steps"
            )
    if not (terms[-1] or truncs[-1]):
        truncs[-1] = True  # the collector's own step budget ended it
    u.set_external_wrench(np.zeros(6))
    start = np.asarray(info0["tip_pose"], dtype=float)
    first = {
        "contact": np.array([bool(info0.get("contact", False))]),
        "n_contacts": np.array([int(info0.get("n_contacts", 0))], dtype=np.int64),
        "clearance": np.array([float(info0["clearance"])]),
        "progress": np.array([float(np.clip(info0["progress"], 0.0, 1.0))]),
        "tip_pose": start[None, :],
        "qpos": np.asarray(obs0, dtype=float)[None, 7 : 7 + demo.qpos.shape[1]],
        "external_wrench": np.zeros((1, 6)),
        "observed_contact": np.array([False]),
    }
    rows = {
        "contact": demo.contact,
        "clearance": demo.clearance,
        "progress": demo.progress,
        "tip_pose": demo.pose,
        "qpos": demo.qpos,
        "external_wrench": wrench,
        "n_contacts": demo.n_contacts
        if demo.n_contacts is not None
        else np.zeros(n, dtype=np.int64),
        "observed_contact": demo.observed_contact
        if demo.observed_contact is not None
        else demo.contact,
    }
    infos = {key: np.concatenate([first[key], rows[key]]) for key in _INFO_ARRAYS}
    return EpisodeBuffer(
        id=index,
        seed=int(demo.meta["env_seed"]),
        options=options,
        observations=np.stack(obs),
        actions=np.asarray(demo.action),
        rewards=rewards,
        terminations=terms,
        truncations=truncs,
        infos=infos,
    )


def export_minari(
    demo_set: DemoSet, dataset_id: str, *, author: str | None = None, description: str | None = None
) -> Any:
    """Write ``demo_set`` as the local Minari dataset ``dataset_id``.

    Args:
        demo_set: Demonstrations made by :func:`~ringrail.demos.collect_demos` (their
            metadata must rebuild the env: ``env_id``, ``env_kwargs``, each ``env_seed``).
        dataset_id: Minari id, ``namespace/name-vN`` (e.g. ``"ringrail/study-v0"``).
        author: Stored as the dataset's author.
        description: Stored as the dataset's description (a default one names the
            operator and seed).

    Returns:
        The ``minari.MinariDataset``.

    Raises:
        InvalidParameterError: if Minari is not installed, ``dataset_id`` is malformed or
            already exists locally, or ``demo_set`` is empty or not a DemoSet.
        DemoFileError: if a demonstration does not replay in the rebuilt env.
    """
    minari = _minari()
    if not isinstance(demo_set, DemoSet) or len(demo_set) == 0:
        raise InvalidParameterError(f"demo_set must be a non-empty DemoSet, got {demo_set!r}")
    if not isinstance(dataset_id, str) or not dataset_id:
        raise InvalidParameterError(
            f"dataset_id must be a string like 'ringrail/study-v0', got {dataset_id!r}"
        )
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except ValueError as exc:  # Minari's own message says what is wrong with the id
        raise InvalidParameterError(f"dataset_id {dataset_id!r}: {exc}") from None
    if dataset_id in minari.list_local_datasets():
        raise InvalidParameterError(
            f"Minari dataset {dataset_id!r} already exists locally; delete it first "
            f"(minari.delete_dataset({dataset_id!r}))"
        )
    for i, d in enumerate(demo_set):
        if "env_seed" not in d.meta:
            raise InvalidParameterError(f"demo_set[{i}].meta has no 'env_seed'; cannot replay it")
    env = make_env_from_meta(demo_set.meta)
    try:
        buffers = [_episode(env, d, i) for i, d in enumerate(demo_set)]
        op = demo_set.meta.get("operator", {}).get("name", "?")
        with warnings.catch_warnings():
            # Minari recommends an author, e-mail and code link; we do not invent them.
            warnings.filterwarnings(
                "ignore", message=r"`(author|author_email|code_permalink)` is set"
            )
            dataset = minari.create_dataset_from_buffers(
                dataset_id,
                buffers,
                env=env.spec,
                eval_env=env.spec,
                algorithm_name=f"ringrail ScriptedTeleoperator ({op})",
                author=author,
                description=description
                or (
                    f"ringrail ring-and-rail demonstrations, operator {op!r}, seed "
                    f"{demo_set.meta.get('seed')!r}; infos['contact'] is the per-step failure label"
                ),
                data_format="hdf5",
            )
    finally:
        env.close()
    dataset.storage.update_metadata(
        {
            "ringrail_meta": json.dumps(demo_set.meta, sort_keys=True),
            # Each demo's metadata, and which optional arrays it has (the infos always hold all).
            "ringrail_demo_meta": json.dumps(
                [
                    {
                        "meta": d.meta,
                        "optional": [
                            k for k in Demonstration.OPTIONAL_FIELDS if getattr(d, k) is not None
                        ],
                    }
                    for d in demo_set
                ],
                sort_keys=True,
            ),
        }
    )
    return dataset


def import_minari(dataset: Any) -> DemoSet:
    """Read a Minari dataset written by :func:`export_minari` back into a DemoSet.

    Args:
        dataset: A local dataset id, or a ``minari.MinariDataset``.

    Returns:
        The DemoSet, equal to the exported one (arrays, labels and metadata).

    Raises:
        DemoFileError: if the dataset is not found locally (nothing is downloaded) or was
            not written by ringrail.
    """
    minari = _minari()
    if isinstance(dataset, str):
        try:
            dataset = minari.load_dataset(dataset, download=False)
        except (FileNotFoundError, ValueError) as exc:
            raise DemoFileError(f"Minari dataset {dataset!r} not found locally: {exc}") from None
    meta = dataset.storage.metadata
    if "ringrail_meta" not in meta or "ringrail_demo_meta" not in meta:
        raise DemoFileError(
            f"Minari dataset {meta.get('dataset_id')!r} was not written by ringrail "
            f"(no 'ringrail_meta'); only ringrail exports can be imported"
        )
    set_meta = json.loads(meta["ringrail_meta"])
    demo_metas = json.loads(meta["ringrail_demo_meta"])
    dt = float(set_meta["dt"])
    demos = []
    if len(demo_metas) != dataset.total_episodes:
        raise DemoFileError(
            f"Minari dataset {meta.get('dataset_id')!r} has {dataset.total_episodes} "
            f"episodes but metadata for {len(demo_metas)}"
        )
    for ep, extra in zip(dataset.iterate_episodes(), demo_metas):
        info = {k: np.asarray(v)[1:] for k, v in ep.infos.items()}  # row 0 is the reset
        n = len(ep.actions)
        arrays: dict[str, Any] = {
            "t": dt * np.arange(1, n + 1),
            "pose": info["tip_pose"],
            "qpos": info["qpos"],
            "action": np.asarray(ep.actions, dtype=float),
            "contact": info["contact"].astype(bool),
            "clearance": info["clearance"],
            "progress": info["progress"],
        }
        casts = {"n_contacts": np.int64, "external_wrench": float, "observed_contact": bool}
        for name in extra["optional"]:
            arrays[name] = info[name].astype(casts[name])
        demos.append(Demonstration(**arrays, meta=extra["meta"]))
    return DemoSet(demos, meta=set_meta)
