"""Aggregation over seeds: t-intervals and Wilson intervals against known values."""

import math

import numpy as np
import pytest

from ringrail.eval.aggregate import (
    aggregate_records,
    paired_success,
    success_rate,
    summarise,
    wilson_interval,
)


def test_summarise_t_interval_by_hand():
    s = summarise([1.0, 2.0, 3.0, 4.0, float("nan")])
    assert s["n"] == 4
    assert s["mean"] == pytest.approx(2.5)
    sd = math.sqrt(5 / 3)
    assert s["std"] == pytest.approx(sd)
    # t_{0.975, 3} = 3.182446305284263
    assert s["ci_half"] == pytest.approx(3.182446305284263 * sd / 2)
    one = summarise([7.0])
    assert one["mean"] == 7.0 and math.isnan(one["ci_half"])
    assert summarise([])["n"] == 0


def test_wilson_known_values():
    # 0/20: upper bound z^2/(n+z^2)
    z = 1.959963984540054
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(z * z / (20 + z * z))
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(20 / (20 + z * z))
    for n in range(1, 60):  # the interval always contains the observed rate
        for k in (0, n // 3, n):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo, hi = wilson_interval(10, 20)  # symmetric about 0.5
    assert lo + hi == pytest.approx(1.0)
    assert (lo, hi) == pytest.approx((0.2993, 0.7007), abs=1e-4)


def test_success_rate_and_bad_input():
    r = success_rate([1, 0, 1, 1])
    assert r["successes"] == 3 and r["rate"] == 0.75 and r["ci_low"] < 0.75 < r["ci_high"]
    with pytest.raises(ValueError, match="flags"):
        success_rate([0.5])
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 4)


def test_aggregate_groups_by_learner():
    recs = [
        {"learner": l, "metrics": {"success": s, "x": x}}
        for l, s, x in [("a", 1, 1.0), ("b", 0, 5.0), ("a", 0, 3.0)]
    ]
    agg = aggregate_records(recs, ["x"])
    assert list(agg) == ["a", "b"]
    assert agg["a"]["success_rate"]["successes"] == 1
    assert agg["a"]["metrics"]["x"]["mean"] == pytest.approx(2.0)
    assert np.isnan(agg["b"]["metrics"]["x"]["std"])


def test_paired_success_exact_mcnemar():
    outcomes = {0: (1, 0), 1: (1, 0), 2: (1, 1), 3: (0, 0), 4: (1, 0), 5: (0, 1)}
    recs = [
        {"seed": s, "learner": n, "metrics": {"success": float(v)}}
        for s, (x, y) in outcomes.items()
        for n, v in (("a", x), ("b", y))
    ]
    p = paired_success(recs, "a", "b")
    assert (p["n_pairs"], p["a_only"], p["b_only"], p["both"], p["neither"]) == (6, 3, 1, 1, 1)
    # two-sided binomial, 3 of 4 discordant: P = 2 * (4 + 1) / 16 = 0.625
    assert p["p_value"] == pytest.approx(0.625)
    with pytest.raises(ValueError, match="no seed"):
        paired_success(recs, "a", "c")
