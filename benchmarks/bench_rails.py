"""Rail families: are sampled rails always usable, and what does sampling cost?

For each seed, a family and level are chosen in turn (seed % 4 picks the family,
(seed // 4) % 3 the level, so 1,000 seeds give ~83 rails of each of the 12 kinds). The
rail is drawn with the arm's reach check (as ``as_rail_spec("family:level:seed")`` does)
and then checked independently of that check: the environment is built (its own IK
check over the whole threaded wire, on the compiled MuJoCo arm) and the ring is carried
along the centreline at 1 cm/s in ``pose`` mode. A rail is *unusable* if sampling fails,
the environment refuses it, or the carried ring touches the wire or does not reach the end.

Prints the unusable count, the redraws the reach check asked for, and sampling times
(median, 90th percentile), per family and level. Run on test seeds (>= 1000: the
families were designed on seeds 0-999). With ``--json``, the records accumulate in that
file (written atomically every 10 rails) and seeds already in it are skipped, so a long
run goes in resumable chunks, and the table covers every rail in the file::

    for first in $(seq 1000 100 1900); do
        python benchmarks/bench_rails.py --seeds 100 --first-seed $first \
            --json rails_1000.json
    done
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter

import numpy as np


def print_properties(records: list[dict], levels: list[str], fams: tuple[str, ...]) -> None:
    """Medians of the measured properties per family and level, as a Markdown table."""
    print(
        "\n| family | level | rails | length (m) | min bend radius (mm) | narrowest gap (mm) "
        "| centred clearance (mm) | max tilt (deg) | twist (deg) | height range (mm) "
        "| reach margin (min) |\n|---|---|---|---|---|---|---|---|---|---|---|"
    )
    for fam in fams:
        for lvl in levels:
            rs = [r for r in records if r["family"] == fam and r["level"] == lvl and "length" in r]
            if not rs:
                continue

            def med(key: str, scale: float = 1.0, rs: list[dict] = rs) -> float:
                return float(np.median([scale * r[key] for r in rs]))

            gap = med("narrowest_gap", 1e3)
            margins = [r["margin"] for r in rs]
            print(
                f"| {fam} | {lvl} | {len(rs)} | {med('length'):.3f} "
                f"| {med('min_bend_radius', 1e3):.1f} "
                f"| {'-' if not np.isfinite(gap) else f'{gap:.1f}'} "
                f"| {med('min_threaded_clearance', 1e3):.2f} | {med('max_tilt_deg'):.0f} "
                f"| {med('total_twist_deg'):.0f} | {med('height_range', 1e3):.1f} "
                f"| {np.median(margins):.1f} ({min(margins):.1f}) |"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=100, help="number of seeds (rails)")
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--no-env", action="store_true", help="skip the independent environment check")
    p.add_argument("--json", default=None, help="also write the per-rail records here")
    args = p.parse_args()

    import ringrail  # noqa: F401
    from ringrail._atomic import atomic_write_text
    from ringrail.envs.reach import check_reach
    from ringrail.envs.ring_rail_v0 import RingRailEnv
    from ringrail.errors import SceneError
    from ringrail.geometry import Rail, families

    levels = list(families.LEVELS)
    records = []
    if args.json and os.path.exists(args.json):
        with open(args.json, encoding="utf-8") as fh:
            records = json.load(fh)
    done = {r["seed"] for r in records}
    todo = [s for s in range(args.first_seed, args.first_seed + args.seeds) if s not in done]
    print(f"{len(records)} rails already in {args.json}, {len(todo)} to check", flush=True)
    t_all = time.perf_counter()
    for k, seed in enumerate(todo):
        fam = families.FAMILIES[seed % 4]
        lvl = levels[(seed // 4) % 3]
        reaches = []

        def counting(spec, reaches=reaches):
            # The predicate sample_rail uses, keeping each verdict (and the margin).
            try:
                reach = check_reach(spec)
            except SceneError as exc:
                reaches.append(None)
                return str(exc)
            reaches.append(reach)
            return reach.problem

        rec: dict = {"seed": seed, "family": fam, "level": lvl, "problem": None}
        t0 = time.perf_counter()
        try:
            spec = families.sample(fam, lvl, seed, usable=counting)
        except Exception as exc:
            rec.update(problem=f"sampling: {exc}", sample_s=time.perf_counter() - t0)
            records.append(rec)
            continue
        rec["sample_s"] = time.perf_counter() - t0
        rec["reach_refusals"] = len(reaches) - 1
        rec["margin"] = reaches[-1].margin
        rec["limiting_joint"] = reaches[-1].limiting_joint
        summary = Rail(spec).summary
        keys = (
            "length",
            "min_bend_radius",
            "narrowest_gap",
            "min_threaded_clearance",
            "max_slope",
            "max_tilt_deg",
            "total_twist_deg",
            "height_range",
        )
        rec.update({key: summary[key] for key in keys})
        if not args.no_env:
            t_env = time.perf_counter()
            try:
                env = RingRailEnv(rail=spec, action_mode="pose")
                env.reset(seed=0, options={"init_noise": 0.0})
                r = env.rail
                n = int((r.s_end - r.s_start) / (0.01 * env.dt))
                out = env.execute(r.threaded_pose(np.linspace(r.s_start, r.s_end, n)))
                env.close()
                if out["contact"].any():
                    rec["problem"] = "the ring carried along the centreline touched the wire"
                elif out["progress"][-1] < 0.99:
                    rec["problem"] = (
                        f"the carried ring stopped at progress {out['progress'][-1]:.3f}"
                    )
            except Exception as exc:
                rec["problem"] = f"environment: {exc}"
            rec["env_check_s"] = time.perf_counter() - t_env
        records.append(rec)
        if args.json and (k + 1) % 10 == 0:  # a partial file: a killed run resumes from it
            atomic_write_text(args.json, json.dumps(records, indent=1))
        if (k + 1) % 50 == 0:
            bad = sum(r["problem"] is not None for r in records)
            print(
                f"  {k + 1} rails, {bad} unusable, {time.perf_counter() - t_all:.0f} s", flush=True
            )

    seeds = [r["seed"] for r in records]
    print(
        f"\nthis run: {len(todo)} rails in {time.perf_counter() - t_all:.0f} s, "
        f"load {os.getloadavg()[0]:.1f} (1-min, {os.cpu_count()} cores); "
        f"table: {len(records)} rails, seeds {min(seeds, default='-')}..{max(seeds, default='-')}"
    )
    print(
        f"{'family':8s} {'level':6s} {'rails':>5s} {'unusable':>8s} {'redraws':>7s} "
        f"{'sample med s':>12s} {'p90 s':>6s} {'margin min':>10s}"
    )
    for fam in families.FAMILIES:
        for lvl in levels:
            rs = [r for r in records if r["family"] == fam and r["level"] == lvl]
            if not rs:
                continue
            ok = [r for r in rs if "reach_refusals" in r]
            t = np.array([r["sample_s"] for r in rs])
            print(
                f"{fam:8s} {lvl:6s} {len(rs):5d} {sum(r['problem'] is not None for r in rs):8d} "
                f"{sum(r['reach_refusals'] for r in ok):7d} {np.median(t):12.2f} "
                f"{np.percentile(t, 90):6.2f} "
                f"{min((r['margin'] for r in ok), default=float('nan')):10.2f}"
            )
    bad = [r for r in records if r["problem"] is not None]
    print(f"total: {len(records)} rails, {len(bad)} unusable")
    t_env = [r["env_check_s"] for r in records if "env_check_s" in r]
    if t_env:
        print(
            f"env check (build + carry) on {len(t_env)} rails: median {np.median(t_env):.2f} s, "
            f"p90 {np.percentile(t_env, 90):.2f} s"
        )
    for r in bad[:20]:
        print(f"  seed {r['seed']} {r['family']}:{r['level']}: {r['problem']}")
    joints = Counter(r["limiting_joint"] for r in records if "limiting_joint" in r)
    print(
        "joint limiting the reach margin:", ", ".join(f"{j} {n}" for j, n in joints.most_common())
    )
    print_properties(records, levels, families.FAMILIES)
    if args.json:
        atomic_write_text(args.json, json.dumps(records, indent=1))


if __name__ == "__main__":
    main()
