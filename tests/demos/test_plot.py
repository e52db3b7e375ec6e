"""The plot helper draws into the rail's plane and writes the file atomically."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ringrail.demos import Demonstration, DemoSet
from ringrail.demos.plot import plot_demos, rail_plane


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


def test_rail_plane_recovers_the_plane():
    rail = _TiltedCircleRail()
    origin, basis = rail_plane(rail.point(np.linspace(0, rail.length, 100)))
    normal = np.cross(basis[0], basis[1])
    np.testing.assert_allclose(abs(normal @ np.cross(rail.u, rail.v)), 1.0, atol=1e-9)
    assert normal[2] > 0
    with pytest.raises(ValueError, match="points must have shape"):
        rail_plane(np.zeros((5, 2)))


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
    ax, axc = fig.axes[:2]
    # The paths are drawn in plane coordinates: the circle's diameter (100 mm) is visible.
    line = ax.lines[-1].get_xydata()
    assert np.ptp(line[:, 0]) == pytest.approx(100, rel=0.05) or np.ptp(
        line[:, 1]
    ) == pytest.approx(100, rel=0.05)
    assert "2 with contact" in fig._suptitle.get_text()
    with pytest.raises(ValueError, match="non-empty DemoSet"):
        plot_demos(DemoSet([]), rail=rail)
    with pytest.raises(ValueError, match="rail_spec"):
        plot_demos(ds)
