"""Closed-loop collection in the real RingRail-v0 env: determinism, metadata, honest labels,
and that each preset does what it claims on a fixed seed set."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ringrail
from ringrail.demos import (
    ScriptedTeleoperator,
    collect_demos,
    load_demos,
    make_env_from_meta,
    replay_demo,
    save_demos,
)
from ringrail.demos.analysis import contact_localisation
from ringrail.geometry import RailSpec


def _env(max_steps=3000, **kwargs):
    return gym.make(
        "ringrail/RingRail-v0", action_mode="pose", max_episode_steps=max_steps, **kwargs
    )


@pytest.fixture(scope="module")
def env():
    e = _env()
    yield e
    e.close()


@pytest.fixture(scope="module")
def novice_set(env):
    return collect_demos(env, ScriptedTeleoperator.from_preset("novice"), 3, seed=0)


@pytest.mark.slow
def test_same_seed_identical_demoset(env, tmp_path):
    a = collect_demos(
        env, ScriptedTeleoperator.from_preset("study", random_state=1), 2, seed=7, max_steps=60
    )
    # A different operator generator state must not matter: collect_demos reseeds from `seed`.
    b = collect_demos(
        env, ScriptedTeleoperator.from_preset("study", random_state=99), 2, seed=7, max_steps=60
    )
    c = collect_demos(env, ScriptedTeleoperator.from_preset("study"), 2, seed=8, max_steps=60)
    assert a == b
    assert a != c
    save_demos(a, tmp_path / "a.h5")
    assert load_demos(tmp_path / "a.h5") == a


@pytest.mark.slow
def test_records_and_metadata(env, novice_set):
    u = env.unwrapped
    m = novice_set.meta
    assert m["env_id"] == "ringrail/RingRail-v0"
    assert m["env_kwargs"]["action_mode"] == "pose"
    assert m["rail_spec"] == RailSpec.default().to_dict()
    assert m["operator"]["name"] == "novice"
    assert m["operator"]["params"]["lag_tau"] == 0.4
    assert m["seed"] == 0 and m["ringrail_version"] == ringrail.__version__
    assert m["dt"] == u.dt
    for i, d in enumerate(novice_set):
        n = len(d)
        assert d.pose.shape == (n, 7) and d.qpos.shape == (n, 6) and d.action.shape == (n, 7)
        np.testing.assert_allclose(np.diff(d.t), u.dt)
        assert d.meta["index"] == i and d.meta["outcome"] in ("terminated", "truncated")
        # Clearance and progress are what the geometry says of the recorded poses.
        np.testing.assert_allclose(d.clearance, u.rail.clearance(d.pose), atol=1e-9)
        # The env tracks progress locally along the wire; the global projection agrees closely.
        np.testing.assert_allclose(d.progress, u.rail.progress(d.pose[:, :3]), atol=2e-3)
        assert np.all(np.diff(d.progress) > -0.05)  # moves forward along the rail


@pytest.mark.slow
def test_labels_agree_with_replay_in_a_fresh_env(novice_set, tmp_path):
    # The fresh env is rebuilt from the saved file's metadata alone.
    save_demos(novice_set, tmp_path / "novice.h5")
    loaded = load_demos(tmp_path / "novice.h5")
    fresh = make_env_from_meta(loaded.meta)
    assert fresh.spec.max_episode_steps == 3000
    try:
        for d in novice_set:
            rep = replay_demo(fresh, d)
            np.testing.assert_array_equal(rep["contact"], d.contact)
            np.testing.assert_array_equal(rep["n_contacts"], d.n_contacts)
            np.testing.assert_allclose(rep["pose"], d.pose, atol=1e-9)
    finally:
        fresh.close()
    assert any(d.failed for d in novice_set)  # the comparison covered contact steps


@pytest.mark.slow
def test_instrument_disturbances_replay_with_the_recorded_wrench():
    env = _env(max_steps=250)
    try:
        op = ScriptedTeleoperator.from_preset(
            "perturbed",
            disturbance_target="instrument",
            disturbance_rate=1.0,
            disturbance_force=1.0,
        )
        ds = collect_demos(env, op, 1, seed=3)
        d = ds[0]
        assert np.abs(d.external_wrench).max() > 0.4
        rep = replay_demo(env, d)
        np.testing.assert_array_equal(rep["contact"], d.contact)
        np.testing.assert_allclose(rep["pose"], d.pose, atol=1e-9)
    finally:
        env.close()


@pytest.fixture(scope="module")
def expert_set(env):
    return collect_demos(env, ScriptedTeleoperator.from_preset("expert"), 3, seed=0)


@pytest.mark.slow
def test_expert_never_touches(expert_set):
    ds = expert_set
    assert not any(d.failed for d in ds)
    assert all(d.completed for d in ds)
    assert min(d.min_clearance for d in ds) > 0.0005


@pytest.mark.slow
def test_novice_fails_in_hard_places(env, novice_set):
    assert all(d.failed for d in novice_set)
    loc = contact_localisation(novice_set, env.unwrapped.rail)
    # Hard places are ~40 % of the rail but take most contacts.
    assert loc["hard_fraction"] < 0.5
    # Uniform failures would give a rate ratio of 1 and ~1/3 of the onsets in hard places.
    assert loc["contact_rate_hard"] > 2.5 * loc["contact_rate_easy"]
    assert loc["onset_share_in_hard"] > 0.6


@pytest.mark.slow
def test_intermediate_has_near_misses(env, expert_set):
    inter = collect_demos(env, ScriptedTeleoperator.from_preset("intermediate"), 3, seed=0)
    mc = np.array([d.min_clearance for d in inter])
    assert all(d.completed for d in inter)
    # Closer calls than the expert's on the same seed (the expert keeps ~1.5 mm, close to
    # the centred ring's ~1.6 mm minimum).
    assert np.median(mc) < 0.8 * min(d.min_clearance for d in expert_set)
    assert sum(d.failed for d in inter) <= 1


@pytest.mark.slow
def test_perturbed_has_contacts_from_disturbances(env):
    ds = collect_demos(env, ScriptedTeleoperator.from_preset("perturbed"), 3, seed=0)
    assert any(d.failed for d in ds)
    # Contacts start during or within 1 s after a pulse: the base operator is the expert,
    # who never touches the wire unperturbed.
    window = int(round(1.0 / env.unwrapped.dt))
    for d in ds.failures:
        pulses = d.meta["pulses"]
        for start, _ in d.contact_segments():
            assert any(a <= start <= b + window for a, b in pulses)


@pytest.mark.slow
def test_study_protocol(env):
    ds = collect_demos(env, ScriptedTeleoperator.from_preset("study"), 5, seed=0)
    starts = np.array([d.meta["reset_options"]["init_noise"] for d in ds])
    assert np.all(starts == 0.0)
    # Same initial pose: every demo's recorded reset gives exactly the same start.
    u = env.unwrapped
    starts = []
    for d in ds:
        env.reset(seed=d.meta["env_seed"], options=d.meta["reset_options"])
        starts.append(u.tip_pose())
    np.testing.assert_array_equal(np.ptp(np.array(starts), axis=0), 0.0)
    assert len({d.meta["env_seed"] for d in ds}) == 5
    assert sum(bool(d.meta["pulses"]) for d in ds) >= 3  # disturbed
    n_failed = len(ds.failures)
    assert 0 < n_failed < 5


@pytest.mark.slow
def test_collect_cli_end_to_end(tmp_path, capsys):
    from ringrail.cli import main

    out = tmp_path / "d.h5"
    assert (
        main(
            [
                "collect",
                "--operator",
                "novice",
                "--n",
                "2",
                "--seed",
                "0",
                "--max-steps",
                "40",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    ds = load_demos(out)
    assert len(ds) == 2 and all(len(d) == 40 for d in ds)
    assert ds.meta["max_steps"] == 40 and ds.meta["operator"]["name"] == "novice"
    png = tmp_path / "d.png"
    assert main(["info", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "demonstrations : 2" in text and "40 40" in text
    assert png.stat().st_size > 10_000


def test_bad_arguments(env):
    op = ScriptedTeleoperator.from_preset("expert")
    with pytest.raises(ValueError, match=r"n must be an int in the range \[1, inf\)"):
        collect_demos(env, op, 0, seed=0)
    with pytest.raises(ValueError, match="seed must be"):
        collect_demos(env, op, 1, seed=-1)
    with pytest.raises(ValueError, match="operator must be a ScriptedTeleoperator"):
        collect_demos(env, "expert", 1, seed=0)
    joint = gym.make("ringrail/RingRail-v0", action_mode="joint")
    with pytest.raises(ValueError, match="action_mode='pose' or 'delta'"):
        collect_demos(joint, op, 1, seed=0)
    joint.close()


@pytest.mark.slow
def test_delta_mode_records_the_same_motion(env):
    delta = gym.make("ringrail/RingRail-v0", action_mode="delta", max_episode_steps=3000)
    try:
        op = ScriptedTeleoperator.from_preset("expert")
        d = collect_demos(delta, op, 1, seed=5, max_steps=150)[0]
        p = collect_demos(env, op, 1, seed=5, max_steps=150)[0]
        assert d.action.shape == (150, 6) and np.abs(d.action).max() <= 1.0
        # The same commands, expressed as changes of the target: the same motion.
        np.testing.assert_allclose(d.pose, p.pose, atol=1e-6)
        rep = replay_demo(delta, d)
        np.testing.assert_allclose(rep["pose"], d.pose, atol=1e-9)
    finally:
        delta.close()
