"""Render the PSM carrying the ring along a rail's centreline to a video file."""

from __future__ import annotations

import os
import tempfile

import numpy as np


def _check_positive(name: str, value, integer: bool = False) -> None:
    ok = (
        isinstance(value, (int, np.integer))
        if integer
        else isinstance(value, (int, float, np.integer, np.floating))
    )
    if isinstance(value, bool) or not ok or not np.isfinite(value) or value <= 0:
        raise ValueError(
            f"{name} must be a positive {'integer' if integer else 'number'}, got {value!r}"
        )


def render_centreline_video(
    out: str,
    camera: str = "overhead",
    width: int = 640,
    height: int = 480,
    seconds: float = 12.0,
    seed: int = 0,
    rail_seed: int | None = None,
    render_quality: str = "fast",
) -> dict:
    """Drive the ring along the rail centreline (threaded poses) and write an MP4.

    One frame per control step (25 fps at the default 0.04 s step); the file is written
    to a temporary name beside ``out`` and moved into place when complete.

    Args:
        out: output path (``.mp4``).
        camera: ``"overhead"`` or ``"oblique"``.
        width, height: frame size, pixels.
        seconds: traversal duration, seconds (the speed follows from the rail length).
        seed: reset seed.
        rail_seed: None for the default rail, else the seed of ``RailSpec.random``.
        render_quality: ``"fast"`` or ``"high"``.

    Returns:
        dict with ``out``, ``frames``, ``fps``, ``contact_steps``, ``min_clearance`` (m)
        and ``progress`` (final).
    """
    import imageio.v2 as imageio

    from ringrail.envs.ring_rail_v0 import RingRailEnv
    from ringrail.geometry import RailSpec

    if not isinstance(out, (str, os.PathLike)) or not str(out):
        raise ValueError(f"out must be a file path, got {out!r}")
    if not str(out).lower().endswith(".mp4"):
        raise ValueError(f"out must end in .mp4, got {out!r}")
    _check_positive("seconds", seconds)
    _check_positive("width", width, integer=True)
    _check_positive("height", height, integer=True)
    if width % 2 or height % 2:
        raise ValueError(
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
        folder = os.path.dirname(os.path.abspath(out))
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".mp4", dir=folder)
        os.close(fd)
        contact_steps, min_clear = 0, np.inf
        try:
            with imageio.get_writer(
                tmp, fps=fps, codec="libx264", quality=7, macro_block_size=1
            ) as writer:
                writer.append_data(env.render())
                for pose in traj:
                    rec = env.execute(pose[None, :])
                    contact_steps += int(rec["contact"][0])
                    min_clear = min(min_clear, float(rec["clearance"][0]))
                    writer.append_data(env.render())
            os.chmod(tmp, 0o644)  # mkstemp makes it private; a video is for sharing
            os.replace(tmp, out)
        except BaseException:
            if os.path.exists(tmp):
                os.remove(tmp)
            raise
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
