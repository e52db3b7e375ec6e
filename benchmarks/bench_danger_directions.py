"""Where and why ``proposed``'s reproductions touch the wire: a per-seed diagnostic.

For every seed of a scenario (the ``novice`` operator by default), fits ``proposed``
exactly as ``ringrail evaluate`` does (same sub-seeds, cached demonstration sets, see
``_ring_cache.py``), executes the reproduction on the simulated PSM and prints:

* per seed: success, the *planned* minimum clearance (the commanded poses measured
  against the wire, :meth:`ringrail.geometry.Rail.clearance`) and the *executed* one
  (the reached poses), the share of failure samples whose danger direction points the
  wrong way, and the median angle between the estimated danger directions and the true
  offset of the failed demos' ring centre from the wire (:meth:`Rail.closest`), both on
  the position part and in degrees;
* per touch of the reproduction (a run of contact steps): where it is (progress), the
  reached and the planned ring-centre offset from the wire in the wire's frame (up,
  side; mm), the planned and the executed clearance and the tracking error there, how
  many demos failed within +-0.02 of that phase, their mean true offset (up, side; mm),
  and the angle between their estimated danger directions and that true offset.

A touch with planned clearance > 0 but executed clearance <= 0 is an execution failure
(tracking lag of the PSM); one with planned clearance <= 0 is in the plan. The rollout's
offset on the same side as the demos' failures means the push was too weak; on the
opposite side, too strong.

Usage (development seeds only, they are < 1000)::

    python benchmarks/bench_danger_directions.py --first-seed 0 --seeds 20 \\
        --scenario novice [--rail tight:medium:3] [--learner '{"margin": 0.002}']
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _ring_cache import RingScenario, demo_file, rail_arg
from bench_failures import SCENARIOS

NEAR_PHASE = 0.02  # normalised time: "the demos failed near this touch"


def _runs(mask):
    """(start, stop) index pairs of the runs of True in a (T,) bool array."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2]))


def _frame_offset(rail, points):
    """Offsets (N, 2) of points from the wire's centreline in its frame: (up, side), m."""
    s, _ = rail.closest(points)
    off = points - rail.point(s)
    local = np.einsum("nij,ni->nj", rail.frames(s), off)
    return local[:, :2]


def _angles(a, b):
    """Angles (degrees) between the rows of a and b (N, 3)."""
    a = a / np.maximum(np.linalg.norm(a, axis=1), 1e-300)[:, None]
    b = b / np.maximum(np.linalg.norm(b, axis=1), 1e-300)[:, None]
    return np.degrees(np.arccos(np.clip(np.einsum("nq,nq->n", a, b), -1.0, 1.0)))


def diagnose(scenario: RingScenario, seed: int, kwargs: dict, cache) -> dict:
    """Fit, roll out and measure one seed (see the module doc)."""
    from ringrail.demos import load_demos
    from ringrail.eval.demosets import subseed
    from ringrail.eval.evaluate import EvalConfig, _make_env, _rail_spec
    from ringrail.eval.rollout import reproduction_steps, rollout_learner
    from ringrail.learners import make_learner

    path = demo_file(scenario, seed, cache)
    demo_set = load_demos(path)
    config = EvalConfig(learners=("proposed",), demos=str(path))
    meta = dict(demo_set.meta)
    env = _make_env(config, _rail_spec(config, meta), render=False, demo_meta=meta)
    try:
        learner = make_learner(
            "proposed", random_state=subseed(seed, "learner", 0), **kwargs
        ).fit_demos(demo_set)
        ro = rollout_learner(env, learner, seed=subseed(seed, "env"), name="proposed")
        rail = env.unwrapped.rail
        n = reproduction_steps(float(learner.duration_), float(env.unwrapped.dt))
    finally:
        env.close()
    planned = rail.clearance(ro.command)
    # Failure evidence: where the failed demos' ring centres really were.
    F = learner.failure_points_[:, :3]
    fails_t = np.asarray(learner.failure_t_, float)
    fails_demo = np.asarray(learner.failure_demo_, int)
    true_f = F - rail.point(rail.closest(F)[0]) if len(F) else np.zeros((0, 3))
    est = learner.danger_directions_[:, :3]
    ang = _angles(est, true_f) if len(F) else np.zeros(0)
    touches = []
    phase = np.minimum(np.arange(len(ro.contact)) / (n - 1), 1.0)
    for a, b in _runs(ro.contact):
        k = a + int(np.argmin(ro.clearance[a:b]))
        near = np.abs(fails_t - phase[k]) <= NEAR_PHASE
        t_off = _frame_offset(rail, F[near]).mean(axis=0) if near.any() else np.full(2, np.nan)
        touches.append(
            {
                "progress": float(ro.progress[k]),
                "phase": float(phase[k]),
                "steps": int(b - a),
                "reached_offset_mm": (_frame_offset(rail, ro.pose[k : k + 1, :3])[0] * 1e3),
                "planned_offset_mm": (_frame_offset(rail, ro.command[k : k + 1, :3])[0] * 1e3),
                "planned_clr_mm": float(planned[k] * 1e3),
                "exec_clr_mm": float(ro.clearance[k] * 1e3),
                "tracking_mm": float(ro.tracking_error[k] * 1e3),
                "demos_failed_near": int(len(np.unique(fails_demo[near]))),
                "demo_offset_mm": t_off * 1e3,
                "angle_near_deg": float(np.median(ang[near])) if near.any() else float("nan"),
            }
        )
    success = bool(ro.metrics()["success"])
    return {
        "seed": seed,
        "success": success,
        "n_failed_demos": int(sum(d.failed for d in demo_set)),
        "planned_min_clr_mm": float(planned[:n].min() * 1e3),
        "exec_min_clr_mm": float(ro.clearance.min() * 1e3),
        "margin_mm": float(learner.margin_ * 1e3),
        "angle_med_deg": float(np.median(ang)) if len(ang) else float("nan"),
        "wrong_way": float(np.mean(ang > 90)) if len(ang) else float("nan"),
        "touches": touches,
    }


def _fmt2(v):
    return f"({v[0]:+.2f}, {v[1]:+.2f})"


def print_report(r: dict) -> None:
    print(
        f"seed {r['seed']}: {'ok  ' if r['success'] else 'FAIL'} failed demos "
        f"{r['n_failed_demos']}/5, planned min clr {r['planned_min_clr_mm']:.2f} mm, executed "
        f"{r['exec_min_clr_mm']:.2f} mm, margin {r['margin_mm']:.2f} mm, danger dirs vs "
        f"true: median {r['angle_med_deg']:.0f} deg, wrong way {r['wrong_way']:.2f}",
        flush=True,
    )
    for t in r["touches"]:
        print(
            f"    touch at progress {t['progress']:.3f} (phase {t['phase']:.3f}, {t['steps']} "
            f"steps): reached "
            f"{_fmt2(t['reached_offset_mm'])} planned {_fmt2(t['planned_offset_mm'])} mm "
            f"(up, side); clr planned {t['planned_clr_mm']:+.2f} executed "
            f"{t['exec_clr_mm']:+.2f} mm, tracking {t['tracking_mm']:.2f} mm; demos failed "
            f"near {t['demos_failed_near']}, at {_fmt2(t['demo_offset_mm'])} mm, their "
            f"directions {t['angle_near_deg']:.0f} deg off",
            flush=True,
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--scenario", default="novice", choices=sorted(SCENARIOS))
    p.add_argument(
        "--rail",
        default=None,
        type=rail_arg,
        help="a RailSpec.random seed or a rail name such as tight:medium:3",
    )
    p.add_argument("--learner", default="{}", help="proposed's hyper-parameters as JSON")
    p.add_argument(
        "--cache", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "ringrail_demo_cache")
    )
    args = p.parse_args(argv)
    if args.seeds < 1 or args.first_seed < 0:
        p.error("--seeds must be >= 1 and --first-seed >= 0")
    kwargs = json.loads(args.learner)
    if not isinstance(kwargs, dict):
        p.error("--learner must be a JSON object")
    scenario = RingScenario(**SCENARIOS[args.scenario], rail_seed=args.rail)
    t0 = time.perf_counter()
    results = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        results.append(diagnose(scenario, seed, kwargs, args.cache))
        print_report(results[-1])
    touches = [t for r in results for t in r["touches"]]
    in_plan = sum(t["planned_clr_mm"] <= 0 for t in touches)
    print(
        f"{scenario.label}: {sum(r['success'] for r in results)}/{len(results)} succeed; "
        f"{len(touches)} touches, {in_plan} planned into the wire, "
        f"{len(touches) - in_plan} from execution; median danger-direction angle "
        f"{np.nanmedian([r['angle_med_deg'] for r in results]):.0f} deg; "
        f"wall {time.perf_counter() - t0:.0f} s, load average {os.getloadavg()[0]:.1f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
