"""Statistics over seeds: mean, standard deviation, confidence intervals, success rates.

* Continuous metrics: mean, sample standard deviation (ddof = 1) and a two-sided 95 %
  Student-t confidence interval of the mean, ``mean ± t_{0.975, n-1} · s / sqrt(n)``
  (``scipy.stats.t``). Non-finite values (e.g. ``rmse_demo`` when no demo succeeded) are
  left out and ``n`` says how many values were used.
* Success rate: the fraction of successful rollouts with a 95 % **Wilson score**
  interval, which, unlike the normal approximation, stays inside [0, 1] and is not
  degenerate when every rollout succeeds or every one fails (the common case here).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from scipy import stats

from ringrail.errors import InvalidParameterError

__all__ = [
    "aggregate_records",
    "describe",
    "paired_success",
    "success_rate",
    "summarise",
    "wilson_interval",
]


def summarise(values: Iterable[float], confidence: float = 0.95) -> dict[str, float]:
    """Mean, std and Student-t confidence interval of the finite values.

    Args:
        values: numbers; NaN/inf are ignored.
        confidence: two-sided level in (0, 1).

    Returns:
        dict with ``n``, ``mean``, ``std``, ``ci_low``, ``ci_high``, ``ci_half``. With no
        finite value everything but ``n`` is NaN; with one, std and the CI are NaN.
    """
    if not 0.0 < confidence < 1.0:
        raise InvalidParameterError(f"confidence must be in (0, 1), got {confidence!r}")
    x = np.asarray(list(values), dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    nan = float("nan")
    if n == 0:
        return {"n": 0, "mean": nan, "std": nan, "ci_low": nan, "ci_high": nan, "ci_half": nan}
    mean = float(x.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "std": nan, "ci_low": nan, "ci_high": nan, "ci_half": nan}
    std = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1) * std / math.sqrt(n))
    return {
        "n": n,
        "mean": mean,
        "std": std,
        "ci_low": mean - half,
        "ci_high": mean + half,
        "ci_half": half,
    }


def describe(values: Iterable[float]) -> dict[str, float | int]:
    """Mean, sample std (ddof = 1; NaN for one value), min, max and count of the finite values.

    Non-finite values (a learner that raised) are counted in ``n_failed_runs``. The 2-D
    study's tables use this; :func:`summarise` adds the confidence interval instead.
    """
    arr = np.asarray(list(values), dtype=float)
    ok = arr[np.isfinite(arr)]
    if ok.size == 0:
        return {
            "mean": float("nan"),
            "std": float("nan"),
            "min": float("nan"),
            "max": float("nan"),
            "n": 0,
            "n_failed_runs": int(arr.size),
        }
    return {
        "mean": float(ok.mean()),
        "std": float(ok.std(ddof=1)) if ok.size > 1 else float("nan"),
        "min": float(ok.min()),
        "max": float(ok.max()),
        "n": int(ok.size),
        "n_failed_runs": int(arr.size - ok.size),
    }


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Args:
        successes: number of successes, 0..n.
        n: number of trials, >= 1.
        confidence: two-sided level in (0, 1).

    Returns:
        (low, high), both in [0, 1].
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InvalidParameterError(f"n must be a positive integer, got {n!r}")
    if not isinstance(successes, (int, np.integer)) or not 0 <= successes <= n:
        raise InvalidParameterError(f"successes must be an integer in [0, {n}], got {successes!r}")
    if not 0.0 < confidence < 1.0:
        raise InvalidParameterError(f"confidence must be in (0, 1), got {confidence!r}")
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # Clip rounding noise: the interval lies in [0, 1] and always contains p itself
    # (at p = 1 the computed upper bound can come out a few ulps below 1).
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def success_rate(flags: Sequence[float], confidence: float = 0.95) -> dict[str, float]:
    """Success rate and its Wilson interval.

    Args:
        flags: per-rollout success, 0/1 (bool or float).

    Returns:
        dict with ``n``, ``successes``, ``rate``, ``ci_low``, ``ci_high``.
    """
    f = np.asarray(flags, dtype=float).ravel()
    if f.size == 0:
        raise InvalidParameterError("flags must not be empty")
    if not np.all((f == 0) | (f == 1)):
        raise InvalidParameterError(f"flags must be 0/1, got {f[(f != 0) & (f != 1)][:3]!r}")
    k, n = int(f.sum()), int(f.size)
    lo, hi = wilson_interval(k, n, confidence)
    return {"n": n, "successes": k, "rate": k / n, "ci_low": lo, "ci_high": hi}


def aggregate_records(
    records: Sequence[Mapping], metric_names: Sequence[str], group_key: str = "learner"
) -> dict[str, dict]:
    """Group per-rollout records and summarise every metric.

    Args:
        records: dicts with ``group_key`` and a ``metrics`` mapping.
        metric_names: the metrics to summarise.
        group_key: the field to group by.

    Returns:
        ``{group: {"success_rate": {...}, "metrics": {name: summarise(...)}}}`` in the
        order groups first appear.
    """
    groups: dict[str, list[Mapping]] = {}
    for rec in records:
        groups.setdefault(rec[group_key], []).append(rec)
    out: dict[str, dict] = {}
    for name, recs in groups.items():
        out[name] = {
            "success_rate": success_rate([r["metrics"]["success"] for r in recs]),
            "metrics": {m: summarise(r["metrics"][m] for r in recs) for m in metric_names},
        }
    return out


def paired_success(records: Sequence[Mapping], a: str, b: str) -> dict[str, float]:
    """Seed-paired comparison of two learners' successes (exact McNemar test).

    Both learners are scored on the same demonstrations in every seed, so the fair test
    looks only at the discordant seeds: ``a_only`` (a succeeded, b failed) and ``b_only``.
    Under "no difference" each discordant seed is a fair coin; the two-sided p-value is
    ``scipy.stats.binomtest(a_only, a_only + b_only, 0.5)``.

    Args:
        records: dicts with ``seed``, ``learner`` and ``metrics["success"]``.
        a, b: learner names.

    Returns:
        dict with ``n_pairs``, ``a_only``, ``b_only``, ``both``, ``neither``, ``p_value``
        (NaN without discordant seeds).
    """
    by = {}
    for r in records:
        by[(r.get("scenario"), r["seed"], r["learner"])] = bool(r["metrics"]["success"])
    keys = sorted({(sc, sd) for sc, sd, _ in by}, key=str)
    pairs = [
        (by[(sc, sd, a)], by[(sc, sd, b)])
        for sc, sd in keys
        if (sc, sd, a) in by and (sc, sd, b) in by
    ]
    if not pairs:
        raise InvalidParameterError(f"no seed has both learners {a!r} and {b!r}")
    a_only = sum(x and not y for x, y in pairs)
    b_only = sum(y and not x for x, y in pairs)
    both = sum(x and y for x, y in pairs)
    p = (
        float(stats.binomtest(a_only, a_only + b_only, 0.5).pvalue)
        if a_only + b_only
        else float("nan")
    )
    return {
        "n_pairs": len(pairs),
        "a_only": a_only,
        "b_only": b_only,
        "both": both,
        "neither": len(pairs) - a_only - b_only - both,
        "p_value": p,
    }
