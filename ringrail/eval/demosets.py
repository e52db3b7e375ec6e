"""Demonstration sets for one seed: collected from an operator, or assembled to a mix.

``collect`` runs a teleoperator with its own time limit; :func:`mixed_demo_set` assembles
a set with exactly k failed demonstrations of n (see :mod:`ringrail.eval.sweep` for the
protocol). Both draw every random number from the seed they are given, through
:func:`subseed`, so that a seed's demonstrations do not depend on anything else.
"""

from __future__ import annotations

import numpy as np

from ringrail.errors import InvalidParameterError, MixError

__all__ = [
    "FALLBACK_FAILED",
    "FALLBACK_SUCCESS",
    "MixError",
    "collect",
    "mixed_demo_set",
    "subseed",
]

_TAGS = {"demos": 1, "env": 2, "learner": 3, "pool": 4}


def subseed(seed: int, tag: str, index: int = 0) -> int:
    """A 32-bit seed for one component (``tag``) of one evaluation seed.

    Args:
        seed: the evaluation seed, >= 0.
        tag: ``"demos"``, ``"env"``, ``"learner"`` or ``"pool"``.
        index: e.g. the learner's position, to separate streams of one kind.
    """
    if tag not in _TAGS:
        raise InvalidParameterError(f"tag must be one of {sorted(_TAGS)!r}, got {tag!r}")
    return int(np.random.SeedSequence([int(seed), _TAGS[tag], int(index)]).generate_state(1)[0])


def collect(env, operator, n: int, seed: int):
    """``collect_demos`` with the operator's own time limit (``suggested_steps``)."""
    from ringrail.demos import collect_demos

    u = env.unwrapped
    budget = (
        operator.suggested_steps(u.rail, u.dt) if hasattr(operator, "suggested_steps") else None
    )
    return collect_demos(env, operator, n, seed=seed, max_steps=budget)


FALLBACK_SUCCESS = "expert"
FALLBACK_FAILED = "novice"


def _collect_until(
    env,
    operator,
    want_succ: int,
    want_fail: int,
    max_pool: int,
    seed: int,
    succ: list,
    fail: list,
    start_index: int,
) -> int:
    i = 0
    while (len(succ) < want_succ or len(fail) < want_fail) and i < max_pool:
        (demo,) = list(collect(env, operator, 1, seed=subseed(seed, "pool", start_index + i)))
        (fail if demo.failed else succ).append((start_index + i, demo))
        i += 1
    return i


def mixed_demo_set(
    env, operator: str, n: int, n_failed: int, seed: int, max_pool: int | None = None
):
    """A demonstration set with exactly ``n_failed`` failed demonstrations of ``n``.

    Args:
        env: the environment to collect in.
        operator: teleoperator preset for the pool.
        n: set size.
        n_failed: failed demonstrations wanted, 0..n.
        seed: seed of the pool (operator and resets).
        max_pool: demonstrations collected with ``operator`` at most (default 6 n).

    Returns:
        (DemoSet, info) where info records the pool size and how many demonstrations came
        from the fallback presets.
    """
    from ringrail.demos import DemoSet, ScriptedTeleoperator

    if not 0 <= n_failed <= n:
        raise InvalidParameterError(f"n_failed must be in [0, {n}], got {n_failed!r}")
    max_pool = 6 * n if max_pool is None else max_pool
    want_succ, want_fail = n - n_failed, n_failed
    succ: list = []
    fail: list = []
    op = ScriptedTeleoperator.from_preset(operator, random_state=subseed(seed, "demos"))
    pool = _collect_until(env, op, want_succ, want_fail, max_pool, seed, succ, fail, 0)
    info = {
        "n_failed": n_failed,
        "operator": operator,
        "pool": pool,
        "pool_failed": len(fail),
        "fallback_success": 0,
        "fallback_failed": 0,
    }
    if len(succ) < want_succ:
        before = len(succ)
        # The expert is used only for what the operator could not supply; a separate list
        # keeps these behind every demonstration of the requested operator.
        extra_s: list = []
        fb = ScriptedTeleoperator.from_preset(
            FALLBACK_SUCCESS, random_state=subseed(seed, "demos", 1)
        )
        _collect_until(env, fb, want_succ - before, 0, 6 * n, seed, extra_s, [], 10_000)
        succ += extra_s
        info["fallback_success"] = min(len(extra_s), want_succ - before)
    if len(fail) < want_fail:
        before = len(fail)
        extra_f: list = []
        fb = ScriptedTeleoperator.from_preset(
            FALLBACK_FAILED, random_state=subseed(seed, "demos", 2)
        )
        _collect_until(env, fb, 0, want_fail - before, 6 * n, seed, [], extra_f, 20_000)
        fail += extra_f
        info["fallback_failed"] = min(len(extra_f), want_fail - before)
    chosen = succ[:want_succ] + fail[:want_fail]
    if len(chosen) < n:
        raise MixError(
            f"could not assemble {n_failed}/{n} failed demonstrations (seed {seed}): "
            f"{len(succ)} successful, {len(fail)} failed collected"
        )
    chosen.sort(key=lambda item: item[0])
    demos = [d for _, d in chosen]
    return DemoSet(demos, meta=_set_meta(env, operator, seed, info)), info


def _set_meta(env, operator, seed, info) -> dict:
    u = env.unwrapped
    meta = {"env_id": "ringrail/RingRail-v0", "operator": operator, "seed": int(seed), "mix": info}
    spec = getattr(u, "rail_spec", None)
    if spec is not None and hasattr(spec, "to_dict"):
        meta["rail_spec"] = spec.to_dict()
    return meta
