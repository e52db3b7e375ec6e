"""The teleoperator model on its own (kinematic stand-in env; the real env is in test_collect)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ringrail.demos import OPERATOR_PRESETS, ScriptedTeleoperator, TeleopParams

from .helpers import QUIET
from .kinematic_env import KinematicRingEnv


def _run(env, op, n_steps, seed=0, random_state=None):
    _, info = env.reset(seed=seed)
    op.reset(env, n_steps, random_state=random_state)
    actions, clear, prog = [], [], []
    for _ in range(n_steps):
        a = op.act(info)
        _, _, term, _, info = env.step(a)
        actions.append(a)
        clear.append(info["clearance"])
        prog.append(info["progress"])
        if term:
            break
    return np.array(actions), np.array(clear), np.array(prog)


@pytest.fixture(scope="module")
def env():
    return KinematicRingEnv()


@pytest.mark.slow
def test_noise_free_operator_threads_the_whole_rail(env):
    op = ScriptedTeleoperator(
        TeleopParams(speed=0.03, curvature_slowdown=0.03, lookahead=0.2, lag_tau=0.15, **QUIET)
    )
    actions, clear, prog = _run(env, op, op.suggested_steps(env.rail, env.dt))
    assert prog[-1] == 1.0
    assert clear.min() > 0
    np.testing.assert_allclose(np.linalg.norm(actions[:, 3:], axis=1), 1.0, atol=1e-12)


@pytest.mark.slow
def test_lag_cuts_corners_in_proportion_to_speed(env):
    # The model's mechanism for failures in bends: cross-track error grows with speed.
    errs = []
    for speed in (0.01, 0.03):
        op = ScriptedTeleoperator(
            TeleopParams(speed=speed, lookahead=0.0, feedback_gain=0.0, lag_tau=0.3, **QUIET)
        )
        actions, _, _ = _run(env, op, op.suggested_steps(env.rail, env.dt))
        _, dist = env.rail.closest(actions[:, :3])
        errs.append(np.percentile(dist, 99))
    assert errs[1] > 4 * errs[0]


def test_same_generator_same_actions(env):
    a1, _, _ = _run(env, ScriptedTeleoperator.from_preset("novice", random_state=4), 200)
    a2, _, _ = _run(env, ScriptedTeleoperator.from_preset("novice", random_state=4), 200)
    a3, _, _ = _run(env, ScriptedTeleoperator.from_preset("novice", random_state=5), 200)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)


def test_instrument_disturbances_go_through_the_env(env):
    op = ScriptedTeleoperator.from_preset(
        "perturbed", disturbance_target="instrument", disturbance_rate=2.0
    )
    env.wrenches.clear()
    _run(env, op, 300)
    w = np.array(env.wrenches)
    assert w.shape == (300, 6) and np.abs(w[:, :3]).max() > 0 and not w[:, 3:].any()
    assert len(op.pulses) > 0


def test_bad_use_raises(env):
    with pytest.raises(ValueError, match="unknown operator preset 'pro'"):
        ScriptedTeleoperator.from_preset("pro")
    with pytest.raises(ValueError, match="unknown teleoperator parameters"):
        ScriptedTeleoperator(speeed=1.0)
    with pytest.raises(ValueError, match=r"speed must be a finite number in the range \(0, inf\)"):
        TeleopParams(speed=0.0)
    with pytest.raises(ValueError, match="disturbance_target"):
        TeleopParams(disturbance_target="hand")
    for bad in ("x", True, -1):
        with pytest.raises(ValueError, match="random_state"):
            ScriptedTeleoperator(random_state=bad)
    op = ScriptedTeleoperator()
    with pytest.raises(RuntimeError, match="reset"):
        op.act({})
    with pytest.raises(ValueError, match="action_mode='pose' or 'delta'"):
        op.reset(KinematicRingEnv(action_mode="joint"), 10)


def test_params_round_trip_and_presets():
    assert set(OPERATOR_PRESETS) == {"expert", "intermediate", "novice", "perturbed", "study"}
    for p in OPERATOR_PRESETS.values():
        assert TeleopParams.from_dict(p.to_dict()) == p
    assert OPERATOR_PRESETS["study"].init_noise == 0.0
    assert OPERATOR_PRESETS["study"].disturbance_rate > 0
    assert OPERATOR_PRESETS["expert"].disturbance_rate == 0
    assert (
        OPERATOR_PRESETS["novice"].lag_tau
        > OPERATOR_PRESETS["intermediate"].lag_tau
        > OPERATOR_PRESETS["expert"].lag_tau
    )
    assert dataclasses.replace(OPERATOR_PRESETS["novice"], speed=0.01).speed == 0.01


def _open_loop_actions(env, n, **params):
    """Actions of an operator that ignores the ring (feedback off), over ``n`` steps."""
    base = dict(QUIET, speed=0.01, feedback_gain=0.0)
    base.update(params)
    op = ScriptedTeleoperator(TeleopParams(**base), random_state=11)
    _, info = env.reset(seed=0)
    op.reset(env, n)
    out = []
    for _ in range(n):
        out.append(op.act(info))
        _, _, _, _, info = env.step(out[-1])
    return np.array(out)


@pytest.mark.slow
def test_tremor_in_the_commands_is_8_to_12_hz():
    # At RingRail-v0's control period (0.04 s, Nyquist 12.5 Hz); tremor is added after the
    # lag and, with feedback off, is the whole difference from a tremor-free operator with
    # the same generator (switching tremor off must not change the drift's realisation).
    from scipy import signal

    env = KinematicRingEnv(dt=0.04)
    n = 2000
    quiet = _open_loop_actions(env, n, drift_sigma=3e-4)
    shaky = _open_loop_actions(env, n, drift_sigma=3e-4, tremor_pos=1e-4)
    d = shaky[:, :3] - quiet[:, :3]
    np.testing.assert_allclose(d.std(axis=0), 1e-4, rtol=0.1)
    f, pxx = signal.welch(d, fs=1 / env.dt, nperseg=256, axis=0)
    assert pxx[f >= 8].sum() / pxx.sum() > 0.9
    assert pxx[f < 6].sum() / pxx.sum() < 0.01


@pytest.mark.slow
def test_orientation_error_is_a_tilt_of_the_ring_with_the_documented_std():
    from ringrail.geometry.rotations import quat_conj, quat_mul, quat_to_rotvec

    env = KinematicRingEnv(dt=0.02)
    quiet = _open_loop_actions(env, 2000, lag_tau=0.0)
    tilted = _open_loop_actions(env, 2000, lag_tau=0.0, tilt_sigma=0.03, tilt_tau=0.2)
    np.testing.assert_allclose(tilted[:, :3], quiet[:, :3], atol=1e-15)  # position untouched
    # Error in the ring's own frame: q_quiet^-1 q_tilted.
    err = quat_to_rotvec(quat_mul(quat_conj(quiet[:, 3:]), tilted[:, 3:]))
    np.testing.assert_allclose(err.std(axis=0), 0.03, rtol=0.15)
    lag = int(0.2 / 0.02)
    rho = np.mean([np.corrcoef(err[:-lag, i], err[lag:, i])[0, 1] for i in range(3)])
    assert rho == pytest.approx(np.exp(-1), abs=0.1)


@pytest.mark.slow
def test_speed_variation_is_a_mean_one_log_normal_modulation():
    env = KinematicRingEnv(dt=0.02)
    op = ScriptedTeleoperator(
        TeleopParams(**dict(QUIET, speed=0.002, speed_variation=0.2, speed_variation_tau=0.3)),
        random_state=3,
    )
    _, info = env.reset(seed=0)
    op.reset(env, 2000)
    s = []
    for _ in range(2000):
        _, _, _, _, info = env.step(op.act(info))
        s.append(op.s_plan)
    ratio = np.diff(s) / (op.params.speed * env.dt)  # instantaneous speed / nominal speed
    assert s[-1] < op._s_goal  # never clamped at the goal in this window
    assert ratio.mean() == pytest.approx(1.0, abs=0.05)
    assert np.log(ratio).std() == pytest.approx(0.2, rel=0.15)
