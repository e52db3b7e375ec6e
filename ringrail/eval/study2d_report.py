"""Tables, figures and files of the 2-D study (:mod:`ringrail.eval.study2d`).

:func:`write_outputs` writes what :func:`ringrail.eval.study2d_run.run_study` produced into a
directory, all atomically: ``study2d_figure.png`` (the study's Fig. 3 re-made for the
study-like seed), ``table.md`` / ``results.json``, ``sensitivity.md`` / ``.json`` with
``study2d_sensitivity.png``, and ``ablation.md`` / ``.json``. The Markdown builders and
the two plots are public for callers that want one of them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ringrail._atomic import atomic_write_bytes, atomic_write_text
from ringrail.eval.plots import LEARNER_COLOURS
from ringrail.eval.report import write_json
from ringrail.eval.study2d_run import STUDY_RMSE, StudyConfig
from ringrail.eval.study2d_scenario import Scenario, generate_scenario

__all__ = [
    "ablation_markdown",
    "plot_sensitivity",
    "plot_study",
    "results_markdown",
    "sensitivity_markdown",
    "write_outputs",
]

_LABELS = {"gmm": "GMM (all demos)", "tlfsd": "TLFSD", "proposed": "proposed"}
# The same colour per learner as the rollout figures (ringrail.eval.plots), so that the
# README's figures read alike.
_COLOURS = LEARNER_COLOURS


def _fmt(s: Mapping[str, Any], pct: bool = False) -> str:
    if s["n"] == 0:
        return "n/a"
    scale, unit = (100.0, "%") if pct else (1.0, "")
    digits = 1 if pct else 3
    text = f"{s['mean'] * scale:.{digits}f}"
    # One value has no spread: "± 0.000" would claim one.
    std = s["std"]
    text += (
        f" ± {std * scale:.{digits}f}{unit}"
        if std is not None and math.isfinite(std)
        else f"{unit} (n = 1)"
    )
    if s["n_failed_runs"]:
        text += f" ({s['n_failed_runs']} raised)"
    return text


def _errors_section(aggregate, heading: str) -> list[str]:
    """Markdown lines listing the distinct learner errors of a table's cells (none: [])."""
    errors = sorted({e for a in aggregate for e in a["errors"]})
    return ["", heading, ""] + [f"- {e}" for e in errors] if errors else []


def _fmt1(x: float, pct: bool = False) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x * 100:.1f}%" if pct else f"{x:.3f}"


def results_markdown(results: Mapping[str, Any]) -> str:
    """The main table (study-like seed and mean ± std over seeds) as Markdown."""
    cfg = results["config"]
    band = {p: cfg["scenario_defaults"][p]["band"] for p in cfg["patterns"]}
    sl = results["study_like"]
    lines = [
        "# 2-D study: sine and cosine with failed demonstrations",
        "",
        f"{cfg['n_failed']} of {cfg['scenario_defaults'][cfg['patterns'][0]]['n_demos']} demos "
        "failed, "
        f"T = {cfg['n_steps']}, band half-width b = {', '.join(f'{p} {band[p]}' for p in band)}. "
        "RMSE and max excursion |Y − g| against the ground truth; violation = fraction of "
        "reproduction steps outside the band.",
        "",
    ]
    if cfg.get("scenario"):
        changes = ", ".join(f"{k}={v!r}" for k, v in cfg["scenario"].items())
        lines += [f"Scenario changed from the defaults: {changes}.", ""]
    if cfg.get("learner_kwargs"):
        changes = "; ".join(f"{m}: {kw!r}" for m, kw in cfg["learner_kwargs"].items() if kw)
        lines += [f"Learner arguments changed from their defaults: {changes}.", ""]
    lines += [
        f"## Study-like seed ({sl['seed']})",
        "",
        "| pattern | method | RMSE | violation | max excursion | study's RMSE |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for p, entry in sl["patterns"].items():
        for m, r in entry["methods"].items():
            ref = STUDY_RMSE.get(p, {}).get(m)
            cell = _fmt1(r["rmse"]) if not r["error"] else f"raised: {r['error']}"
            lines.append(
                f"| {p} | {_LABELS.get(m, m)} | {cell} | {_fmt1(r['violation'], True)} | "
                f"{_fmt1(r['max_excursion'])} | {ref if ref is not None else '—'} |"
            )
    n_seeds = len(cfg["seed_list"])
    lines += [
        "",
        f"## Mean ± std over {n_seeds} seeds ({cfg['seed_list'][0]}..{cfg['seed_list'][-1]})",
        "",
        "| pattern | method | RMSE | violation | max excursion | runs inside band | study's RMSE |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for a in results["aggregate"]:
        p, m = a["pattern"], a["method"]
        ref = STUDY_RMSE.get(p, {}).get(m)
        lines.append(
            f"| {p} | {_LABELS.get(m, m)} | {_fmt(a['rmse'])} | {_fmt(a['violation'], True)} | "
            f"{_fmt(a['max_excursion'])} | {_fmt1(a['inside_band_fraction'], True)} | "
            f"{ref if ref is not None else '—'} |"
        )
    for a in results.get("reference_success_mean", []):
        lines.append(
            f"| {a['pattern']} | *mean of the successful demos (no learning, reference)* | "
            f"{_fmt(a['rmse'])} | "
            f"{_fmt(a['violation'], True)} | {_fmt(a['max_excursion'])} | "
            f"{_fmt1(a['inside_band_fraction'], True)} | — |"
        )
    if results.get("paired"):
        lines += [
            "",
            "## Paired by seed (same data): proposed against each baseline",
            "",
            "| pattern | baseline | seeds proposed has lower RMSE | median RMSE ratio "
            "baseline/proposed "
            "| geometric mean ratio | study's ratio |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for c in results["paired"]:
            ref = STUDY_RMSE.get(c["pattern"], {})
            study_ratio = (
                f"{ref[c['other']] / ref[c['reference']]:.2f}"
                if c["other"] in ref and c["reference"] in ref
                else "—"
            )
            lines.append(
                f"| {c['pattern']} | {_LABELS.get(c['other'], c['other'])} | {c['wins']} / "
                f"{c['n']} | "
                f"{_fmt1(c['median_ratio'])} | {_fmt1(c['geomean_ratio'])} | {study_ratio} |"
            )
    return (
        "\n".join(lines + _errors_section(results["aggregate"], "Errors raised by learners:"))
        + "\n"
    )


def sensitivity_markdown(sensitivity: Mapping[str, Any]) -> str:
    """The failed-demo sweep as Markdown."""
    n_seeds = len(sensitivity["config"]["seed_list"])
    lines = [
        "# 2-D study: sensitivity to the number of failed demos",
        "",
        f"Mean ± std over {n_seeds} seeds; same noise per seed, nested failed sets.",
        "",
        "| pattern | failed demos | method | RMSE | violation | max excursion | runs inside band |",
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    for a in sensitivity["aggregate"]:
        lines.append(
            f"| {a['pattern']} | {a['n_failed']} | {_LABELS.get(a['method'], a['method'])} | "
            f"{_fmt(a['rmse'])} | "
            f"{_fmt(a['violation'], True)} | {_fmt(a['max_excursion'])} | "
            f"{_fmt1(a['inside_band_fraction'], True)} |"
        )
    heading = "Errors raised by learners (cells marked 'raised'):"
    return "\n".join(lines + _errors_section(sensitivity["aggregate"], heading)) + "\n"


def ablation_markdown(ablation: Mapping[str, Any]) -> str:
    """The ablation of the proposed cost as Markdown."""
    n_seeds = len(ablation["config"]["seed_list"])
    cfg = ablation["config"]
    lines = [
        "# 2-D study: ablation of the proposed cost",
        "",
        f"`proposed` with one change to its defaults at a time; {cfg['n_failed']} failed demos, "
        f"mean ± std over {n_seeds} seeds.",
        "",
        "| pattern | variant | kwargs | RMSE | violation | max excursion | runs inside band |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for a in ablation["aggregate"]:
        kw = ablation["variants"].get(a["variant"], {})
        kw_text = ", ".join(f"{k}={v!r}" for k, v in kw.items()) or "—"
        lines.append(
            f"| {a['pattern']} | {a['variant']} | `{kw_text}` | {_fmt(a['rmse'])} | "
            f"{_fmt(a['violation'], True)} | "
            f"{_fmt(a['max_excursion'])} | {_fmt1(a['inside_band_fraction'], True)} |"
        )
    return (
        "\n".join(lines + _errors_section(ablation["aggregate"], "Errors raised by the learner:"))
        + "\n"
    )


def _canvas(n_panels: int, height: float = 4.0, n_rows: int = 1):
    # Figure + Agg canvas directly: no pyplot global state, no backend switching.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0 * n_panels, height * n_rows), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_rows, n_panels, squeeze=False)
    return fig, (axes[0] if n_rows == 1 else axes)


def _save_figure(fig: Any, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())


def plot_study(
    scenarios: Mapping[str, Scenario],
    reproductions: Mapping[str, Mapping[str, np.ndarray | None]],
    path: str | os.PathLike,
    metrics: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
) -> Path:
    """Draw the study's Fig. 3: one panel per pattern.

    Each panel shows the demos (grey; steps labelled failed in red), the band (dashed),
    the ground truth (black) and each method's reproduction.

    Args:
        scenarios: Pattern -> scenario.
        reproductions: Pattern -> method -> reproduction, shape ``(n, 1)`` (or ``None``
            if the method raised).
        path: PNG file to write (atomically).
        metrics: Optional pattern -> method -> metrics, shown in the legend.

    Returns:
        The path written.
    """
    path = Path(path)
    fig, axes = _canvas(len(scenarios))
    for ax, (p, sc) in zip(axes, scenarios.items()):
        cfg = sc.config
        tt = np.linspace(0.0, 1.0, 400)
        g = cfg.ground_truth(tt)
        first_bad = next((i for i, lab in enumerate(sc.labels) if lab.any()), None)
        for i, (t, x, lab) in enumerate(zip(sc.t, sc.X, sc.labels)):
            ax.plot(t, x[:, 0], color="0.6", lw=0.9, zorder=1, label="demos" if i == 0 else None)
            # Only the labelled steps in red: NaN breaks the line elsewhere.
            bad = np.where(lab, x[:, 0], np.nan)
            label = "failed steps (outside band)" if i == first_bad else None
            ax.plot(t, bad, color="tab:red", lw=2.2, zorder=2, label=label)
        ax.plot(tt, g + cfg.band, "k--", lw=0.9, zorder=1, label=f"band ±{cfg.band:g}")
        ax.plot(tt, g - cfg.band, "k--", lw=0.9, zorder=1)
        ax.plot(tt, g, color="k", lw=1.6, zorder=3, label="ground truth")
        extra_colours = iter(["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"])
        for m, Y in reproductions.get(p, {}).items():
            label = _LABELS.get(m, m)
            colour = _COLOURS.get(m) or next(extra_colours, None)
            r = (metrics or {}).get(p, {}).get(m)
            if (
                r is not None
                and r.get("error") is None
                and math.isfinite(r.get("rmse", float("nan")))
            ):
                label += f" (RMSE {r['rmse']:.3f}, out {100 * r['violation']:.0f}%)"
            if Y is None:
                ax.plot([], [], color=colour, lw=2, label=label + " — raised")
                continue
            Y = np.asarray(Y)[:, 0]
            ax.plot(
                np.linspace(0.0, 1.0, Y.shape[0]), Y, color=colour, lw=2.0, zorder=4, label=label
            )
        ax.set_title(f"{p}: {len(sc.failed_demos)} of {cfg.n_demos} demos failed (seed {sc.seed})")
        ax.set_xlabel("normalised time t")
        ax.set_ylabel("x")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left" if p == "sine" else "upper center")
    _save_figure(fig, path)
    return path


def plot_sensitivity(sensitivity: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Against the number of failed demos, per pattern: RMSE and runs inside the band.

    Top row: RMSE mean ± std on a log axis (TLFSD's all-failed straight line is 50×
    the others; the lower bar is clipped at 10 % of the mean to stay on the axis).
    Bottom row: the fraction of seeds whose whole reproduction stayed inside the band.
    """
    path = Path(path)
    agg = sensitivity["aggregate"]
    patterns = list(dict.fromkeys(a["pattern"] for a in agg))
    n_demos = max(a["n_failed"] for a in agg)
    fig, axes = _canvas(len(patterns), height=3.3, n_rows=2)
    for j, p in enumerate(patterns):
        top, bottom = axes[0][j], axes[1][j]
        methods = list(dict.fromkeys(a["method"] for a in agg if a["pattern"] == p))
        for m in methods:
            rows = [a for a in agg if a["pattern"] == p and a["method"] == m and a["rmse"]["n"] > 0]
            if not rows:
                continue
            k = np.array([a["n_failed"] for a in rows])
            mu = np.array([a["rmse"]["mean"] for a in rows])
            sd = np.nan_to_num(
                np.array([a["rmse"]["std"] for a in rows], dtype=float)
            )  # NaN for one seed
            top.errorbar(
                k,
                mu,
                yerr=[np.minimum(sd, 0.9 * mu), sd],
                marker="o",
                capsize=3,
                color=_COLOURS.get(m),
                label=_LABELS.get(m, m),
            )
            inside = np.array([a["inside_band_fraction"] for a in rows])
            bottom.plot(k, 100 * inside, marker="o", color=_COLOURS.get(m), label=_LABELS.get(m, m))
        band = sensitivity["config"]["scenario_defaults"][p]["band"]
        top.axhline(band, color="k", ls="--", lw=0.8, label=f"band half-width {band:g}")
        top.set_yscale("log")
        top.set_title(f"{p}: RMSE vs failed demos (mean ± std)")
        top.set_ylabel("RMSE (log)")
        bottom.set_title(f"{p}: seeds whose reproduction stays inside the band")
        bottom.set_ylabel("inside band (% of seeds)")
        bottom.set_ylim(-5, 105)
        for ax in (top, bottom):
            ax.set_xlabel(f"failed demos (of {n_demos})")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7)
    _save_figure(fig, path)
    return path


def write_outputs(
    out: str | os.PathLike,
    config: StudyConfig,
    results: Mapping[str, Any],
    reproductions: Mapping[str, Mapping[str, np.ndarray | None]],
    sensitivity: Mapping[str, Any] | None,
    ablation: Mapping[str, Any] | None,
) -> list[str]:
    """Write the figures, Markdown and JSON files of a study; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    scenarios = {
        p: generate_scenario(
            config.scenario_config(p, config.n_failed), random_state=config.study_seed
        )
        for p in config.patterns
    }
    metrics = {p: e["methods"] for p, e in results["study_like"]["patterns"].items()}
    written.append(plot_study(scenarios, reproductions, out / "study2d_figure.png", metrics))
    study_json = dict(results)
    study_json["study_like"] = dict(
        results["study_like"],
        reproductions={p: dict(d) for p, d in reproductions.items()},
    )
    atomic_write_text(out / "table.md", results_markdown(results))
    write_json(out / "results.json", study_json)
    written += [out / "table.md", out / "results.json"]
    if sensitivity is not None:
        atomic_write_text(out / "sensitivity.md", sensitivity_markdown(sensitivity))
        write_json(out / "sensitivity.json", sensitivity)
        written += [out / "sensitivity.md", out / "sensitivity.json"]
        written.append(plot_sensitivity(sensitivity, out / "study2d_sensitivity.png"))
    if ablation is not None:
        atomic_write_text(out / "ablation.md", ablation_markdown(ablation))
        write_json(out / "ablation.json", ablation)
        written += [out / "ablation.md", out / "ablation.json"]
    return [str(p) for p in written]
