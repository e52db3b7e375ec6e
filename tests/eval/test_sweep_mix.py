"""Assembly of demo mixes for the sweep, with the collection faked (no MuJoCo)."""

import numpy as np
import pytest

from ringrail.demos import Demonstration, DemoSet
from ringrail.eval import demosets, sweep


def _demo(failed: bool, tag: float) -> Demonstration:
    T = 5
    pose = np.zeros((T, 7))
    pose[:, 0] = tag
    pose[:, 3] = 1.0
    contact = np.zeros(T, bool)
    contact[2] = failed
    return Demonstration(
        t=np.arange(1, T + 1) * 0.1,
        pose=pose,
        qpos=np.zeros((T, 2)),
        action=np.zeros((T, 7)),
        contact=contact,
        clearance=np.full(T, 1e-3),
        progress=np.linspace(0, 1, T),
        meta={"tag": tag},
    )


class _FakeEnv:
    class unwrapped:
        rail_spec = None


def _fake_collect(outcomes_by_operator):
    counters = {}

    def collect(env, operator, n, seed=None):
        assert n == 1
        k = counters.get(operator.name, 0)
        counters[operator.name] = k + 1
        seq = outcomes_by_operator[operator.name]
        failed = seq[k % len(seq)]
        return DemoSet([_demo(failed, tag=1000 * len(operator.name) + k)])

    return collect


def test_mix_picks_first_of_each_kind_in_collection_order(monkeypatch):
    # study: F S F F S S ...
    monkeypatch.setattr(
        demosets, "collect", _fake_collect({"study": [True, False, True, True, False, False]})
    )
    ds, info = sweep.mixed_demo_set(_FakeEnv(), "study", 5, 2, seed=0)
    tags = [float(d.pose[0, 0]) - 5000 for d in ds]
    assert [d.failed for d in ds] == [True, False, True, False, False]
    assert tags == [0, 1, 2, 4, 5]
    assert info == {
        "n_failed": 2,
        "operator": "study",
        "pool": 6,
        "pool_failed": 3,
        "fallback_success": 0,
        "fallback_failed": 0,
    }


def test_mix_tops_up_from_fallback_and_says_so(monkeypatch):
    monkeypatch.setattr(demosets, "collect", _fake_collect({"study": [True], "expert": [False]}))
    ds, info = sweep.mixed_demo_set(_FakeEnv(), "study", 3, 1, seed=0, max_pool=4)
    assert sum(d.failed for d in ds) == 1 and len(ds) == 3
    assert info["pool"] == 4 and info["fallback_success"] == 2 and info["fallback_failed"] == 0
    with pytest.raises(ValueError, match="n_failed"):
        sweep.mixed_demo_set(_FakeEnv(), "study", 3, 4, seed=0)
