"""The failure label cannot be cheated: speed limits, no tunnelling, derail detection."""

import math

import numpy as np
import pytest

from ringrail.envs.limits import JointLimits, ReferenceLimiter
from ringrail.envs.psm_kinematics import LOWER, PSM_LIMITS, UPPER
from ringrail.envs.ring_rail_v0 import RingRailEnv

DEG = math.pi / 180.0


def test_speed_limits_are_the_dvrk_figures_written_once_in_the_mjcf(env):
    """sawIntuitiveResearchKit's PSM joint-trajectory limits: 90 deg/s and 90 deg/s^2 for
    yaw and pitch, 0.2 m/s and 0.2 m/s^2 for insertion, 3 x 360 deg/s and 2 x 360 deg/s^2
    for the instrument's roll and wrist."""
    lim = env.arm.limits
    np.testing.assert_allclose(
        lim.velocity, [90 * DEG, 90 * DEG, 0.2] + [1080 * DEG] * 3, rtol=1e-7
    )
    np.testing.assert_allclose(
        lim.acceleration, [90 * DEG, 90 * DEG, 0.2] + [720 * DEG] * 3, rtol=1e-7
    )
    np.testing.assert_array_equal(lim.lower, LOWER)
    np.testing.assert_array_equal(lim.upper, UPPER)
    m = env.model
    servo = np.array(
        [
            m.actuator(n + "_servo").actrange
            for n in (
                "psm_yaw",
                "psm_pitch",
                "psm_insert",
                "psm_roll",
                "psm_wrist_pitch",
                "psm_wrist_yaw",
            )
        ]
    )
    np.testing.assert_array_equal(servo, np.column_stack([lim.lower, lim.upper]))  # inherited


def _run_reference(targets, dt=0.04, limits=PSM_LIMITS):
    limiter = ReferenceLimiter(limits, dt)
    q, v = targets[0].copy(), np.zeros(6)
    last = targets[0].copy()
    qs, vs = [q], [v]
    for t in targets:
        q, v = limiter.advance(q, v, t.tolist(), last.tolist())
        last = t
        qs.append(q)
        vs.append(v)
    return np.array(qs), np.array(vs)


def test_reference_respects_velocity_and_acceleration_limits():
    rng = np.random.default_rng(0)
    lim = PSM_LIMITS
    # Bang-bang targets between random extremes: the hardest thing an agent can command.
    targets = np.repeat(np.where(rng.random((15, 6)) < 0.5, LOWER, UPPER), 50, axis=0)
    qs, vs = _run_reference(targets)
    assert np.all(np.abs(vs) <= lim.velocity * (1 + 1e-9))
    assert np.all(np.abs(np.diff(vs, axis=0)) <= lim.acceleration * 0.04 * (1 + 1e-9) + 1e-12)
    assert np.all((qs >= LOWER) & (qs <= UPPER))
    # Some joints reach their speed limit (the limit binds, it is not just never reached).
    assert np.any(np.abs(vs) > 0.99 * lim.velocity, axis=0)[[0, 1]].all()


def _advance_as_written(limits, dt, q_ref, v_ref, target, last_target):
    """ReferenceLimiter.advance's rule spelled plainly (builtin min/max, every bound
    evaluated): the limiter's faster form must give the same floats."""
    out_q, out_v = [], []
    for i in range(6):
        lo, hi = float(limits.lower[i]), float(limits.upper[i])
        vmax, a = float(limits.velocity[i]), float(limits.acceleration[i])
        q, vp, goal, last = q_ref[i], v_ref[i], target[i], last_target[i]
        vt = min(max((goal - last) / dt, -vmax), vmax)
        rel = goal - q - vt * dt
        dist = abs(rel)
        closing = dist / dt
        if dist > a * dt * dt:
            closing = min(max(math.sqrt(2.0 * a * dist) - 0.5 * a * dt, 0.0), closing)
        v = vt + closing if rel >= 0.0 else vt - closing
        v = min(v, max(math.sqrt(2.0 * a * max(hi - q, 0.0)) - 0.5 * a * dt, 0.0))
        v = max(v, -max(math.sqrt(2.0 * a * max(q - lo, 0.0)) - 0.5 * a * dt, 0.0))
        v = max(min(max(v, vp - a * dt), vp + a * dt, vmax), -vmax)
        x = min(max(q + v * dt, lo), hi)
        out_q.append(x)
        out_v.append((x - q) / dt)
    return out_q, out_v


def test_limiter_equals_its_plain_rule_bit_for_bit():
    lim, dt = PSM_LIMITS, 0.04
    limiter = ReferenceLimiter(lim, dt)
    rng = np.random.default_rng(3)
    span = lim.upper - lim.lower
    # Joints at the distance from a limit beyond which its braking bound is not evaluated.
    edge = (lim.velocity + 0.5 * lim.acceleration * dt) ** 2 / (2.0 * lim.acceleration)
    for k in range(3000):
        q = lim.lower + rng.uniform(-0.01, 1.01, 6) * span
        if k % 3 == 1:
            near = rng.uniform(0.999, 1.001, 6) * edge
            q = np.where(rng.random(6) < 0.5, lim.lower + near, lim.upper - near)
        v = rng.choice([-1.0, 1.0], 6) * lim.velocity * rng.uniform(0.0, 1.1, 6)
        target = np.clip(lim.lower + rng.uniform(0, 1, 6) * span, lim.lower, lim.upper)
        last = target + rng.normal(0.0, 0.01, 6) * (k % 2)
        args = [x.tolist() for x in (q, v, target, last)]
        assert limiter.advance(*args) == _advance_as_written(lim, dt, *args), args


def test_reference_reaches_a_far_target_without_overshoot_and_tracks_a_moving_one():
    lim = PSM_LIMITS
    start, goal = np.array([0, 0, 0.1, 0, 0, 0.0]), np.array([0.5, -0.4, 0.15, 2.0, 1.0, -1.0])
    qs, vs = _run_reference(np.vstack([start, np.tile(goal, (200, 1))]))
    np.testing.assert_allclose(qs[-1], goal, atol=1e-12)
    sign = np.sign(goal - start)
    assert np.all((qs - start) * sign >= -1e-12) and np.all((goal - qs) * sign >= -1e-12)
    # Time-optimal within the limits: yaw needs 0.5 rad at <= 1.57 rad/s^2: >= 1.13 s.
    arrive = int(np.argmax(np.abs(qs[:, 0] - goal[0]) < 1e-9))
    assert 1.13 <= arrive * 0.04 <= 1.6
    # A target moving at a constant, feasible velocity is tracked exactly once caught up.
    ramp = start + np.outer(np.arange(60) * 0.04, [0.1, -0.05, 0.01, 0.5, 0.2, -0.2])
    qs, vs = _run_reference(ramp, limits=lim)
    np.testing.assert_allclose(qs[-20:], ramp[-20:], atol=1e-12)


def _check_free_moves(contacts, moves, bound, settle=25):
    """Moves of at most ``bound`` per substep, away from contact."""
    c = np.convolve(np.asarray(contacts, dtype=float), np.ones(settle))[: len(contacts)] > 0
    free = np.asarray(moves)[~c]
    assert len(free) == 0 or free.max() < bound
    return len(free), float(free.max()) if len(free) else 0.0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["joint", "pose"])
def test_no_tunnelling_under_fastest_commands(mode):
    """Commands that would fling the ring through the wire: in free motion the ring moves
    at most a tenth of the jump that could clear the wire untouched (ring tube and wire
    diameters, 4 mm) per 2 ms substep, and it never leaves the wire without a contact
    being reported first."""
    e = RingRailEnv(action_mode=mode, frame_skip=1)  # one env step = one physics substep
    spec = e.rail_spec
    bound = 0.1 * 2 * (spec.ring_tube_radius + spec.wire_radius)
    rng = np.random.default_rng(1)
    lo, hi = e.arm.limits.lower, e.arm.limits.upper
    contacts, moves, n_free, fastest = [], [], 0, 0.0
    e.reset(seed=0)
    prev = e.tip_pose()[:3]
    for step in range(2500):
        if step % 60 == 0:  # a new extreme target every 0.12 s
            q = np.where(rng.random(6) < 0.5, lo, hi)
            target = (
                q if mode == "joint" else np.concatenate([e.arm.fk_pose(q)[:3], e.tip_pose()[3:]])
            )
        info = e.step(target)[4]
        contacts.append(info["contact"])
        moves.append(np.linalg.norm(info["tip_pose"][:3] - prev))
        prev = info["tip_pose"][:3]
        if info["derailed"]:
            assert any(contacts), "left the wire without any contact"
            n, top = _check_free_moves(contacts, moves, bound)
            n_free, fastest = n_free + n, max(fastest, top)
            e.reset(seed=step)
            prev = e.tip_pose()[:3]
            contacts, moves = [], []
    n, top = _check_free_moves(contacts, moves, bound)
    n_free, fastest = n_free + n, max(fastest, top)
    # The bound was checked on many substeps of free motion, some of them fast.
    assert n_free > 100 and fastest > 0.05 * bound
    e.close()


def test_derailed_ring_ends_the_episode_as_a_failure():
    """A ring lifted off the wire (no contact on the way: teleported by IK) is derailed:
    the episode terminates with the derail penalty and no progress reward."""
    e = RingRailEnv(action_mode="pose")
    obs, info = e.reset(seed=0, options={"init_noise": 0.0})
    assert info["threaded"] and not info["derailed"]
    r = e.rail
    # Thread, then put the ring 12 mm above the wire at the task's end: a cheater's goal.
    pose = r.threaded_pose(r.s_end)
    pose[2] += 0.012
    res = e.ik(pose)
    assert res.success
    e.arm.reset(res.q)
    obs, reward, terminated, truncated, info = e.step(pose)
    assert not info["contact"]
    assert info["derailed"] and not info["threaded"] and terminated
    assert reward == pytest.approx(-e.task.derail_penalty)
    # The closest point says "finished" (the old fake success), the reward says failure.
    assert info["progress"] > 0.99


def test_threading_is_topological():
    e = RingRailEnv()
    r, task = e.rail, e.task
    s = np.linspace(0.0, r.length, 400)
    poses = r.threaded_pose(s)
    frames = r.frames(s)
    axes = frames[:, :, 2]
    assert all(task.threaded(p[:3], a, si) for p, a, si in zip(poses, axes, s))
    # Off-centre by less than the core radius, tilted a little: still threaded.
    core = r.ring_core_radius
    side = frames[:, :, 1]
    assert all(
        task.threaded(p[:3] + 0.8 * core * n, a, si) for p, a, n, si in zip(poses, axes, side, s)
    )
    # Beside the wire, the wire outside the disc: not threaded.
    assert not any(
        task.threaded(p[:3] + 1.3 * core * n, a, si) for p, a, n, si in zip(poses, axes, side, s)
    )


def test_joint_limits_class_refuses_models_without_limits():
    import mujoco

    from ringrail.errors import SceneError

    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    with pytest.raises(SceneError, match="PSM"):
        JointLimits.from_model(m)
