"""How hard is each rail family at each level? Demo failure rate and learner agreement.

For every family and level, a few rails (test seeds, >= 1000 by default: the families
were designed on seeds 0-999) get demonstrations from the scripted ``study`` operator
(the preset the evaluation uses); a demonstration fails if the ring touches the wire
at any step. With ``--learners``, the evaluation protocol (:func:`ringrail.eval.evaluate.
evaluate_seed`: 5 demonstrations, fit, roll out on the PSM) is also run on each rail,
and each learner's success count is printed, to see whether the learners disagree.

Prints one table row per family and level::

    nice -n 5 python benchmarks/bench_rail_difficulty.py --rails 3 --demos 10
    nice -n 5 python benchmarks/bench_rail_difficulty.py --rails 3 --levels hard --learners
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def rail_interval(rates: list[float], n_boot: int = 2000) -> tuple[float, float]:
    """95 % bootstrap interval of the mean failure rate, resampling whole rails.

    Demonstrations on one rail are not independent (a rail with one bad bend fails
    most of its demos), so the rails are the units resampled.
    """
    rates_arr = np.asarray(rates, dtype=float)
    rng = np.random.default_rng(0)
    means = rates_arr[rng.integers(0, len(rates_arr), (n_boot, len(rates_arr)))].mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", nargs="*", default=None)
    p.add_argument("--levels", nargs="*", default=["easy", "medium", "hard"])
    p.add_argument("--rails", type=int, default=3, help="rails per family and level")
    p.add_argument(
        "--first-seed", type=int, default=1000, help="rail seeds are first..first+rails-1"
    )
    p.add_argument("--demos", type=int, default=10, help="study demonstrations per rail")
    p.add_argument(
        "--learners", action="store_true", help="also run the evaluation protocol per rail"
    )
    p.add_argument("--json", default=None, help="also write the records here")
    args = p.parse_args()

    import gymnasium as gym

    import ringrail  # noqa: F401
    from ringrail.demos import ScriptedTeleoperator, collect_demos
    from ringrail.geometry import FAMILIES, Rail, as_rail_spec

    fams = args.families or list(FAMILIES)
    rows = []
    t_all = time.perf_counter()
    for fam in fams:
        for lvl in args.levels:
            row = {
                "family": fam,
                "level": lvl,
                "demos": 0,
                "failed": 0,
                "contact_steps": 0,
                "steps": 0,
                "learners": {},
                "rails": [],
            }
            for seed in range(args.first_seed, args.first_seed + args.rails):
                name = f"{fam}:{lvl}:{seed}"
                spec = as_rail_spec(name)
                summary = Rail(spec).summary
                row["rails"].append(
                    {
                        "name": name,
                        **{
                            k: summary[k]
                            for k in (
                                "length",
                                "min_bend_radius",
                                "min_threaded_clearance",
                                "max_slope",
                                "total_twist_deg",
                            )
                        },
                    }
                )
                env = gym.make("ringrail/RingRail-v0", rail=spec, action_mode="pose")
                op = ScriptedTeleoperator.from_preset("study", random_state=seed)
                ds = collect_demos(env, op, args.demos, seed=seed)
                env.close()
                row["rails"][-1]["failed"] = sum(int(d.failed) for d in ds)
                row["rails"][-1]["demos"] = len(ds)
                for d in ds:
                    row["demos"] += 1
                    row["failed"] += int(d.failed)
                    row["contact_steps"] += int(np.sum(d.contact))
                    row["steps"] += len(d.contact)
                if args.learners:
                    from ringrail.eval.evaluate import EvalConfig, evaluate_seed

                    res = evaluate_seed(EvalConfig(rail=spec.to_dict(), scenario=name), seed)
                    for rec in res["records"]:
                        ok = bool(rec["metrics"].get("success")) if rec["error"] is None else False
                        stat = row["learners"].setdefault(rec["learner"], [0, 0])
                        stat[0] += int(ok)
                        stat[1] += 1
            rows.append(row)
            lo, hi = rail_interval([r["failed"] / r["demos"] for r in row["rails"]])
            lrn = "  ".join(f"{k} {v[0]}/{v[1]}" for k, v in row["learners"].items())
            rate = 100 * row["failed"] / max(row["demos"], 1)
            print(
                f"{fam:8s} {lvl:6s} demos failed {row['failed']:3d}/{row['demos']:3d} "
                f"({rate:5.1f} %, rails' 95 % interval {100 * lo:4.1f}-{100 * hi:4.1f}), "
                f"contact steps {100 * row['contact_steps'] / max(row['steps'], 1):5.2f} %  {lrn}",
                flush=True,
            )
    print(
        f"rail seeds {args.first_seed}..{args.first_seed + args.rails - 1}, "
        f"{args.demos} study demos per rail, load {os.getloadavg()[0]:.1f} "
        f"({os.cpu_count()} cores), {time.perf_counter() - t_all:.0f} s"
    )
    if args.json:
        from ringrail._atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
