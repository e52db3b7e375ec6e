"""HDF5 -> Minari -> HDF5: observations, labels and metadata survive; the recorded env
comes back. Minari writes only into a temporary MINARI_DATASETS_PATH and never downloads."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")

import ringrail  # noqa: E402,F401  (registers the env id)
from ringrail.cli import main  # noqa: E402
from ringrail.demos import ScriptedTeleoperator, collect_demos, load_demos, save_demos  # noqa: E402
from ringrail.demos.minari_io import export_minari, import_minari  # noqa: E402
from ringrail.errors import DemoFileError, InvalidParameterError  # noqa: E402


@pytest.fixture(autouse=True)
def minari_home(tmp_path, monkeypatch):
    path = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(path))
    return path


@pytest.fixture(scope="module")
def demo_set():
    # study: init_noise=0 in the reset options; instrument pulses: recorded external wrench.
    env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=70)
    try:
        op = ScriptedTeleoperator.from_preset(
            "study", disturbance_target="instrument", disturbance_rate=2.0, disturbance_start=0.2
        )
        return collect_demos(env, op, 2, seed=5)
    finally:
        env.close()


def test_round_trip_keeps_arrays_labels_and_metadata(demo_set, tmp_path, minari_home):
    save_demos(demo_set, tmp_path / "a.h5")
    assert (
        main(
            [
                "export",
                "--format",
                "minari",
                str(tmp_path / "a.h5"),
                "--dataset-id",
                "ringrail/study-v0",
            ]
        )
        == 0
    )
    assert (minari_home / "ringrail" / "study-v0").is_dir()
    assert main(["import", "ringrail/study-v0", "--out", str(tmp_path / "b.h5")]) == 0
    back = load_demos(tmp_path / "b.h5")
    assert back == demo_set  # every array bit for bit (labels included) and all metadata
    assert any(d.external_wrench.any() for d in back)


def test_minari_episodes_hold_the_offline_rl_fields(demo_set):
    export_minari(demo_set, "ringrail/fields-v0")
    ds = minari.load_dataset("ringrail/fields-v0")
    assert ds.total_episodes == 2 and ds.total_steps == sum(len(d) for d in demo_set)
    for ep, demo in zip(ds.iterate_episodes(), demo_set):
        n = len(demo)
        assert ep.observations.shape == (n + 1, ds.observation_space.shape[0])
        assert ep.actions.shape == (n, 7) and ep.rewards.shape == (n,)
        assert ep.terminations.shape == ep.truncations.shape == (n,)
        assert ep.terminations[-1] or ep.truncations[-1]
        np.testing.assert_array_equal(ep.infos["contact"][1:], demo.contact)
        np.testing.assert_array_equal(ep.infos["tip_pose"][1:], demo.pose)


def test_recovered_environment_replays_the_dataset(demo_set):
    export_minari(demo_set, "ringrail/recover-v0")
    ds = minari.load_dataset("ringrail/recover-v0")
    env = ds.recover_environment()
    try:
        assert env.spec.id == "ringrail/RingRail-v0"
        ep = next(ds.iterate_episodes())
        demo = demo_set[0]
        obs, _ = env.reset(seed=demo.meta["env_seed"], options=demo.meta["reset_options"])
        np.testing.assert_array_equal(obs, ep.observations[0])
        for k in range(len(demo)):
            env.unwrapped.set_external_wrench(demo.external_wrench[k])
            obs, _, _, _, info = env.step(ep.actions[k])
            np.testing.assert_array_equal(obs, ep.observations[k + 1])
            assert info["contact"] == ep.infos["contact"][k + 1]
    finally:
        env.close()


def test_bad_export_and_import(demo_set):
    with pytest.raises(InvalidParameterError, match="dataset_id"):
        export_minari(demo_set, "not a valid id/with spaces-vx")
    export_minari(demo_set[:1], "ringrail/once-v0")
    with pytest.raises(InvalidParameterError, match="already exists locally"):
        export_minari(demo_set[:1], "ringrail/once-v0")
    with pytest.raises(DemoFileError, match="not found locally"):
        import_minari("ringrail/missing-v0")
