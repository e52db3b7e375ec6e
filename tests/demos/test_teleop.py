"""The teleoperator model on its own (kinematic stand-in env; the real env is in test_collect)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ringrail.demos import OPERATOR_PRESETS, ScriptedTeleoperator, TeleopParams

from .kinematic_env import KinematicRingEnv

QUIET = dict(speed_variation=0.0, tremor_pos=0.0, tremor_rot=0.0, drift_sigma=0.0, tilt_sigma=0.0,
             tilt_bias=0.0, disturbance_rate=0.0)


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


def test_noise_free_operator_threads_the_whole_rail(env):
    op = ScriptedTeleoperator(TeleopParams(speed=0.03, curvature_slowdown=0.03, lookahead=0.2,
                                           lag_tau=0.15, **QUIET))
    actions, clear, prog = _run(env, op, op.suggested_steps(env.rail, env.dt))
    assert prog[-1] == 1.0
    assert clear.min() > 0
    np.testing.assert_allclose(np.linalg.norm(actions[:, 3:], axis=1), 1.0, atol=1e-12)


def test_lag_cuts_corners_in_proportion_to_speed(env):
    # The model's mechanism for failures in bends: cross-track error grows with speed.
    errs = []
    for speed in (0.01, 0.03):
        op = ScriptedTeleoperator(TeleopParams(speed=speed, lookahead=0.0, feedback_gain=0.0,
                                               lag_tau=0.3, **QUIET))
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
    op = ScriptedTeleoperator.from_preset("perturbed", disturbance_target="instrument",
                                          disturbance_rate=2.0)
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
    with pytest.raises(ValueError, match="speed must be a positive"):
        TeleopParams(speed=0.0)
    with pytest.raises(ValueError, match="disturbance_target"):
        TeleopParams(disturbance_target="hand")
    with pytest.raises(ValueError, match="random_state"):
        ScriptedTeleoperator(random_state="x")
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
    assert OPERATOR_PRESETS["novice"].lag_tau > OPERATOR_PRESETS["intermediate"].lag_tau > OPERATOR_PRESETS["expert"].lag_tau
    assert dataclasses.replace(OPERATOR_PRESETS["novice"], speed=0.01).speed == 0.01
