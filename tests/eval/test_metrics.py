"""Metrics on hand-made rollouts against hand-computed values."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ringrail.eval import metrics as M


def _poses(pos, quat=None):
    pos = np.asarray(pos, float)
    if quat is None:
        quat = np.tile([1.0, 0, 0, 0], (len(pos), 1))
    return np.column_stack([pos, quat])


def test_contact_events_counts_rising_edges():
    assert M.contact_events([0, 1, 1, 0, 1, 0, 0, 1]) == 3
    assert M.contact_events([1, 1, 0, 1]) == 2  # starting in contact is an event
    assert M.contact_events([0, 0, 0]) == 0
    assert M.contact_events([]) == 0


def test_path_length_of_a_right_angle():
    assert M.path_length([[0, 0, 0], [3, 0, 0], [3, 4, 0]]) == pytest.approx(7.0)


def test_linear_jerk_exact_for_cubic():
    dt = 0.1
    t = np.arange(20) * dt
    a = 2.5
    pos = np.column_stack([a * t**3, np.zeros_like(t), np.zeros_like(t)])
    # x = a t^3 has constant jerk 6a; the third difference is exact for cubics.
    assert M.linear_jerk(pos, dt) == pytest.approx(6 * a, rel=1e-9)
    # a straight constant-speed line has zero jerk
    assert M.linear_jerk(np.column_stack([t, 2 * t, -t]), dt) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(M.linear_jerk(pos[:3], dt))


def test_angular_jerk_exact_for_cubic_angle_about_z():
    dt = 0.05
    t = np.arange(30) * dt
    a = 0.8
    theta = a * t**3
    q = Rotation.from_euler("z", theta[:, None]).as_quat(scalar_first=True)
    q[::2] *= -1  # sign flips of the quaternion must not matter
    w = M.angular_velocity(q, dt)
    assert w[:, :2] == pytest.approx(0.0, abs=1e-9)
    assert w[:, 2] == pytest.approx(np.diff(theta) / dt)
    assert M.angular_jerk(q, dt) == pytest.approx(6 * a, rel=1e-6)


def test_rmse_to_nearest_takes_the_closest_reference_after_resampling():
    t = np.linspace(0, 1, 11)
    path = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    ref_far = np.column_stack([np.linspace(0, 1, 6), np.full(6, 0.3), np.zeros(6)])
    ref_near = np.column_stack([np.linspace(0, 1, 21), np.full(21, 0.1), np.full(21, 0.0)])
    assert M.rmse_to_nearest(path, [ref_far, ref_near]) == pytest.approx(0.1)
    assert math.isnan(M.rmse_to_nearest(path, []))


def test_path_rmse_ignores_timing():
    t = np.linspace(0, 1, 11)
    path = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    # the same line at 0.1 m offset but traversed at another pace (quadratic in time)
    ref = np.column_stack([np.linspace(0, 1, 101) ** 2, np.full(101, 0.1), np.zeros(101)])
    assert M.path_rmse_to_nearest(path, [ref]) == pytest.approx(0.1, abs=1e-3)
    assert M.rmse_to_nearest(path, [ref]) > 0.15  # the time-indexed error sees the pace
    # closest point of a 2-point reference: distances 1 and 0 -> RMS sqrt(1/2)
    two = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    assert M.path_rmse_to_nearest(
        two, [np.array([[0.0, 0, 0]]), np.array([[5.0, 0, 0]])]
    ) == pytest.approx(np.sqrt(0.5))
    assert math.isnan(M.path_rmse_to_nearest(path, []))


def test_rollout_metrics_hand_computed():
    dt = 0.5
    pos = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0]]
    contact = np.array([0, 1, 1, 0, 1], bool)
    clearance = np.array([0.004, -0.001, 0.0, 0.002, -0.0005])
    progress = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    dist = np.array([0.0, 0.003, 0.004, 0.0, 0.0])
    track = np.array([0.0, 0.001, 0.002, 0.003, 0.004])
    m = M.rollout_metrics(
        _poses(pos),
        contact,
        clearance,
        progress,
        dt,
        centreline_distance=dist,
        tracking_error=track,
        commanded_pose=_poses(pos),
    )
    assert m["success"] == 0.0  # reached the end but touched
    assert m["contact_steps"] == 3
    assert m["contact_fraction"] == pytest.approx(0.6)
    assert m["contact_events"] == 2
    assert m["min_clearance"] == pytest.approx(-0.001)
    assert m["mean_clearance"] == pytest.approx(0.0009)
    assert m["completion"] == 1.0
    assert m["rmse_centreline"] == pytest.approx(math.sqrt((9e-6 + 16e-6) / 5))
    assert math.isnan(m["rmse_demo"]) and math.isnan(m["rmse_demo_path"])
    assert m["path_length"] == pytest.approx(4.0)
    assert m["jerk"] == pytest.approx(0.0, abs=1e-9)
    assert m["angular_jerk"] == pytest.approx(0.0, abs=1e-9)
    assert m["cmd_jerk"] == pytest.approx(0.0, abs=1e-9)
    assert m["tracking_error_mean"] == pytest.approx(0.002)
    assert m["tracking_error_max"] == pytest.approx(0.004)
    assert m["duration"] == pytest.approx(2.5)
    assert set(M.METRIC_NAMES) <= set(m)


def test_success_needs_the_end_and_no_contact():
    pose = _poses(np.zeros((4, 3)))
    clear = np.full(4, 0.001)
    ok = M.rollout_metrics(pose, np.zeros(4, bool), clear, [0, 0.5, 0.9, 0.99], 0.1)
    short = M.rollout_metrics(pose, np.zeros(4, bool), clear, [0, 0.5, 0.9, 0.95], 0.1)
    assert ok["success"] == 1.0 and short["success"] == 0.0
    assert short["completion"] == pytest.approx(0.95)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(pose=np.zeros((3, 6))), "pose"),
        (dict(contact=np.zeros(2, bool)), "contact"),
        (dict(clearance=[0.0, np.nan, 0.0]), "clearance"),
        (dict(dt=0.0), "dt"),
        (dict(dt="0.1"), "dt.*'0.1'"),
        (dict(dt=True), "dt"),
        (
            dict(pose=np.column_stack([np.zeros((3, 3)), np.full((3, 4), np.nan)])),
            r"pose.*\[0, 3\]",
        ),
        (dict(completion_threshold=1.5), "completion_threshold"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(
        pose=_poses(np.zeros((3, 3))),
        contact=np.zeros(3, bool),
        clearance=np.zeros(3),
        progress=np.zeros(3),
        dt=0.1,
    )
    args.update(kwargs)
    dt = args.pop("dt")
    thr = args.pop("completion_threshold", 0.98)
    with pytest.raises(ValueError, match=match):
        M.rollout_metrics(
            args["pose"],
            args["contact"],
            args["clearance"],
            args["progress"],
            dt,
            completion_threshold=thr,
        )
