"""Off-screen rendering: frames are not blank, the LED shows contact, depth works."""

import os
import subprocess
import sys

import numpy as np
import pytest

from ringrail.envs.ring_rail_v0 import RingRailEnv


def led_pixels(env):
    """Pixel box around the LED's projection in the current camera."""

    m, d = env.model, env.data
    cam = m.camera(env.camera).id
    p = d.geom_xpos[m.geom("led").id]
    rc = d.cam_xmat[cam].reshape(3, 3)
    v = rc.T @ (p - d.cam_xpos[cam])
    f = 0.5 * env.height / np.tan(np.deg2rad(m.cam_fovy[cam]) / 2)
    u = int(env.width / 2 + f * v[0] / -v[2])
    w = int(env.height / 2 - f * v[1] / -v[2])
    return slice(max(w - 6, 0), w + 6), slice(max(u - 6, 0), u + 6)


@pytest.mark.parametrize("camera", ["overhead", "oblique"])
def test_rgb_frame_not_blank_and_led_visible(camera):
    env = RingRailEnv(render_mode="rgb_array", width=320, height=240, camera=camera)
    env.reset(seed=0)
    off = env.render()
    assert off.shape == (240, 320, 3) and off.dtype == np.uint8
    assert off.std() > 10  # plate, wire, arm: not a flat image
    env.set_led(True)
    on = env.render()
    rows, cols = led_pixels(env)
    diff = np.abs(on.astype(int) - off.astype(int))
    assert diff[rows, cols].max() > 60  # the LED region lights up
    outside = diff.copy()
    outside[rows, cols] = 0
    assert outside.max() < 40  # and only the LED changes (bar its glow)
    env.close()


def test_led_follows_contact_in_frames():
    env = RingRailEnv(render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0, options={"init_noise": 0.0})
    before = env.render()
    side = np.concatenate([env.rail.frames(env.rail.s_start)[:, 1], np.zeros(3)]).astype(np.float32)
    for _ in range(4):
        *_, info = env.step(side)
        if info["contact"]:
            break
    assert info["contact"]
    lit = env.render()
    rows, cols = led_pixels(env)

    def redness(img):  # red over green: the lit LED is red, the unlit one grey
        patch = img[rows, cols].astype(int)
        return int((patch[..., 0] - patch[..., 1]).max())

    assert redness(lit) > redness(before) + 60
    env.close()


def test_depth_array_and_quality():
    env = RingRailEnv(render_mode="depth_array", width=160, height=120, render_quality="high")
    assert env.model.vis.quality.shadowsize > 0
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (120, 160) and np.all(np.isfinite(depth))
    assert 0.2 < float(np.median(depth)) < 1.5  # metres to the plate from the overhead camera
    env.close()
    fast = RingRailEnv()
    assert fast.model.vis.quality.shadowsize == 0 and fast.model.vis.quality.offsamples == 0
    fast.close()


def test_human_mode_without_display_raises(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    with pytest.raises(ValueError, match="render_mode"):
        RingRailEnv(render_mode="human")


@pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="human rendering needs a display")
def test_human_render_opens_window():  # pragma: no cover - needs a display
    env = RingRailEnv(render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(6, dtype=np.float32))
    env.close()


@pytest.mark.slow
def test_render_command_writes_video(tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "clip.mp4"
    cmd = [
        sys.executable,
        "-m",
        "ringrail.cli",
        "render",
        "--out",
        str(out),
        "--seconds",
        "0.4",
        "--width",
        "160",
        "--height",
        "120",
        "--camera",
        "oblique",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    # 0.4 s for the whole rail is ~80 cm/s, far faster than the servos follow: the
    # summary reports the resulting contacts honestly, so only its format is checked.
    assert "contact steps" in res.stdout and "final progress" in res.stdout
    frames = iio.imread(out)
    assert frames.shape[1:] == (120, 160, 3) and frames.shape[0] == 11
    # A bad --out is checked in-process in tests/test_cli.py (no second subprocess).


@pytest.mark.slow
def test_clear_error_when_mujoco_was_imported_first_without_gl(tmp_path):
    """MuJoCo picks its GL backend at import: importing it before ringrail on a headless
    machine leaves no GL platform, which must surface as a clear, actionable error."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")
    }
    code = (
        "import mujoco, ringrail\n"
        "from ringrail.envs.ring_rail_v0 import RingRailEnv\n"
        "from ringrail.errors import RingRailError\n"
        "e = RingRailEnv(render_mode='rgb_array', width=64, height=48); e.reset(seed=0)\n"
        "try:\n    e.render()\n"
        "except RingRailError as exc:\n    print('ERR', exc)\n"
        "else:\n    print('OK')\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert res.returncode == 0, res.stderr
    out = res.stdout.strip()
    # Either the platform still found a GL backend (then rendering simply works) or the
    # error names the fix.
    assert out == "OK" or ("ERR" in out and "MUJOCO_GL=egl" in out)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"seconds": 1e9}, "seconds"),
        ({"seed": -1}, "seed"),
        ({"rail_seed": -1}, "rail_seed"),
        ({"width": 63}, "even"),
        ({"out": "clip.avi"}, ".mp4"),
    ],
)
def test_render_video_refuses_bad_arguments_before_rendering(tmp_path, kwargs, word):
    from ringrail.envs.render_video import render_centreline_video
    from ringrail.errors import InvalidParameterError

    args = {"out": str(tmp_path / "clip.mp4"), **kwargs}
    with pytest.raises(InvalidParameterError, match=word):
        render_centreline_video(**args)
    assert not list(tmp_path.iterdir())  # nothing half-written
