"""A seed means one demonstration set: independent of the time limit, of how many demos are
requested, and of the process that collects it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ringrail  # noqa: F401  (registers the env id)
from ringrail.demos import ScriptedTeleoperator, collect_demos

from .helpers import digest


def _collect(preset: str, n: int, seed: int, max_steps: int):
    env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=max_steps)
    try:
        return collect_demos(env, ScriptedTeleoperator.from_preset(preset), n, seed=seed)
    finally:
        env.close()


@pytest.fixture(scope="module")
def study_long():
    # The README tour's time limit; every demo of seed 0 ends well before it.
    return _collect("study", 2, 0, 2000)


@pytest.mark.slow
def test_time_limit_that_is_not_reached_changes_nothing(study_long):
    short = _collect("study", 2, 0, 876)  # the limit `ringrail collect` picks for `study`
    assert all(d.completed and len(d) < 876 for d in study_long)
    assert list(short) == list(study_long)


@pytest.mark.slow
def test_a_shorter_limit_gives_a_prefix_of_the_same_demo(study_long):
    cut = 120
    short = _collect("study", 2, 0, cut)
    for a, b in zip(short, study_long):
        assert len(a) == cut and a.meta["outcome"] == "truncated"
        for name, arr in a.arrays().items():
            np.testing.assert_array_equal(arr, b.arrays()[name][:cut], err_msg=name)


@pytest.mark.slow
def test_more_demos_requested_keeps_the_first_ones(study_long):
    one = _collect("study", 1, 0, 2000)
    assert one[0] == study_long[0]


@pytest.mark.slow
def test_pulse_metadata_lists_only_what_happened_within_the_demo():
    # perturbed: 0.2 pulses/s from 1 s; 60 steps = 2.4 s, so pulses may run past the end.
    for seed in range(4):
        ds = _collect("perturbed", 2, seed, 60)
        for d in ds:
            for start, stop in d.meta["pulses"]:
                assert 0 <= start < stop <= len(d)
    long = _collect("perturbed", 1, 3, 400)
    short = _collect("perturbed", 1, 3, 60)
    expected = [[a, min(b, 60)] for a, b in long[0].meta["pulses"] if a < 60]
    assert short[0].meta["pulses"] == expected


_CHILD = """
import sys
sys.path.insert(0, {tests!r})
import gymnasium as gym
import ringrail
from demos.helpers import digest
from ringrail.demos import ScriptedTeleoperator, collect_demos
env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=int(sys.argv[1]))
print(digest(collect_demos(env, ScriptedTeleoperator.from_preset("study"), 2, seed=0)))
"""


@pytest.mark.slow
def test_same_demos_in_another_process(study_long):
    out = subprocess.run(
        [sys.executable, "-c", _CHILD.format(tests=str(Path(__file__).parents[1])), "1500"],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONHASHSEED": "123", "MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"},
        timeout=300,
    )
    assert out.stdout.strip() == digest(study_long)
