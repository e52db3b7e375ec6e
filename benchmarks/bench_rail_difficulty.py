"""How hard is each rail family at each level? Demo failure rate and learner agreement.

For every family and level, a few rails (test seeds, >= 1000 by default: the families
were designed on seeds 0-999) get demonstrations from the scripted ``study`` operator
(the preset the evaluation uses); a demonstration fails if the ring touches the wire
at any step. The failure rate's 95 % interval is a bootstrap over rails (the demos of
one rail share its hard places, so the rail is the unit). With ``--eval-seeds K``, the
evaluation protocol (:func:`ringrail.eval.evaluate.evaluate_seed`: 5 study
demonstrations, fit, roll out on the PSM) also runs K seeds on each rail, and each
learner's successes are printed with Wilson intervals, to see whether the learners
disagree (``--demos 0`` runs the protocol only). ``--merge A.json B.json ...`` prints
one Markdown table over the rails of several runs (e.g. chunks of seeds, or one family
per run), with a bootstrap comparison of adjacent levels.

Prints one table row per family and level::

    python benchmarks/bench_rail_difficulty.py --rails 16 --demos 8
    python benchmarks/bench_rail_difficulty.py --rails 8 --levels hard \
        --demos 0 --eval-seeds 1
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


def level_difference(a: list[float], b: list[float], n_boot: int = 4000) -> tuple[float, ...]:
    """Bootstrap of mean(b) - mean(a) over rails (each level's rails resampled on its own).

    Returns:
        (difference, 2.5th percentile, 97.5th percentile, fraction of resamples <= 0).
    """
    rng = np.random.default_rng(1)
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ma = xa[rng.integers(0, len(xa), (n_boot, len(xa)))].mean(axis=1)
    mb = xb[rng.integers(0, len(xb), (n_boot, len(xb)))].mean(axis=1)
    d = mb - ma
    return (
        float(xb.mean() - xa.mean()),
        float(np.percentile(d, 2.5)),
        float(np.percentile(d, 97.5)),
        float(np.mean(d <= 0)),
    )


def summarize(paths: list[str]) -> None:
    """One Markdown table over the rails of several runs' JSON files, by family and level."""
    from ringrail.eval.aggregate import wilson_interval

    cells: dict[tuple[str, str], list[dict]] = {}
    for path in paths:
        with open(path, encoding="utf-8") as fh:
            for row in json.load(fh):
                cells.setdefault((row["family"], row["level"]), []).extend(row["rails"])
    print("| family | level | rails | demos failed | rate | rails' 95 % interval | learners |")
    print("|---|---|---|---|---|---|---|")
    for (fam, lvl), rails in cells.items():
        demo_rails = [r for r in rails if "demos" in r]
        failed = sum(r["failed"] for r in demo_rails)
        n = sum(r["demos"] for r in demo_rails)
        rate = "-" if not n else f"{100 * failed / n:.1f} %"
        lo, hi = rail_interval([r["failed"] / r["demos"] for r in demo_rails]) if n else (0, 0)
        wins: dict[str, list[int]] = {}
        for r in rails:
            for name, ok in r.get("success", {}).items():
                wins.setdefault(name, []).extend(ok)
        lrn = ", ".join(
            "{} {}/{} ({:.0f}-{:.0f} %)".format(
                k, sum(v), len(v), *(100 * x for x in wilson_interval(sum(v), len(v)))
            )
            for k, v in wins.items()
        )
        interval = f"{100 * lo:.1f}-{100 * hi:.1f} %" if n else "-"
        print(f"| {fam} | {lvl} | {len(rails)} | {failed}/{n} | {rate} | {interval} | {lrn} |")
    print("\nAdjacent levels: rate difference (95 % bootstrap over rails), P(difference <= 0)")
    for fam in dict.fromkeys(f for f, _ in cells):
        for a, b in (("easy", "medium"), ("medium", "hard")):
            ra, rb = cells.get((fam, a)), cells.get((fam, b))
            if not ra or not rb or "demos" not in ra[0] or "demos" not in rb[0]:
                continue
            d, lo, hi, p = level_difference(
                [r["failed"] / r["demos"] for r in ra], [r["failed"] / r["demos"] for r in rb]
            )
            print(
                f"  {fam:8s} {a} -> {b}: {100 * d:+5.1f} points "
                f"({100 * lo:+5.1f} to {100 * hi:+5.1f}), P = {p:.4f}"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", nargs="*", default=None)
    p.add_argument("--levels", nargs="*", default=["easy", "medium", "hard"])
    p.add_argument("--rails", type=int, default=3, help="rails per family and level")
    p.add_argument(
        "--first-seed", type=int, default=1000, help="rail seeds are first..first+rails-1"
    )
    p.add_argument("--demos", type=int, default=10, help="study demonstrations per rail")
    p.add_argument("--eval-seeds", type=int, default=0, help="evaluation seeds per rail (0: none)")
    p.add_argument("--json", default=None, help="also write the records here")
    p.add_argument("--merge", nargs="+", default=None, help="only summarise these runs' JSON files")
    args = p.parse_args()
    if args.merge:
        summarize(args.merge)
        return

    import gymnasium as gym

    import ringrail  # noqa: F401
    from ringrail.demos import ScriptedTeleoperator, collect_demos
    from ringrail.eval.aggregate import wilson_interval
    from ringrail.eval.evaluate import EvalConfig, evaluate_seed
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
                if args.demos:
                    # The limit is the operator's (below), not gym.make's default 1,000 steps.
                    env = gym.make(
                        "ringrail/RingRail-v0",
                        rail=spec,
                        action_mode="pose",
                        max_episode_steps=10**6,
                    )
                    op = ScriptedTeleoperator.from_preset("study", random_state=seed)
                    u = env.unwrapped  # the operator's own time limit, as the evaluation's
                    budget = op.suggested_steps(u.rail, u.dt)
                    ds = collect_demos(env, op, args.demos, seed=seed, max_steps=budget)
                    env.close()
                    row["rails"][-1]["failed"] = sum(int(d.failed) for d in ds)
                    row["rails"][-1]["demos"] = len(ds)
                    for d in ds:
                        row["demos"] += 1
                        row["failed"] += int(d.failed)
                        row["contact_steps"] += int(np.sum(d.contact))
                        row["steps"] += len(d.contact)
                # Evaluation seeds differ from the rail seed's demos: 10 * rail seed + k.
                for k in range(args.eval_seeds):
                    res = evaluate_seed(
                        EvalConfig(rail=spec.to_dict(), scenario=name), 10 * seed + k
                    )
                    for rec in res.records:
                        ok = rec.error is None and bool(rec.metrics.get("success"))
                        row["rails"][-1].setdefault("success", {}).setdefault(rec.learner, [])
                        row["rails"][-1]["success"][rec.learner].append(int(ok))
                        stat = row["learners"].setdefault(rec.learner, [0, 0])
                        stat[0] += int(ok)
                        stat[1] += 1
            rows.append(row)
            lo, hi = (
                rail_interval([r["failed"] / r["demos"] for r in row["rails"]])
                if args.demos
                else (float("nan"),) * 2
            )
            lrn = "  ".join(
                "{} {}/{} ({:.0f}-{:.0f} %)".format(
                    k, v[0], v[1], *(100 * x for x in wilson_interval(v[0], v[1]))
                )
                for k, v in row["learners"].items()
            )
            rate = 100 * row["failed"] / max(row["demos"], 1)
            print(
                f"{fam:8s} {lvl:6s} demos failed {row['failed']:3d}/{row['demos']:3d} "
                f"({rate:5.1f} %, rails' 95 % interval {100 * lo:4.1f}-{100 * hi:4.1f}), "
                f"contact steps {100 * row['contact_steps'] / max(row['steps'], 1):5.2f} %  {lrn}",
                flush=True,
            )
    print(
        f"rail seeds {args.first_seed}..{args.first_seed + args.rails - 1}, "
        f"{args.demos} study demos and {args.eval_seeds} evaluation seeds per rail, "
        f"load {os.getloadavg()[0]:.1f} "
        f"({os.cpu_count()} cores), {time.perf_counter() - t_all:.0f} s"
    )
    if args.json:
        from ringrail._atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
