"""Timing of the learners (fit + reproduce), of DTW alignment, and of TLFSD with
analytic gradients against the reference's finite-difference BFGS.

Usage::

    python benchmarks/bench_learners.py                 # T = 250 500 1000 2000, Q = 6
    python benchmarks/bench_learners.py --sizes 250 500 --fd-steps 40 --repeats 1
    python benchmarks/bench_learners.py --sizes 1000 --study2d-seeds 8 --rail-presets study novice

Data: 5 demonstrations of a smooth 6-D trajectory (3-D positions on a few-cm curve plus
3 rotation features, as produced by ``fit_demos``), lengths T +- 5 %, 2 of them failed
(a labelled bulge). Each figure is the best of ``--repeats`` runs (the machine is
shared). Prints a table; ``--json PATH`` also writes the figures (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits


def make_demos(T: int, rng: np.random.Generator, n_demos: int = 5, n_failed: int = 2):
    X, L = [], []
    for i in range(n_demos):
        Ti = int(T * (1 + 0.05 * rng.uniform(-1, 1)))
        s = np.linspace(0, 1, Ti) ** (1 + 0.1 * rng.standard_normal())
        pos = np.stack([0.08 * s, 0.03 * np.sin(2 * np.pi * s), 0.01 * np.sin(np.pi * s)], axis=1)
        rot = 0.01 * np.stack([np.cos(2 * np.pi * s), 0.2 * np.sin(np.pi * s), 0.1 * s], axis=1)
        x = np.hstack([pos, rot]) + 2e-4 * rng.standard_normal((Ti, 6))
        lab = np.zeros(Ti, dtype=bool)
        if i >= n_demos - n_failed:
            c = rng.uniform(0.3, 0.7)
            bump = 0.004 * np.exp(-0.5 * ((s - c) / 0.03) ** 2)
            x[:, 1] += bump
            lab = bump > 0.0025
        X.append(x)
        L.append(lab)
    return X, L


def fresh_fit(name, X, L, **kwargs):
    """A fit that makes its GMM fits (identical fits are cached across learners within
    a process, which would turn every repeat after the first into a cache hit)."""
    from ringrail.learners import gmm, make_learner

    gmm._FIT_CACHE.clear()
    return make_learner(name, random_state=0, **kwargs).fit(X, L)


def best_of(fn, repeats: int, cpu: dict | None = None) -> float:
    """Best wall time of ``repeats`` runs; the process CPU time of that run goes to
    ``cpu["s"]`` (less sensitive than wall time to other jobs on a shared machine)."""
    best = None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall, proc = time.perf_counter() - t0, time.process_time() - c0
        if best is None or wall < best[0]:
            best = (wall, proc)
    if cpu is not None:
        cpu["s"] = best[1]
    return best[0]


def study2d(names, n_seeds: int) -> dict:
    """Mean RMSE / band violation / max excursion over seeds on the 2-D study's scenarios."""
    from ringrail.eval.study2d import generate_scenario, run_method

    res = {}
    print(f"# 2-D study (ringrail.eval.study2d defaults), seeds 0..{n_seeds - 1}, learner defaults")
    for pattern in ("sine", "cosine"):
        for name in names:
            rows = [
                run_method(name, generate_scenario(pattern, random_state=s), random_state=0)
                for s in range(n_seeds)
            ]
            agg = {
                k: float(np.nanmean([r[k] for r in rows]))
                for k in ("rmse", "violation", "max_excursion", "seconds")
            }
            res[f"{pattern}/{name}"] = agg
            print(
                f"{pattern:>7} {name:>9}: RMSE {agg['rmse']:.3f}, "
                f"violation {100 * agg['violation']:.1f} %, "
                f"max excursion {agg['max_excursion']:.3f}, {agg['seconds']:.2f} s"
            )
    return res


def rail_clearance(names, presets) -> dict:
    """Collect 5 demos per preset (seed 0) and check each learner's poses with Rail.clearance."""
    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the env)
    from ringrail.demos import ScriptedTeleoperator, collect_demos
    from ringrail.geometry import Rail, RailSpec
    from ringrail.learners import make_learner
    from ringrail.learners.preprocess import features_to_poses

    res = {}
    env = gym.make("ringrail/RingRail-v0", action_mode="pose", max_episode_steps=3000)
    print(
        "# default rail, 5 demos per preset (seed 0); clearance of the commanded poses (no rollout)"
    )
    for preset in presets:
        ds = collect_demos(env, ScriptedTeleoperator.from_preset(preset), n=5, seed=0)
        rail = Rail(RailSpec.from_dict(ds.meta["rail_spec"]))
        n_failed = sum(bool(d.failed) for d in ds)
        row = {"n_failed": n_failed}
        for name in names:
            m = make_learner(name, random_state=0).fit_demos(ds)
            c = rail.clearance(m.reproduce_poses(len(m.t_)))
            row[name] = {
                "min_clearance_m": float(c.min()),
                "contact_fraction": float(np.mean(c <= 0)),
            }
        ok = ~m.failed_ if (~m.failed_).any() else np.ones(len(ds), bool)
        mean_poses = features_to_poses(
            m.aligned_[ok].mean(axis=0), m.mean_rotation_, m.rotation_length_
        )
        row["mean_of_aligned_demos"] = {"min_clearance_m": float(rail.clearance(mean_poses).min())}
        res[preset] = row
        print(
            f"{preset:>12} ({n_failed}/5 failed): "
            + ", ".join(
                f"{k} {1e3 * v['min_clearance_m']:+.2f} mm"
                + (
                    f" ({100 * v['contact_fraction']:.1f} % <= 0)"
                    if "contact_fraction" in v
                    else ""
                )
                for k, v in row.items()
                if isinstance(v, dict)
            )
        )
    env.close()
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000, 2000])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument(
        "--fd-steps", type=int, default=60, help="T for the finite-difference TLFSD comparison"
    )
    p.add_argument("--json", default=None, help="write the figures to this JSON file")
    p.add_argument(
        "--study2d-seeds",
        type=int,
        default=0,
        help="also score the learners on ringrail.eval.study2d scenarios, seeds 0..N-1",
    )
    p.add_argument(
        "--rail-presets",
        nargs="*",
        default=[],
        help="also collect 5 demos per teleoperator preset on the default rail (MuJoCo) and "
        "report the clearance of each learner's commanded poses",
    )
    args = p.parse_args(argv)

    from ringrail.learners import available_learners, make_learner, preprocess

    rng = np.random.default_rng(0)
    names = [n for n in ("gmm", "tlfsd", "proposed") if n in available_learners()]
    out = {
        "machine": (
            f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
        ),
        "fit_reproduce_s": {},
        "fit_reproduce_cpu_s": {},
        "dtw_s": {},
    }
    print(f"# {out['machine']}; 5 demos, Q = 6, best of {args.repeats}")
    print("wall-clock seconds (process CPU seconds of the same run)")
    print(f"{'T':>6} {'DTW':>15} " + " ".join(f"{n:>15}" for n in names))
    # Warm-up: first calls pay imports and dtaidistance's library load.
    Xw, Lw = make_demos(100, np.random.default_rng(5))
    for name in names:
        make_learner(name, random_state=0).fit(Xw, Lw).reproduce(10)
    for T in args.sizes:
        X, L = make_demos(T, rng)
        demos, labels = preprocess.validate_demos(X, L)

        def dtw_only(demos=demos, labels=labels):
            with threadpool_limits(1, "blas"):
                preprocess.align_demos(demos, labels, method="dtw")

        c = {}
        out["dtw_s"][T] = best_of(dtw_only, args.repeats, c)
        dtw_cpu = c["s"]
        row, row_cpu = {}, {}
        for name in names:
            row[name] = best_of(
                lambda name=name, X=X, L=L, T=T: fresh_fit(name, X, L).reproduce(T),
                args.repeats,
                c,
            )
            row_cpu[name] = c["s"]
        out["fit_reproduce_s"][T] = row
        out["fit_reproduce_cpu_s"][T] = row_cpu
        cells = [f"{out['dtw_s'][T]:.3f} ({dtw_cpu:.3f})"] + [
            f"{row[n]:.3f} ({row_cpu[n]:.3f})" for n in names
        ]
        print(f"{T:>6} " + " ".join(f"{x:>15}" for x in cells))

    if 500 in out["fit_reproduce_s"] and 2000 in out["fit_reproduce_s"]:
        ratio = {n: out["fit_reproduce_s"][2000][n] / out["fit_reproduce_s"][500][n] for n in names}
        ratio_cpu = {
            n: out["fit_reproduce_cpu_s"][2000][n] / out["fit_reproduce_cpu_s"][500][n]
            for n in names
        }
        out["ratio_2000_over_500"] = ratio
        out["ratio_2000_over_500_cpu"] = ratio_cpu
        print(
            "time(T=2000) / time(T=500), wall (CPU): "
            + ", ".join(f"{n} {ratio[n]:.2f}x ({ratio_cpu[n]:.2f}x)" for n in names)
        )

    # TLFSD: analytic gradient + L-BFGS-B vs the reference's BFGS with finite differences,
    # same data, same objective, same run.
    T = args.fd_steps
    X, L = make_demos(T, np.random.default_rng(1))
    res = {}
    for grad in ("analytic", "numeric"):
        reps = args.repeats if grad == "analytic" else 1
        holder = {}

        def run(holder=holder, grad=grad):
            holder["m"] = fresh_fit("tlfsd", X, L, gradient=grad, max_iter=100000)

        res[grad] = {"fit_s": best_of(run, reps)}
        m = holder["m"]
        res[grad]["optimize_s"] = m.optimize_seconds_
        res[grad]["cost"] = float(m.objective_.value_and_grad_full(m.trajectory_)[0])
        res[grad]["evaluations"] = m.n_evaluations_
        res[grad]["trajectory"] = m.reproduce(T)
    diff = float(np.abs(res["analytic"]["trajectory"] - res["numeric"]["trajectory"]).max())
    speedup_opt = res["numeric"]["optimize_s"] / res["analytic"]["optimize_s"]
    speedup_fit = res["numeric"]["fit_s"] / res["analytic"]["fit_s"]
    out["tlfsd_gradient"] = {
        "T": T,
        "Q": 6,
        "analytic_optimize_s": res["analytic"]["optimize_s"],
        "numeric_optimize_s": res["numeric"]["optimize_s"],
        "speedup_optimize": speedup_opt,
        "analytic_fit_s": res["analytic"]["fit_s"],
        "numeric_fit_s": res["numeric"]["fit_s"],
        "speedup_fit": speedup_fit,
        "analytic_cost": res["analytic"]["cost"],
        "numeric_cost": res["numeric"]["cost"],
        "max_trajectory_difference": diff,
        "numeric_function_evaluations": res["numeric"]["evaluations"],
    }
    print(
        f"TLFSD at T = {T}, Q = 6 ({(T - 2) * 6} variables): optimisation analytic L-BFGS-B "
        f"{res['analytic']['optimize_s']:.4f} s vs finite-difference BFGS "
        f"{res['numeric']['optimize_s']:.2f} s "
        f"({res['numeric']['evaluations']} cost evaluations) -> {speedup_opt:.0f}x; "
        f"whole fit (DTW + 2 GMMs + "
        f"optimisation) {res['analytic']['fit_s']:.3f} s vs {res['numeric']['fit_s']:.2f} s "
        f"-> {speedup_fit:.0f}x; "
        f"costs {res['analytic']['cost']:.8g} vs {res['numeric']['cost']:.8g}, "
        f"max trajectory difference {diff:.1e}"
    )
    if args.study2d_seeds:
        out["study2d"] = study2d(names, args.study2d_seeds)
    if args.rail_presets:
        out["rail"] = rail_clearance(names, args.rail_presets)
    if args.json:
        d = os.path.dirname(os.path.abspath(args.json))
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(out, f, indent=2, default=str)
        os.replace(tmp, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
