"""Builders of small synthetic demonstrations, and what several demos tests share."""

from __future__ import annotations

import hashlib

import numpy as np

from ringrail.demos import Demonstration, DemoSet


def make_demo(
    rng: np.random.Generator,
    n: int = 50,
    *,
    contact_at: tuple[int, int] | None = (10, 14),
    optional: bool = True,
) -> Demonstration:
    """A demonstration of ``n`` steps with random but valid contents."""
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pose = np.concatenate([rng.standard_normal((n, 3)) * 0.05, q], axis=1)
    contact = np.zeros(n, dtype=bool)
    if contact_at is not None:
        contact[contact_at[0] : contact_at[1]] = True
    clearance = np.where(contact, -1e-4, rng.uniform(1e-4, 3e-3, n))
    extra = {}
    if optional:
        extra = {
            "n_contacts": contact.astype(np.int64) * 2,
            "external_wrench": rng.standard_normal((n, 6)),
        }
    return Demonstration(
        t=0.02 * np.arange(1, n + 1),
        pose=pose,
        qpos=rng.standard_normal((n, 6)),
        action=rng.standard_normal((n, 7)),
        contact=contact,
        clearance=clearance,
        progress=np.linspace(0.0, 1.0, n),
        meta={"env_seed": 3, "outcome": "terminated", "pulses": [(1, 4)], "x": np.float32(0.1)},
        **extra,
    )


def make_set(seed: int = 0, n_demos: int = 3) -> DemoSet:
    rng = np.random.default_rng(seed)
    demos = [
        make_demo(rng, n=30 + 7 * i, contact_at=None if i == 0 else (5, 9 + i), optional=i != 1)
        for i in range(n_demos)
    ]
    return DemoSet(
        demos,
        meta={
            "env_id": "ringrail/RingRail-v0",
            "env_kwargs": {"action_mode": "pose"},
            "seed": seed,
            "operator": {"name": "novice", "params": {"speed": 0.02}},
            "tuple": (1, 2.5),
        },
    )


# Teleoperator parameters that switch every noise source off.
QUIET = dict(
    speed_variation=0.0,
    tremor_pos=0.0,
    tremor_rot=0.0,
    drift_sigma=0.0,
    tilt_sigma=0.0,
    tilt_bias=0.0,
    disturbance_rate=0.0,
)


def digest(demo_set) -> str:
    """SHA-256 of every array of every demonstration, in a fixed order."""
    h = hashlib.sha256()
    for d in demo_set:
        for name, arr in sorted(d.arrays().items()):
            h.update(name.encode())
            h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()
