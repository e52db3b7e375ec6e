"""The plan and developed-profile views every path figure draws with."""

import numpy as np
import pytest

from ringrail.geometry import Rail, as_rail_spec
from ringrail.geometry.plot import RailViews


def test_rail_views_read_height_and_arc_length_of_a_spatial_rail():
    rail = Rail(as_rail_spec("spatial:hard:3"))
    s = np.linspace(rail.s_start, rail.s_end, 200)
    # Points 1 mm to the side of the wire (along the frame's lateral axis) keep the wire's s.
    side = rail.frames(s)[..., 1]
    pts = rail.point(s) + 1e-3 * side
    for views in (RailViews(rail), RailViews(rail.point(np.linspace(0, rail.length, 3000)))):
        prof = views.profile(pts)
        np.testing.assert_allclose(prof[:, 1], pts[:, 2], atol=1e-15)
        np.testing.assert_allclose(prof[:, 0], s, atol=3e-4)
        np.testing.assert_allclose(views.plan(pts), pts[:, :2])
        assert views.length == pytest.approx(rail.length, rel=1e-3)
    with pytest.raises(ValueError, match="rail"):
        RailViews(np.zeros((5, 2)))
