"""The operators' failure modes: named, mixable, consistent with the presets, and each
causing failures where its mechanism says."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import ringrail  # noqa: F401  (registers the env id)
from ringrail.demos import (
    FAILURE_MODES,
    OPERATOR_PRESETS,
    ScriptedTeleoperator,
    TeleopParams,
    collect_demos,
)

from .helpers import QUIET
from .kinematic_env import KinematicRingEnv


def test_modes_are_named_and_the_presets_are_made_of_them():
    assert set(FAILURE_MODES) == {
        "transient_push",
        "drift_into_wire",
        "corner_cutting",
        "late_correction",
    }
    expert = OPERATOR_PRESETS["expert"]
    assert OPERATOR_PRESETS["perturbed"] == expert.with_failure_modes("transient_push")
    novice = OPERATOR_PRESETS["novice"]
    assert novice.failure_modes == ("corner_cutting", "late_correction")
    assert novice.with_failure_modes(*novice.failure_modes) == novice  # its values are the modes'
    for mode, changes in FAILURE_MODES.items():
        p = expert.with_failure_modes(mode)
        assert p.failure_modes == (mode,)
        assert all(getattr(p, k) == v for k, v in changes.items())
    # Modes set disjoint fields, so mixing is order-independent.
    fields = [set(c) for c in FAILURE_MODES.values()]
    assert sum(map(len, fields)) == len(set().union(*fields))
    mixed = expert.with_failure_modes("drift_into_wire", "transient_push")
    assert mixed == dataclasses.replace(
        expert.with_failure_modes("transient_push", "drift_into_wire"),
        failure_modes=("drift_into_wire", "transient_push"),
    )
    assert TeleopParams.from_dict(mixed.to_dict()) == mixed


def test_bad_failure_modes():
    with pytest.raises(ValueError, match="unknown failure mode 'sneeze'"):
        OPERATOR_PRESETS["expert"].with_failure_modes("sneeze")
    with pytest.raises(ValueError, match="failure_modes must be a sequence"):
        TeleopParams(failure_modes="drift_into_wire")
    op = ScriptedTeleoperator.from_preset("expert", failure_modes=("drift_into_wire",))
    assert op.name == "expert+drift_into_wire" and op.params.lapse_rate > 0


def _actions(env, params, n):
    op = ScriptedTeleoperator(params, random_state=4)
    _, info = env.reset(seed=0)
    op.reset(env, n)
    out, tangents = [], []
    for _ in range(n):
        out.append(op.act(info).copy())
        tangents.append(env.rail.tangent(op.s_plan))
        _, _, _, _, info = env.step(out[-1])
    return np.array(out), np.array(tangents), op


def test_a_lapse_drifts_across_the_wire_without_correction():
    env = KinematicRingEnv()
    base = TeleopParams(speed=0.01, lag_tau=0.0, lookahead=0.0, **QUIET)
    speed, duration = 0.008, 0.8
    lapsing = dataclasses.replace(
        base, lapse_rate=0.5, lapse_speed=speed, lapse_duration=duration, disturbance_start=0.5
    )
    n = 150
    a0, _, _ = _actions(env, base, n)
    a1, tangents, op = _actions(env, lapsing, n)
    assert op.lapses, "no lapse within 3 s at 0.5 /s (seeded)"
    k0, k1 = op.lapses[0]
    assert a1[:k0, :3] == pytest.approx(a0[:k0, :3], abs=1e-12)  # identical until it starts
    offset = a1[k1 - 1, :3] - a0[k1 - 1, :3]
    # Across the wire (each increment is across the local tangent; the wire turns a little
    # during the lapse), at most the half-sine's integral.
    assert abs(np.dot(offset, tangents[k1 - 1])) < 0.15 * np.linalg.norm(offset)
    assert 1e-4 < np.linalg.norm(offset) <= speed * duration * 2 / math.pi + 1e-6
    # After the lapse the operator sees the error and corrects it.
    later = a1[min(n, k1 + 60) - 1, :3] - a0[min(n, k1 + 60) - 1, :3]
    if not any(a < min(n, k1 + 60) for a, _ in op.lapses[1:]):
        assert np.linalg.norm(later) < 0.6 * np.linalg.norm(offset)


@pytest.mark.slow
def test_drift_into_wire_makes_an_expert_fail_during_lapses():
    env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=1000)
    try:
        clean = collect_demos(env, ScriptedTeleoperator.from_preset("expert"), 3, seed=0)
        lapsing = collect_demos(
            env,
            ScriptedTeleoperator.from_preset("expert", failure_modes=("drift_into_wire",)),
            3,
            seed=0,
        )
    finally:
        env.close()
    assert not clean.failures
    assert lapsing.failures
    for d in lapsing.failures:
        # Each touch begins during a lapse or within the second after it (the correction).
        for start, _ in d.contact_segments():
            assert any(a <= start <= b + 25 for a, b in d.meta["lapses"]), (start, d.meta["lapses"])
