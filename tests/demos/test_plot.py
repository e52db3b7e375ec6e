"""The plot helper draws paths in plan and height profile and writes the file atomically."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ringrail.demos import Demonstration, DemoSet
from ringrail.demos.plot import plot_demos


class _TiltedCircleRail:
    """A circular wire of radius 50 mm in a tilted plane (a stand-in with Rail's API)."""

    def __init__(self):
        self.length = 0.05 * np.pi
        a = np.deg2rad(30)
        self.u = np.array([1.0, 0.0, 0.0])
        self.v = np.array([0.0, np.cos(a), np.sin(a)])

    def point(self, s):
        th = np.asarray(s) / 0.05
        return 0.05 * (np.cos(th)[..., None] * self.u + np.sin(th)[..., None] * self.v)


def test_plot_demos_writes_png(tmp_path):
    rail = _TiltedCircleRail()
    s = np.linspace(0, rail.length, 40)
    pose = np.concatenate([rail.point(s), np.tile([1.0, 0, 0, 0], (40, 1))], axis=1)
    contact = np.zeros(40, bool)
    contact[20:25] = True
    demo = Demonstration(
        t=0.05 * np.arange(1, 41),
        pose=pose,
        qpos=np.zeros((40, 6)),
        action=pose,
        contact=contact,
        clearance=np.where(contact, -1e-4, 1e-3),
        progress=np.linspace(0, 1, 40),
    )
    ds = DemoSet([demo, demo], meta={"operator": {"name": "novice"}})
    out = tmp_path / "demos.png"
    fig = plot_demos(ds, rail=rail, out=out)
    assert out.stat().st_size > 10_000
    assert os.listdir(tmp_path) == ["demos.png"]
    ax, axc, axz = fig.axes[:3]
    # Plan: world x-y of the tilted half circle (100 mm wide, 50 cos 30 deg = 43.3 mm deep).
    plan = ax.lines[-1].get_xydata()
    assert np.ptp(plan[:, 0]) == pytest.approx(100, rel=0.02)
    assert np.ptp(plan[:, 1]) == pytest.approx(43.3, rel=0.02)
    # Profile: the height (50 sin 30 deg sin th, 0..25 mm) against the arc length, which the
    # best-fit-plane projection of the old figure lost.
    prof = axz.lines[-1].get_xydata()
    np.testing.assert_allclose(prof[:, 1], pose[:, 2] * 1000, atol=1e-9)
    np.testing.assert_allclose(prof[:, 0], s * 1000, atol=0.5)
    assert "2 with contact" in fig._suptitle.get_text()
    with pytest.raises(ValueError, match="non-empty DemoSet"):
        plot_demos(DemoSet([]), rail=rail)
    with pytest.raises(ValueError, match="rail_spec"):
        plot_demos(ds)
