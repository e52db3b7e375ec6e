"""The study's 2-D simulation (its section 4.1, Fig. 3): sine and cosine with failed demos.

The study learns a 1-D signal over time from six synthetic demonstrations, some of which
leave a safety band around the ground truth, and reports the RMSE of each method's
reproduction against the ground truth (sine: proposed 0.021, GMM 0.202, TLFSD 0.081;
cosine: proposed 0.123, GMM 0.173, TLFSD 0.244). It gives one run and no generator. This
module gives a documented, seeded generator, runs the three learners on identical data
over many seeds, and reports the spread, a sensitivity to the number of failed demos and
an ablation of the proposed cost.

Scenario generator (:func:`generate_scenario`), all times normalised to ``t in [0, 1]``:

* **Ground truth** ``g(t) = A sin(2 pi p t)`` (``"sine"``) or ``A cos(2 pi p t)``
  (``"cosine"``) with amplitude ``A = 1`` and ``p = 1`` period.
* **Band**: the tube ``|y - g(t)| <= b`` with half-width ``b = 0.15``. The per-step
  failure label is exactly ``|y_t - g(t_t)| > b`` (strictly outside the band); a demo
  failed if any of its steps is labelled.
* **Every demo** (six, ``T = 200`` steps each) is the ground truth with its own amplitude
  ``A (1 + 0.03 z)``, plus a smooth deviation (three sinusoids of random frequency in
  0.5..3 cycles and random phase, RMS 0.02) and white noise (std 0.005). These stay far
  inside the band, so successful demos carry no label.
* **Failed demos** (three of six by default; which ones is a seeded draw) add a smooth
  Gaussian bump of height 0.35..0.55 (2.3..3.7 b) and width (std) 0.04..0.07 centred on
  the task's "hard" segment with a jitter of 0.03: for the sine, the crest at t = 0.25,
  pushed *outwards* (overshoot); for the cosine, the trough at t = 0.5, pushed *inwards*
  (the operator cuts the turn short, an undershoot). The bump leaves the band, so the
  steps around it are labelled failures; the rest of a failed demo is labelled fine.

Optional, off by default (held-out variants; ``--scenario`` on the command line): a
per-demo time warp (``time_warp``: the task phase runs ahead or behind the demo's own
clock, the band and the bump living in task phase) and per-demo lengths
(``length_jitter``). Any field of :class:`ScenarioConfig` can be changed the same way.

Draw order does not depend on the number of failed demos: the demos' noise is the same
for a given seed whatever ``n_failed`` is, and the failed sets are nested (the first
``n_failed`` of one seeded permutation), so the sensitivity study changes one thing only.

Metrics of a reproduction ``Y`` of shape ``(n, 1)`` on ``t = linspace(0, 1, n)``:
``rmse = sqrt(mean((Y - g)^2))``; ``violation`` = fraction of steps with
``|Y - g| > b``; ``max_excursion = max |Y - g|`` (compare with ``b``).

Learners (:mod:`ringrail.learners`) take ``X`` = list of ``(T_i, 1)`` arrays (time is the
implicit input) and per-step ``labels``; ``"gmm"`` is the study's baseline "trained on
all demonstrations without distinguishing failures", so it is fitted with every label
``False``; ``"tlfsd"`` and ``"proposed"`` see the true labels. Learners run with their own
defaults unless the caller passes keyword arguments.

Outputs of :func:`run_study` in ``out``: ``study2d_figure.png``, ``table.md``,
``results.json``, ``sensitivity.md``, ``sensitivity.json``, ``study2d_sensitivity.png``,
``ablation.md``, ``ablation.json`` and ``report.html``, with the result store
(``run.json``, ``tasks/``) they are rebuilt from by ``ringrail report``.

The study lives in three modules, all reachable from this one:
:mod:`ringrail.eval.study2d_scenario` (the generator and metrics),
:mod:`ringrail.eval.study2d_run` (cells, the runner, the assembled results) and
:mod:`ringrail.eval.study2d_report` (tables, figures, files).
"""

from __future__ import annotations

from typing import Any

from ringrail.eval.aggregate import describe as summarise  # the study's per-cell statistics
from ringrail.eval.machine import machine_info
from ringrail.eval.study2d_run import (
    ABLATIONS,
    METHODS,
    STUDY_RMSE,
    STUDY_SEED,
    CellTask,
    StudyConfig,
    assemble,
    paired_comparison,
    run_method,
    run_study,
    study_cells,
    write_study,
)
from ringrail.eval.study2d_scenario import (
    METRICS,
    PATTERNS,
    Scenario,
    ScenarioConfig,
    band_labels,
    generate_scenario,
    reproduction_metrics,
    success_mean_metrics,
)

__all__ = [
    "ABLATIONS",
    "METHODS",
    "METRICS",
    "PATTERNS",
    "STUDY_RMSE",
    "STUDY_SEED",
    "CellTask",
    "Scenario",
    "ScenarioConfig",
    "StudyConfig",
    "assemble",
    "band_labels",
    "generate_scenario",
    "machine_info",
    "paired_comparison",
    "reproduction_metrics",
    "run_method",
    "run_study",
    "study_cells",
    "success_mean_metrics",
    "summarise",
    "write_study",
]

# The tables and figures live in ringrail.eval.study2d_report (which imports the study's
# modules); these names stay reachable from here without an import cycle.
_REPORT_NAMES = (
    "results_markdown",
    "sensitivity_markdown",
    "ablation_markdown",
    "plot_study",
    "plot_sensitivity",
    "write_outputs",
)


def __getattr__(name: str) -> Any:
    if name in _REPORT_NAMES:
        from ringrail.eval import study2d_report

        return getattr(study2d_report, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
