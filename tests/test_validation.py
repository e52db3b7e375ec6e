"""ringrail._validation: every constraint kind, bool refusal, NaN/inf, messages."""

from __future__ import annotations

import math
import numbers
from fractions import Fraction

import numpy as np
import pytest

from ringrail._validation import (
    Interval,
    Options,
    StrOptions,
    check_array,
    check_bool,
    check_random_state,
    check_scalar,
    validate_params,
)
from ringrail.errors import InvalidParameterError, RingRailError

Integral, Real = numbers.Integral, numbers.Real


def test_error_is_ringrail_value_and_type_error():
    with pytest.raises(InvalidParameterError) as info:
        validate_params({"n": -1}, {"n": [Interval(Integral, 0, None)]})
    assert isinstance(info.value, RingRailError)
    assert isinstance(info.value, ValueError) and isinstance(info.value, TypeError)


@pytest.mark.parametrize(
    "interval,inside,outside",
    [
        (Interval(Integral, 1, 3, closed="both"), [1, 2, 3, np.int64(2)], [0, 4, 2.0]),
        (Interval(Integral, 1, 3, closed="left"), [1, 2], [3]),
        (Interval(Integral, 1, 3, closed="right"), [2, 3], [1]),
        (Interval(Integral, 1, 3, closed="neither"), [2], [1, 3]),
        (Interval(Real, 0, 1), [0, 0.5, 1, np.float32(0.25), Fraction(1, 2)], [-1e-12, 1.0001]),
        (Interval(Real, 0, None, closed="neither"), [1e-300, 1e300], [0, -1.0, math.inf]),
        (Interval(Real, None, None), [-1e300, 0.0, 3], [math.nan, math.inf, -math.inf]),
        (Interval(Integral, 0, None), [0, 10**400], [-(10**400)]),
    ],
)
def test_interval_bounds(interval, inside, outside):
    for v in inside:
        assert interval.is_satisfied_by(v), (interval, v)
    for v in outside:
        assert not interval.is_satisfied_by(v), (interval, v)


def test_interval_refuses_bools_strings_and_nan():
    iv = Interval(Real, None, None)
    for v in (True, False, np.bool_(True), "1", None, [1.0], math.nan, np.float64("nan")):
        assert not iv.is_satisfied_by(v), v


def test_interval_inf_only_on_an_unbounded_side_when_allowed():
    assert Interval(Real, 0, None, allow_inf=True).is_satisfied_by(math.inf)
    assert not Interval(Real, 0, None, allow_inf=True).is_satisfied_by(-math.inf)
    assert Interval(Real, None, 0, allow_inf=True).is_satisfied_by(-math.inf)
    assert not Interval(Real, 0, 1, allow_inf=True).is_satisfied_by(math.inf)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(type=Real, left=0, right=1, closed="open"), "closed must be"),
        (dict(type=float, left=0, right=1), "numbers.Integral or numbers.Real"),
        (dict(type=Real, left=2, right=1), "above its right bound"),
    ],
)
def test_malformed_interval_is_refused(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        Interval(**kwargs)


def test_interval_descriptions():
    assert str(Interval(Integral, 1, None, closed="left")) == "an int in the range [1, inf)"
    assert str(Interval(Real, 0, 1, closed="right")) == "a finite number in the range (0, 1]"
    assert str(Interval(Real, None, 0.5, closed="neither")) == (
        "a finite number in the range (-inf, 0.5)"
    )
    assert str(Interval(Integral, 1, 1_000_000)) == "an int in the range [1, 1000000]"
    assert str(Interval(Real, 0.0, 1e6)) == "a finite number in the range [0, 1000000]"
    assert str(Interval(Real, 1e-6, None)) == "a finite number in the range [1e-06, inf)"
    assert str(Interval(Real, None, None)) == "a finite number"


def test_options_and_str_options():
    opts = StrOptions({"hinge", "paper"})
    assert opts.is_satisfied_by("hinge") and opts.is_satisfied_by(np.str_("paper"))
    assert not opts.is_satisfied_by("Hinge") and not opts.is_satisfied_by(None)
    assert not opts.is_satisfied_by(["hinge"])  # unhashable: refused, not an error
    ints = Options(Integral, {1, 2})
    assert ints.is_satisfied_by(1) and ints.is_satisfied_by(np.int32(2))
    assert not ints.is_satisfied_by(True)  # True == 1, but a bool is no int option
    assert Options(bool, {True}).is_satisfied_by(True)
    assert str(opts) == "one of 'hinge', 'paper'"


def test_validate_params_every_constraint_kind():
    constraints = {
        "n": [Interval(Integral, 1, None, closed="left"), StrOptions({"bic"})],
        "margin": [Interval(Real, 0, None, closed="left"), None],
        "flag": ["boolean"],
        "rs": ["random_state"],
        "x": ["array-like"],
        "fn": ["callable"],
        "kind": [dict],
    }
    good = dict(
        n="bic",
        margin=None,
        flag=np.bool_(False),
        rs=np.random.SeedSequence(1),
        x=np.zeros(3),
        fn=len,
        kind={},
    )
    validate_params(good, constraints)
    validate_params(dict(good, n=3, margin=0.0, flag=True, rs=None, x=[1, 2]), constraints)
    bad = {
        "n": 0,
        "margin": -0.1,
        "flag": 1,
        "rs": True,
        "x": "abc",
        "fn": 3,
        "kind": [],
    }
    for name, value in bad.items():
        with pytest.raises(InvalidParameterError) as info:
            validate_params(dict(good, **{name: value}), constraints, caller="Learner")
        msg = str(info.value)
        assert msg.startswith(f"Learner: {name} must be "), msg
        assert msg.endswith(f"got {value!r}"), msg


def test_message_lists_every_alternative():
    with pytest.raises(InvalidParameterError) as info:
        validate_params(
            {"n_components": 0.5},
            {"n_components": [Interval(Integral, 1, None), StrOptions({"bic"}), None]},
        )
    assert str(info.value) == (
        "n_components must be an int in the range [1, inf), one of 'bic' or None, got 0.5"
    )


def test_type_constraint_refuses_bool_for_numbers():
    validate_params({"a": 3}, {"a": [int]})
    for t in (int, float, Real, Integral):
        with pytest.raises(InvalidParameterError, match="must be an instance of"):
            validate_params({"a": True}, {"a": [t]})


def test_unconstrained_and_no_validation_parameters_are_skipped():
    validate_params({"free": object(), "skip": object()}, {"skip": "no_validation"})


@pytest.mark.parametrize(
    "constraints,match",
    [
        ({"a": ["boolen"]}, "unknown constraint 'boolen' for parameter 'a'"),
        ({"a": [3]}, "invalid constraint 3 for parameter 'a'"),
        ({"a": Interval(Real, 0, 1)}, "must be a list of constraints"),
    ],
)
def test_malformed_declarations_fail_even_when_the_value_is_fine(constraints, match):
    with pytest.raises(InvalidParameterError, match=match):
        validate_params({"a": True}, constraints)


def test_check_scalar_returns_python_numbers():
    v = check_scalar(np.int64(4), "n", Integral, min_val=1)
    assert v == 4 and type(v) is int
    f = check_scalar(np.float32(0.5), "alpha", min_val=0, max_val=1)
    assert type(f) is float and f == 0.5
    assert check_scalar(None, "tol", allow_none=True) is None
    assert check_scalar(math.inf, "tol", min_val=0, allow_inf=True) == math.inf


@pytest.mark.parametrize(
    "value,kwargs,match",
    [
        (True, {}, r"alpha must be a finite number, got True"),
        (
            math.nan,
            {"min_val": 0},
            r"alpha must be a finite number in the range \[0, inf\), got nan",
        ),
        (math.inf, {"min_val": 0}, r"got inf"),
        ("0.5", {}, r"got '0.5'"),
        (0.0, {"min_val": 0, "closed": "neither"}, r"\(0, inf\), got 0.0"),
        (None, {}, r"alpha must be a finite number, got None"),
        (2.5, {"target_type": Integral}, r"alpha must be an int, got 2.5"),
    ],
)
def test_check_scalar_messages_name_the_parameter(value, kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        check_scalar(value, "alpha", **kwargs)


def test_check_bool():
    assert check_bool(np.bool_(True), "flag") is True
    for v in (0, 1, "yes", None, 1.0):
        with pytest.raises(InvalidParameterError, match=f"flag must be a bool, got {v!r}"):
            check_bool(v, "flag")


def test_check_random_state():
    gen = np.random.default_rng(0)
    assert check_random_state(gen) is gen
    a = check_random_state(7).random(3)
    assert np.array_equal(a, np.random.default_rng(7).random(3))
    assert np.array_equal(a, check_random_state(np.int16(7)).random(3))
    ss = np.random.SeedSequence(11)
    assert np.array_equal(
        check_random_state(ss).random(2),
        np.random.default_rng(np.random.SeedSequence(11)).random(2),
    )
    assert isinstance(check_random_state(None), np.random.Generator)
    for bad in (True, False, np.bool_(True), -1, 1.0, "0", np.random.RandomState(0)):
        with pytest.raises(InvalidParameterError, match=r"^seed must be None, a non-negative int"):
            check_random_state(bad, "seed")


def test_check_array_converts_and_checks():
    x = check_array([[1, 2, 3, 4, 5, 6, 7]], "pose", shape=(None, 7))
    assert x.dtype == np.float64 and x.shape == (1, 7)
    same = np.zeros((2, 7))
    assert check_array(same, "pose") is same
    assert check_array(np.array([1, 2], dtype=object), "x").dtype == np.float64
    assert check_array(np.array([True, False]), "x").tolist() == [1.0, 0.0]
    assert check_array([np.nan], "x", finite=False).shape == (1,)


@pytest.mark.parametrize(
    "x,kwargs,match",
    [
        ([1j, 2], {}, "pose must be real, got a complex array"),
        (["a", "b"], {}, "pose must be numeric, got an array of dtype <U1"),
        ([None, 1.0], {}, "pose must be numeric, got an array of dtype object"),
        ([[1, 2], [3]], {}, "pose must be a rectangular array"),
        (np.zeros((2, 3)), {"ndim": 1}, r"pose must be 1-dimensional, got shape \(2, 3\)"),
        (np.zeros((2, 6)), {"shape": (None, 7)}, r"pose must have shape \(any, 7\), got \(2, 6\)"),
        (np.zeros(7), {"shape": (None, 7)}, r"must have shape \(any, 7\), got \(7,\)"),
        (np.zeros((1, 7)), {"min_rows": 2}, "pose must have at least 2 rows, got 1"),
        (3.0, {"min_rows": 1}, "pose must have at least 1 rows, got 0"),
        ([[0.0, 1.0], [np.inf, 0.0]], {}, r"pose must be finite, got inf at index \(1, 0\)"),
        ([0.0, np.nan], {}, r"pose must be finite, got nan at index \(1,\)"),
    ],
)
def test_check_array_refusals_name_the_argument(x, kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        check_array(x, "pose", **kwargs)


@pytest.mark.parametrize("name", ["gmm", "tlfsd", "proposed"])
def test_learners_declare_constraints_of_their_own_parameters(name):
    # A constraint under a misspelt name would silently check nothing.
    from ringrail.learners import get_learner_factory

    cls = get_learner_factory(name)
    params = cls().get_params(deep=False)
    assert set(cls._parameter_constraints) <= set(params)
    # Every default satisfies its declaration, and a bool is refused wherever a number is.
    validate_params(params, cls._parameter_constraints)
    for param, accepted in cls._parameter_constraints.items():
        if any(isinstance(c, Interval) for c in accepted):
            with pytest.raises(InvalidParameterError, match=f"{cls.__name__}: {param} must be"):
                cls(**{param: True})._validate_params()
