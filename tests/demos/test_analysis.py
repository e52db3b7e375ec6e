"""Hard-place map of the default rail and contact localisation on synthetic demos."""

from __future__ import annotations

import numpy as np
import pytest

from ringrail.demos import Demonstration, DemoSet
from ringrail.demos.analysis import contact_localisation, hard_mask
from ringrail.geometry import Rail, RailSpec


@pytest.fixture(scope="module")
def rail():
    return Rail(RailSpec.default())


def test_hard_mask_marks_tight_bends_and_narrow_passages(rail):
    s, hard = hard_mask(rail)
    kappa = rail.curvature(s)
    assert hard[np.argmax(kappa)]  # the tightest bend
    assert hard[np.argmin(rail.clearance(rail.threaded_pose(s)))]  # the narrowest place
    assert not hard[0] and not hard[-1]  # straight lead-in and lead-out
    assert 0.2 < hard.mean() < 0.6
    with pytest.raises(ValueError, match="curvature must be"):
        hard_mask(rail, curvature=-1.0)


def test_localisation_counts(rail):
    s, hard = hard_mask(rail)
    pick = np.concatenate([np.flatnonzero(hard)[:20], np.flatnonzero(~hard)[:20]])
    pose = rail.threaded_pose(s[pick])
    contact = np.zeros(40, bool)
    contact[2:6] = True  # one segment in a hard place
    contact[30] = True  # one in an easy place
    d = Demonstration(
        t=0.04 * np.arange(1, 41),
        pose=pose,
        qpos=np.zeros((40, 6)),
        action=pose,
        contact=contact,
        clearance=np.ones(40) * 1e-3,
        progress=np.linspace(0, 1, 40),
    )
    loc = contact_localisation(DemoSet([d]), rail)
    assert loc["hard_steps"] == 20 and loc["easy_steps"] == 20
    assert loc["contact_rate_hard"] == pytest.approx(4 / 20)
    assert loc["contact_rate_easy"] == pytest.approx(1 / 20)
    assert loc["ratio"] == pytest.approx(4.0)
    assert loc["n_onsets"] == 2 and loc["onset_share_in_hard"] == pytest.approx(0.5)
    assert loc["share_in_hard"] == pytest.approx(0.8)
