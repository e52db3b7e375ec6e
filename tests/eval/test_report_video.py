"""Result writers, video encoding and the LED overlay (no MuJoCo needed)."""

import csv
import json
import math

import imageio.v3 as iio
import numpy as np
import pytest

from ringrail.eval import report
from ringrail.eval.video import annotate_frame, side_by_side, write_video


def _results():
    return {
        "schema": report.SCHEMA,
        "config": {"learners": ["a"], "operator": "study", "n_demos": 5, "completion_threshold": 0.98,
                   "rail_name": "default"},
        "seeds": [0, 1],
        "records": [{"scenario": "default", "seed": s, "learner": "a", "n_demos": 5, "n_failed_demos": 2,
                     "metrics": {"success": 1.0, "rmse_demo": float("nan")}} for s in (0, 1)],
        "summary": {"a": {"success_rate": {"n": 2, "successes": 2, "rate": 1.0, "ci_low": 0.34, "ci_high": 1.0},
                          "metrics": {"success": {"n": 2, "mean": 1.0, "std": 0.0, "ci_half": 0.0},
                                      "rmse_demo": {"n": 0, "mean": float("nan"), "std": float("nan"),
                                                    "ci_half": float("nan")}}}},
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
    rows = list(csv.DictReader(open(tmp_path / "r.csv")))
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
    both = side_by_side([frames, frames[:4]])
    assert len(both) == 9 and both[0].shape == (37, 100, 3)
    # the shorter stream holds its last frame
    assert np.array_equal(both[8][:, 50:], frames[3])
    write_video(tmp_path / "v.mp4", both, fps=10)
    video = iio.imread(tmp_path / "v.mp4")
    # odd heights are padded by one row, never rescaled
    assert video.shape == (9, 38, 100, 3)
    with pytest.raises(ValueError, match="frames"):
        write_video(tmp_path / "e.mp4", [], fps=10)
    with pytest.raises(ValueError, match="fps"):
        write_video(tmp_path / "e.mp4", frames, fps=0)
    assert math.isclose(iio.immeta(tmp_path / "v.mp4")["fps"], 10.0)
