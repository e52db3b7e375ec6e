"""Execute a learner's reproduction on the simulated PSM and record what happened.

The reproduction is time-parametrised to the demonstrations' mean duration
(``learner.duration_``): ``n = round(duration / env.dt)`` poses, one target per control
step, tracked by the environment's controller through ``env.unwrapped.execute``, from the
nominal initial pose (a reset without initial noise, the pose every demonstration starts
near). The last target is then held for ``settle_time`` seconds (default 0.5 s), as a
robot finishing its motion would, so that the controller's lag does not cut the rail's
end short; those steps are scored like the others. Per step it records the reached pose,
the contact flag (the LED), clearance, progress and tracking error; videos replay the
recorded joint positions (:func:`iter_lockstep_frames`).
"""

from __future__ import annotations

import numbers
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError
from ringrail.eval.metrics import rollout_metrics

__all__ = [
    "Rollout",
    "iter_lockstep_frames",
    "iter_rollout_frames",
    "render_rollout",
    "reproduction_steps",
    "rollout_learner",
]


@dataclass
class Rollout:
    """Per-step record of one executed reproduction.

    Attributes:
        t: shape (T,), seconds from the start.
        command: shape (T, 7), the learner's pose targets.
        pose: shape (T, 7), reached ring-centre poses.
        contact: shape (T,), bool.
        clearance: shape (T,), metres.
        progress: shape (T,), 0..1.
        tracking_error: shape (T,), metres.
        centreline_distance: shape (T,), metres, ring centre to the wire's centreline.
        qpos: shape (T, J), joint positions (for replaying frames).
        dt: control period, seconds.
        rollout_time: wall-clock seconds spent executing.
    """

    t: np.ndarray
    command: np.ndarray
    pose: np.ndarray
    contact: np.ndarray
    clearance: np.ndarray
    progress: np.ndarray
    tracking_error: np.ndarray
    centreline_distance: np.ndarray
    qpos: np.ndarray
    dt: float
    rollout_time: float = 0.0
    extra: dict = field(default_factory=dict)

    def metrics(
        self, success_demo_positions=(), completion_threshold: float = 0.99
    ) -> dict[str, float]:
        """The metrics of :func:`ringrail.eval.metrics.rollout_metrics` for this rollout."""
        return rollout_metrics(
            self.pose,
            self.contact,
            self.clearance,
            self.progress,
            self.dt,
            centreline_distance=self.centreline_distance,
            success_demo_positions=success_demo_positions,
            commanded_pose=self.command,
            tracking_error=self.tracking_error,
            completion_threshold=completion_threshold,
        )


def reproduction_steps(duration: float, dt: float) -> int:
    """Number of control steps that spans ``duration`` seconds (at least 2)."""
    if not np.isfinite(duration) or duration <= 0:
        raise InvalidParameterError(
            f"duration must be a positive number of seconds, got {duration!r}"
        )
    if not np.isfinite(dt) or dt <= 0:
        raise InvalidParameterError(f"dt must be positive, got {dt!r}")
    return max(2, int(round(duration / dt)))


def _check_trajectory(traj, n: int, name: str) -> np.ndarray:
    arr = np.array(traj, dtype=float)
    if arr.shape != (n, 7):
        raise InvalidParameterError(
            f"{name}.reproduce_poses({n}) must return shape ({n}, 7), got {arr.shape!r}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{name}.reproduce_poses({n}) returned non-finite values")
    norms = np.linalg.norm(arr[:, 3:], axis=1)
    if np.any(norms < 1e-9):
        raise InvalidParameterError(f"{name}.reproduce_poses({n}) returned a zero quaternion")
    arr[:, 3:] /= norms[:, None]  # tolerate round-off, the contract says unit quaternions
    return arr


def rollout_learner(
    env,
    learner,
    *,
    seed: int | None = None,
    name: str = "learner",
    reset_options: dict | None = None,
    settle_time: float = 0.5,
) -> Rollout:
    """Reproduce with a fitted learner and execute the trajectory in the environment.

    Args:
        env: a ``ringrail/RingRail-v0`` environment (wrapped or not).
        learner: a fitted learner with ``duration_`` and ``reproduce_poses(n)``.
        seed: reset seed of the environment.
        name: the learner's name, for messages.
        reset_options: options for ``env.reset``; default ``{"init_noise": 0.0}``.
        settle_time: seconds the final target is held after the reproduction (>= 0).

    Returns:
        The :class:`Rollout`.
    """
    u = env.unwrapped
    dt = float(u.dt)
    n = reproduction_steps(float(learner.duration_), dt)
    traj = _check_trajectory(learner.reproduce_poses(n), n, name)
    if not np.isfinite(settle_time) or settle_time < 0:
        raise InvalidParameterError(
            f"settle_time must be a non-negative number of seconds, got {settle_time!r}"
        )
    n_settle = int(round(settle_time / dt))
    if n_settle:
        traj = np.vstack([traj, np.repeat(traj[-1:], n_settle, axis=0)])
        n = traj.shape[0]
    env.reset(
        seed=seed, options=dict({"init_noise": 0.0} if reset_options is None else reset_options)
    )
    t0 = time.perf_counter()
    rec = u.execute(traj)
    elapsed = time.perf_counter() - t0
    pose = np.asarray(rec["pose"], dtype=float)
    _, dist = u.rail.closest(pose[:, :3])
    return Rollout(
        t=np.arange(n) * dt,
        command=traj,
        pose=pose,
        contact=np.asarray(rec["contact"], dtype=bool),
        clearance=np.asarray(rec["clearance"], dtype=float),
        progress=np.asarray(rec["progress"], dtype=float),
        tracking_error=np.asarray(rec["tracking_error"], dtype=float),
        centreline_distance=np.asarray(dist, dtype=float),
        qpos=np.asarray(rec["qpos"], dtype=float),
        dt=dt,
        rollout_time=elapsed,
    )


def iter_rollout_frames(
    env, rollout: Rollout, frame_stride: int = 1, label: str = "", close_up: bool = True
) -> Iterator[np.ndarray]:
    """Frames of a recorded rollout, replayed from its joint positions, one at a time.

    One rollout of :func:`iter_lockstep_frames` (see there).

    Args:
        env: the environment the rollout ran in, with ``render_mode="rgb_array"``.
        rollout: the record to show.
        frame_stride: render every k-th control step (k >= 1); the last step is always shown.
        label: caption (e.g. the learner's name).
        close_up: add the inset.

    Yields:
        (H, W, 3) uint8 frames.
    """
    for frames in iter_lockstep_frames(env, {label: rollout}, frame_stride, close_up):
        yield frames[label]


def iter_lockstep_frames(
    env, rollouts: Mapping[str, Rollout], frame_stride: int = 1, close_up: bool = True
) -> Iterator[dict[str, np.ndarray]]:
    """Frames of several recorded rollouts in step, replayed from their joint positions.

    Replaying the recorded ``qpos`` (kinematically, ``mj_forward``) rather than
    re-simulating guarantees that the video shows exactly the rollout that was scored, and
    lets one environment show several rollouts frame by frame (each frame sets the whole
    replayed state), so a side-by-side comparison is assembled from the rendered frames.
    The contact LED and a caption (the rollout's name and time) are painted on every
    frame; with ``close_up`` a second camera that follows the ring (centred on the ring,
    4 cm away) is rendered at the inset's size and shown in the bottom-right corner, its
    border red while the ring touches the wire.

    Args:
        env: the environment the rollouts ran in, with ``render_mode="rgb_array"``.
        rollouts: caption → record; the yielded dicts keep this order.
        frame_stride: render every k-th control step (k >= 1); each rollout's last step is
            always shown.
        close_up: add the inset.

    Yields:
        For frame index i = 0, 1, ... up to the longest rollout's frame count: caption →
        (H, W, 3) uint8 frame, for the rollouts that have an i-th frame (a rollout that
        has ended is absent).
    """
    import mujoco

    from ringrail.eval.video import annotate_frame, inset

    frame_stride = check_scalar(frame_stride, "frame_stride", numbers.Integral, min_val=1)
    steps = {}
    for name, ro in rollouts.items():
        idx = list(range(0, len(ro.t), frame_stride))
        if idx[-1] != len(ro.t) - 1:
            idx.append(len(ro.t) - 1)
        steps[name] = idx
    u = env.unwrapped
    qadr = np.asarray(u.qpos_adr, dtype=int)
    renderer = camera = None
    try:
        for i in range(max(len(idx) for idx in steps.values())):
            frames = {}
            for name, ro in rollouts.items():
                if i >= len(steps[name]):
                    continue
                k = steps[name][i]
                contact = bool(ro.contact[k])
                u.set_led(contact)  # the scene's own LED geom, seen by the overview camera
                u.data.qpos[qadr] = ro.qpos[k]
                u.data.qvel[:] = 0.0
                mujoco.mj_forward(u.model, u.data)
                frame = np.asarray(env.render(), dtype=np.uint8)
                if close_up:
                    if renderer is None:
                        h, w = frame.shape[:2]
                        renderer = mujoco.Renderer(
                            u.model,
                            height=max(8, (h * 2 // 5) // 2 * 2),
                            width=max(8, (w * 2 // 5) // 2 * 2),
                        )
                        camera = mujoco.MjvCamera()
                        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
                        camera.distance, camera.azimuth, camera.elevation = 0.04, 90.0, -35.0
                    camera.lookat[:] = ro.pose[k, :3]
                    renderer.update_scene(u.data, camera=camera)
                    frame = inset(frame, renderer.render(), contact)
                frames[name] = annotate_frame(frame, contact, name, float(ro.t[k]))
            yield frames
    finally:
        if renderer is not None:
            renderer.close()


def render_rollout(
    env, rollout: Rollout, frame_stride: int = 1, label: str = "", close_up: bool = True
) -> list[np.ndarray]:
    """All frames of :func:`iter_rollout_frames` as a list (for short clips and tests)."""
    return list(iter_rollout_frames(env, rollout, frame_stride, label, close_up))
