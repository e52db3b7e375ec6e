"""``report.html`` in a real browser: headless Chromium shows the tables and a video frame.

Needs Debian's ``chromium`` (``.ci/run`` installs it). Outside CI the test is skipped when
no Chromium is installed; under CI (``CI`` set) a missing browser is a failure.
"""

import os
import re
import shutil
import subprocess

import imageio.v3 as iio
import numpy as np
import pytest

from ringrail.eval.evaluate import EvalConfig, run_evaluation
from ringrail.eval.html import markdown_to_html

from ._rails import SHORT


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("CI must install Chromium (apt-get install chromium) for the report.html test")
    pytest.skip("no Chromium installed (apt-get install chromium); CI runs this test")


def test_markdown_tables_images_and_videos_become_self_contained_html(tmp_path):
    (tmp_path / "f.png").write_bytes(b"\x89PNG fake")
    md = (
        "# T\n\ntext with `code` & <b>\n\n| a | b |\n|---|---:|\n| 1 | 2 |\n\n"
        "![fig](f.png)\n\n- [v](v.mp4)\n"
    )
    page = markdown_to_html(md, tmp_path)
    assert "<h1>T</h1>" in page and "<code>code</code> &amp; &lt;b&gt;" in page
    assert "<th>a</th>" in page and "<td>2</td>" in page
    assert 'src="data:image/png;base64,' in page
    assert '<a href="v.mp4">v</a>' in page  # a missing file stays a link


@pytest.mark.slow
def test_chromium_shows_the_table_and_a_video_frame(tmp_path):
    browser = _chromium()
    config = EvalConfig(
        rail=SHORT.to_dict(),
        learners=("gmm",),
        n_demos=2,
        video_width=240,
        video_height=180,
        frame_stride=4,
    )
    out = tmp_path / "run"
    run_evaluation(config, [0], out, jobs=1, video=True, figures=False, progress=False)
    page = (out / "report.html").read_text()
    assert "<table>" in page and "<video" in page
    assert not re.findall(r'src="(?!data:)', page)  # every image and video is embedded
    shot = tmp_path / "shot.png"
    done = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1000,2600",
            "--virtual-time-budget=8000",
            f"--screenshot={shot}",
            (out / "report.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    img = iio.imread(shot)[..., :3].astype(int)
    # The table: its header cells have the #eee background.
    assert (np.abs(img - 238).max(axis=2) <= 1).sum() > 2000
    # A video frame: the scene's most common colour (board or backdrop) fills part of the page.
    frame = iio.imread(out / "videos" / "gmm.mp4", index=0)[..., :3].astype(int)
    colours, counts = np.unique((frame // 16).reshape(-1, 3), axis=0, return_counts=True)
    scene = colours[np.argmax(counts)] * 16 + 8
    assert (np.abs(img - scene).max(axis=2) <= 10).sum() > 0.1 * frame.shape[0] * frame.shape[1]
