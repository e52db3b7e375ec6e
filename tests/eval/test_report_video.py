"""Result writers, video encoding, the LED overlay and the replay behind the videos."""

import csv
import json
import math

import imageio.v3 as iio
import numpy as np
import pytest

from ringrail.eval import report
from ringrail.eval.video import VideoWriter, annotate_frame, hstack_videos, inset, write_video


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
    with pytest.raises(ValueError, match="fps"):
        write_video(tmp_path / "e.mp4", frames, fps=0)
    with pytest.raises(ValueError, match="shape"):
        write_video(tmp_path / "e.mp4", [frames[0], np.zeros((20, 20, 3), np.uint8)], fps=10)
    assert not (tmp_path / "e.mp4").exists() and not list(
        tmp_path.glob(".*")
    )  # nothing half-written
    assert math.isclose(iio.immeta(tmp_path / "v.mp4")["fps"], 10.0)


def test_hstack_holds_the_shorter_video_and_does_not_rescale(tmp_path):
    dark = [np.full((40, 48, 3), 20, np.uint8)] * 9
    light = [np.full((40, 32, 3), 220, np.uint8)] * 4
    write_video(tmp_path / "a.mp4", dark, fps=10)
    write_video(tmp_path / "b.mp4", light, fps=10)
    hstack_videos([tmp_path / "a.mp4", tmp_path / "b.mp4"], tmp_path / "ab.mp4")
    both = iio.imread(tmp_path / "ab.mp4")
    assert both.shape == (9, 40, 80, 3)
    assert both[8, :, 48:].mean() > 200 and both[8, :, :48].mean() < 40  # last frame held
    with pytest.raises(ValueError, match="at least two"):
        hstack_videos([tmp_path / "a.mp4"], tmp_path / "x.mp4")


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


def test_replayed_frames_depend_only_on_the_recorded_rollout(session_env):
    # The videos are rendered after the run, in a fresh environment, from the stored joint
    # positions: the frames must not depend on the state the environment was left in.
    from types import SimpleNamespace

    from ringrail.eval.rollout import render_rollout

    env = session_env(render_mode="rgb_array", width=96, height=72, action_mode="pose")
    _, info = env.reset(seed=0, options={"init_noise": 0.0})
    n = 12
    traj = np.tile(info["tip_pose"], (n, 1))
    traj[:, 0] += np.linspace(0.0, 0.004, n)  # 4 mm along x
    rec = env.unwrapped.execute(traj)
    ro = SimpleNamespace(
        t=np.arange(n) * env.unwrapped.dt,
        contact=rec["contact"],
        pose=rec["pose"],
        qpos=rec["qpos"],
    )
    after_run = render_rollout(env, ro, frame_stride=4, label="x")
    env.reset(seed=7)  # another state: initial noise, the ring elsewhere
    fresh = render_rollout(env, ro, frame_stride=4, label="x")
    assert len(after_run) == len(fresh) == 4
    for a, b in zip(after_run, fresh):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(after_run[0], after_run[-1])  # the replay moves the arm
