"""Label models: the camera's frame rate, latency, misses and false alarms do what they
say, both labels are stored, and the demonstrations do not depend on the label model."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ringrail  # noqa: F401  (registers the env id)
from ringrail.demos import (
    Demonstration,
    DemoSet,
    ScriptedTeleoperator,
    collect_demos,
    load_demos,
    save_demos,
)
from ringrail.demos.labels import LabelModel, apply_label_model, camera_frames
from ringrail.errors import InvalidParameterError

from .helpers import make_demo

DT = 0.04


def _segments(x):
    c = np.concatenate([[False], x, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(c))
    return edges[::2], edges[1::2]


def _contacts(rng, n=6000):
    """Contact segments of 3-30 steps separated by 20-80 clean steps."""
    c = np.zeros(n, dtype=bool)
    k = 10
    while k < n - 40:
        length = int(rng.integers(3, 31))
        c[k : k + length] = True
        k += length + int(rng.integers(20, 81))
    return c


@pytest.mark.parametrize("m", [0, 1, 3, 7])
def test_latency_shifts_onsets_by_the_set_amount(m):
    # Frames at the control rate: the observed label is the physics label m steps late.
    model = LabelModel("camera", fps=1 / DT, latency=m * DT)
    for seed in range(3):
        contact = _contacts(np.random.default_rng(seed))
        seen = model.observe(contact, DT, np.random.default_rng(100 + seed))
        np.testing.assert_array_equal(seen[m:], contact[: len(contact) - m])
        assert not seen[:m].any()


def test_latency_at_30_fps_delays_onsets_by_latency_plus_up_to_a_frame():
    latency = 0.1
    model = LabelModel("camera", fps=30.0, latency=latency)
    delays = []
    for seed in range(5):
        contact = _contacts(np.random.default_rng(seed))
        seen = model.observe(contact, DT, np.random.default_rng(seed))
        (on_true, _), (on_seen, _) = _segments(contact), _segments(seen)
        assert len(on_true) == len(on_seen)  # segments >= 3 steps = 0.12 s > one frame
        delays.extend(DT * (on_seen - on_true))
    delays = np.array(delays)
    # The touch starts within step k; the first frame after it comes within 1/30 s, its
    # verdict `latency` later, visible at the end of the step that contains that time.
    assert delays.min() >= latency - DT - 1e-9
    assert delays.max() <= latency + 1 / 30 + DT + 1e-9
    assert abs(delays.mean() - latency) < DT


@pytest.mark.parametrize("rate", [0.1, 0.3, 0.6])
def test_miss_rate_within_binomial_bounds(rate):
    model = LabelModel("camera", fps=1 / DT, latency=0.0, miss_rate=rate)
    missed, lit = 0, 0
    for seed in range(5):  # a fixed seed set
        contact = _contacts(np.random.default_rng(seed))
        seen = model.observe(contact, DT, np.random.default_rng(seed))
        lit += int(contact.sum())
        missed += int((contact & ~seen).sum())
        assert not (seen & ~contact).any()  # no false alarms asked for
    bound = 4 * np.sqrt(rate * (1 - rate) / lit)
    assert abs(missed / lit - rate) < bound


def test_false_alarm_rate_within_binomial_bounds():
    rate = 0.05
    model = LabelModel("camera", fps=1 / DT, latency=0.0, false_alarm_rate=rate)
    contact = np.zeros(20000, dtype=bool)
    seen = model.observe(contact, DT, np.random.default_rng(0))
    assert abs(seen.mean() - rate) < 4 * np.sqrt(rate * (1 - rate) / contact.size)


def test_a_touch_shorter_than_a_frame_can_be_missed_entirely():
    # One-step touches (0.04 s) seen at 10 fps: most fall between frames.
    contact = np.zeros(4000, dtype=bool)
    contact[10::37] = True  # not a multiple of the frame period: every phase occurs
    seen = LabelModel("camera", fps=10.0, latency=0.0).observe(
        contact, DT, np.random.default_rng(0)
    )
    n_seen = len(_segments(seen)[0])
    assert 0.25 * contact.sum() < n_seen < 0.55 * contact.sum()  # expected 0.04 / 0.1 = 40 %


def test_camera_frames():
    f = camera_frames(100, DT, 30.0, np.random.default_rng(0))
    assert np.all(np.diff(f["time"]) == pytest.approx(1 / 30))
    assert 0 <= f["time"][0] < 1 / 30 and f["time"][-1] <= 100 * DT
    assert np.all(
        (f["step"] * DT < f["time"] + 1e-12) & (f["time"] <= (f["step"] + 1) * DT + 1e-12)
    )


def test_bad_label_models():
    with pytest.raises(InvalidParameterError, match="labels model must be one of"):
        LabelModel.from_spec("webcam")
    with pytest.raises(InvalidParameterError, match="miss_rate"):
        LabelModel("camera", miss_rate=1.5)
    with pytest.raises(InvalidParameterError, match="fps"):
        LabelModel("camera", fps=0)
    with pytest.raises(InvalidParameterError, match="unknown label model fields"):
        LabelModel.from_spec({"model": "camera", "delay": 0.1})
    with pytest.raises(InvalidParameterError, match="pixels=True needs model='camera'"):
        LabelModel(pixels=True)


@pytest.fixture(scope="module")
def env():
    e = gym.make(
        "ringrail/RingRail-v0",
        action_mode="pose",
        max_episode_steps=150,
        render_mode="rgb_array",
        width=160,
        height=120,
    )
    yield e
    e.close()


@pytest.mark.slow
def test_both_labels_stored_and_demos_unchanged(env, tmp_path):
    camera = {"model": "camera", "latency": 0.2, "miss_rate": 0.2}
    physics = collect_demos(env, ScriptedTeleoperator.from_preset("novice"), 2, seed=0)
    seen = collect_demos(env, ScriptedTeleoperator.from_preset("novice"), 2, seed=0, labels=camera)
    assert seen.meta["labels"] == LabelModel.from_spec(camera).to_dict()
    for a, b in zip(physics, seen):
        assert a.observed_contact is None and b.observed_contact is not None
        np.testing.assert_array_equal(a.contact, b.contact)  # same demonstration
        np.testing.assert_array_equal(a.pose, b.pose)
        assert b.contact.any() and not np.array_equal(b.observed_contact, b.contact)
    # Applying the model afterwards gives the labels collected with it.
    assert apply_label_model(physics, camera) == seen
    save_demos(seen, tmp_path / "s.h5")
    assert load_demos(tmp_path / "s.h5") == seen
    relabelled = seen.with_observed_labels()
    np.testing.assert_array_equal(relabelled[0].contact, seen[0].observed_contact)


@pytest.mark.slow
def test_pixel_labels_see_the_rendered_led(env):
    model = {"model": "camera", "fps": 25.0, "latency": 0.0, "pixels": True}
    ds = collect_demos(env, ScriptedTeleoperator.from_preset("novice"), 1, seed=1, labels=model)
    d = ds[0]
    assert d.contact.any()
    # The LED is in plain view of the overhead camera: the pixels agree with the physics
    # label of each frame's step on (nearly) every step.
    same = apply_label_model(ds, {**model, "pixels": False})[0].observed_contact
    assert np.mean(d.observed_contact == same) > 0.95
    with pytest.raises(InvalidParameterError, match="pixel label model"):
        apply_label_model(ds, model)


def test_pixel_labels_need_a_rendering_env():
    e = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=5)
    try:
        with pytest.raises(InvalidParameterError, match="render_mode='rgb_array'"):
            collect_demos(
                e,
                ScriptedTeleoperator.from_preset("novice"),
                1,
                seed=0,
                labels={"model": "camera", "pixels": True},
            )
    finally:
        e.close()


def test_collect_cli_with_camera_labels_and_a_failure_mode(tmp_path, capsys):
    from ringrail.cli import main

    out = tmp_path / "c.h5"
    argv = [
        "collect",
        "--operator",
        "expert",
        "--failure-modes",
        "drift_into_wire",
        "--n",
        "1",
        "--max-steps",
        "30",
        "--labels",
        "camera",
        "--label-latency",
        "0.2",
        "--label-miss-rate",
        "0.1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    ds = load_demos(out)
    assert ds.meta["labels"] == LabelModel("camera", latency=0.2, miss_rate=0.1).to_dict()
    assert ds.meta["operator"]["params"]["failure_modes"] == ["drift_into_wire"]
    assert ds[0].observed_contact is not None
    assert main(["collect", "--labels", "camera", "--label-miss-rate", "2", "--out", str(out)]) == 2
    assert "expected a number in [0, 1]" in capsys.readouterr().err


def test_with_observed_labels_records_the_swap():
    rng = np.random.default_rng(0)
    demos = [make_demo(rng, n=20, contact_at=(2, 5)) for _ in range(2)]
    seen = [
        Demonstration(**{**d.arrays(), "observed_contact": np.zeros(20, bool)}, meta=d.meta)
        for d in demos
    ]
    ds = DemoSet(seen, meta={"labels": {"model": "camera"}})
    rig = ds.with_observed_labels()
    assert rig.meta["labels"] == {"model": "camera", "contact_is_observed": True}
    assert not rig.failures and rig[0].observed_contact is None
    with pytest.raises(ValueError, match=r"demos\[0\] has no observed_contact"):
        DemoSet(demos).with_observed_labels()
