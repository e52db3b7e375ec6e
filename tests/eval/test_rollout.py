"""Rollout time-parametrisation and bookkeeping with a fake environment (no MuJoCo)."""

import numpy as np
import pytest

from ringrail.eval.rollout import reproduction_steps, rollout_learner


class _Rail:
    def closest(self, points):
        points = np.asarray(points)
        return points[:, 0], np.abs(points[:, 1])  # "centreline" = the x axis


class _Env:
    """Records what it is asked; "reaches" each target exactly, touches where y > 0.5."""

    def __init__(self, dt):
        self.unwrapped = self
        self.dt = dt
        self.rail = _Rail()
        self.resets, self.executed = [], []

    def reset(self, seed=None, options=None):
        self.resets.append((seed, options))
        return None, {}

    def execute(self, traj):
        self.executed.append(traj.copy())
        n = traj.shape[0]
        return {
            "pose": traj,
            "contact": traj[:, 1] > 0.5,
            "clearance": 0.5 - traj[:, 1],
            "progress": np.linspace(0, 1, n),
            "tracking_error": np.zeros(n),
            "qpos": np.zeros((n, 2)),
        }


class _Learner:
    def __init__(self, duration):
        self.duration_ = duration
        self.asked = []

    def reproduce_poses(self, n):
        self.asked.append(n)
        u = np.linspace(0.0, 1.0, n)
        quat = np.tile([2.0, 0.0, 0.0, 0.0], (n, 1))  # not unit: the rollout normalises it
        return np.column_stack([u, np.where(u > 0.9, 1.0, 0.0), np.zeros(n), quat])


def test_reproduction_spans_the_demo_duration_then_holds_the_last_target():
    env, learner = _Env(dt=0.02), _Learner(duration=3.0)
    ro = rollout_learner(env, learner, seed=5, settle_time=0.5)
    assert learner.asked == [150]  # round(3.0 / 0.02) targets, one per control step
    n = 150 + 25  # plus round(0.5 / 0.02) steps holding the last target
    assert ro.command.shape == ro.pose.shape == (n, 7)
    np.testing.assert_array_equal(ro.command[150:], np.repeat(ro.command[149:150], 25, axis=0))
    np.testing.assert_allclose(ro.t, np.arange(n) * 0.02)
    np.testing.assert_allclose(ro.command[:, 3], 1.0)  # unit quaternions sent
    assert env.resets == [(5, {"init_noise": 0.0})]  # nominal start, no initial noise
    np.testing.assert_array_equal(env.executed[0], ro.command)
    np.testing.assert_allclose(ro.centreline_distance, np.abs(ro.pose[:, 1]))
    m = ro.metrics()
    assert m["n_steps"] == n and m["duration"] == pytest.approx(n * 0.02)
    assert m["contact_events"] == 1 and m["contact_steps"] == np.count_nonzero(
        ro.command[:, 1] > 0.5
    )
    no_hold = rollout_learner(env, learner, settle_time=0.0)
    assert no_hold.command.shape == (150, 7)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(settle_time=-1.0), "settle_time"),
        (dict(settle_time=float("nan")), "settle_time"),
    ],
)
def test_bad_settle_time(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rollout_learner(_Env(0.02), _Learner(1.0), **kwargs)


def test_reproduction_steps():
    assert reproduction_steps(1.0, 0.02) == 50
    assert reproduction_steps(0.001, 0.02) == 2  # at least two poses
    with pytest.raises(ValueError, match="duration"):
        reproduction_steps(0.0, 0.02)
    with pytest.raises(ValueError, match="dt"):
        reproduction_steps(1.0, -0.02)
    with pytest.raises(ValueError, match=r"reproduce_poses\(50\)"):
        rollout_learner(
            _Env(0.02),
            type(
                "L", (), {"duration_": 1.0, "reproduce_poses": lambda self, n: np.zeros((n, 6))}
            )(),
        )
