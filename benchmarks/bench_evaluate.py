"""Benchmark of the evaluation protocol (``ringrail evaluate``'s default).

Prints seconds per seed without video (``--jobs 1`` and ``--jobs 2``), the extra cost of
the videos of one seed, the speed-up of ``--jobs 2`` over ``--jobs 1``, the projected
time of a 20-seed run, and checks that both job counts give identical results. The
one-minute load average before and after is printed: on a shared machine other work
inflates the figures (and depresses the speed-up), so quote it with them.

    python benchmarks/bench_evaluate.py --seeds 8

Targets (issue 6): 20 seeds without video in <= 5 min on 2 cores; --jobs 2 >= 1.7x.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "?"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=8, help="seeds per measurement (default 8)")
    parser.add_argument("--no-video", action="store_true", help="skip the video measurement")
    args = parser.parse_args(argv)

    from ringrail.eval.evaluate import EvalConfig, machine_description, run_tasks
    from ringrail.eval.report import _clean

    config = EvalConfig()
    seeds = list(range(args.seeds))
    print(f"machine: {machine_description()}")
    print(f"load average before: {_load()}")
    # Warm-up outside the timings: imports, MuJoCo model compilation caches, EGL.
    t0 = time.perf_counter()
    run_tasks([(config, 1000, {})], jobs=1, progress=False)
    print(f"warm-up seed (imports included): {time.perf_counter() - t0:.1f} s")

    timings = {}
    outputs = {}
    for jobs in (1, 2):
        t0 = time.perf_counter()
        res = run_tasks([(config, s, {}) for s in seeds], jobs=jobs, progress=False)
        timings[jobs] = time.perf_counter() - t0
        outputs[jobs] = json.dumps(_clean([{k: v for k, v in r.items() if k != "timing"} for r in res]),
                                   sort_keys=True)
        print(f"--jobs {jobs}: {timings[jobs]:.1f} s for {len(seeds)} seeds = "
              f"{timings[jobs] / len(seeds):.2f} s/seed (no video)")
    per_seed_fit = {}
    for r in res:
        for t in r["timing"]["learners"]:
            per_seed_fit.setdefault(t["learner"], []).append(t["fit_time"])
    print("fit time per seed: " + ", ".join(f"{k} {sum(v) / len(v):.2f} s" for k, v in per_seed_fit.items()))
    cpu = [r["timing"]["cpu"] for r in res]
    print(f"CPU time per seed (this process only, load-independent): {sum(cpu) / len(cpu):.2f} s")
    speedup = timings[1] / timings[2]
    print(f"speed-up --jobs 2 over --jobs 1: {speedup:.2f}x (target >= 1.7x)")
    print(f"identical results for --jobs 1 and 2: {outputs[1] == outputs[2]}")
    print(f"projected 20 seeds, no video, --jobs 2: {20 * timings[2] / len(seeds) / 60:.1f} min (target <= 5 min)")

    if not args.no_video:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_tasks([(config, seeds[0], {"video_dir": tmp})], jobs=1, progress=False)
            tv = time.perf_counter() - t0
        t_no = timings[1] / len(seeds)
        print(f"one seed with video ({config.video_width}x{config.video_height}, stride {config.frame_stride}): "
              f"{tv:.1f} s (video adds {tv - t_no:.1f} s over {t_no:.1f} s)")
    print(f"load average after: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
