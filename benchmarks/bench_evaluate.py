"""Benchmark of ``ringrail evaluate``'s default run: video cost and peak memory.

1. The cost of the videos of seed 0 on the default configuration: what a run adds for
   them, :func:`~ringrail.eval.evaluate.write_seed_videos` from the seed's kept arrays
   (a rendering environment, replaying, encoding the per-learner MP4s, the side-by-side
   montage), once cold and ``--repeats`` times warm, in this process.
2. The default command with videos (``ringrail evaluate --seeds N``, every usable core),
   ``--runs`` times: its wall time and the peak memory of its whole process tree —
   parent, fork server, workers, ffmpeg —, the summed proportional set size (PSS, shared
   pages divided among the processes sharing them) sampled every 0.2 s, with each
   process's share at the peak; the summed RSS (an upper bound that counts shared pages
   once per process) is printed too. Medians over the runs.

The machine is shared: the load average before and after is printed; quote it.

    python benchmarks/bench_evaluate.py               # both; the default run: 20 seeds
    python benchmarks/bench_evaluate.py --no-memory --repeats 3   # the video cost only
    python benchmarks/bench_evaluate.py --no-video-cost --runs 2  # the default run only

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


def _group_memory(pgid: int) -> tuple[int, int, dict[str, int]]:
    """(PSS, RSS, PSS by process) in bytes over the live processes of process group ``pgid``."""
    pss = rss = 0
    by_process: dict[str, int] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
            if int(stat.rsplit(")", 1)[1].split()[2]) != pgid:
                continue
            cmd = Path(entry.path, "cmdline").read_bytes().split(b"\0")
            p_pss = 0
            for line in Path(entry.path, "smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    p_pss = int(line.split()[1]) * 1024
                elif line.startswith("Rss:"):
                    rss += int(line.split()[1]) * 1024
            pss += p_pss
            by_process[f"{entry.name} {_role(cmd)}"] = p_pss
        except (OSError, IndexError, ValueError):
            continue  # the process ended meanwhile
    return pss, rss, by_process


def _role(cmd: list[bytes]) -> str:
    text = b" ".join(cmd).decode(errors="replace")
    for needle, role in (
        ("ffmpeg", "ffmpeg"),
        ("forkserver", "worker or fork server"),
        ("resource_tracker", "resource tracker"),
        ("ringrail.cli", "parent"),
    ):
        if needle in text:
            return role
    return text[:40]


def video_cost(repeats: int) -> None:
    from ringrail.eval.evaluate import EvalConfig, evaluate_seed, write_seed_videos

    config = EvalConfig()
    evaluate_seed(config, 0)  # warm-up: imports, model compilation
    t0 = time.perf_counter()
    seed0 = evaluate_seed(config, 0, keep_arrays=True)
    print(f"seed 0 without video: {time.perf_counter() - t0:.1f} s")
    times = []
    for _ in range(repeats + 1):  # the first includes the GL start-up a run pays once
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            names = write_seed_videos(config, seed0.arrays, tmp)
            times.append(time.perf_counter() - t0)
            sizes = {n: os.path.getsize(os.path.join(tmp, n)) for n in names}
    print(
        f"video cost of seed 0 ({config.video_width}x{config.video_height}, stride "
        f"{config.frame_stride}, close-up inset, {len(names)} MP4s): first {times[0]:.1f} s, "
        f"median of the next {repeats} {statistics.median(times[1:]):.1f} s (target <= 10 s)"
    )
    print("video sizes: " + ", ".join(f"{k} {v / 1e3:.0f} kB" for k, v in sizes.items()))


def default_run(seeds: int) -> tuple[float, int, int, dict[str, int]]:
    """One ``ringrail evaluate --seeds N`` with videos: (wall s, peak PSS, peak RSS, shares)."""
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
        at_peak: dict[str, int] = {}
        while proc.poll() is None:
            pss, rss, by_process = _group_memory(proc.pid)
            if pss > peak_pss:
                peak_pss, at_peak = pss, by_process
            peak_rss = max(peak_rss, rss)
            time.sleep(0.2)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stderr.read().decode()[-2000:])
            raise SystemExit(f"ringrail evaluate failed with exit status {proc.returncode}")
    return wall, peak_pss, peak_rss, at_peak


def peak_memory(seeds: int, runs: int) -> None:
    walls, peaks = [], []
    for i in range(runs):
        wall, pss, rss, at_peak = default_run(seeds)
        walls.append(wall)
        peaks.append(pss)
        shares = ", ".join(f"{k} {v / 2**20:.0f}" for k, v in sorted(at_peak.items()))
        print(
            f"run {i + 1}: {wall:.1f} s; peak PSS {pss / 2**20:.0f} MB (summed RSS "
            f"{rss / 2**20:.0f} MB); at the peak, MB: {shares}"
        )
    print(
        f"`ringrail evaluate --seeds {seeds}` (videos on, every core), median of {runs}: "
        f"{statistics.median(walls):.1f} s; peak memory of the process tree: PSS "
        f"{statistics.median(peaks) / 2**20:.0f} MB (max {max(peaks) / 2**20:.0f}; "
        "target <= 400 MB)"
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
    parser.add_argument(
        "--runs", type=int, default=1, help="default runs measured for memory (default 1)"
    )
    parser.add_argument("--no-memory", action="store_true", help="skip the default run")
    parser.add_argument(
        "--no-video-cost", action="store_true", help="skip the video-cost measurement"
    )
    args = parser.parse_args(argv)
    from ringrail.eval.machine import machine_description

    print(f"machine: {machine_description()}")
    print(f"load average before: {_load()}")
    if not args.no_video_cost:
        video_cost(args.repeats)
    if not args.no_memory:
        peak_memory(args.seeds, args.runs)
    print(f"load average after: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
