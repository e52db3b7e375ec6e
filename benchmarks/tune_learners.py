"""Same-budget tuning of each learner's main hyper-parameters on development data.

Every learner gets the same number of candidate settings (its defaults plus
``budget - 1`` alternatives of its main hyper-parameters, listed in ``CANDIDATES``) and
each is scored on the same development seeds and rails, by rollout on the simulated PSM
(successes; ties broken by the median minimum clearance). The best setting per learner
is printed beside its defaults; report the test-split figures of both
(``bench_failures.py --learner ...``), never the development score.

Usage::

    python benchmarks/tune_learners.py --seeds 6 --jobs 2          # seeds 0-5 (development)
    python benchmarks/tune_learners.py --seeds 4 --rails default planar:medium:2 omega:easy:3
    # the same in chunks (one rail each, --json), then the score over all of them:
    python benchmarks/tune_learners.py --summarise /tmp/tune_*.json

Development split (see docs/learners.md, "Protocol"): seeds 0-999, the default rail and
the named development rails ``planar:medium:2`` and ``omega:easy:3`` (earlier sessions:
``RailSpec.random`` rails 3 and 7).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _ring_cache import RingScenario, rail_arg
from bench_failures import SCENARIOS, run

# Defaults first; the same number of candidates for every learner.
CANDIDATES = {
    "gmm": [
        {},
        {"selection": "bic", "max_components": 40},  # the default before "reproduction"
        {"n_components": 40},
        {"n_components": 60},
    ],
    "tlfsd": [{}, {"k_elastic": 1e-3}, {"k_elastic": 1e-1}, {"max_repulsion": 0.5}],
    "proposed": [{}, {"margin": 0.001}, {"margin": 0.002}, {"alpha3": 100.0}],
}


def _rail(text: str) -> int | str | None:
    return None if text == "default" else rail_arg(text)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--seeds", type=int, default=6)
    p.add_argument(
        "--scenarios", nargs="+", default=["study", "mix5", "novice"], choices=sorted(SCENARIOS)
    )
    p.add_argument(
        "--rails",
        nargs="+",
        type=_rail,
        default=None,
        help="RailSpec.random seeds, rail names such as planar:medium:2, or 'default' (the "
        "built-in rail, also used when omitted)",
    )
    p.add_argument("--budget", type=int, default=4, help="settings per learner (defaults included)")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument(
        "--cache", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "ringrail_demo_cache")
    )
    p.add_argument("--json", default=None, help="write the records here (atomically)")
    p.add_argument(
        "--summarise",
        nargs="+",
        default=None,
        metavar="JSON",
        help="score the records of earlier --json outputs (chunks of one tuning run, e.g. "
        "one per rail) instead of running",
    )
    args = p.parse_args(argv)
    if args.summarise:
        records, learners = [], {}
        for path in args.summarise:
            with open(path) as f:
                chunk = json.load(f)
            records += chunk["records"]
            learners.update(chunk["learners"])
        print(f"{len(records)} records from {len(args.summarise)} file(s)")
        summarise(records, learners)
        return 0
    if args.first_seed + args.seeds > 1000:
        p.error("tuning uses development seeds only (0-999)")
    if not 1 <= args.budget <= min(len(c) for c in CANDIDATES.values()):
        p.error(f"--budget must be in 1..{min(len(c) for c in CANDIDATES.values())}")
    learners = {}
    for name, cands in CANDIDATES.items():
        for i, kw in enumerate(cands[: args.budget]):
            learners[f"{name}#{i}"] = {"name": name, "kwargs": kw}
    rails = args.rails or [None]
    scenarios = [RingScenario(**SCENARIOS[s], rail_seed=r) for r in rails for s in args.scenarios]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    records = run(scenarios, seeds, learners, args.cache, args.jobs)
    print(
        f"development seeds {seeds[0]}-{seeds[-1]}, scenarios {[s.label for s in scenarios]}, "
        f"budget {args.budget} settings per learner, wall {time.perf_counter() - t0:.0f} s"
    )
    best = summarise(records, learners)
    if args.json:
        from ringrail._atomic import atomic_write_text

        atomic_write_text(
            args.json,
            json.dumps({"records": records, "learners": learners, "best": best}),
        )
    return 0


def summarise(records: list[dict], learners: dict[str, dict]) -> dict[str, dict]:
    """Print each setting's development score; returns the best kwargs per learner.

    A setting scores (successes, median minimum clearance); the better tuple wins, the
    earlier setting (the defaults first) on a tie.
    """
    best: dict[str, tuple] = {}
    for label, spec in learners.items():
        rs = [r for r in records if r["label"] == label]
        ok = sum(r["success"] for r in rs)
        clr = sorted(r["min_clearance"] for r in rs)
        score = (ok, clr[len(clr) // 2])
        print(
            f"  {label:12s} {json.dumps(spec['kwargs']):32s} {ok:.0f}/{len(rs)}  "
            f"median min clearance {1e3 * score[1]:.2f} mm"
        )
        name = spec["name"]
        if name not in best or score > best[name][0]:
            best[name] = (score, spec["kwargs"])
    print("defaults vs tuned (development score):")
    for name, (score, kw) in best.items():
        print(f"  {name}: tuned {json.dumps(kw)} ({score[0]:.0f} successes)")
    return {k: v[1] for k, v in best.items()}


if __name__ == "__main__":
    raise SystemExit(main())
