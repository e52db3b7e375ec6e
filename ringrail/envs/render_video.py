"""Render the PSM carrying the ring along a rail's centreline to a video file."""

from __future__ import annotations

import numbers
import os

import numpy as np

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError

# Longest traversal rendered, seconds (a frame per 40 ms step; ~10 MB of frames per
# second at 640 x 480 pass through the encoder, so this bounds the work, not memory).
MAX_SECONDS = 600.0


def render_centreline_video(
    out: str,
    camera: str = "overhead",
    width: int = 640,
    height: int = 480,
    seconds: float = 20.0,
    seed: int = 0,
    rail_seed: int | None = None,
    render_quality: str = "fast",
) -> dict:
    """Drive the ring along the rail centreline (threaded poses) and write an MP4.

    One frame per control step (25 fps at the default 0.04 s step); the file is written
    atomically (``ringrail._atomic``). The default 20 s is 1.6 cm/s on the default
    rail: within the PSM's joint speed limits (at 12 s, 2.7 cm/s, the arm lags in the
    Omega loop and touches the wire).

    Args:
        out: output path (``.mp4``).
        camera: ``"overhead"`` or ``"oblique"``.
        width, height: frame size, pixels.
        seconds: traversal duration, seconds, at most ``MAX_SECONDS`` (the speed follows
            from the rail length).
        seed: reset seed.
        rail_seed: None for the default rail, else the seed of ``RailSpec.random``.
        render_quality: ``"fast"`` or ``"high"``.

    Returns:
        dict with ``out``, ``frames``, ``fps``, ``contact_steps``, ``min_clearance`` (m)
        and ``progress`` (final).
    """
    import imageio.v2 as imageio

    from ringrail._atomic import atomic_path
    from ringrail.envs.ring_rail_v0 import RingRailEnv
    from ringrail.geometry import RailSpec

    if not isinstance(out, (str, os.PathLike)) or not str(out):
        raise InvalidParameterError(f"out must be a file path, got {out!r}")
    if not str(out).lower().endswith(".mp4"):
        raise InvalidParameterError(f"out must end in .mp4, got {out!r}")
    check_scalar(seconds, "seconds", min_val=0.0, max_val=MAX_SECONDS, closed="right")
    check_scalar(width, "width", numbers.Integral, min_val=16, max_val=8192)
    check_scalar(height, "height", numbers.Integral, min_val=16, max_val=8192)
    check_scalar(seed, "seed", numbers.Integral, min_val=0)
    if rail_seed is not None:
        check_scalar(rail_seed, "rail_seed", numbers.Integral, min_val=0)
    if width % 2 or height % 2:
        raise InvalidParameterError(
            f"width and height must be even for H.264 video, got {width!r} x {height!r}"
        )
    rail = RailSpec.default() if rail_seed is None else RailSpec.random(rail_seed)
    env = RingRailEnv(
        rail=rail,
        render_mode="rgb_array",
        width=width,
        height=height,
        camera=camera,
        render_quality=render_quality,
    )
    try:
        env.reset(seed=seed)
        r = env.rail
        n = max(2, int(round(seconds / env.dt)))
        traj = r.threaded_pose(np.linspace(r.s_start, r.s_end, n))
        fps = int(round(1.0 / env.dt))
        contact_steps, min_clear = 0, np.inf
        with atomic_path(out) as tmp:
            with imageio.get_writer(
                tmp, fps=fps, codec="libx264", quality=7, macro_block_size=1
            ) as writer:
                writer.append_data(env.render())
                for pose in traj:
                    rec = env.execute(pose[None, :])
                    contact_steps += int(rec["contact"][0])
                    min_clear = min(min_clear, float(rec["clearance"][0]))
                    writer.append_data(env.render())
        return {
            "out": str(out),
            "frames": n + 1,
            "fps": fps,
            "contact_steps": contact_steps,
            "min_clearance": min_clear,
            "progress": float(rec["progress"][0]),
        }
    finally:
        env.close()
