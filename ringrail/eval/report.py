"""Writers of ``results.json``, ``results.csv`` and ``report.md`` (all atomic).

``results.json`` layout (schema ``ringrail.eval/1``)::

    {"schema": ..., "config": {...}, "seeds": [...],
     "records": [{"seed", "learner", "n_demos", "n_failed_demos", "metrics": {...}}, ...],
     "summary": {learner: {"success_rate": {...}, "metrics": {name: {...}}}},
     "timing": {...}}

Everything except ``timing`` is a deterministic function of the configuration and the
seeds; wall-clock quantities (fit times, rollout times, the number of jobs, the machine)
live in ``timing`` only, so two runs can be compared honestly by dropping that key.
NaN is written as JSON ``null``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from ringrail._atomic import atomic_write_text
from ringrail.errors import ResultsFileError

__all__ = [
    "SCHEMA",
    "deterministic_part",
    "format_ci",
    "format_rate",
    "load_results",
    "write_csv",
    "write_json",
    "write_report",
]

SCHEMA = "ringrail.eval/1"

# Metric, table heading, unit scale, format: metres shown in millimetres for reading.
_DISPLAY = {
    "success": ("success", 1.0, "{:.2f}"),
    "contact_steps": ("contact steps", 1.0, "{:.1f}"),
    "contact_fraction": ("contact fraction", 1.0, "{:.3f}"),
    "contact_events": ("contact events", 1.0, "{:.2f}"),
    "min_clearance": ("min clearance (mm)", 1e3, "{:.2f}"),
    "mean_clearance": ("mean clearance (mm)", 1e3, "{:.2f}"),
    "completion": ("completion", 1.0, "{:.3f}"),
    "rmse_centreline": ("RMSE to centreline (mm)", 1e3, "{:.2f}"),
    "rmse_demo": ("RMSE to nearest successful demo, same time (mm)", 1e3, "{:.2f}"),
    "rmse_demo_path": ("RMS distance to nearest successful demo path (mm)", 1e3, "{:.2f}"),
    "path_length": ("path length (m)", 1.0, "{:.3f}"),
    "jerk": ("jerk, executed (m/s³)", 1.0, "{:.3g}"),
    "angular_jerk": ("angular jerk, executed (rad/s³)", 1.0, "{:.3g}"),
    "cmd_jerk": ("jerk, commanded (m/s³)", 1.0, "{:.3g}"),
    "cmd_angular_jerk": ("angular jerk, commanded (rad/s³)", 1.0, "{:.3g}"),
    "tracking_error_mean": ("mean tracking error (mm)", 1e3, "{:.2f}"),
    "tracking_error_max": ("max tracking error (mm)", 1e3, "{:.2f}"),
}


def _clean(obj):
    """Recursively turn numpy scalars/arrays into JSON types and NaN/inf into None."""
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy scalar or array
        return _clean(obj.tolist())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def deterministic_part(results: Mapping) -> dict:
    """``results`` without its wall-clock ``timing`` section (for reproducibility checks)."""
    return {k: v for k, v in results.items() if k != "timing"}


def write_json(path: str | os.PathLike, results: Mapping) -> Path:
    """Write ``results`` as indented JSON (NaN → null), atomically."""
    text = json.dumps(_clean(results), indent=2, sort_keys=False, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def load_results(path: str | os.PathLike) -> dict:
    """Read a ``results.json`` written by :func:`write_json`."""
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    if data.get("schema") != SCHEMA:
        raise ResultsFileError(
            f"{os.fspath(path)!r} is not a ringrail results file (schema {data.get('schema')!r})"
        )
    return data


def write_csv(
    path: str | os.PathLike,
    records: Sequence[Mapping],
    metric_names: Sequence[str],
    extra_columns: Sequence[str] = (),
) -> Path:
    """One row per (scenario, seed, learner) rollout, metrics as columns, SI units."""
    buf = io.StringIO()
    base = ["scenario", "seed", "learner", "n_demos", "n_failed_demos", *extra_columns]
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(base + list(metric_names))
    for rec in records:
        row = [rec.get(k, "") for k in base]
        for m in metric_names:
            v = rec["metrics"].get(m)
            row.append(
                ""
                if v is None or (isinstance(v, float) and not math.isfinite(v))
                else repr(float(v))
            )
        writer.writerow(row)
    return atomic_write_text(path, buf.getvalue())


def format_ci(stat: Mapping, scale: float = 1.0, fmt: str = "{:.3g}") -> str:
    """``mean ± ci_half`` (or just the mean when n < 2, ``–`` when nothing is finite)."""
    mean = stat.get("mean")
    if mean is None or not math.isfinite(mean):
        return "–"
    half = stat.get("ci_half")
    if half is None or not math.isfinite(half):
        return fmt.format(mean * scale)
    return f"{fmt.format(mean * scale)} ± {fmt.format(half * scale)}"


def format_rate(rate: Mapping) -> str:
    """``k/n = 0.85 [0.64, 0.95]`` with the Wilson interval."""
    return (
        f"{rate['successes']}/{rate['n']} = {rate['rate']:.2f} "
        f"[{rate['ci_low']:.2f}, {rate['ci_high']:.2f}]"
    )


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def summary_table(summary: Mapping[str, Mapping]) -> str:
    """The headline table: success rate with Wilson CI and the key metrics per learner."""
    keys = [
        "contact_steps",
        "contact_events",
        "min_clearance",
        "completion",
        "rmse_centreline",
        "rmse_demo_path",
        "cmd_angular_jerk",
    ]
    header = ["learner", "success rate [95 % Wilson CI]"] + [_DISPLAY[k][0] for k in keys]
    rows = []
    for learner, s in summary.items():
        row = [f"`{learner}`", format_rate(s["success_rate"])]
        for k in keys:
            _, scale, fmt = _DISPLAY[k]
            row.append(format_ci(s["metrics"].get(k, {}), scale, fmt))
        rows.append(row)
    return _md_table(header, rows)


def paired_table(paired: Mapping[str, Mapping]) -> str:
    """One row per comparison: discordant seeds and the exact McNemar p-value."""
    rows = []
    for label, p in paired.items():
        pv = p.get("p_value")
        rows.append(
            [
                label,
                str(p["n_pairs"]),
                str(p["a_only"]),
                str(p["b_only"]),
                str(p["both"]),
                str(p["neither"]),
                "–" if pv is None or not math.isfinite(pv) else f"{pv:.2g}",
            ]
        )
    return _md_table(
        [
            "comparison (a vs b)",
            "seeds",
            "only a succeeded",
            "only b succeeded",
            "both",
            "neither",
            "p (exact McNemar)",
        ],
        rows,
    )


def learner_table(stats: Mapping[str, Mapping]) -> str:
    """Every metric of one learner: mean ± 95 % t-CI, std, n."""
    rows = []
    for m, st in stats.items():
        if m == "success":  # a proportion: shown with its Wilson interval instead
            continue
        label, scale, fmt = _DISPLAY.get(m, (m, 1.0, "{:.3g}"))
        std = st.get("std")
        std_s = fmt.format(std * scale) if std is not None and math.isfinite(std) else "–"
        rows.append([label, format_ci(st, scale, fmt), std_s, str(st.get("n", 0))])
    return _md_table(["metric", "mean ± 95 % CI", "std", "n"], rows)


def write_report(
    path: str | os.PathLike,
    results: Mapping,
    figures: Sequence[str] = (),
    videos: Sequence[str] = (),
    title: str = "ringrail evaluation",
) -> Path:
    """Write the Markdown report of one evaluation run.

    Args:
        path: the ``report.md`` to write.
        results: the dict written to ``results.json``.
        figures: file names (relative to the report) of the figures to embed.
        videos: file names of the videos to link.
    """
    cfg = results.get("config", {})
    seeds = results.get("seeds", [])
    recs = results.get("records", [])
    timing = results.get("timing", {})
    parts = [f"# {title}", ""]
    n_demos = recs[0].get("n_demos", cfg.get("n_demos")) if recs else cfg.get("n_demos")
    source = (
        f"loaded from `{cfg['demos']}` (the same set for every seed)"
        if cfg.get("demos")
        else f"collected per seed with the `{cfg.get('operator')}` operator"
    )
    parts.append(
        f"{len(seeds)} seeds ({_seed_range(seeds)}), learners "
        f"{', '.join(cfg.get('learners', []))}, "
        f"{n_demos} demonstrations {source}, rail `{cfg.get('rail_name')}`."
    )
    if recs:
        by_seed = {}
        for r in recs:
            by_seed[r["seed"]] = r.get("n_failed_demos", 0)
        failed = sorted(by_seed.values())
        parts.append(
            f"Failed demonstrations per seed: mean {sum(failed) / len(failed):.2f} "
            f"(min {failed[0]}, max {failed[-1]}) of {n_demos}."
        )
    thr = results.get("completion_threshold")
    thr_s = f"{thr:.4f}" if isinstance(thr, float) else str(thr)
    if cfg.get("completion_threshold") is None and cfg.get("end_tolerance") is not None:
        thr_s += f", i.e. within {1e3 * cfg['end_tolerance']:.1f} mm of the end"
    parts += [
        "",
        f"Success = reaches the rail's end (progress ≥ {thr_s}) with zero contact steps. "
        "Intervals: success rate "
        "95 % Wilson score; other metrics mean ± 95 % Student-t CI over seeds.",
        "",
    ]
    parts += ["## Summary", "", summary_table(results["summary"]), ""]
    if results.get("paired"):
        parts += [
            "Seed-paired successes (same demonstrations; exact McNemar test on the discordant "
            "seeds):",
            "",
            paired_table(results["paired"]),
            "",
        ]
    for learner, s in results["summary"].items():
        parts += [
            f"## `{learner}`",
            "",
            f"Success rate {format_rate(s['success_rate'])} (95 % Wilson).",
            "",
            learner_table(s["metrics"]),
            "",
        ]
        if s.get("errors"):
            parts += [
                f"**{s['errors']} rollout(s) raised an error** (counted as failures), first: "
                f"`{s.get('first_error')}`",
                "",
            ]
        ft = timing.get("fit_time", {}).get(learner)
        if ft:
            parts += [f"Fit time: {format_ci(ft, 1.0, '{:.2f}')} s per seed (wall clock).", ""]
    if figures:
        parts += ["## Figures", ""] + [f"![{Path(f).stem}]({f})" for f in figures] + [""]
    if videos:
        parts += ["## Videos", ""] + [f"- [{Path(v).name}]({v})" for v in videos] + [""]
    if timing:
        parts += [
            "## Run",
            "",
            f"{timing.get('jobs')} job(s), wall time {timing.get('wall_time', float('nan')):.1f} "
            "s, "
            f"{timing.get('machine', '')}.",
            "",
        ]
    return atomic_write_text(path, "\n".join(parts))


def _seed_range(seeds: Sequence[int]) -> str:
    if not seeds:
        return "none"
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ", ".join(map(str, seeds))
