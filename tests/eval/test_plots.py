"""Figures: orientation conventions by hand, and every figure written as a PNG."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ringrail.eval import plots

# Ring frame whose axis (local z) points along world x, local x along world y.
_R0 = Rotation.from_matrix(np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]).astype(float))


def _q(rot):
    return rot.as_quat(scalar_first=True)[None]


def test_ring_axis_roll_pitch_yaw_conventions():
    assert np.degrees(plots.euler_angles(_q(_R0))) == pytest.approx(
        np.array([[0, 0, 0]], float), abs=1e-9
    )
    heading = Rotation.from_euler("z", 30, degrees=True) * _R0  # axis turned 30 deg about world Z
    assert np.degrees(plots.euler_angles(_q(heading))) == pytest.approx(
        np.array([[0, 0, 30]], float), abs=1e-9
    )
    spin = _R0 * Rotation.from_euler("z", 20, degrees=True)  # ring spun about its own axis
    assert np.degrees(plots.euler_angles(_q(spin))) == pytest.approx(
        np.array([[20, 0, 0]], float), abs=1e-9
    )
    nose_down = Rotation.from_euler("y", 10, degrees=True) * _R0  # axis tipped towards -z
    assert np.degrees(plots.euler_angles(_q(nose_down))) == pytest.approx(
        np.array([[0, 10, 0]], float), abs=1e-9
    )


def test_continuous_quaternions_removes_sign_flips():
    q = Rotation.from_euler("z", np.linspace(0, 3, 20)[:, None]).as_quat(scalar_first=True)
    flipped = q.copy()
    flipped[1::2] *= -1
    assert plots.continuous_quaternions(flipped, reference=q[0]) == pytest.approx(q)


def test_paths_figure_shows_the_height_of_a_spatial_rail(tmp_path, monkeypatch):
    s = np.linspace(0, 1, 120)
    rail = np.column_stack([0.1 * s, 0.02 * np.sin(6 * s), 0.03 + 0.01 * np.sin(9 * s)])
    pose = np.column_stack([rail + [0, 0, 0.001], np.tile(_q(_R0), (120, 1))])
    roll = {"t": s, "pose": pose, "contact": np.zeros(120, bool), "clearance": np.full(120, 1e-3)}
    figs = []
    real_save = plots._save
    monkeypatch.setattr(plots, "_save", lambda f, path: figs.append(f) or real_save(f, path))
    plots.plot_paths(tmp_path / "p.png", rail, [roll], {"gmm": roll}, 0.003)
    profile = next(a for a in figs[0].axes if a.get_title() == "height profile")
    # The rollout is drawn at its own height, 1 mm over the wire, along the whole wire.
    z = profile.lines[-1].get_xydata()
    np.testing.assert_allclose(z[:, 1], pose[:, 2], atol=1e-12)
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(rail, axis=0), axis=1))])
    # s is that of the nearest wire point: 1 mm over a wire climbing at up to 42 deg, it is
    # up to 0.7 mm along the wire from the point below.
    np.testing.assert_allclose(z[:, 0], arc, atol=1e-3)
    assert (tmp_path / "p.png").stat().st_size > 5000


@pytest.mark.slow
def test_every_figure_is_written(tmp_path):
    s = np.linspace(0, 1, 80)
    rail = np.column_stack([0.1 * s, 0.02 * np.sin(6 * s), np.full_like(s, 0.03)])
    q = np.tile(_q(_R0), (80, 1))

    def run(offset, contact_at):
        c = np.zeros(80, bool)
        c[contact_at] = True
        return {
            "t": s * 10,
            "pose": np.column_stack([rail + [0, offset, 0], q]),
            "contact": c,
            "clearance": np.full(80, 0.003 - abs(offset)),
        }

    demos = [run(0.001 * i, slice(10 * i, 10 * i + 3)) for i in range(3)]
    rollouts = {"gmm": run(0.002, slice(40, 42)), "proposed": run(0.0, slice(0, 0))}
    summary = {
        n: {"success_rate": {"rate": r, "ci_low": 0.1, "ci_high": 0.9, "n": 4}}
        for n, r in (("gmm", 0.25), ("proposed", 0.75))
    }
    names = plots.save_all(tmp_path, rail, demos, rollouts, summary, 0.003, prefix="fig_")
    assert len(names) == 5
    for name in names:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
