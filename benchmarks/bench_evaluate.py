"""Benchmark of ``ringrail evaluate``'s default run: video cost and peak memory.

1. The cost of the videos of seed 0: ``evaluate_seed`` on the default configuration with
   and without ``video_dir`` in this process (the difference is rendering, encoding and
   the side-by-side montage), ``--repeats`` times each, medians printed.
2. The peak memory of the default command with videos (``ringrail evaluate --seeds N``,
   every usable core): the summed proportional set size (PSS, shared pages divided
   among the processes sharing them) of the command's whole process tree — parent, fork
   server, workers, ffmpeg — sampled every 0.2 s; the summed RSS (an upper bound that
   counts shared pages once per process) is printed too.

The machine is shared: the load average before and after is printed; quote it.

    python benchmarks/bench_evaluate.py               # the default run: 20 seeds
    python benchmarks/bench_evaluate.py --seeds 4     # quicker, same per-seed memory

Targets (issue 12): peak memory of the default run with videos <= 400 MB; video cost for
seed 0 <= 10 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _group_memory(pgid: int) -> tuple[int, int]:
    """(PSS, RSS) in bytes summed over the live processes of process group ``pgid``."""
    pss = rss = 0
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
            if int(stat.rsplit(")", 1)[1].split()[2]) != pgid:
                continue
            for line in Path(entry.path, "smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    pss += int(line.split()[1]) * 1024
                elif line.startswith("Rss:"):
                    rss += int(line.split()[1]) * 1024
        except (OSError, IndexError, ValueError):
            continue  # the process ended meanwhile
    return pss, rss


def video_cost(repeats: int) -> None:
    from ringrail.eval.evaluate import EvalConfig, evaluate_seed

    config = EvalConfig()
    evaluate_seed(config, 0)  # warm-up: imports, model compilation, EGL
    with_video, without = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluate_seed(config, 0)
        without.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = evaluate_seed(config, 0, video_dir=tmp)
            with_video.append(time.perf_counter() - t0)
            sizes = {v: os.path.getsize(os.path.join(tmp, v)) for v in res.videos}
    a, b = statistics.median(with_video), statistics.median(without)
    print(
        f"seed 0 without video: {b:.1f} s, with video "
        f"({config.video_width}x{config.video_height}, stride "
        f"{config.frame_stride}, close-up inset): {a:.1f} s; video cost {a - b:.1f} s "
        f"(median of {repeats}; target <= 10 s)"
    )
    print("video sizes: " + ", ".join(f"{k} {v / 1e3:.0f} kB" for k, v in sizes.items()))


def peak_memory(seeds: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "ringrail.cli",
            "evaluate",
            "--seeds",
            str(seeds),
            "--out",
            os.path.join(tmp, "run"),
            "--no-progress",
        ]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        peak_pss = peak_rss = 0
        while proc.poll() is None:
            pss, rss = _group_memory(proc.pid)
            peak_pss, peak_rss = max(peak_pss, pss), max(peak_rss, rss)
            time.sleep(0.2)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stderr.read().decode()[-2000:])
            raise SystemExit(f"ringrail evaluate failed with exit status {proc.returncode}")
    print(
        f"`ringrail evaluate --seeds {seeds}` (videos on, every core): {wall:.0f} s; peak memory "
        "of the "
        f"process tree: PSS {peak_pss / 2**20:.0f} MB (target <= 400 MB), summed RSS "
        f"{peak_rss / 2**20:.0f} MB"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=20,
        help="seeds of the memory run (default 20, the default run)",
    )
    parser.add_argument(
        "--repeats", type=int, default=2, help="repeats of the video-cost measurement (default 2)"
    )
    parser.add_argument("--no-memory", action="store_true", help="skip the memory run")
    args = parser.parse_args(argv)
    from ringrail.eval.machine import machine_description

    print(f"machine: {machine_description()}")
    print(f"load average before: {_load()}")
    video_cost(args.repeats)
    if not args.no_memory:
        peak_memory(args.seeds)
    print(f"load average after: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
