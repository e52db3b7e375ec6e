"""``ringrail tune``: grid search of one learner's hyper-parameters on development seeds.

Every combination of the search space (``[tune.LEARNER]`` of a grid file) is one scenario
evaluated on the development seeds through the same runner as ``sweep`` (so it has the
backends, the result store, ``--resume`` and ``ringrail report``). Combinations are
ranked by success rate, ties broken by the higher mean minimum clearance, then by grid
order; the best is written as ``{LEARNER: {...}}``, the form ``--learner-kwargs`` takes.

Why plain grid search: the spaces worth searching here are a few discrete values per
hyper-parameter (numbers of components, cost weights), every trial is a full set of
rollouts, and an exhaustive grid is deterministic, resumable task by task and trivially
parallel on any backend. A sequential optimiser (Optuna, Ray Tune's schedulers) pays off
for large continuous spaces with cheap trials — not this case — and would add a
dependency and an order-dependent search.

Only development seeds (0–999) are accepted: reported results use seeds >= 1000.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ringrail._atomic import atomic_write_text
from ringrail.errors import InvalidParameterError

__all__ = ["DEV_SEED_LIMIT", "run_tune", "write_tune"]

#: Seeds below this are development seeds (for tuning); reported results use the rest.
DEV_SEED_LIMIT = 1000


def _combos(space: Mapping[str, Sequence]) -> list[dict[str, Any]]:
    keys = list(space)
    return [dict(zip(keys, values)) for values in itertools.product(*(space[k] for k in keys))]


def run_tune(
    base,
    learner: str,
    space: Mapping[str, Sequence],
    dev_seeds: Sequence[int],
    out: str | os.PathLike,
    *,
    best_path: str | os.PathLike | None = None,
    jobs: int | None = None,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Evaluate every combination of ``space`` on ``dev_seeds``; write the ranking and the best.

    Args:
        base: the scenario (an :class:`~ringrail.eval.evaluate.EvalConfig`); its
            ``learner_kwargs[learner]`` are the starting point each combination updates.
        learner: the learner to tune.
        space: hyper-parameter → values to try.
        dev_seeds: development seeds (each < 1000).
        out: output directory (``tune.json``, ``tune.md``, ``best.json``, the store).
        best_path: where else to write the best settings (default: only ``out/best.json``).
        jobs, backend, address, resume, progress: as for ``run_evaluation``.

    Returns:
        dict with ``settings`` (the best combination merged into the base kwargs),
        ``success_rate``, ``path`` (the best-settings file) and ``ranking``.
    """
    from ringrail.eval.evaluate import SeedTask, check_inputs, validate_seeds
    from ringrail.eval.runner import resolve_jobs, run_and_commit
    from ringrail.eval.store import RunDirectory

    seeds = validate_seeds(dev_seeds)
    test = [s for s in seeds if s >= DEV_SEED_LIMIT]
    if test:
        raise InvalidParameterError(
            f"dev_seeds must be development seeds (< {DEV_SEED_LIMIT}); seeds >= "
            f"{DEV_SEED_LIMIT} are kept for reported results, got {test[:3]!r}"
        )
    if not space or not all(isinstance(v, (list, tuple)) and v for v in space.values()):
        raise InvalidParameterError(
            f"space must map hyper-parameters to non-empty lists, got {dict(space)!r}"
        )
    start = dict(base.learner_kwargs.get(learner, {}))
    scenarios = []
    for combo in _combos(space):
        label = ", ".join(f"{k}={v}" for k, v in combo.items())
        cfg = replace(
            base, learners=(learner,), learner_kwargs={learner: {**start, **combo}}, scenario=label
        )
        check_inputs(cfg)
        scenarios.append(cfg)
    jobs = resolve_jobs(jobs)
    tasks = [SeedTask(cfg, s) for cfg in scenarios for s in seeds]
    run = {
        "command": "tune",
        "learner": learner,
        "space": {k: list(v) for k, v in space.items()},
        "scenarios": [c.to_dict() for c in scenarios],
        "seeds": seeds,
        "tasks": [t.key for t in tasks],
        "best_path": None if best_path is None else os.fspath(Path(best_path).absolute()),
    }
    best = run_and_commit(
        RunDirectory(out, resume=resume).open(run),
        run,
        tasks,
        write_tune,
        backend=backend,
        jobs=jobs,
        address=address,
        progress=progress,
        desc=f"tune {learner}",
    )
    best["path"] = os.fspath(best_path or Path(out) / "best.json")
    if best_path is not None:
        atomic_write_text(best_path, json.dumps({learner: best["settings"]}, indent=1) + "\n")
    if log:
        log(f"wrote {Path(out) / 'tune.md'}, tune.json, best.json")
    return best


def _score(res: dict, learner: str) -> tuple[float, float]:
    s = res["summary"][learner]
    clearance = s["metrics"]["min_clearance"]["mean"]
    return s["success_rate"]["rate"], clearance if clearance is not None and math.isfinite(
        clearance
    ) else -math.inf


def write_tune(out: str | os.PathLike, run: dict, records: Sequence) -> dict[str, Any]:
    """Write ``tune.json``, ``tune.md``, ``best.json`` and ``report.html`` from a stored run.

    Returns:
        dict with ``settings``, ``success_rate`` and ``ranking``.
    """
    from ringrail.eval import report
    from ringrail.eval.evaluate import collect_results, config_from_dict
    from ringrail.eval.html import write_html_report
    from ringrail.eval.store import write_run_json

    out = Path(out)
    learner = run["learner"]
    scenarios = [config_from_dict(d) for d in run["scenarios"]]
    per = len(run["seeds"])
    results = [
        collect_results(cfg, records[i * per : (i + 1) * per]) for i, cfg in enumerate(scenarios)
    ]
    order = sorted(
        range(len(results)),
        key=lambda i: (-_score(results[i], learner)[0], -_score(results[i], learner)[1], i),
    )
    ranking = []
    for rank, i in enumerate(order, 1):
        rate, clearance = _score(results[i], learner)
        ranking.append(
            {
                "rank": rank,
                "settings": scenarios[i].learner_kwargs[learner],
                "success_rate": rate,
                "mean_min_clearance": clearance if math.isfinite(clearance) else None,
                "errors": results[i]["summary"][learner]["errors"],
            }
        )
    best = ranking[0]
    write_run_json(out, run)
    report.write_json(
        out / "tune.json",
        {
            "learner": learner,
            "seeds": run["seeds"],
            "space": run["space"],
            "ranking": ranking,
            "timing": run.get("timing", {}),
        },
    )
    atomic_write_text(out / "best.json", json.dumps({learner: best["settings"]}, indent=1) + "\n")
    seeds = run["seeds"]
    lines = [
        f"# ringrail tune {learner}",
        "",
        f"Grid search over {', '.join(run['space'])} on development seeds {seeds[0]}..{seeds[-1]} "
        f"({len(seeds)} seeds); ranked by success rate, then mean minimum clearance.",
        "",
        "| rank | settings | success rate | mean min clearance (mm) | errors |",
        "|---|---|---|---|---|",
    ]
    for r in ranking:
        mm = "—" if r["mean_min_clearance"] is None else f"{r['mean_min_clearance'] * 1e3:.2f}"
        lines.append(
            f"| {r['rank']} | `{json.dumps(r['settings'])}` | {r['success_rate']:.2f} | {mm} | "
            f"{r['errors']} |"
        )
    lines += ["", f"Best: `--learner-kwargs '{json.dumps({learner: best['settings']})}'`", ""]
    atomic_write_text(out / "tune.md", "\n".join(lines))
    write_html_report(out / "report.html", out / "tune.md")
    return {"settings": best["settings"], "success_rate": best["success_rate"], "ranking": ranking}
