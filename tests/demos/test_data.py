"""Validation and derived quantities of Demonstration / DemoSet."""

from __future__ import annotations

import numpy as np
import pytest

from ringrail.demos import Demonstration, DemoSet

from .helpers import make_demo, make_set


def _kwargs(n=5):
    return dict(
        t=0.1 * np.arange(1, n + 1),
        pose=np.tile([0, 0, 0, 1, 0, 0, 0.0], (n, 1)),
        qpos=np.zeros((n, 6)),
        action=np.zeros((n, 7)),
        contact=np.zeros(n, bool),
        clearance=np.full(n, 1e-3),
        progress=np.linspace(0, 1, n),
    )


def test_valid_and_derived():
    kw = _kwargs()
    kw["contact"] = np.array([0, 1, 1, 0, 1], bool)
    kw["clearance"] = np.array([1e-3, -1e-4, -2e-4, 5e-4, 0.0])
    d = Demonstration(**kw, meta={"outcome": "terminated"})
    assert len(d) == 5 and d.failed and d.completed
    assert d.contact_fraction == pytest.approx(0.6)
    assert d.min_clearance == pytest.approx(-2e-4)
    assert d.duration == pytest.approx(0.5)
    assert d.contact_segments() == [(1, 3), (4, 5)]
    assert not d.pose.flags.writeable


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("pose", np.zeros((5, 7)), "quaternions must be unit"),
        ("pose", np.zeros((5, 6)), r"pose must have shape \(T, 7\)"),
        ("t", np.array([0.1, 0.2, 0.2, 0.3, 0.4]), "strictly increasing"),
        ("clearance", np.array([0, np.nan, 0, 0, 0.0]), "clearance must be finite"),
        ("progress", np.array([0, 0.5, 1.2, 1, 1.0]), r"progress must lie in \[0, 1\]"),
        ("contact", np.array([0, 2, 0, 0, 0]), "contact must be boolean"),
        ("qpos", np.zeros((4, 6)), "qpos has 4 rows but t has 5"),
        ("action", "abc", "action must be a numeric array"),
    ],
)
def test_invalid_arrays_raise(field, value, match):
    kw = _kwargs()
    kw[field] = value
    with pytest.raises(ValueError, match=match):
        Demonstration(**kw)


def test_meta_must_be_json():
    with pytest.raises(ValueError, match="meta must be JSON-serialisable"):
        Demonstration(**_kwargs(), meta={"f": object()})
    with pytest.raises(ValueError, match="NaN"):
        Demonstration(**_kwargs(), meta={"f": float("nan")})
    with pytest.raises(ValueError, match="keys must be strings"):
        DemoSet([], meta={1: 2})


def test_demoset_sequence_and_summary():
    ds = make_set(n_demos=3)
    assert len(ds) == 3 and [len(d) for d in ds] == [30, 37, 44]
    sub = ds[1:]
    assert isinstance(sub, DemoSet) and len(sub) == 2 and sub.meta == ds.meta
    s = ds.summary()
    assert s["n_demos"] == 3 and s["n_failed"] == 2 and s["lengths"] == [30, 37, 44]
    n_contact = sum(int(d.contact.sum()) for d in ds)
    assert s["contact_fraction"] == pytest.approx(n_contact / (30 + 37 + 44))
    assert s["min_clearance"] == pytest.approx(-1e-4)
    with pytest.raises(ValueError, match=r"demos\[1\] must be a Demonstration"):
        DemoSet([ds[0], "x"])


def test_equality_is_by_value():
    a = make_demo(np.random.default_rng(5))
    b = make_demo(np.random.default_rng(5))
    c = make_demo(np.random.default_rng(6))
    assert a == b and a != c
