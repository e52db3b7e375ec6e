"""Benchmark demonstration collection: speed, and the outcome mix of an operator preset.

Timing (demonstrations per minute, real-time factor, wall time of an n-demo set)::

    taskset -c 0 python benchmarks/bench_collect.py --operator study --n 5 --repeats 3

Outcome mix over seeds (failed demos per set, clearance, where contacts happen)::

    python benchmarks/bench_collect.py --mix --operator study --n 5 --seeds 20

The effect of a failure mode added to a preset::

    python benchmarks/bench_collect.py --mix --operator expert --failure-modes drift_into_wire

Target (issue 3): the 5-demo study set in under 10 s on one core.
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import time

import gymnasium as gym
import numpy as np

import ringrail
from ringrail.demos import FAILURE_MODES, OPERATOR_PRESETS, ScriptedTeleoperator, collect_demos
from ringrail.demos.analysis import contact_localisation


def _make_env(operator: ScriptedTeleoperator):
    env = gym.make("ringrail/RingRail-v0", action_mode="pose")
    budget = operator.suggested_steps(env.unwrapped.rail, env.unwrapped.dt)
    env.close()
    return gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=budget)


def _machine() -> str:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (
        f"ringrail {ringrail.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}, "
        f"cores usable by this process: {cores}"
    )


def timing(args: argparse.Namespace) -> None:
    env = _make_env(ScriptedTeleoperator.from_preset(args.operator))
    # Warm-up (caches, first-call overheads) outside the timing.
    collect_demos(
        env, ScriptedTeleoperator.from_preset(args.operator), 1, seed=10_000, max_steps=25
    )
    walls, sims, steps, failed = [], [], [], []
    for r in range(args.repeats):
        op = ScriptedTeleoperator.from_preset(args.operator)
        t0 = time.perf_counter()
        ds = collect_demos(env, op, args.n, seed=args.seed + r)
        walls.append(time.perf_counter() - t0)
        sims.append(sum(d.duration for d in ds))
        steps.append(sum(len(d) for d in ds))
        failed.append(len(ds.failures))
    env.close()
    w = np.array(walls)
    print(_machine())
    print(
        f"operator {args.operator!r}: {args.repeats} sets of {args.n} demonstrations, seeds "
        f"{args.seed}..{args.seed + args.repeats - 1}"
    )
    for r in range(args.repeats):
        print(
            f"  set {r}: {walls[r]:6.2f} s wall, {sims[r]:6.1f} s simulated, {steps[r]} steps, "
            f"{failed[r]} failed"
        )
    print(
        f"wall time per {args.n}-demo set : {w.mean():.2f} s (min {w.min():.2f}, max {w.max():.2f})"
    )
    print(f"demonstrations per minute    : {60 * args.n / w.mean():.1f}")
    print(
        f"real-time factor             : {np.sum(sims) / w.sum():.1f}x "
        f"({np.sum(steps) / w.sum():.0f} control steps/s)"
    )


def mix(args: argparse.Namespace) -> None:
    op = ScriptedTeleoperator.from_preset(args.operator, failure_modes=tuple(args.failure_modes))
    env = _make_env(op)
    rail = env.unwrapped.rail
    per_set, all_demos = [], []
    t0 = time.perf_counter()
    for seed in range(args.seed, args.seed + args.seeds):
        ds = collect_demos(env, op, args.n, seed=seed)
        per_set.append(len(ds.failures))
        all_demos.extend(ds)
    wall = time.perf_counter() - t0
    env.close()
    from ringrail.demos import DemoSet

    every = DemoSet(all_demos)
    loc = contact_localisation(every, rail)
    mc = np.array([d.min_clearance for d in every]) * 1e3
    hist = collections.Counter(per_set)
    n_sets = len(per_set)
    mixed = sum(1 for f in per_set if 0 < f < args.n)
    print(_machine())
    print(
        f"operator {op.name!r}: {n_sets} seeds ({args.seed}..{args.seed + n_sets - 1}) x {args.n} "
        f"demonstrations, {wall:.1f} s wall"
    )
    print(f"failed per set       : {per_set}")
    print(
        "sets by failed count : "
        + ", ".join(f"{k} failed: {hist.get(k, 0)}" for k in range(args.n + 1))
    )
    print(f"sets with a mix      : {mixed} of {n_sets} (1..{args.n - 1} failed)")
    print(
        f"failed demos         : {len(every.failures)} of {len(every)} "
        f"({100 * len(every.failures) / len(every):.0f} %)"
    )
    print(f"reached the end      : {sum(d.completed for d in every)} of {len(every)}")
    print(f"duration (s)         : mean {np.mean([d.duration for d in every]):.1f}")
    print(
        f"min clearance (mm)   : median {np.median(mc):.2f}, 10th pct {np.percentile(mc, 10):.2f}, "
        f"90th pct {np.percentile(mc, 90):.2f}"
    )
    print(f"contact steps        : {100 * every.summary()['contact_fraction']:.2f} %")
    print(
        f"hard places          : {100 * loc['hard_fraction']:.0f} % of the task segment "
        f"(curvature > 60/m or centred clearance < 85 % of nominal)"
    )
    if np.isnan(loc["share_in_hard"]):
        print("contacts in hard places: no contacts")
    else:
        print(
            f"contacts in hard places: {100 * loc['share_in_hard']:.0f} % of contact steps, "
            f"{100 * loc['onset_share_in_hard']:.0f} % of the {loc['n_onsets']} contact onsets; "
            "contact rate "
            f"hard {100 * loc['contact_rate_hard']:.2f} % vs easy "
            f"{100 * loc['contact_rate_easy']:.2f} % of steps"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--operator", choices=sorted(OPERATOR_PRESETS), default="study")
    parser.add_argument("--n", type=int, default=5, help="demonstrations per set")
    parser.add_argument("--repeats", type=int, default=3, help="timing: sets timed (seeds seed..)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument(
        "--mix", action="store_true", help="report the outcome mix instead of timing"
    )
    parser.add_argument("--seeds", type=int, default=20, help="mix: number of seeds (sets)")
    parser.add_argument(
        "--failure-modes",
        nargs="*",
        default=[],
        choices=sorted(FAILURE_MODES),
        help="mix: failure modes added to the preset",
    )
    args = parser.parse_args()
    (mix if args.mix else timing)(args)


if __name__ == "__main__":
    main()
