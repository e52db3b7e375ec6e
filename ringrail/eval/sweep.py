"""Scenario sweep: demo mixes from all-successful to all-failed, and every teleoperator.

Two families of scenarios, all evaluated with the same protocol and seeds:

* **mix k/n** (k = 0..n failed of n demonstrations): for each seed, demonstrations are
  collected one at a time with the chosen operator (the study preset by default) into a
  pool, until the pool holds k failed and n − k successful ones (or ``max_pool`` demos
  were collected). The first k failed and the first n − k successful demonstrations, in
  collection order, form the set. If the operator did not produce enough of one kind
  within ``max_pool`` attempts, the shortfall is filled from a fallback preset (successes
  from ``"expert"``, failures from ``"novice"``) and counted in the results (``mix``), so a
  table never silently mixes operators.
* **operator p**: n demonstrations from preset p, as they come (the mix is whatever p
  produces).

Outputs in ``out_dir``: ``sweep.json`` (all per-rollout records and per-scenario
summaries), ``sweep.csv``, ``sweep.md`` (one table) and ``fig_sweep_mix.png`` (success
rate against the number of failed demonstrations).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ringrail._atomic import atomic_write_text
from ringrail.errors import InvalidParameterError, MixError
from ringrail.eval.demosets import FALLBACK_FAILED, FALLBACK_SUCCESS, mixed_demo_set
from ringrail.eval.evaluate import (
    EvalConfig,
    SeedTask,
    check_inputs,
    collect_results,
    config_from_dict,
)
from ringrail.eval.machine import machine_description
from ringrail.eval.metrics import METRIC_NAMES

__all__ = [
    "FALLBACK_FAILED",
    "FALLBACK_SUCCESS",
    "MixError",
    "mixed_demo_set",
    "run_sweep",
    "sweep_scenarios",
    "write_sweep",
]


def sweep_scenarios(
    base: EvalConfig, mixes: Sequence[int] | None = None, operators: Sequence[str] | None = None
) -> list[EvalConfig]:
    """The sweep's scenarios: one config per demo mix and per teleoperator preset."""
    from ringrail.demos import OPERATOR_PRESETS

    n = base.n_demos
    mixes = list(range(n + 1)) if mixes is None else list(mixes)
    operators = list(OPERATOR_PRESETS) if operators is None else list(operators)
    out = [
        replace(base, n_failed=k, scenario=f"mix {k}/{n} failed ({base.operator})") for k in mixes
    ]
    out += [replace(base, operator=p, n_failed=None, scenario=f"operator {p}") for p in operators]
    return out


def _sweep_table(scen_results: Sequence[dict], learners: Sequence[str]) -> str:
    from ringrail.eval.report import format_ci, format_rate

    header = (
        ["scenario", "failed demos / seed"]
        + [f"`{n}` success [95 % Wilson]" for n in learners]
        + [f"`{n}` min clearance (mm)" for n in learners]
    )
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for res in scen_results:
        failed = [r["n_failed_demos"] for r in res["records"] if r["learner"] == learners[0]]
        cells = [res["config"]["scenario"], f"{np.mean(failed):.2f}"]
        cells += [format_rate(res["summary"][n]["success_rate"]) for n in learners]
        cells += [
            format_ci(res["summary"][n]["metrics"]["min_clearance"], 1e3, "{:.2f}")
            for n in learners
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_sweep(
    base: EvalConfig,
    seeds: Sequence[int],
    out_dir: str | os.PathLike,
    *,
    jobs: int | None = None,
    mixes: Sequence[int] | None = None,
    operators: Sequence[str] | None = None,
    scenarios: Sequence[EvalConfig] | None = None,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Evaluate every sweep scenario over ``seeds`` and write the sweep table.

    Args:
        base: the configuration the scenarios vary.
        seeds: distinct non-negative seeds, the same for every scenario.
        out_dir: output directory (committed together at the end, as for
            :func:`~ringrail.eval.evaluate.run_evaluation`).
        jobs, backend, address, resume, progress: as for ``run_evaluation``.
        mixes, operators: the default scenarios (:func:`sweep_scenarios`).
        scenarios: explicit scenarios instead (e.g. from a grid file); each is checked
            with :func:`~ringrail.eval.evaluate.check_inputs` before any task runs.

    Returns:
        dict with ``scenarios`` (each a results dict like ``results.json``), ``table`` and
        ``timing``.
    """
    from ringrail.eval.evaluate import validate_seeds
    from ringrail.eval.runner import resolve_jobs, run_and_commit
    from ringrail.eval.store import RunDirectory

    seeds = validate_seeds(seeds)
    if scenarios is None:
        if base.demos is not None:
            raise InvalidParameterError(
                "a sweep collects its own demonstrations; do not pass demos"
            )
        scenarios = sweep_scenarios(base, mixes, operators)
    scenarios = list(scenarios)
    labels = [c.scenario for c in scenarios]
    if not scenarios or len(set(labels)) != len(labels):
        raise InvalidParameterError(
            f"scenarios must be a non-empty list with distinct labels, got {labels!r}"
        )
    for cfg in scenarios:
        check_inputs(cfg)
    jobs = resolve_jobs(jobs)
    tasks = [SeedTask(cfg, s) for cfg in scenarios for s in seeds]
    run = {
        "command": "sweep",
        "base": base.to_dict(),
        "scenarios": [c.to_dict() for c in scenarios],
        "seeds": seeds,
        "tasks": [t.key for t in tasks],
    }
    out = run_and_commit(
        RunDirectory(out_dir, resume=resume).open(run),
        run,
        tasks,
        write_sweep,
        backend=backend,
        jobs=jobs,
        address=address,
        progress=progress,
        desc="sweep",
    )
    if log:
        log(f"wrote {Path(out_dir) / 'sweep.md'}, sweep.json, sweep.csv, fig_sweep_mix.png")
    return out


def write_sweep(out: str | os.PathLike, run: dict, flat: Sequence) -> dict:
    """Write ``sweep.json``, ``sweep.csv``, ``sweep.md``, ``report.html`` and the figure from
    ``run`` (``run.json``) and the records of its tasks, in task order."""
    from ringrail.eval import report
    from ringrail.eval.html import write_html_report
    from ringrail.eval.store import write_run_json

    out = Path(out)
    base = config_from_dict(run["base"])
    scenarios = [config_from_dict(d) for d in run["scenarios"]]
    seeds = list(run["seeds"])
    timing = run.get("timing", {})
    per = len(seeds)
    scen_results = [
        collect_results(
            cfg,
            flat[i * per : (i + 1) * per],
            jobs=timing.get("jobs"),
            backend=timing.get("backend", "local"),
            machine=timing.get("machine"),
        )
        for i, cfg in enumerate(scenarios)
    ]
    records = [r for res in scen_results for r in res["records"]]
    data = {
        "schema": report.SCHEMA,
        "kind": "sweep",
        "seeds": seeds,
        "base": base.to_dict(),
        "scenarios": [{k: v for k, v in res.items() if k != "timing"} for res in scen_results],
        "timing": {
            "jobs": timing.get("jobs"),
            "backend": timing.get("backend", "local"),
            "wall_time": timing.get("wall_time", float("nan")),
            "machine": timing.get("machine") or machine_description(),
        },
    }
    write_run_json(out, run)
    report.write_json(out / "sweep.json", data)
    report.write_csv(out / "sweep.csv", records, METRIC_NAMES)
    table = _sweep_table(scen_results, base.learners)
    has_fig = _plot_mix(out / "fig_sweep_mix.png", scen_results, base.learners)
    wall = data["timing"]["wall_time"]
    text = [
        "# ringrail scenario sweep",
        "",
        f"{len(seeds)} seeds per scenario, {base.n_demos} demonstrations per seed, learners "
        f"{', '.join(base.learners)}. Mix scenarios draw a pool from the `{base.operator}` "
        "operator "
        f"(fallback presets `{FALLBACK_SUCCESS}`/`{FALLBACK_FAILED}` only for a shortfall: "
        f"{_fallback_note(scen_results)}).",
        "",
        table,
        "",
        *(
            ["![success rate against failed demonstrations](fig_sweep_mix.png)", ""]
            if has_fig
            else []
        ),
        f"{data['timing']['jobs']} job(s) on the {data['timing']['backend']} backend, wall time "
        f"{wall:.1f} s, {data['timing']['machine']}.",
        "",
    ]
    atomic_write_text(out / "sweep.md", "\n".join(text))
    write_html_report(out / "report.html", out / "sweep.md")
    return {"scenarios": scen_results, "table": table, "timing": data["timing"]}


def _fallback_note(scen_results) -> str:
    fs = sum(m.get("fallback_success", 0) for res in scen_results for m in res.get("mix", []))
    ff = sum(m.get("fallback_failed", 0) for res in scen_results for m in res.get("mix", []))
    return f"{fs} successful and {ff} failed demonstrations came from a fallback"


def _plot_mix(path, scen_results, learners) -> bool:
    from ringrail.eval.plots import _colour, _pyplot, _save

    mixes = [r for r in scen_results if r["config"].get("n_failed") is not None]
    if not mixes:
        return False
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4))
    k = np.array([r["config"]["n_failed"] for r in mixes])
    for i, name in enumerate(learners):
        sr = [r["summary"][name]["success_rate"] for r in mixes]
        rate = np.array([s["rate"] for s in sr])
        err = np.clip(
            np.vstack([rate - [s["ci_low"] for s in sr], [s["ci_high"] for s in sr] - rate]),
            0.0,
            None,
        )
        shift = (i - (len(learners) - 1) / 2) * 0.08
        ax.errorbar(
            k + shift, rate, yerr=err, marker="o", capsize=4, color=_colour(name, i), label=name
        )
        cs = [r["summary"][name]["metrics"]["contact_steps"] for r in mixes]
        mean = np.array([c["mean"] if c["mean"] is not None else np.nan for c in cs], dtype=float)
        half = np.array(
            [c["ci_half"] if c.get("ci_half") is not None else np.nan for c in cs], dtype=float
        )
        bx.errorbar(
            k + shift,
            mean,
            yerr=np.nan_to_num(half),
            marker="o",
            capsize=4,
            color=_colour(name, i),
            label=name,
        )
    labels = [f"{x}/{mixes[0]['config']['n_demos']}" for x in k]
    for a in (ax, bx):
        a.set_xticks(k)
        a.set_xticklabels(labels)
        a.set_xlabel("failed demonstrations in the set")
        a.grid(alpha=0.3)
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.05)
    ax.set_title(f"Success rate ({len(mixes[0]['seeds'])} seeds, 95 % Wilson CI)")
    ax.legend()
    bx.set_yscale("symlog", linthresh=1.0)  # all-failed TLFSD reaches hundreds; the rest are a few
    bx.set_ylim(bottom=0.0)  # counts: the t-interval's negative tail carries no information
    bx.set_ylabel("contact steps per rollout (symlog)")
    bx.set_title("Contact steps (mean, 95 % t-CI)")
    _save(fig, path)
    return True
