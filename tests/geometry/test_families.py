"""Rail families: determinism per seed, graded difficulty, names, exact feasibility checks."""

import ast
import functools
import pathlib

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry import FAMILIES, LEVELS, Rail, RailSpec, as_rail_spec, families, paths
from ringrail.geometry.catalog import parse_rail_name
from ringrail.geometry.rotations import quat_to_mat, rotvec_to_quat

Z = 0.03
GEOMETRY = pathlib.Path(families.__file__).parent


@pytest.mark.parametrize("family", FAMILIES)
def test_family_sampling_is_deterministic_per_seed(family):
    a = families.sample(family, "hard", 11)
    assert a == families.sample(family, "hard", 11)
    assert a != families.sample(family, "hard", 12)
    assert a != families.sample(family, "easy", 11)
    assert a.name == f"{family}:hard:11"
    rail = Rail(a)  # feasible by construction
    assert rail.summary["min_bend_radius"] >= a.ring_core_radius


@functools.cache
def _summary(family, level, seed):
    # Each rail once: the grading test reads several keys of the same rails.
    return Rail(families.sample(family, level, seed)).summary


def _mean(family, level, key, seeds=range(3)):
    return np.mean([_summary(family, level, s)[key] for s in seeds])


@pytest.mark.slow
def test_difficulty_grades_what_each_family_says():
    # Bends tighten (planar, tight), the Omega's neck narrows, the spatial wire climbs.
    assert _mean("planar", "hard", "min_bend_radius") < 0.6 * _mean(
        "planar", "easy", "min_bend_radius"
    )
    assert _mean("tight", "hard", "min_bend_radius") < 0.7 * _mean(
        "tight", "easy", "min_bend_radius"
    )
    assert (
        _mean("omega", "hard", "min_threaded_clearance")
        < _mean("omega", "easy", "min_threaded_clearance") - 1e-3
    )
    assert _mean("spatial", "hard", "max_slope") > 0.4 > 0.2 > _mean("spatial", "easy", "max_slope")
    assert _mean("spatial", "hard", "total_twist_deg") > 2 * _mean(
        "planar", "hard", "total_twist_deg"
    )
    # What makes a rail hard for the scripted operator: Omega loops (1 / 2 / 3, each
    # ~0.1 m of wire) and the number of tight bends (3 / 4 / 9).
    lengths = [_mean("omega", level, "length") for level in ("easy", "medium", "hard")]
    assert lengths[0] + 0.1 < lengths[1] < lengths[2] - 0.03
    assert _mean("tight", "hard", "length") > 1.4 * _mean("tight", "medium", "length")


def test_names_and_their_errors():
    assert families.sample("tight", 0.25, 3).name == "tight:0.25:3"
    assert parse_rail_name("spatial:hard:7") == ("spatial", "hard", 7)
    assert parse_rail_name("omega:0.3:12") == ("omega", 0.3, 12)
    assert as_rail_spec("default") == RailSpec.default()
    with pytest.raises(InvalidParameterError, match="unknown family 'wiggly'"):
        as_rail_spec("wiggly:hard:1")
    with pytest.raises(InvalidParameterError, match="difficulty"):
        as_rail_spec("planar:1.5:1")
    with pytest.raises(InvalidParameterError, match="difficulty"):
        as_rail_spec("planar:brutal:1")
    with pytest.raises(InvalidParameterError, match="--rail must be .*family:difficulty:seed"):
        as_rail_spec("planar:hard", "--rail")
    with pytest.raises(InvalidParameterError, match="family must be one of"):
        families.sample("zigzag", "hard", 0)
    with pytest.raises(InvalidParameterError, match="max_tries"):
        families.sample("planar", "hard", 0, max_tries=0)
    with pytest.raises(InvalidParameterError, match="usable must be None or a callable, got 3"):
        families.sample("planar", "hard", 0, usable=3)


def test_json_path_form(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(
        '{"control_points": [[0, 0, 0.03], [0.03, 0, 0.03], [0.06, 0, 0.03], [0.09, 0, 0.03]]}'
    )
    assert as_rail_spec(str(path)).control_points[1] == (0.03, 0.0, 0.03)
    with pytest.raises(InvalidParameterError, match="no such file"):
        as_rail_spec(str(tmp_path / "missing.json"), "--rail")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(InvalidParameterError, match="not valid JSON"):
        as_rail_spec(str(tmp_path / "bad.json"))


def test_sampler_redraws_what_usable_refuses_deterministically():
    refused = []

    def every_other(spec):
        refused.append(spec)
        return "refused for the test" if len(refused) % 2 == 1 else None

    spec = families.sample("planar", "medium", 5, usable=every_other)
    assert spec == refused[1] != refused[0]
    refused.clear()
    assert families.sample("planar", "medium", 5, usable=every_other) == spec
    with pytest.raises(SceneError, match="last problem: never"):
        families.sample("planar", "medium", 5, usable=lambda s: "never", max_tries=3)


def _hairpin(gap, leg=0.06, tip_points=5):
    """A wire out along y = 0 that turns back and returns `gap` from itself."""
    a = np.linspace(-np.pi / 2, np.pi / 2, tip_points)
    r = gap / 2
    tip = np.column_stack([leg + r * np.cos(a), r + r * np.sin(a), np.full_like(a, Z)])
    out = np.column_stack([np.linspace(0.0, leg - 0.004, 6), np.zeros(6), np.full(6, Z)])
    back = out[::-1] + [0.0, gap, 0.0]
    return RailSpec(control_points=tuple(map(tuple, np.vstack([out, tip, back]))), name="hairpin")


@pytest.mark.parametrize("gap", [0.001, 0.0015, 0.002])
def test_hairpin_doubling_back_within_two_mm_is_refused(gap):
    with pytest.raises(SceneError, match="tighter than the wire|comes back within"):
        Rail(_hairpin(gap))


def test_min_bend_radius_is_found_between_samples():
    # A 45 deg kink of the control polygon across 0.7 mm: the spline turns sharply there.
    pts = [
        (0.0, 0.0, Z),
        (0.02, 0.0, Z),
        (0.04, 0.0, Z),
        (0.0405, 0.0005, Z),
        (0.06, 0.02, Z),
        (0.08, 0.04, Z),
    ]
    rail = Rail(RailSpec(control_points=pts))
    r, s = rail.min_bend_radius()
    # Brute force in two stages: a 0.5 um grid over the whole rail, then a 10^4 x finer one
    # around its sharpest sample (one 2,000,001-sample pass took ~2 s).
    grid = np.linspace(0.0, rail.length, 200_001)
    k, h = int(np.argmax(rail.curvature(grid))), grid[1]
    fine = np.linspace(max(0.0, grid[k] - 5 * h), min(rail.length, grid[k] + 5 * h), 100_001)
    brute = 1.0 / rail.curvature(fine).max()
    assert brute * (1 - 1e-3) <= r <= brute * (1 + 1e-9)
    assert rail.curvature(s) == pytest.approx(1.0 / r, rel=1e-6)
    # A hairpin 0.4 mm wide: its bend (~0.3 mm) is tighter than the wire itself (1 mm).
    hair = [
        (0.0, 0.0, Z),
        (0.02, 0.0, Z),
        (0.04, 0.0, Z),
        (0.04005, 0.0002, Z),
        (0.04, 0.0004, Z),
        (0.02, 0.0004, Z),
        (0.0, 0.0004, Z),
    ]
    with pytest.raises(
        SceneError, match=r"a bend of radius 0\.\d+ mm .* tighter than the wire's own radius"
    ):
        Rail(RailSpec(control_points=hair))


def test_wire_crossing_over_itself_is_refused():
    # A gentle loop (radius 25 mm) whose end passes 3 mm above its start: no tight bend,
    # yet the wire comes back within 3 mm of itself.
    t = np.linspace(0.0, 1.0, 40)
    ang = 2.2 * np.pi * t
    pts = np.column_stack(
        [0.025 * np.sin(ang) + 0.05 * t, 0.025 * (1 - np.cos(ang)), Z + 0.003 * t]
    )
    rail_spec = RailSpec(control_points=tuple(map(tuple, pts)))
    with pytest.raises(SceneError, match="comes back within"):
        Rail(rail_spec)


def test_narrowest_gap_of_a_flat_omega_matches_its_construction():
    pieces = [paths.straight(0.03), *paths.omega_loop(0.008, 0.014, 57), paths.straight(0.03)]
    pts = paths.lift(paths.turtle_path(pieces), Z)
    rail = Rail(RailSpec(control_points=tuple(map(tuple, pts))))
    gap, s_a, s_b = rail.self_distance()
    assert gap == pytest.approx(paths.omega_neck_gap(0.008, 0.014, 57), abs=2e-5)
    assert rail.summary["narrowest_gap"] == gap
    # The centred ring at the neck keeps gap - core radius - tube - wire to the other leg.
    spec = rail.spec
    expect = gap - spec.ring_core_radius - spec.ring_tube_radius - spec.wire_radius
    assert rail.summary["min_threaded_clearance"] == pytest.approx(expect, abs=2e-5)


def test_spatial_clearance_matches_brute_force():
    rail = Rail(families.sample("spatial", "hard", 2))
    rng = np.random.default_rng(0)
    s = rng.uniform(rail.s_start, rail.s_end, 40)
    poses = rail.threaded_pose(s)
    poses[:, :3] += rng.normal(0.0, 0.0012, (40, 3))
    tilt = rotvec_to_quat(rng.normal(0.0, 0.15, (40, 3)))
    from ringrail.geometry.rotations import quat_mul

    poses[:, 3:] = quat_mul(tilt, poses[:, 3:])
    fast = rail.clearance(poses)
    # Brute force: the ring's core circle at 0.5 deg and the wire every 20 um, posts included.
    sw = np.linspace(0.0, rail.length, int(rail.length / 2e-5))
    wire = [rail.point(sw)]
    for top in rail.post_points:
        z = np.linspace(top[2], 0.0, 2000)
        wire.append(np.column_stack([np.full_like(z, top[0]), np.full_like(z, top[1]), z]))
    tree = cKDTree(np.concatenate(wire))
    ang = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    circle = rail.ring_core_radius * np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    rot = quat_to_mat(poses[:, 3:])
    brute = np.array([tree.query(poses[k, :3] + circle @ rot[k].T)[0].min() for k in range(40)])
    brute -= rail.ring_tube_radius + rail.wire_radius
    # The fast query samples the wire every 0.2 mm: its minimum can only be a little too
    # large, by up to spacing^2 / (8 d) with d >= 2 mm the wire-to-core-circle distance.
    np.testing.assert_allclose(fast, brute, atol=5e-6)
    assert np.all(fast >= brute - 1e-7)
    assert np.ptp(poses[:, 2]) > 0.005  # the poses really are spread in height


def test_spatial_frames_follow_the_wire():
    rail = Rail(families.sample("spatial", "hard", 4))
    s = np.linspace(rail.s_start, rail.s_end, 200)
    f = rail.frames(s)
    np.testing.assert_allclose(f[:, :, 2], rail.tangent(s), atol=1e-12)  # ring axis = tangent
    np.testing.assert_allclose(
        np.einsum("nij,nik->njk", f, f), np.broadcast_to(np.eye(3), (200, 3, 3)), atol=1e-12
    )
    assert np.all(f[:, 2, 0] > 0.7)  # jaws side (x) stays upward while the axis tilts
    assert np.max(np.abs(f[:, 2, 2])) > 0.4  # the ring does tilt: the wire climbs steeply
    assert rail.summary["total_twist_deg"] > 60.0


def test_layers_point_one_way():
    def module_imports(path):
        tree = ast.parse(path.read_text())
        names = set()
        for node in tree.body:  # module level only
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
        return names

    assert not any("ringrail.geometry.rail" in n for n in module_imports(GEOMETRY / "spec.py"))
    for path in GEOMETRY.glob("*.py"):
        imports = module_imports(path)
        assert not any(n.startswith(("ringrail.envs", "mujoco")) for n in imports), path.name
    # Nobody outside rail.py reads the Rail's private samples.
    root = GEOMETRY.parent
    for path in root.rglob("*.py"):
        if path.name == "rail.py":
            continue
        text = path.read_text()
        for private in ("rail._x", "rail._s", "._dense_tangent"):
            assert private not in text, f"{path} reads {private}"


def test_levels_are_documented_numbers():
    assert LEVELS == {"easy": 0.0, "medium": 0.5, "hard": 1.0}
