"""Benchmark of the experiment runner: tasks/s on the local pool and on Ray, one and two nodes.

Runs the same sweep of ``--seeds`` evaluation tasks (one (scenario, seed) each: collect
demonstrations, fit, roll out) with

* the local backend, ``--jobs 1`` and ``--jobs 2``;
* Ray on a local instance with 2 CPUs — its start-up timed apart and excluded;
* a two-node Ray cluster simulated on this machine (``ray.cluster_utils.Cluster``, one
  CPU per node), checking that tasks ran on both nodes,

and checks that every run gives the same records. The per-task cost printed at the end
feeds docs/scaling.md. The machine is shared: the load average before and after is
printed; quote it with the figures.

    python benchmarks/bench_runner.py                  # 40 seeds on a short rail
    python benchmarks/bench_runner.py --rail default   # the default rail (~10x slower)
    python benchmarks/bench_runner.py --parts ray      # one part (each < 3 min when idle)

The local pool's own start-up (its fork server importing what the workers need, then the
workers) is part of every local run, and this process waits through it. It is timed
apart once (``fork server start-up``). The ceiling for ``--jobs 2`` is what two
independent ``--jobs 1`` processes, each given half of the tasks and started together,
reach on this machine (``two processes``): two tasks at once run slower than one (shared
caches and memory bandwidth), which no runner can remove.

Target (issue 12): Ray within 15 % of the local pool on 2 CPUs, start-up excluded (the
ratio of alternating ray / local runs, so that both see the same background load).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _short_rail() -> dict:
    """The eval tests' 6 cm rail, read from their file (benchmarks do not import tests)."""
    from ringrail.geometry import as_rail_spec

    path = Path(__file__).resolve().parents[1] / "tests" / "eval" / "short_rail.json"
    return as_rail_spec(path).to_dict()


def _same(a, b) -> bool:
    return [json.dumps(r.deterministic()) for r in a] == [json.dumps(r.deterministic()) for r in b]


def _server_start(config) -> float:
    """Seconds for a fresh interpreter to import the fork server's preload (and build the rail)."""
    import subprocess
    import sys

    env = dict(os.environ, RINGRAIL_FORKSERVER_RAILS=json.dumps([config.rail]))
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", "import ringrail.eval._forkserver_preload"], env=env, check=True
    )
    return time.perf_counter() - t0


def _two_processes(rail: str, seeds: int) -> float:
    """Seconds for two warmed-up ``--jobs 1`` processes to run half of the tasks each."""
    import subprocess
    import sys

    halves = [f"0:{seeds // 2}", f"{seeds // 2}:{seeds}"]
    argv = [sys.executable, os.path.abspath(__file__), "--rail", rail, "--half"]
    procs = [
        subprocess.Popen([*argv, h], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        for h in halves
    ]
    try:
        for p in procs:  # each has imported and run a warm-up task
            assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        t0 = time.perf_counter()
        for p in procs:  # both started before either is waited for
            assert p.stdin is not None
            p.stdin.write("go\n")
            p.stdin.flush()
        for p in procs:  # "done" before its interpreter's exit, which is not timed
            assert p.stdout is not None and p.stdout.readline().strip() == "done"
        wall = time.perf_counter() - t0
        for p in procs:
            p.communicate(timeout=60)
    finally:
        for p in procs:
            p.kill()
    if any(p.returncode for p in procs):
        raise SystemExit("two processes: a half failed")
    return wall


def _run_half(config, half: str) -> int:
    """``--half START:STOP``: warm up, say ready, wait for a line, run those seeds, say done."""
    import sys

    from ringrail.eval.evaluate import SeedTask
    from ringrail.eval.runner import run_tasks

    start, stop = (int(x) for x in half.split(":"))
    run_tasks([SeedTask(config, 10_000)], jobs=1, progress=False)
    print("ready", flush=True)
    sys.stdin.readline()
    run_tasks([SeedTask(config, s) for s in range(start, stop)], jobs=1, progress=False)
    print("done", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=40, help="tasks per measurement (default 40)")
    parser.add_argument(
        "--rail",
        choices=("short", "default"),
        default="short",
        help="rail of the tasks: a 6.5 cm test rail (~1 s/task) or the default (~10 s/task)",
    )
    parser.add_argument(
        "--parts",
        default="local,ray,cluster",
        help="comma-separated parts to run: local (jobs 1 and 2), ray (alternating ray/local "
        "pairs), cluster (two nodes); default all",
    )
    parser.add_argument(
        "--repeats", type=int, default=3, help="alternating ray/local pairs (default 3)"
    )
    parser.add_argument("--half", help=argparse.SUPPRESS)  # one of the two processes
    args = parser.parse_args(argv)
    parts = set(args.parts.split(","))
    if not parts <= {"local", "ray", "cluster"}:
        parser.error(f"--parts: expected local, ray and/or cluster, got {args.parts!r}")

    from ringrail.eval.evaluate import EvalConfig, SeedTask
    from ringrail.eval.machine import machine_description
    from ringrail.eval.runner import run_tasks

    config = EvalConfig(rail=_short_rail() if args.rail == "short" else None)
    if args.half:
        return _run_half(config, args.half)
    tasks = [SeedTask(config, s) for s in range(args.seeds)]
    print(f"machine: {machine_description()}")
    print(f"load average before: {_load()}")
    t0 = time.perf_counter()
    run_tasks([SeedTask(config, 10_000)], jobs=1, progress=False)  # imports, model compilation, EGL
    print(f"warm-up task (imports included): {time.perf_counter() - t0:.1f} s")

    server_start = _server_start(config)
    print(f"fork server start-up (preload imports + the tasks' rail): {server_start:.1f} s")

    results, rates = {}, {}
    for jobs in (1, 2) if "local" in parts else ():
        t0 = time.perf_counter()
        results[f"local {jobs}"] = run_tasks(tasks, jobs=jobs, progress=False)
        wall = time.perf_counter() - t0
        rates[f"local {jobs}"] = len(tasks) / wall
        print(
            f"local --jobs {jobs}: {wall:.1f} s for {len(tasks)} tasks = "
            f"{rates[f'local {jobs}']:.3f} tasks/s"
        )
    if "local" in parts:
        two = _two_processes(args.rail, len(tasks))
        print(
            f"two processes, --jobs 1 on half of the tasks each: {two:.1f} s = "
            f"{len(tasks) / two:.3f} tasks/s"
        )
        print(
            f"speed-up over --jobs 1: local --jobs 2 {rates['local 2'] / rates['local 1']:.2f}x; "
            f"two processes (the ceiling) {len(tasks) / two / rates['local 1']:.2f}x"
        )
        cpu = [r.cpu_time for r in results["local 1"]]
        print(
            f"per-task CPU time (jobs 1): median {sorted(cpu)[len(cpu) // 2]:.2f} s; "
            f"record size ~{len(json.dumps(results['local 1'][0].to_dict()))} bytes of JSON"
        )

    if parts & {"ray", "cluster"}:
        try:
            import ray
        except ImportError:
            print("ray: not installed (pip install 'ringrail[ray]'); skipped")
            return 0
    if "ray" in parts:
        t0 = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
        print(f"ray start-up (local instance, 2 CPUs): {time.perf_counter() - t0:.1f} s")
        try:
            # One warm-up wave so that worker processes exist and have imported ringrail.
            t0 = time.perf_counter()
            run_tasks(tasks[:2], backend="ray", progress=False)
            print(f"ray worker warm-up (2 tasks): {time.perf_counter() - t0:.1f} s")
            # Alternate the two backends so that both see the same background load (the
            # machine is shared); the ratio of each pair is the figure to quote.
            ratios, net_ratios = [], []
            for r in range(args.repeats):
                t0 = time.perf_counter()
                results["ray"] = run_tasks(tasks, backend="ray", progress=False)
                t_ray = time.perf_counter() - t0
                t0 = time.perf_counter()
                results["local 2 (pairs)"] = run_tasks(tasks, jobs=2, progress=False)
                t_local = time.perf_counter() - t0
                ratios.append(t_ray / t_local)
                net_ratios.append(t_ray / (t_local - server_start))
                print(
                    f"pair {r + 1}: ray, 2 CPUs {t_ray:.1f} s ({len(tasks) / t_ray:.3f} tasks/s); "
                    f"local --jobs 2 {t_local:.1f} s; ray/local wall time {ratios[-1]:.2f}, "
                    f"{net_ratios[-1]:.2f} without the local fork server's start-up"
                )
            print(
                f"ray/local wall-time ratio, median of {len(ratios)} pairs: "
                f"{statistics.median(ratios):.2f}; both without start-up "
                f"{statistics.median(net_ratios):.2f} (target <= 1.15)"
            )
        finally:
            ray.shutdown()

    if "cluster" in parts:
        from ray.cluster_utils import Cluster

        t0 = time.perf_counter()
        cluster = Cluster(
            initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False}
        )
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False, configure_logging=False)
        print(f"two-node cluster start-up: {time.perf_counter() - t0:.1f} s")
        try:
            run_tasks(tasks[:2], backend="ray", progress=False)
            placement: dict[str, int] = {}
            t0 = time.perf_counter()
            results["ray 2 nodes"] = run_tasks(
                tasks, backend="ray", progress=False, placement=placement
            )
            wall = time.perf_counter() - t0
            rates["ray 2 nodes"] = len(tasks) / wall
            print(
                f"ray, two nodes x 1 CPU: {wall:.1f} s = {rates['ray 2 nodes']:.3f} tasks/s; "
                "tasks per node: "
                f"{sorted(placement.values())} on {len(placement)} nodes"
            )
        finally:
            ray.shutdown()
            cluster.shutdown()

    if len(results) == 1:  # one part alone: compare it with the local pool
        results = {"local 2 (reference)": run_tasks(tasks, jobs=2, progress=False), **results}
    ref_name = next(iter(results))
    for name, res in list(results.items())[1:]:
        print(f"records identical to {ref_name}: {name}: {_same(results[ref_name], res)}")
    print(f"load average after: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
