"""Evaluation: rollouts, metrics, plots, videos, reports and the 2-D study.

Modules (one job each; import them directly, nothing heavy is imported here):

* :mod:`ringrail.eval.runner` — the one runner: tasks → typed records on a local process
  pool or on Ray (:mod:`ringrail.eval.ray_backend`), with interrupts handled;
* :mod:`ringrail.eval.records` — the typed records (``SeedResult``, ``LearnerRecord``,
  ``CellResult``); :mod:`ringrail.eval.store` — the result store and the staged run
  directory; :mod:`ringrail.eval.rebuild` — ``ringrail report DIR``;
* :mod:`ringrail.eval.machine` — the machine description; :mod:`ringrail.eval.progress`
  — the progress display; :mod:`ringrail.eval.aggregate` — statistics over seeds;
* :mod:`ringrail.eval.metrics` — per-rollout metrics on plain arrays;
* :mod:`ringrail.eval.rollout` — execute a learner's reproduction on the simulated PSM;
* :mod:`ringrail.eval.demosets` — the demonstrations of one seed (collected or mixed);
* :mod:`ringrail.eval.evaluate` — the protocol per seed (``SeedTask``) and
  :func:`~ringrail.eval.evaluate.run_evaluation` (``ringrail evaluate``);
* :mod:`ringrail.eval.sweep` — demo-mix, teleoperator and grid sweeps (``ringrail sweep``),
  :mod:`ringrail.eval.grid` — grid files, :mod:`ringrail.eval.tune` — ``ringrail tune``;
* :mod:`ringrail.eval.plots`, :mod:`ringrail.eval.video`, :mod:`ringrail.eval.report`,
  :mod:`ringrail.eval.html` — figures, MP4 videos, result files, ``report.html``;
* :mod:`ringrail.eval.study2d` — the study's 2-D sine/cosine experiment
  (:mod:`~ringrail.eval.study2d_scenario`, :mod:`~ringrail.eval.study2d_run`,
  :mod:`~ringrail.eval.study2d_report`).

``EvalConfig``, ``run_evaluation``, ``run_sweep``, ``run_study`` and ``run_tasks`` are also
reachable from here; they
are imported on first access so that ``import ringrail.eval`` stays cheap.
"""

_LAZY = {
    "EvalConfig": "ringrail.eval.evaluate",
    "run_evaluation": "ringrail.eval.evaluate",
    "evaluate_seed": "ringrail.eval.evaluate",
    "run_sweep": "ringrail.eval.sweep",
    "run_study": "ringrail.eval.study2d_run",
    "run_tasks": "ringrail.eval.runner",
    "rollout_metrics": "ringrail.eval.metrics",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ringrail.eval' has no attribute {name!r}")


__all__ = sorted(_LAZY)
