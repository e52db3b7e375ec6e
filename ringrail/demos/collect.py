"""Closed-loop collection of demonstrations, and replay of recorded actions.

The environment is passed in (never imported here), so :mod:`ringrail.demos` stays free
of MuJoCo at import time.
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from ringrail._validation import check_scalar
from ringrail.demos.data import Demonstration, DemoSet
from ringrail.demos.labels import LabelModel, label_seed
from ringrail.demos.teleop import ScriptedTeleoperator
from ringrail.errors import InvalidParameterError

__all__ = ["collect_demos", "replay_demo", "env_metadata", "make_env_from_meta"]


def _jsonable_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Env kwargs with rich values (a RailSpec) replaced by their dict form."""
    out: dict[str, Any] = {}
    for key, value in kwargs.items():
        if hasattr(value, "to_dict"):
            value = value.to_dict()
        out[key] = value
    return out


def env_metadata(env: Any) -> dict[str, Any]:
    """Env id, kwargs, rail spec and control period of ``env`` (for DemoSet.meta)."""
    u = env.unwrapped
    spec = getattr(env, "spec", None)
    meta: dict[str, Any] = {
        "env_id": getattr(spec, "id", None),
        "env_kwargs": _jsonable_kwargs(dict(getattr(spec, "kwargs", None) or {})),
        "max_episode_steps": getattr(spec, "max_episode_steps", None),
        "rail_spec": u.rail_spec.to_dict(),
        "dt": float(u.dt),
        "action_mode": getattr(u, "action_mode", None),
    }
    meta.update(_joint_metadata(u))
    return meta


def _joint_metadata(u: Any) -> dict[str, Any]:
    """Names and units of the recorded joint positions (``qpos`` columns), from the model."""
    try:
        import mujoco

        from ringrail.envs.psm_kinematics import JOINT_NAMES

        slide = mujoco.mjtJoint.mjJNT_SLIDE
        units = ["m" if u.model.joint(n).type == slide else "rad" for n in JOINT_NAMES]
    except (ImportError, AttributeError, KeyError):  # a stand-in env without a MuJoCo model
        return {}
    return {"joint_names": list(JOINT_NAMES), "joint_units": units}


# Joint positions (yaw, pitch, insertion, roll, wrist pitch, wrist yaw) sit at these
# indices of RingRail-v0's observation (see its class docstring).
_OBS_QPOS = slice(7, 13)


def make_env_from_meta(meta: Mapping[str, Any], **overrides: Any) -> Any:
    """Rebuild the environment that recorded a DemoSet, from its ``meta``.

    Args:
        meta: ``DemoSet.meta`` as written by :func:`collect_demos` (``env_id``,
            ``env_kwargs``, ``max_episode_steps``).
        **overrides: Replace or add ``gym.make`` keyword arguments (e.g. ``render_mode``).

    Returns:
        The env from ``gymnasium.make``.

    Raises:
        ValueError: if ``meta`` has no ``env_id``.
    """
    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the env ids)

    env_id = meta.get("env_id")
    if not env_id:
        raise InvalidParameterError(
            f"meta has no 'env_id' to rebuild the env from; keys: {sorted(meta)!r}"
        )
    kwargs = dict(meta.get("env_kwargs") or {})
    if meta.get("max_episode_steps") is not None:
        kwargs.setdefault("max_episode_steps", int(meta["max_episode_steps"]))
    kwargs.update(overrides)
    return gym.make(env_id, **kwargs)


def _joint_positions(u: Any, obs: Any, info: Mapping[str, Any]) -> np.ndarray:
    """The PSM's joint positions after a step, shape (J,)."""
    if "qpos" in info:
        return np.asarray(info["qpos"], dtype=float)
    if hasattr(u, "joint_positions"):
        return np.asarray(u.joint_positions(), dtype=float)
    return np.asarray(obs, dtype=float)[_OBS_QPOS].copy()


def _step_budget(env: Any, max_steps: int | None) -> int:
    if max_steps is not None:
        return check_scalar(max_steps, "max_steps", numbers.Integral, min_val=1)
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    if limit is None:
        raise InvalidParameterError(
            "max_steps=None needs an env made by gym.make with max_episode_steps; pass max_steps="
        )
    return int(limit)


def _run_episode(
    env: Any,
    operator: ScriptedTeleoperator,
    budget: int,
    env_seed: int,
    options: dict[str, Any],
    rng: np.random.Generator,
    labels: LabelModel,
    label_rng: np.random.Generator,
) -> tuple[dict[str, np.ndarray], str]:
    u = env.unwrapped
    _, info = env.reset(seed=env_seed, options=options or None)
    operator.reset(env, budget, random_state=rng)
    dt = float(u.dt)
    frames: list[bool] = []
    if labels.pixels:
        from ringrail.demos.labels import LedDetector, frame_step

        detector = LedDetector(env)
        # The frame phase is the label generator's first draw (as in camera_frames).
        period = 1.0 / labels.fps
        next_frame = float(copy.deepcopy(label_rng).uniform(0.0, period))
    rec: dict[str, list] = {
        k: []
        for k in (
            "pose",
            "qpos",
            "action",
            "contact",
            "n_contacts",
            "clearance",
            "progress",
            "external_wrench",
        )
    }
    outcome = "truncated"
    for _ in range(budget):
        action = operator.act(info)
        wrench = operator.applied_wrench.copy()
        obs, _, terminated, truncated, info = env.step(action)
        rec["pose"].append(np.asarray(info["tip_pose"], dtype=float))
        rec["qpos"].append(_joint_positions(u, obs, info))
        rec["action"].append(action)
        rec["contact"].append(bool(info["contact"]))
        rec["n_contacts"].append(int(info["n_contacts"]))
        rec["clearance"].append(float(info["clearance"]))
        rec["progress"].append(float(info["progress"]))
        rec["external_wrench"].append(wrench)
        if labels.pixels:
            k = len(rec["pose"]) - 1
            while frame_step(next_frame, dt) <= k:  # frames within this step see its LED
                frames.append(detector.lit())
                next_frame += period
        if terminated or truncated:
            outcome = "terminated" if terminated else "truncated"
            break
    arrays = {k: np.asarray(v) for k, v in rec.items()}
    arrays["n_contacts"] = arrays["n_contacts"].astype(np.int64)
    arrays["t"] = dt * np.arange(1, len(rec["pose"]) + 1)
    # Progress is a fraction; clip round-off outside [0, 1] from the env's projection.
    arrays["progress"] = np.clip(arrays["progress"], 0.0, 1.0)
    if not labels.is_physics:
        arrays["observed_contact"] = labels.observe(
            arrays["contact"], dt, label_rng, frame_lit=frames if labels.pixels else None
        )
    return arrays, outcome


def collect_demos(
    env: Any,
    operator: ScriptedTeleoperator,
    n: int,
    seed: int | None = None,
    *,
    max_steps: int | None = None,
    progress: bool = False,
    labels: str | Mapping[str, Any] | LabelModel = "physics",
) -> DemoSet:
    """Run ``operator`` closed loop in ``env`` ``n`` times and record every step.

    Each demonstration starts with ``env.reset(seed=..., options=operator.reset_options)``
    and ends when the ring reaches the rail's end (``terminated``), the env truncates, or
    after ``max_steps`` steps. Row k of a demonstration is the state after step k (time
    ``(k + 1) * dt``), the action of step k, and its contact label (any substep).

    The seed fixes everything: per demonstration it spawns (``numpy.random.SeedSequence``)
    one env reset seed, one generator for the operator and one for the label model, so the
    same ``seed``, env configuration and operator parameters give an identical DemoSet,
    whatever the operator's own generator has drawn before, whatever the time limit (a
    shorter one gives a prefix of the same demonstration), whatever the number of
    demonstrations requested after it and whatever the label model. With ``seed=None`` a
    seed is drawn from the operator's generator and recorded.

    Args:
        env: A ``ringrail/RingRail-v0`` env (from ``gym.make``) in ``action_mode="pose"``
            (actions recorded as target poses, (T, 7)) or ``"delta"`` ((T, 6)).
        operator: The teleoperator.
        n: Number of demonstrations (>= 1).
        seed: Non-negative int, or None.
        max_steps: Step budget per demonstration; default the env's ``max_episode_steps``.
        progress: Show a tqdm progress bar.
        labels: Label model (:class:`~ringrail.demos.labels.LabelModel`, or "physics",
            "camera", or a dict of its fields). Other than "physics", each demonstration
            also gets ``observed_contact``; ``contact`` stays the physics label. A pixel
            model needs an env with ``render_mode="rgb_array"``.

    Returns:
        DemoSet whose ``meta`` holds ``env_id``, ``env_kwargs``, ``rail_spec``, ``dt``,
        ``operator`` (name and parameters), ``seed``, ``ringrail_version`` and
        ``max_steps`` and ``labels``; each demo's ``meta`` holds ``index``, ``env_seed``,
        ``reset_options``, ``outcome`` ("terminated" or "truncated") and ``pulses``
        (disturbance pulses as step ranges) and ``lapses`` (attention lapses, likewise).

    Raises:
        ValueError: on bad ``n``, ``seed``, ``max_steps``, operator or env action mode.
    """
    from ringrail import __version__

    if not isinstance(operator, ScriptedTeleoperator):
        raise InvalidParameterError(f"operator must be a ScriptedTeleoperator, got {operator!r}")
    n = check_scalar(n, "n", numbers.Integral, min_val=1)
    if seed is None:
        seed = int(operator.rng.integers(2**63 - 1))
    seed = check_scalar(seed, "seed", numbers.Integral, min_val=0)
    budget = _step_budget(env, max_steps)
    mode = getattr(env.unwrapped, "action_mode", "pose")
    if mode not in ("pose", "delta"):
        raise InvalidParameterError(
            f"collect_demos needs an env with action_mode='pose' or 'delta', got {mode!r}"
        )
    options = dict(operator.reset_options)
    label_model = LabelModel.from_spec(labels)

    children = np.random.SeedSequence(seed).spawn(int(n))
    iterator = range(int(n))
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc=f"collect {operator.name}", unit="demo")
    demos = []
    for i in iterator:
        env_seed = int(children[i].generate_state(1)[0])
        rng = np.random.default_rng(children[i].spawn(1)[0])
        label_rng = np.random.default_rng(label_seed(seed, i))
        arrays, outcome = _run_episode(
            env, operator, budget, env_seed, options, rng, label_model, label_rng
        )
        demos.append(
            Demonstration(
                **arrays,
                meta={
                    "index": i,
                    "env_seed": env_seed,
                    "reset_options": options,
                    "outcome": outcome,
                    "pulses": [list(p) for p in operator.pulses],
                    "lapses": [list(p) for p in operator.lapses],
                },
            )
        )
    meta = env_metadata(env)
    meta.update(
        {
            "operator": operator.to_dict(),
            "seed": seed,
            "n_demos": int(n),
            "max_steps": budget,
            "labels": label_model.to_dict(),
            "ringrail_version": __version__,
        }
    )
    return DemoSet(demos, meta=meta)


def replay_demo(env: Any, demo: Demonstration) -> dict[str, np.ndarray]:
    """Re-run a demonstration's recorded actions open loop in ``env``.

    The env is reset with the demo's recorded ``env_seed`` and ``reset_options``, and the
    recorded external wrench (if any) is re-applied at each step, so a deterministic env
    reproduces the recorded states and contact labels.

    Args:
        env: An env built like the one that recorded ``demo``.
        demo: The demonstration.

    Returns:
        dict of per-step arrays: "pose" (T, 7), "contact" (T,) bool, "clearance" (T,),
        "progress" (T,), "n_contacts" (T,).

    Raises:
        ValueError: if the demo lacks the ``env_seed`` needed to rebuild its start.
    """
    if "env_seed" not in demo.meta:
        raise InvalidParameterError(
            f"demo.meta has no 'env_seed'; cannot rebuild its initial state: {demo.meta!r}"
        )
    u = env.unwrapped
    env.reset(seed=int(demo.meta["env_seed"]), options=demo.meta.get("reset_options") or None)
    out: dict[str, list] = {
        k: [] for k in ("pose", "contact", "clearance", "progress", "n_contacts")
    }
    for k in range(len(demo)):
        if demo.external_wrench is not None:
            u.set_external_wrench(demo.external_wrench[k])
        _, _, terminated, truncated, info = env.step(demo.action[k])
        out["pose"].append(np.asarray(info["tip_pose"], dtype=float))
        out["contact"].append(bool(info["contact"]))
        out["clearance"].append(float(info["clearance"]))
        out["progress"].append(float(info["progress"]))
        out["n_contacts"].append(int(info["n_contacts"]))
        if (terminated or truncated) and k < len(demo) - 1:
            break
    return {k: np.asarray(v) for k, v in out.items()}
