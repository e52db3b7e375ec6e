"""How much do the learners degrade when the failure labels are late, missed or false?

For each test seed (>= 1000, never used while tuning anything) one `study` set of five
demonstrations is collected on the default rail; the same demonstrations are then
labelled by each label model (``ringrail.demos.labels.apply_label_model``: the camera's
frame rate, latency, misses and false alarms; the demonstrations themselves do not
change), each learner is fitted on the observed labels and its reproduction executed on
the PSM. Printed: per label model, the share of demonstrations whose failed/successful
status the observed label gets wrong, and per learner the success rate, mean contact
steps and median minimum clearance of the rollouts.

    nice -n 5 python benchmarks/bench_label_models.py --seeds 10

The `gmm` baseline ignores labels (one GMM on all demonstrations), so its row is the same
for every label model; it is fitted once per set.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import ringrail
from ringrail.demos import ScriptedTeleoperator, collect_demos
from ringrail.demos.labels import apply_label_model
from ringrail.eval.rollout import rollout_learner
from ringrail.learners import make_learner

LABEL_MODELS: dict[str, dict] = {
    "physics (every substep)": {"model": "physics"},
    "camera 30 fps": {"model": "camera", "fps": 30.0, "latency": 0.0},
    "camera 30 fps, latency 0.1 s": {"model": "camera", "fps": 30.0, "latency": 0.1},
    "camera 30 fps, latency 0.3 s": {"model": "camera", "fps": 30.0, "latency": 0.3},
    "camera 30 fps, 0.1 s, miss 30 %": {
        "model": "camera",
        "fps": 30.0,
        "latency": 0.1,
        "miss_rate": 0.3,
    },
    "camera 30 fps, 0.1 s, miss 60 %": {
        "model": "camera",
        "fps": 30.0,
        "latency": 0.1,
        "miss_rate": 0.6,
    },
    "camera 10 fps, 0.1 s, miss 30 %": {
        "model": "camera",
        "fps": 10.0,
        "latency": 0.1,
        "miss_rate": 0.3,
    },
    "camera 30 fps, 0.1 s, false alarm 0.2 %": {
        "model": "camera",
        "fps": 30.0,
        "latency": 0.1,
        "false_alarm_rate": 0.002,
    },
}
LEARNERS = ("gmm", "tlfsd", "proposed")


def _rollout(env, name: str, demo_set, seed: int) -> dict[str, float]:
    try:
        learner = make_learner(name, random_state=0).fit_demos(demo_set)
        r = rollout_learner(env, learner, seed=seed, name=name)
    except Exception as exc:  # a learner that cannot fit these labels counts as a failure
        return {
            "success": 0.0,
            "contact_steps": np.nan,
            "min_clearance": np.nan,
            "error": f"{type(exc).__name__}: {exc}",
        }
    m = r.metrics()
    return {
        "success": m["success"],
        "contact_steps": m["contact_steps"],
        "min_clearance": m["min_clearance"],
        "error": None,
    }


def report(results, wrong, seeds, n, n_demos, n_failed, errors, wall) -> None:
    """Print the table of the seeds done so far."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"\nringrail {ringrail.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}, "
        f"{cores} cores usable; load average {os.getloadavg()[0]:.1f}"
    )
    print(
        f"study preset, {len(seeds)} test seeds {seeds[0]}..{seeds[-1]} x {n} demos "
        f"({n_failed} of {n_demos} failed by the physics label), default rail; {wall:.0f} s wall\n"
    )
    header = (
        "| label model | demos mislabelled | "
        + " | ".join(f"{name}: success, contact steps, min clearance (mm)" for name in LEARNERS)
        + " |"
    )
    print(header)
    print("|---" * (2 + len(LEARNERS)) + "|")
    for label in LABEL_MODELS:
        cells = []
        for name in LEARNERS:
            rs = results[label][name]
            succ = 100 * np.mean([r["success"] for r in rs])
            cs = np.nanmean([r["contact_steps"] for r in rs])
            mc = 1e3 * np.nanmedian([r["min_clearance"] for r in rs])
            cells.append(f"{succ:.0f} %, {cs:.1f}, {mc:.2f}")
        print(f"| {label} | {wrong[label]} of {n_demos} | " + " | ".join(cells) + " |")
    if errors:
        print(f"\n{len(errors)} fits failed (counted as unsuccessful):")
        for e in errors:
            print("  " + e)
    sys.stdout.flush()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="number of test seeds from --first")
    parser.add_argument("--first", type=int, default=1000, help="first seed (reported: >= 1000)")
    parser.add_argument("--n", type=int, default=5, help="demonstrations per set")
    args = parser.parse_args()
    op = ScriptedTeleoperator.from_preset("study")
    probe = gym.make("ringrail/RingRail-v0", action_mode="pose")
    budget = op.suggested_steps(probe.unwrapped.rail, probe.unwrapped.dt)
    probe.close()
    env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=budget)
    seeds = list(range(args.first, args.first + args.seeds))
    results = {label: {name: [] for name in LEARNERS} for label in LABEL_MODELS}
    wrong = dict.fromkeys(LABEL_MODELS, 0)
    n_demos = n_failed = 0
    errors: list[str] = []
    t0 = time.perf_counter()
    for seed in seeds:
        ds = collect_demos(env, op, args.n, seed=seed)
        n_demos += len(ds)
        n_failed += len(ds.failures)
        gmm = _rollout(env, "gmm", ds, seed)
        for label, spec in LABEL_MODELS.items():
            seen = (
                ds
                if spec["model"] == "physics"
                else apply_label_model(ds, spec).with_observed_labels()
            )
            wrong[label] += sum(a.failed != b.failed for a, b in zip(ds, seen))
            results[label]["gmm"].append(gmm)
            for name in LEARNERS[1:]:
                res = _rollout(env, name, seen, seed)
                if res["error"]:
                    errors.append(f"seed {seed}, {label}, {name}: {res['error']}")
                results[label][name].append(res)
        done = seeds[: seeds.index(seed) + 1]
        print(f"seed {seed} done ({time.perf_counter() - t0:.0f} s)", flush=True)
        report(results, wrong, done, args.n, n_demos, n_failed, errors, time.perf_counter() - t0)
    env.close()


if __name__ == "__main__":
    main()
