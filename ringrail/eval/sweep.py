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
import time
from dataclasses import replace
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ringrail.eval.evaluate import EvalConfig, collect_results, machine_description, run_tasks, subseed
from ringrail.errors import RingRailError
from ringrail.eval.metrics import METRIC_NAMES

__all__ = ["MixError", "mixed_demo_set", "sweep_scenarios", "run_sweep", "FALLBACK_SUCCESS", "FALLBACK_FAILED"]

class MixError(RingRailError, RuntimeError):
    """Neither the operator nor the fallback produced the demonstrations a mix needs."""


FALLBACK_SUCCESS = "expert"
FALLBACK_FAILED = "novice"


def _collect_until(env, operator, want_succ: int, want_fail: int, max_pool: int, seed: int,
                   succ: list, fail: list, start_index: int) -> int:
    from ringrail.eval import evaluate

    i = 0
    while (len(succ) < want_succ or len(fail) < want_fail) and i < max_pool:
        (demo,) = list(evaluate.collect(env, operator, 1, seed=subseed(seed, "pool", start_index + i)))
        (fail if demo.failed else succ).append((start_index + i, demo))
        i += 1
    return i


def mixed_demo_set(env, operator: str, n: int, n_failed: int, seed: int, max_pool: int | None = None):
    """A demonstration set with exactly ``n_failed`` failed demonstrations of ``n``.

    Args:
        env: the environment to collect in.
        operator: teleoperator preset for the pool.
        n: set size.
        n_failed: failed demonstrations wanted, 0..n.
        seed: seed of the pool (operator and resets).
        max_pool: demonstrations collected with ``operator`` at most (default 6 n).

    Returns:
        (DemoSet, info) where info records the pool size and how many demonstrations came
        from the fallback presets.
    """
    from ringrail.demos import DemoSet, ScriptedTeleoperator

    if not 0 <= n_failed <= n:
        raise ValueError(f"n_failed must be in [0, {n}], got {n_failed!r}")
    max_pool = 6 * n if max_pool is None else max_pool
    want_succ, want_fail = n - n_failed, n_failed
    succ: list = []
    fail: list = []
    op = ScriptedTeleoperator.from_preset(operator, random_state=subseed(seed, "demos"))
    pool = _collect_until(env, op, want_succ, want_fail, max_pool, seed, succ, fail, 0)
    info = {"n_failed": n_failed, "operator": operator, "pool": pool, "pool_failed": len(fail),
            "fallback_success": 0, "fallback_failed": 0}
    if len(succ) < want_succ:
        before = len(succ)
        # The expert is used only for what the operator could not supply; a separate list
        # keeps these behind every demonstration of the requested operator.
        extra_s: list = []
        fb = ScriptedTeleoperator.from_preset(FALLBACK_SUCCESS, random_state=subseed(seed, "demos", 1))
        _collect_until(env, fb, want_succ - before, 0, 6 * n, seed, extra_s, [], 10_000)
        succ += extra_s
        info["fallback_success"] = min(len(extra_s), want_succ - before)
    if len(fail) < want_fail:
        before = len(fail)
        extra_f: list = []
        fb = ScriptedTeleoperator.from_preset(FALLBACK_FAILED, random_state=subseed(seed, "demos", 2))
        _collect_until(env, fb, 0, want_fail - before, 6 * n, seed, [], extra_f, 20_000)
        fail += extra_f
        info["fallback_failed"] = min(len(extra_f), want_fail - before)
    chosen = succ[:want_succ] + fail[:want_fail]
    if len(chosen) < n:
        raise MixError(f"could not assemble {n_failed}/{n} failed demonstrations (seed {seed}): "
                           f"{len(succ)} successful, {len(fail)} failed collected")
    chosen.sort(key=lambda item: item[0])
    demos = [d for _, d in chosen]
    return DemoSet(demos, meta=_set_meta(env, operator, seed, info)), info


def _set_meta(env, operator, seed, info) -> dict:
    u = env.unwrapped
    meta = {"env_id": "ringrail/RingRail-v0", "operator": operator, "seed": int(seed), "mix": info}
    spec = getattr(u, "rail_spec", None)
    if spec is not None and hasattr(spec, "to_dict"):
        meta["rail_spec"] = spec.to_dict()
    return meta


def sweep_scenarios(base: EvalConfig, mixes: Sequence[int] | None = None,
                    operators: Sequence[str] | None = None) -> list[EvalConfig]:
    """The sweep's scenarios: one config per demo mix and per teleoperator preset."""
    from ringrail.demos import OPERATOR_PRESETS

    n = base.n_demos
    mixes = list(range(n + 1)) if mixes is None else list(mixes)
    operators = list(OPERATOR_PRESETS) if operators is None else list(operators)
    out = [replace(base, n_failed=k, scenario=f"mix {k}/{n} failed ({base.operator})") for k in mixes]
    out += [replace(base, operator=p, n_failed=None, scenario=f"operator {p}") for p in operators]
    return out


def _sweep_table(scen_results: Sequence[dict], learners: Sequence[str]) -> str:
    from ringrail.eval.report import format_ci, format_rate

    header = ["scenario", "failed demos / seed"] + [f"`{n}` success [95 % Wilson]" for n in learners] + \
             [f"`{n}` min clearance (mm)" for n in learners]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for res in scen_results:
        failed = [r["n_failed_demos"] for r in res["records"] if r["learner"] == learners[0]]
        cells = [res["config"]["scenario"], f"{np.mean(failed):.2f}"]
        cells += [format_rate(res["summary"][n]["success_rate"]) for n in learners]
        cells += [format_ci(res["summary"][n]["metrics"]["min_clearance"], 1e3, "{:.2f}") for n in learners]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_sweep(base: EvalConfig, seeds: Sequence[int], out_dir: str | os.PathLike, *, jobs: int = 1,
              mixes: Sequence[int] | None = None, operators: Sequence[str] | None = None,
              progress: bool = True, log: Callable[[str], None] | None = None) -> dict:
    """Evaluate every sweep scenario over ``seeds`` and write the sweep table.

    Returns:
        dict with ``scenarios`` (each a results dict like ``results.json``) and ``timing``.
    """
    from ringrail.eval import report
    from ringrail.eval.evaluate import _validate_seeds, check_inputs
    from ringrail.eval.fileio import atomic_write_text

    seeds = _validate_seeds(seeds)
    if base.demos is not None:
        raise ValueError("a sweep collects its own demonstrations; do not pass demos")
    check_inputs(base)
    scenarios = sweep_scenarios(base, mixes, operators)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(cfg, s, {}) for cfg in scenarios for s in seeds]
    t0 = time.perf_counter()
    flat = run_tasks(tasks, jobs=jobs, progress=progress, desc="sweep")
    wall = time.perf_counter() - t0
    per = len(seeds)
    scen_results = [collect_results(cfg, flat[i * per:(i + 1) * per], jobs, float("nan"))
                    for i, cfg in enumerate(scenarios)]
    records = [r for res in scen_results for r in res["records"]]
    data = {"schema": report.SCHEMA, "kind": "sweep", "seeds": seeds, "base": base.to_dict(),
            "scenarios": [{k: v for k, v in res.items() if k != "timing"} for res in scen_results],
            "timing": {"jobs": jobs, "wall_time": wall, "machine": machine_description()}}
    report.write_json(out / "sweep.json", data)
    report.write_csv(out / "sweep.csv", records, METRIC_NAMES)
    table = _sweep_table(scen_results, base.learners)
    _plot_mix(out / "fig_sweep_mix.png", scen_results, base.learners)
    text = [
        "# ringrail scenario sweep", "",
        f"{len(seeds)} seeds per scenario, {base.n_demos} demonstrations per seed, learners "
        f"{', '.join(base.learners)}. Mix scenarios draw a pool from the `{base.operator}` operator "
        f"(fallback presets `{FALLBACK_SUCCESS}`/`{FALLBACK_FAILED}` only for a shortfall: "
        f"{_fallback_note(scen_results)}).", "",
        table, "",
        "![success rate against failed demonstrations](fig_sweep_mix.png)", "",
        f"{jobs} job(s), wall time {wall:.1f} s, {machine_description()}.", "",
    ]
    atomic_write_text(out / "sweep.md", "\n".join(text))
    if log:
        log(f"wrote {out / 'sweep.md'}, sweep.json, sweep.csv, fig_sweep_mix.png")
    return {"scenarios": scen_results, "table": table, "timing": data["timing"]}


def _fallback_note(scen_results) -> str:
    fs = sum(m.get("fallback_success", 0) for res in scen_results for m in res.get("mix", []))
    ff = sum(m.get("fallback_failed", 0) for res in scen_results for m in res.get("mix", []))
    return f"{fs} successful and {ff} failed demonstrations came from a fallback"


def _plot_mix(path, scen_results, learners) -> None:
    from ringrail.eval.plots import _colour, _pyplot, _save

    mixes = [r for r in scen_results if r["config"].get("n_failed") is not None]
    if not mixes:
        return
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4))
    k = np.array([r["config"]["n_failed"] for r in mixes])
    for i, name in enumerate(learners):
        sr = [r["summary"][name]["success_rate"] for r in mixes]
        rate = np.array([s["rate"] for s in sr])
        err = np.clip(np.vstack([rate - [s["ci_low"] for s in sr], [s["ci_high"] for s in sr] - rate]), 0.0, None)
        shift = (i - (len(learners) - 1) / 2) * 0.08
        ax.errorbar(k + shift, rate, yerr=err, marker="o", capsize=4, color=_colour(name, i), label=name)
        cs = [r["summary"][name]["metrics"]["contact_steps"] for r in mixes]
        mean = np.array([c["mean"] if c["mean"] is not None else np.nan for c in cs], dtype=float)
        half = np.array([c["ci_half"] if c.get("ci_half") is not None else np.nan for c in cs], dtype=float)
        bx.errorbar(k + shift, mean, yerr=np.nan_to_num(half), marker="o", capsize=4, color=_colour(name, i),
                    label=name)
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
