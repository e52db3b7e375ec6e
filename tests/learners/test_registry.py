"""Registry: decorator, duplicates, unknown names, entry-point plugins."""

from __future__ import annotations

import numpy as np
import pytest

from ringrail.learners import available_learners, base, make_learner, register_learner


def test_decorator_returns_the_object_and_duplicates_raise(monkeypatch):
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))

    def factory(random_state=None, **hyper):
        return ("made", random_state, hyper)

    assert register_learner("toy")(factory) is factory
    assert "toy" in available_learners()
    assert make_learner("toy", random_state=5, a=1) == ("made", 5, {"a": 1})
    with pytest.raises(ValueError, match="already registered"):
        register_learner("toy")(factory)
    with pytest.raises(ValueError, match="already registered"):
        register_learner("gmm")(factory)


def test_unknown_name_lists_available():
    with pytest.raises(
        ValueError, match=r"unknown learner 'nope'; available: \[.*'gmm'.*'proposed'.*'tlfsd'"
    ):
        make_learner("nope")
    with pytest.raises(ValueError, match="non-empty string"):
        register_learner("")


class _FakeEntryPoint:
    def __init__(self, name, obj):
        self.name, self._obj, self.value = name, obj, f"fake:{name}"

    def load(self):
        return self._obj


def test_entry_point_plugins_are_discovered(monkeypatch):
    from ringrail.learners.gmm import GMMLearner

    class PluginLearner(GMMLearner):
        pass

    seen = {}

    def fake_entry_points(group):
        seen["group"] = group
        return [_FakeEntryPoint("plugin_gmm", PluginLearner)]

    monkeypatch.setattr(base, "entry_points", fake_entry_points)
    assert "plugin_gmm" in available_learners()
    assert seen["group"] == "ringrail.learners"
    learner = make_learner("plugin_gmm", random_state=0, max_components=3)
    assert isinstance(learner, PluginLearner) and learner.max_components == 3
    X = [np.sin(np.linspace(0, 3, 30))[:, None]] * 2
    assert learner.fit(X).reproduce(5).shape == (5, 1)


def test_broken_plugin_reports_its_name(monkeypatch):
    class Broken:
        name, value = "broken", "nowhere:thing"

        def load(self):
            raise ImportError("no module named nowhere")

    monkeypatch.setattr(base, "entry_points", lambda group: [Broken()])
    with pytest.raises(ValueError, match="'broken'.*failed to load"):
        make_learner("broken")
