"""MP4 videos of rollouts, streamed frame by frame into ffmpeg.

Frames are (H, W, 3) uint8 RGB arrays. Nothing holds a whole video in memory: each
frame goes to the encoder (H.264, x264 preset ``veryfast``) as soon as it is rendered,
and the side-by-side comparison is encoded from the same rendered frames, in the same pass
(:func:`write_rollout_videos`). The ffmpeg child writes to a hidden
temporary (renamed into place only after it exits cleanly) and is killed with its parent,
so ``kill -9`` leaves neither a growing file nor an orphaned encoder.

:func:`annotate_frame` paints the simulated LED (the real trainer's contact indicator) in
a corner of each frame from the step's contact flag, and :func:`inset` places a close-up
view that follows the ring in the bottom-right corner, where a touch can be seen.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ringrail._atomic import atomic_path
from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError, OutputPathError
from ringrail.eval._procs import die_with_parent

__all__ = [
    "VideoWriter",
    "annotate_frame",
    "inset",
    "write_rollout_videos",
    "write_video",
]

_LED_ON = np.array([255, 30, 30], np.uint8)
_LED_OFF = np.array([60, 60, 60], np.uint8)
#: x264 settings: ``veryfast`` encodes ~3x faster than the default ``medium`` at a few
#: per cent larger files, which are small anyway (tens of kB per second of video); no
#: B-frames and no rate-control lookahead, because the frames x264 holds for them are most
#: of its memory (four encoders at once count against the run's memory budget).
X264_ARGS = (
    "-c:v",
    "libx264",
    "-preset",
    "veryfast",
    "-x264-params",
    "bframes=0:rc-lookahead=0",
    "-crf",
    "23",
    "-pix_fmt",
    "yuv420p",
)
#: One thread per encoder: four run at once beside the renderer on two cores, and x264's
#: frame threads each hold frames (measured on an earlier three-input montage: ffmpeg's
#: peak resident memory 122 -> 95 MB, as fast); these videos are small, the run's memory
#: budget is not.
THREADS = ("-threads", "1")


def _check_frame(frame) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise InvalidParameterError(
            f"frame must be an (H, W, 3) uint8 array, got shape {f.shape!r} dtype {f.dtype!r}"
        )
    return f


def annotate_frame(
    frame, contact: bool, label: str = "", time_s: float | None = None
) -> np.ndarray:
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
    draw.ellipse(
        [cx - r, cy - r, cx + r, cy + r],
        fill=colour,
        outline=(255, 255, 255),
        width=max(1, r // 6),
    )
    return np.asarray(img)


def inset(frame: np.ndarray, close_up: np.ndarray, contact: bool = False) -> np.ndarray:
    """Place ``close_up`` in the bottom-right corner of ``frame`` with a 2-pixel border.

    The border is red while the ring touches the wire, so the close-up shows the LED too.

    Args:
        frame: shape (H, W, 3) uint8.
        close_up: shape (h, w, 3) uint8 with h <= H - 4 and w <= W - 4.
        contact: the step's contact flag.

    Returns:
        A new (H, W, 3) uint8 frame.
    """
    f, c = _check_frame(frame).copy(), _check_frame(close_up)
    (H, W), (h, w) = f.shape[:2], c.shape[:2]
    if h > H - 4 or w > W - 4:
        raise InvalidParameterError(
            f"close_up of shape {c.shape!r} does not fit in a frame of shape {f.shape!r}"
        )
    f[H - h - 4 : H, W - w - 4 : W] = _LED_ON if contact else (255, 255, 255)
    f[H - h - 2 : H - 2, W - w - 2 : W - 2] = c
    return f


class VideoWriter:
    """Stream frames into an H.264 MP4, written atomically.

    Use as a context manager; the file appears only if the block ends without an error.
    Odd frame sizes are padded by one black row/column (yuv420p needs even sizes) instead
    of being rescaled, so a decoded frame has the rendered pixels.

    With ``panels``, the frames are equally wide panels placed left to right, and the
    same ffmpeg process also writes panel i, cropped out and cut after its frame count, to
    its own file: one process encodes all of them (measured on a synthetic 1440x360
    stream with three panels: 161 MB PSS against 270 MB for four processes).

    Args:
        path: the ``.mp4`` to write.
        fps: frames per second, > 0.
        panels: optional (path, n_frames) per panel, left to right.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        fps: float,
        panels: Sequence[tuple[str | os.PathLike, int]] = (),
    ):
        self.path = Path(path)
        self.fps = check_scalar(fps, "fps", min_val=0.0, closed="neither")
        self.panels = [(Path(p), int(n)) for p, n in panels]
        if any(n < 1 for _, n in self.panels):
            raise InvalidParameterError(f"panels need at least one frame each, got {panels!r}")
        self.n_frames = 0
        self._proc: subprocess.Popen | None = None
        self._shape: tuple[int, ...] | None = None
        self._stack: contextlib.ExitStack | None = None
        self._tmp: list[Path] = []

    def __enter__(self) -> VideoWriter:
        with contextlib.ExitStack() as stack:
            self._tmp = [
                stack.enter_context(atomic_path(p))
                for p in [self.path, *(p for p, _ in self.panels)]
            ]
            self._stack = stack.pop_all()
        return self

    def _outputs(self, w: int) -> list[str]:
        """ffmpeg's arguments after its input: the encoder(s) and the temporary file(s)."""
        encode = ["-an", *X264_ARGS, *THREADS, "-f", "mp4"]
        if not self.panels:
            return [*encode, os.fspath(self._tmp[0])]
        n = len(self.panels)
        if w % (2 * n):
            raise InvalidParameterError(
                f"frames {w} pixels wide do not split into {n} panels of even width"
            )
        pw = w // n
        graph = f"[0:v]split={n + 1}[all]" + "".join(f"[s{i}]" for i in range(n)) + ";"
        graph += ";".join(
            f"[s{i}]crop={pw}:ih:{i * pw}:0,trim=end_frame={k}[p{i}]"
            for i, (_, k) in enumerate(self.panels)
        )
        args = [
            "-filter_complex",
            graph,
            "-map",
            "[all]",
            *encode,
            os.fspath(self._tmp[0]),
        ]
        for i, tmp in enumerate(self._tmp[1:]):
            args += ["-map", f"[p{i}]", *encode, os.fspath(tmp)]
        return args

    def _start(self, shape: tuple[int, ...]) -> None:
        import imageio_ffmpeg

        h, w = shape[0] + shape[0] % 2, shape[1] + shape[1] % 2
        cmd = [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{w}x{h}",
            "-r",
            f"{self.fps}",
            "-i",
            "-",
            *self._outputs(w),
        ]
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            preexec_fn=die_with_parent,
        )
        _widen_pipe(self._proc.stdin, 3 * h * w)
        self._shape = shape

    def append(self, frame) -> None:
        """Encode one (H, W, 3) uint8 frame (all frames must have the first one's shape)."""
        f = _check_frame(frame)
        if self._proc is None:
            self._start(f.shape)
        elif f.shape != self._shape:
            raise InvalidParameterError(
                f"frame {self.n_frames} has shape {f.shape!r}, expected {self._shape!r}"
            )
        if f.shape[0] % 2 or f.shape[1] % 2:
            f = np.pad(f, ((0, f.shape[0] % 2), (0, f.shape[1] % 2), (0, 0)))
        try:
            self._proc.stdin.write(np.ascontiguousarray(f).tobytes())
        except BrokenPipeError:
            raise OutputPathError(
                f"{os.fspath(self.path)!r}: the video encoder stopped: {self._stderr()}"
            ) from None
        self.n_frames += 1

    def _stderr(self) -> str:
        with contextlib.suppress(Exception):
            self._proc.wait(timeout=5)
            return self._proc.stderr.read().decode(errors="replace").strip()[-500:]
        return "no message"

    def __exit__(self, exc_type, exc, tb) -> None:
        proc = self._proc
        try:
            if exc_type is None and proc is None:
                raise InvalidParameterError(f"{os.fspath(self.path)!r}: no frames were written")
            if proc is not None:
                if exc_type is None:
                    proc.stdin.close()
                    if proc.wait() != 0:
                        raise OutputPathError(
                            f"{os.fspath(self.path)!r}: ffmpeg failed: {self._stderr()}"
                        )
                else:
                    proc.kill()
                    proc.wait()
        except BaseException as err:
            self._stack.__exit__(type(err), err, err.__traceback__)
            raise
        finally:
            if proc is not None:
                for stream in (proc.stdin, proc.stderr):
                    with contextlib.suppress(Exception):
                        stream.close()
        self._stack.__exit__(exc_type, exc, tb)


def _widen_pipe(stream, frame_bytes: int) -> None:
    """Let the pipe to ffmpeg hold a whole frame (Linux; else a no-op).

    With the default 64 kB buffer every frame's write waits for ffmpeg to read it, so
    rendering and encoding take turns; with room for a frame the next one is rendered
    while ffmpeg encodes (on two cores). Capped by ``/proc/sys/fs/pipe-max-size``.
    """
    import fcntl

    set_size = getattr(fcntl, "F_SETPIPE_SZ", None)
    if set_size is None:
        return
    try:
        cap = int(Path("/proc/sys/fs/pipe-max-size").read_text())
    except (OSError, ValueError):
        cap = 1 << 20
    with contextlib.suppress(OSError):
        fcntl.fcntl(stream.fileno(), set_size, min(cap, max(frame_bytes, 1 << 16)))


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float) -> Path:
    """Encode frames (any iterable, consumed one at a time) as an H.264 MP4, atomically.

    Returns:
        The path written.
    """
    with VideoWriter(path, fps) as writer:
        for f in frames:
            writer.append(f)
    return Path(path)


def write_rollout_videos(
    env,
    rollouts: dict,
    video_dir: Path,
    config,
    comparison: str | None = "comparison.mp4",
) -> list[str]:
    """One video per learner (the overview with the close-up inset) and a side-by-side one.

    The rollouts are rendered in step (:func:`~ringrail.eval.rollout.iter_lockstep_frames`)
    and every frame goes to its learner's encoder and, placed left to right, to the
    comparison's encoder, so the comparison costs neither a decode of the learners' files
    nor a second rendering; a rollout that has ended holds its last frame there. The
    files are committed together: an error leaves none of them.

    Args:
        env: an environment of the rollouts' rail with ``render_mode="rgb_array"``.
        rollouts: learner name → :class:`~ringrail.eval.rollout.Rollout` (or anything with
            its ``t``, ``contact``, ``pose`` and ``qpos``).
        video_dir: the directory to write into.
        config: an :class:`~ringrail.eval.evaluate.EvalConfig` (``frame_stride``,
            ``video_fps``).
        comparison: file name of the side-by-side video (written when there are at least
            two rollouts), or None for none.

    Returns:
        The file names written, relative to ``video_dir`` (the learners' in order, then the
        comparison).
    """
    from ringrail.eval.rollout import iter_lockstep_frames

    if comparison is not None and comparison in {f"{name}.mp4" for name in rollouts}:
        raise InvalidParameterError(f"comparison {comparison!r} is also a learner's video")
    fps = config.video_fps or 1.0 / (env.unwrapped.dt * config.frame_stride)
    names = [f"{name}.mp4" for name in rollouts]
    lockstep = iter_lockstep_frames(env, rollouts, config.frame_stride)
    if comparison is None or len(rollouts) < 2:
        with contextlib.ExitStack() as stack:
            writers = {
                name: stack.enter_context(VideoWriter(Path(video_dir) / file, fps))
                for name, file in zip(rollouts, names)
            }
            for frames in lockstep:
                for name, frame in frames.items():
                    writers[name].append(frame)
        return names
    # One encoder process for all four files (memory): it receives the comparison frames
    # and crops each learner's panel out, cut after that learner's own frame count.
    stride = config.frame_stride
    counts = [
        len(range(0, len(ro.t), stride)) + ((len(ro.t) - 1) % stride != 0)
        for ro in rollouts.values()
    ]
    panels = [(Path(video_dir) / file, n) for file, n in zip(names, counts)]
    last: dict[str, np.ndarray] = {}
    with VideoWriter(Path(video_dir) / comparison, fps, panels=panels) as both:
        for frames in lockstep:
            last.update(frames)
            both.append(np.hstack([_even(last[name]) for name in rollouts]))
    return [*names, comparison]


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad a (H, W, 3) frame by a black row/column to even sizes (yuv420p panels)."""
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0))) if h % 2 or w % 2 else frame
