"""Result writers, video encoding, the LED overlay and the replay behind the videos."""

import csv
import json
import math

import imageio.v3 as iio
import numpy as np
import pytest

from ringrail.eval import report
from ringrail.eval.video import (
    VideoWriter,
    annotate_frame,
    inset,
    write_rollout_videos,
    write_video,
)


def _results():
    return {
        "schema": report.SCHEMA,
        "config": {
            "learners": ["a"],
            "operator": "study",
            "n_demos": 5,
            "completion_threshold": 0.98,
            "rail_name": "default",
        },
        "seeds": [0, 1],
        "records": [
            {
                "scenario": "default",
                "seed": s,
                "learner": "a",
                "n_demos": 5,
                "n_failed_demos": 2,
                "metrics": {"success": 1.0, "rmse_demo": float("nan")},
            }
            for s in (0, 1)
        ],
        "summary": {
            "a": {
                "success_rate": {
                    "n": 2,
                    "successes": 2,
                    "rate": 1.0,
                    "ci_low": 0.34,
                    "ci_high": 1.0,
                },
                "metrics": {
                    "success": {"n": 2, "mean": 1.0, "std": 0.0, "ci_half": 0.0},
                    "rmse_demo": {
                        "n": 0,
                        "mean": float("nan"),
                        "std": float("nan"),
                        "ci_half": float("nan"),
                    },
                },
            }
        },
        "timing": {"jobs": 1, "wall_time": 3.0},
    }


def test_json_nan_becomes_null_and_round_trips(tmp_path):
    res = _results()
    report.write_json(tmp_path / "r.json", res)
    back = report.load_results(tmp_path / "r.json")
    assert back["records"][0]["metrics"]["rmse_demo"] is None
    assert report.deterministic_part(back).keys() == {k for k in res if k != "timing"}
    (tmp_path / "bad.json").write_text(json.dumps({"schema": "x"}))
    with pytest.raises(ValueError, match="schema"):
        report.load_results(tmp_path / "bad.json")
    assert not list(tmp_path.glob(".r.*"))  # no temporary left behind


def test_csv_rows_and_markdown(tmp_path):
    res = _results()
    report.write_csv(tmp_path / "r.csv", res["records"], ["success", "rmse_demo"])
    rows = list(csv.DictReader((tmp_path / "r.csv").read_text().splitlines()))
    assert len(rows) == 2 and rows[0]["success"] == "1.0" and rows[0]["rmse_demo"] == ""
    report.write_report(tmp_path / "report.md", res, figures=["fig_paths.png"])
    text = (tmp_path / "report.md").read_text()
    assert "2/2 = 1.00 [0.34, 1.00]" in text and "![fig_paths](fig_paths.png)" in text


def test_format_ci():
    assert report.format_ci({"mean": 0.002, "ci_half": 0.0005}, 1e3, "{:.2f}") == "2.00 ± 0.50"
    assert report.format_ci({"mean": float("nan")}) == "–"
    assert report.format_ci({"mean": 1.0, "ci_half": float("nan")}, 1, "{:.1f}") == "1.0"


def test_led_overlay_colours():
    on = annotate_frame(np.zeros((120, 160, 3), np.uint8), True, "gmm")
    off = annotate_frame(np.zeros((120, 160, 3), np.uint8), False, "gmm")
    r = 120 // 18
    cx, cy = 160 - r - r // 2, r + r // 2
    assert tuple(on[cy, cx]) == (255, 30, 30)
    assert tuple(off[cy, cx]) == (60, 60, 60)
    with pytest.raises(ValueError, match="frame"):
        annotate_frame(np.zeros((10, 10)), True)


def test_video_decodes_with_expected_count_and_size(tmp_path):
    frames = [annotate_frame(np.full((37, 50, 3), 10 * i, np.uint8), i % 2 == 0) for i in range(9)]
    write_video(tmp_path / "v.mp4", iter(frames), fps=10)  # any iterable, streamed
    video = iio.imread(tmp_path / "v.mp4")
    # odd heights are padded by one row, never rescaled
    assert video.shape == (9, 38, 50, 3)
    assert abs(float(video[4, :37].mean()) - 40.0) < 6.0  # the frame's own grey level
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "e.mp4", [], fps=10)
    for fps in (0, True, float("nan")):
        with pytest.raises(ValueError, match="fps must be a finite number"):
            write_video(tmp_path / "e.mp4", frames, fps=fps)
    with pytest.raises(ValueError, match="shape"):
        write_video(tmp_path / "e.mp4", [frames[0], np.zeros((20, 20, 3), np.uint8)], fps=10)
    assert not (tmp_path / "e.mp4").exists() and not list(
        tmp_path.glob(".*")
    )  # nothing half-written
    assert math.isclose(iio.immeta(tmp_path / "v.mp4")["fps"], 10.0)


def test_inset_border_shows_contact():
    frame = np.zeros((60, 80, 3), np.uint8)
    close = np.full((20, 30, 3), 7, np.uint8)
    touching, clear = inset(frame, close, True), inset(frame, close, False)
    assert tuple(touching[-1, -1]) == (255, 30, 30) and tuple(clear[-1, -1]) == (255, 255, 255)
    assert (touching[-22:-2, -32:-2] == 7).all() and (touching[:30, :40] == 0).all()
    with pytest.raises(ValueError, match="does not fit"):
        inset(close, frame)


def test_writer_error_inside_block_leaves_no_file(tmp_path):
    with pytest.raises(RuntimeError, match="boom"):
        with VideoWriter(tmp_path / "v.mp4", fps=5) as w:
            w.append(np.zeros((16, 16, 3), np.uint8))
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def _short_rollout(env, n=12):
    """A recorded rollout of ``n`` steps moving the tip 4 mm along x, as the videos see it."""
    from types import SimpleNamespace

    _, info = env.reset(seed=0, options={"init_noise": 0.0})
    traj = np.tile(info["tip_pose"], (n, 1))
    traj[:, 0] += np.linspace(0.0, 0.004, n)
    rec = env.unwrapped.execute(traj)
    return SimpleNamespace(
        t=np.arange(n) * env.unwrapped.dt,
        contact=rec["contact"],
        pose=rec["pose"],
        qpos=rec["qpos"],
    )


def test_replayed_frames_depend_only_on_the_recorded_rollout(session_env):
    # The videos are rendered after the run, in a fresh environment, from the stored joint
    # positions: the frames must not depend on the state the environment was left in.
    from ringrail.eval.rollout import render_rollout

    env = session_env(render_mode="rgb_array", width=96, height=72, action_mode="pose")
    ro = _short_rollout(env)
    after_run = render_rollout(env, ro, frame_stride=4, label="x")
    env.reset(seed=7)  # another state: initial noise, the ring elsewhere
    fresh = render_rollout(env, ro, frame_stride=4, label="x")
    assert len(after_run) == len(fresh) == 4
    for a, b in zip(after_run, fresh):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(after_run[0], after_run[-1])  # the replay moves the arm


def test_lockstep_videos_and_comparison_in_one_pass(session_env, tmp_path):
    # Rendered in step, each learner's frames are exactly its own replay's; the comparison
    # is those frames left to right, the shorter rollout holding its last frame.
    from types import SimpleNamespace

    from ringrail.eval.rollout import iter_lockstep_frames, render_rollout

    env = session_env(render_mode="rgb_array", width=96, height=72, action_mode="pose")
    long = _short_rollout(env)
    short = SimpleNamespace(**{k: v[:5] for k, v in vars(long).items()})  # steps 0 and 4
    short.qpos = short.qpos[::-1].copy()  # another motion: the arm goes back
    assert not long.contact.any()
    short.contact = np.ones(5, bool)  # b's LED and inset border are red, a's are not
    rollouts = {"a": long, "b": short}
    steps = list(iter_lockstep_frames(env, rollouts, frame_stride=4))
    assert [list(f) for f in steps] == [["a", "b"], ["a", "b"], ["a"], ["a"]]  # 0 4 8 11
    for name, ro in rollouts.items():
        alone = render_rollout(env, ro, frame_stride=4, label=name)
        with_other = [f[name] for f in steps if name in f]
        assert len(alone) == len(with_other)
        for x, y in zip(alone, with_other):
            np.testing.assert_array_equal(x, y)

    config = SimpleNamespace(frame_stride=4, video_fps=10.0)
    names = write_rollout_videos(env, rollouts, tmp_path, config)
    assert names == ["a.mp4", "b.mp4", "comparison.mp4"]
    a, b = iio.imread(tmp_path / "a.mp4"), iio.imread(tmp_path / "b.mp4")
    both = iio.imread(tmp_path / "comparison.mp4")
    assert a.shape == (4, 72, 96, 3) and b.shape == (2, 72, 96, 3)
    assert both.shape == (4, 72, 192, 3)
    err = lambda x, y: float(np.abs(x.astype(float) - y).mean())  # noqa: E731 (lossy codec)
    a_last, b_last = steps[3]["a"], steps[1]["b"]
    held, left = both[3, :, 96:], both[3, :, :96]
    assert 2 * err(held, b_last) < err(held, a_last)  # b's last frame held, red LED and all
    assert 2 * err(left, a_last) < err(left, b_last)

    with pytest.raises(ValueError, match="comparison"):
        write_rollout_videos(env, rollouts, tmp_path / "x", config, comparison="a.mp4")
    assert not (tmp_path / "x").exists()
