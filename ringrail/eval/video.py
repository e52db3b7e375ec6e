"""MP4 videos of rollouts: the contact LED drawn on every frame, side-by-side montages.

Frames are (H, W, 3) uint8 RGB arrays (``env.render()`` in ``rgb_array`` mode). The
simulated LED (the real trainer's contact indicator seen by the overhead camera) is
painted in a corner of each frame from the step's contact flag, so it is visible whatever
the camera sees. Encoding is H.264 through imageio's ffmpeg plugin; files are written
atomically.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ringrail.eval.fileio import atomic_path

__all__ = ["annotate_frame", "side_by_side", "write_video"]

_LED_ON = np.array([255, 30, 30], np.uint8)
_LED_OFF = np.array([60, 60, 60], np.uint8)


def _check_frame(frame) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"frame must be an (H, W, 3) uint8 array, got shape {f.shape!r} dtype {f.dtype!r}")
    return f


def annotate_frame(frame, contact: bool, label: str = "", time_s: float | None = None) -> np.ndarray:
    """Paint the contact LED (red = touching, grey = clear) and a caption on a frame.

    Args:
        frame: shape (H, W, 3) uint8.
        contact: the step's contact flag.
        label: text drawn at the top-left (e.g. the learner's name).
        time_s: time stamp shown after the label.

    Returns:
        A new (H, W, 3) uint8 frame.
    """
    from PIL import Image, ImageDraw  # Pillow ships with matplotlib

    f = _check_frame(frame)
    h, w = f.shape[:2]
    img = Image.fromarray(f.copy())
    draw = ImageDraw.Draw(img)
    r = max(4, min(h, w) // 18)
    cx, cy = w - r - max(3, r // 2), r + max(3, r // 2)
    colour = tuple(int(c) for c in (_LED_ON if contact else _LED_OFF))
    text = label if time_s is None else f"{label}  t={time_s:5.2f}s".strip()
    if text:
        draw.rectangle([0, 0, min(w, 8 + 7 * len(text)), 16], fill=(0, 0, 0))
        draw.text((4, 2), text, fill=(255, 255, 255))
    # The LED is drawn last so that a caption never hides it on small frames.
    draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour, outline=(255, 255, 255), width=max(1, r // 6))
    return np.asarray(img)


def side_by_side(streams: Sequence[Sequence[np.ndarray]]) -> list[np.ndarray]:
    """Montage several frame sequences left to right.

    Shorter sequences hold their last frame so that every stream is shown to its end;
    frames of different heights are padded with black at the bottom.

    Args:
        streams: one sequence of (H_i, W_i, 3) uint8 frames per panel, each non-empty.

    Returns:
        list of (max H, sum W, 3) uint8 frames, as many as the longest stream.
    """
    if not streams or any(len(s) == 0 for s in streams):
        raise ValueError(f"streams must be a non-empty list of non-empty frame lists, got lengths "
                         f"{[len(s) for s in streams]!r}")
    n = max(len(s) for s in streams)
    height = max(_check_frame(s[0]).shape[0] for s in streams)
    out = []
    for i in range(n):
        panels = []
        for s in streams:
            f = _check_frame(s[min(i, len(s) - 1)])
            if f.shape[0] < height:
                f = np.pad(f, ((0, height - f.shape[0]), (0, 0), (0, 0)))
            panels.append(f)
        out.append(np.concatenate(panels, axis=1))
    return out


def write_video(path: str | os.PathLike, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Encode frames as an H.264 MP4, atomically.

    Odd frame sizes are padded by one black row/column (yuv420p needs even sizes) instead
    of being rescaled, so a decoded frame has the rendered pixels.

    Args:
        path: the ``.mp4`` to write.
        frames: (H, W, 3) uint8 frames of one size, at least one.
        fps: frames per second, > 0.

    Returns:
        The path written.
    """
    import imageio.v2 as imageio

    if not frames:
        raise ValueError("frames must not be empty")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    shape = _check_frame(frames[0]).shape
    pad = ((0, shape[0] % 2), (0, shape[1] % 2), (0, 0))
    with atomic_path(path) as tmp:
        writer = imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=float(fps), codec="libx264",
                                    macro_block_size=1, pixelformat="yuv420p", quality=7,
                                    ffmpeg_log_level="error")
        try:
            for i, f in enumerate(frames):
                f = _check_frame(f)
                if f.shape != shape:
                    raise ValueError(f"frames[{i}] has shape {f.shape!r}, expected {shape!r}")
                writer.append_data(np.pad(f, pad) if any(p[1] for p in pad) else f)
        finally:
            writer.close()
    return Path(path)
