"""Rail geometry against analytic answers."""

import json

import numpy as np
import pytest

from ringrail.errors import SceneError
from ringrail.geometry import Rail, RailSpec
from ringrail.geometry.rotations import quat_mul, quat_to_mat, rotvec_to_quat

Z = 0.03


def straight_spec(length=0.12, **kw):
    x = np.linspace(-length / 2, length / 2, 7)
    pts = np.column_stack([x, np.zeros_like(x), np.full_like(x, Z)])
    kw.setdefault("name", "straight")
    return RailSpec(control_points=tuple(map(tuple, pts)), **kw)


def arc_spec(radius=0.05, degrees=180.0, n=73):
    a = np.deg2rad(np.linspace(0.0, degrees, n))
    pts = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, Z)])
    return RailSpec(control_points=tuple(map(tuple, pts)), name="arc")


@pytest.fixture(scope="module")
def straight():
    return Rail(straight_spec())


@pytest.fixture(scope="module")
def default_rail():
    return Rail(RailSpec.default())


def test_straight_length_point_tangent(straight):
    assert straight.length == pytest.approx(0.12, abs=1e-9)
    s = np.array([0.0, 0.03, 0.12])
    np.testing.assert_allclose(
        straight.point(s), [[-0.06, 0, Z], [-0.03, 0, Z], [0.06, 0, Z]], atol=1e-9
    )
    np.testing.assert_allclose(straight.tangent(0.05), [1.0, 0.0, 0.0], atol=1e-9)
    assert straight.point(0.03).shape == (3,)


def test_arc_length_of_semicircle():
    rail = Rail(arc_spec(radius=0.05))
    assert rail.length == pytest.approx(np.pi * 0.05, rel=1e-5)
    # Curvature of a circle is 1/R away from the natural-spline ends.
    assert rail.curvature(rail.length / 2) == pytest.approx(20.0, rel=1e-3)
    # Points lie on the circle.
    p = rail.point(np.linspace(0, rail.length, 50))
    # Natural end conditions bend the spline by ~1 um near its ends.
    np.testing.assert_allclose(np.linalg.norm(p[:, :2], axis=1), 0.05, atol=2e-6)


def test_closest_point_known_offsets(straight):
    s_true = np.array([0.01, 0.05, 0.09])
    base = straight.point(s_true)
    offsets = np.array([[0, 0.002, 0], [0, 0, -0.003], [0, -0.0015, 0.0015]])
    s, d = straight.closest(base + offsets)
    np.testing.assert_allclose(s, s_true, atol=1e-9)
    np.testing.assert_allclose(d, np.linalg.norm(offsets, axis=1), atol=1e-9)
    s1, d1 = straight.closest(base[1] + offsets[1])
    assert isinstance(s1, float) and s1 == pytest.approx(0.05, abs=1e-9)


def test_closest_on_arc_is_radial():
    rail = Rail(arc_spec(radius=0.05))
    ang = np.deg2rad(60.0)
    p = np.array([0.053 * np.cos(ang), 0.053 * np.sin(ang), Z])
    s, d = rail.closest(p[None])
    assert s[0] == pytest.approx(0.05 * ang, abs=2e-6)
    assert d[0] == pytest.approx(0.003, abs=1e-6)


def test_clearance_of_centred_ring_is_inner_minus_wire(straight):
    spec = straight.spec
    pose = straight.threaded_pose(0.06)
    assert straight.clearance(pose) == pytest.approx(
        spec.ring_inner_radius - spec.wire_radius, abs=1e-9
    )
    # Shift the ring by d inside its own plane: the wire nears its inner rim by d.
    shifted = pose.copy()
    shifted[1] += 0.0012
    assert straight.clearance(shifted) == pytest.approx(
        spec.ring_inner_radius - spec.wire_radius - 0.0012, abs=1e-9
    )
    shifted[1] += 0.005  # wire now cuts through the tube: negative clearance
    assert straight.clearance(shifted) < 0


def test_fast_paths_match_vectorised(default_rail):
    rng = np.random.default_rng(3)
    s = rng.uniform(0, default_rail.length, 300)
    poses = default_rail.threaded_pose(s)
    poses[:, :3] += rng.normal(0, 0.0015, (300, 3))
    # Tilted rings too (~0.4 rad): the fast paths take the ring axis, not the tangent.
    poses[:, 3:] = quat_mul(rotvec_to_quat(rng.normal(0, 0.4, (300, 3))), poses[:, 3:])
    exact = default_rail.clearance(poses)
    s_all, d_all = default_rail.closest(poses[:, :3])
    for k, p in enumerate(poses):
        s1, d1, idx = default_rail.closest_one(p[:3])
        axis = quat_to_mat(p[3:])[:, 2]
        assert default_rail.clearance_one(p[:3], axis, idx) == pytest.approx(exact[k], abs=1e-9)
        assert d1 == pytest.approx(d_all[k], abs=1e-6)
        # The merged per-step query, with a hint from a nearby point, gives the same.
        hint = min(max(idx + int(rng.integers(-10, 11)), 0), len(default_rail._s) - 1)
        s2, d2, idx2, c2 = default_rail.measure_one(p[:3], axis, hint)
        assert c2 == pytest.approx(exact[k], abs=1e-9)
        assert s2 == pytest.approx(s1, abs=1e-6) and d2 == pytest.approx(d1, abs=1e-6)


def test_threaded_pose_frame(default_rail):
    s = np.linspace(0.0, default_rail.length, 40)
    poses = default_rail.threaded_pose(s)
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)
    rot = quat_to_mat(poses[:, 3:])
    np.testing.assert_allclose(rot[:, :, 2], default_rail.tangent(s), atol=1e-9)
    assert np.all(rot[:, 2, 0] > 0.8)  # ring x points up (towards the jaws)
    np.testing.assert_allclose(poses[:, :3], default_rail.point(s), atol=1e-12)


def test_progress_over_task_segment(straight):
    pts = straight.point(np.array([0.0, straight.s_start, 0.06, straight.s_end, straight.length]))
    np.testing.assert_allclose(straight.progress(pts), [0, 0, 0.5, 1, 1], atol=1e-9)


def test_default_rail_has_tight_bend_and_narrow_passage(default_rail):
    spec = default_rail.spec
    summary = default_rail.summary
    # Tight bend: radius of curvature within 2.5 ring core radii.
    assert summary["min_bend_radius"] < 2.5 * spec.ring_core_radius
    passages = default_rail.narrow_passages()
    assert len(passages) >= 1
    s_mid = 0.5 * (passages[0][0] + passages[0][1])
    c = default_rail.threaded_clearance(s_mid)
    assert 0.0 < c < spec.nominal_clearance - 0.5e-3
    assert 0.25 < default_rail.length < 0.45
    # Mostly planar.
    assert summary["max_slope"] < 0.2


def test_spec_round_trip_json():
    spec = RailSpec.default()
    d = json.loads(json.dumps(spec.to_dict()))
    again = RailSpec.from_dict(d)
    assert again == spec
    assert Rail(again).length == pytest.approx(Rail(spec).length, abs=1e-15)


def test_default_spec_is_built_once_and_overrides_still_apply():
    # Every env made with rail=None asks for it: one shared frozen value.
    assert RailSpec.default() is RailSpec.default()
    wider = RailSpec.default(ring_inner_radius=0.0045)
    assert wider.ring_inner_radius == 0.0045 and wider.name == "default"
    assert wider.control_points == RailSpec.default().control_points
    assert RailSpec.default().ring_inner_radius != 0.0045


def test_random_is_seeded_and_valid():
    a, b, c = RailSpec.random(5), RailSpec.random(5), RailSpec.random(6)
    assert a == b
    assert a != c
    assert a.name == "planar:medium:5"
    for spec in (a, c, RailSpec.random(np.random.default_rng(7))):
        rail = Rail(spec)
        assert 0.12 < rail.length < 0.45
        s = np.arange(rail.s_start, rail.s_end, 1e-4)
        assert rail.threaded_clearance(s).min() > 0.0  # a centred ring never touches
        assert rail.summary["min_bend_radius"] >= spec.ring_core_radius


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"ring_inner_radius": 0.0009}, "ring_inner_radius"),
        ({"ring_inner_radius": 0.001, "wire_radius": 0.001}, "ring_inner_radius"),
        ({"wire_radius": -0.001}, "wire_radius"),
        ({"ring_tube_radius": float("nan")}, "ring_tube_radius"),
        ({"lead_length": 0.0}, "lead_length"),
        ({"name": ""}, "name"),
    ],
)
def test_bad_fields_raise_value_error(kwargs, word):
    with pytest.raises(ValueError, match=word):
        straight_spec(**kwargs)


def test_bad_control_points():
    with pytest.raises(ValueError, match=r"control_points must be finite.*index \(2, 0\)"):
        RailSpec(control_points=((0, 0, Z), (0.01, 0, Z), (np.nan, 0, Z), (0.03, 0, Z)))
    with pytest.raises(ValueError, match="control_points"):
        RailSpec(control_points=((0, 0, Z), (0.01, 0, Z)))
    with pytest.raises(ValueError, match="control_points"):
        RailSpec(control_points="abc")
    with pytest.raises(ValueError, match="unknown"):
        RailSpec.from_dict({**RailSpec.default().to_dict(), "colour": "red"})


def test_impossible_rails_raise_scene_error():
    # A hairpin tighter than the ring: the two legs 4 mm apart. The spec is a valid value;
    # building it into a Rail refuses it.
    a = np.deg2rad(np.linspace(-90, 90, 19))
    hair = np.column_stack([0.002 * np.cos(a), 0.002 * np.sin(a), np.full_like(a, Z)])
    legs_in = np.column_stack([np.linspace(-0.06, -0.005, 6), np.full(6, -0.002), np.full(6, Z)])
    legs_out = legs_in[::-1] * [1, -1, 1]
    pts = np.vstack([legs_in, hair[1:-1], legs_out])
    spec = RailSpec(control_points=tuple(map(tuple, pts)))
    with pytest.raises(SceneError, match="comes back within"):
        Rail(spec)
    # Too steep.
    x = np.linspace(0, 0.1, 6)
    steep = np.column_stack([x, np.zeros(6), 0.02 + 1.5 * x])
    with pytest.raises(SceneError, match="slope"):
        Rail(RailSpec(control_points=tuple(map(tuple, steep))))
    # Too low over the base plate: a field check, raised by the spec itself.
    with pytest.raises(SceneError, match="base plate"):
        RailSpec(
            control_points=tuple(map(tuple, np.column_stack([x, np.zeros(6), np.full(6, 0.004)])))
        )
    assert issubclass(SceneError, ValueError)
