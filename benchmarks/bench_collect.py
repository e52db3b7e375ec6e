"""Benchmark: demonstration collection speed for an operator preset (default: study).

Prints demonstrations per minute and the real-time factor (simulated seconds per wall
second) of ``collect_demos``, the wall time of the whole n-demo set, and the outcome mix.
Run on one core, e.g.::

    taskset -c 0 python benchmarks/bench_collect.py --operator study --n 5 --repeats 3

Target (issue 3): the 5-demo study set in under 10 s on one core.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import ringrail
from ringrail.demos import OPERATOR_PRESETS, ScriptedTeleoperator, collect_demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--operator", choices=sorted(OPERATOR_PRESETS), default="study")
    parser.add_argument("--n", type=int, default=5, help="demonstrations per set")
    parser.add_argument("--repeats", type=int, default=3, help="sets timed (different seeds)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make("ringrail/RingRail-v0", action_mode="pose")
    # Warm-up (model compile, caches) outside the timing.
    collect_demos(env, ScriptedTeleoperator.from_preset(args.operator), 1, seed=10_000, max_steps=50)
    walls, sims, steps, failed, completed = [], [], [], [], []
    for r in range(args.repeats):
        op = ScriptedTeleoperator.from_preset(args.operator)
        t0 = time.perf_counter()
        ds = collect_demos(env, op, args.n, seed=args.seed + r)
        walls.append(time.perf_counter() - t0)
        sims.append(sum(d.duration for d in ds))
        steps.append(sum(len(d) for d in ds))
        failed.append(len(ds.failures))
        completed.append(sum(d.completed for d in ds))
    env.close()
    walls_a, sims_a = np.array(walls), np.array(sims)
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"ringrail {ringrail.__version__}, Python {platform.python_version()}, {platform.machine()}, "
          f"cores usable by this process: {affinity}")
    print(f"operator {args.operator!r}: {args.repeats} sets of {args.n} demonstrations (seeds {args.seed}.."
          f"{args.seed + args.repeats - 1})")
    for r in range(args.repeats):
        print(f"  set {r}: {walls[r]:6.2f} s wall, {sims[r]:6.1f} s simulated, {steps[r]} steps, "
              f"{failed[r]} failed, {completed[r]} reached the end")
    print(f"wall time per {args.n}-demo set : {walls_a.mean():.2f} s (min {walls_a.min():.2f}, max {walls_a.max():.2f})")
    print(f"demonstrations per minute    : {60 * args.n / walls_a.mean():.1f}")
    print(f"real-time factor             : {sims_a.sum() / walls_a.sum():.1f}x  "
          f"({np.sum(steps) / walls_a.sum():.0f} control steps/s)")


if __name__ == "__main__":
    main()
