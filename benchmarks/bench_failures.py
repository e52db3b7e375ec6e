"""Success rates of the learners on the ring task's failure scenarios, by rollout.

Scenarios (each a demonstration set of 5 per seed, built exactly as ``ringrail sweep``
builds it, see ``_ring_cache.py``): mixes k/5 failed of the ``study`` operator, the
``novice`` operator as it comes, the ``study`` operator as it comes, each on the default
rail or on ``RailSpec.random(random_state=R)``.

Usage::

    # the test split (seeds >= 1000; rails 3 and 7 were the development rails)
    python benchmarks/bench_failures.py --first-seed 1000 --seeds 20 --jobs 2 \\
        --scenarios mix5 novice mix0 mix1 mix2 mix3 mix4 --json /tmp/test.json
    python benchmarks/bench_failures.py --first-seed 1000 --seeds 10 --scenarios study \\
        --rails 11 12 13 14 15

Prints one line per scenario: successes per learner, median minimum clearance and the
failing seeds. Demonstration sets are cached in ``--cache`` (HDF5), so another learner
setting on the same seeds collects nothing again.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _ring_cache import RingScenario, rail_arg, score

SCENARIOS = {
    "study": dict(operator="study"),
    "novice": dict(operator="novice"),
    "perturbed": dict(operator="perturbed"),
    **{f"mix{k}": dict(operator="study", n_failed=k) for k in range(6)},
}


def _one(task):
    scenario, seed, learners, cache = task
    return score(scenario, seed, learners, cache)


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


def run(scenarios, seeds, learners, cache, jobs=1):
    """Score every (scenario, seed); returns the flat list of records."""
    tasks = [(sc, s, learners, cache) for sc in scenarios for s in seeds]
    if jobs == 1:
        return [r for t in tasks for r in _one(t)]
    # SIGTERM becomes SystemExit, and leaving the pool's context terminates its workers:
    # they die with this process instead of running on.
    signal.signal(signal.SIGTERM, _terminate)
    with multiprocessing.Pool(jobs) as pool:
        return [r for rs in pool.imap(_one, tasks) for r in rs]


def summary_lines(records, scenarios, labels):
    lines = []
    for sc in scenarios:
        cells = [sc.label]
        for lab in labels:
            rs = [r for r in records if r["scenario"] == sc.label and r["label"] == lab]
            ok = sum(r["success"] for r in rs)
            clr = sorted(r["min_clearance"] * 1e3 for r in rs)
            bad = [r["seed"] for r in rs if r["success"] < 1]
            err = sum(1 for r in rs if r["error"])
            cells.append(
                f"{lab} {ok:.0f}/{len(rs)} (min clr med {clr[len(clr) // 2]:.2f} mm"
                f"{', errors ' + str(err) if err else ''}; failed seeds {bad})"
            )
        lines.append(" | ".join(cells))
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--scenarios", nargs="+", default=["mix5", "novice"], choices=sorted(SCENARIOS))
    p.add_argument(
        "--rails",
        nargs="+",
        type=rail_arg,
        default=None,
        help="RailSpec.random seeds or rail names such as omega:easy:1000 "
        "(default: the built-in rail)",
    )
    p.add_argument(
        "--learner",
        action="append",
        default=None,
        metavar="LABEL=JSON",
        help='e.g. proposed=\'{"name": "proposed", "margin": 0.003}\' (repeatable; '
        "default: gmm, tlfsd, proposed with their defaults)",
    )
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument(
        "--cache", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "ringrail_demo_cache")
    )
    p.add_argument("--json", default=None, help="also write every record here (atomically)")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.first_seed < 0 or args.jobs < 1:
        p.error("--seeds and --jobs must be >= 1 and --first-seed >= 0")
    learners = {}
    for spec in args.learner or ["gmm={}", "tlfsd={}", "proposed={}"]:
        label, _, text = spec.partition("=")
        kwargs = json.loads(text or "{}")
        if not isinstance(kwargs, dict):
            p.error(f"--learner {spec!r}: the JSON must be an object")
        learners[label] = {"name": kwargs.pop("name", label), "kwargs": kwargs}
    rails = args.rails or [None]
    scenarios = [
        RingScenario(**SCENARIOS[name], rail_seed=r) for r in rails for name in args.scenarios
    ]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    records = run(scenarios, seeds, learners, args.cache, args.jobs)
    wall = time.perf_counter() - t0
    for line in summary_lines(records, scenarios, list(learners)):
        print(line)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"seeds {seeds[0]}-{seeds[-1]}, {args.jobs} job(s), wall {wall:.0f} s, "
        f"load average {load:.1f}"
    )
    if args.json:
        from ringrail._atomic import atomic_write_text

        atomic_write_text(
            args.json,
            json.dumps({"seeds": seeds, "learners": learners, "records": records}, indent=1),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
