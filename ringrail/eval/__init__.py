"""Evaluation: rollouts, metrics, plots, videos, reports and the 2-D study.

Modules (one job each; import them directly, nothing heavy is imported here):

* :mod:`ringrail.eval.metrics` — per-rollout metrics on plain arrays;
* :mod:`ringrail.eval.aggregate` — statistics over seeds (t and Wilson intervals);
* :mod:`ringrail.eval.rollout` — execute a learner's reproduction on the simulated PSM;
* :mod:`ringrail.eval.evaluate` — the protocol per seed, the seed-parallel runner and
  :func:`~ringrail.eval.evaluate.run_evaluation` (``ringrail evaluate``);
* :mod:`ringrail.eval.sweep` — demo-mix and teleoperator sweep (``ringrail sweep``);
* :mod:`ringrail.eval.plots`, :mod:`ringrail.eval.video`, :mod:`ringrail.eval.report`,
  :mod:`ringrail.eval.fileio` — figures, MP4 videos, result files, atomic writes;
* :mod:`ringrail.eval.study2d` — the study's 2-D sine/cosine experiment, and
  :mod:`ringrail.eval.study2d_report` — its tables, figures and files.

``EvalConfig``, ``run_evaluation`` and ``run_sweep`` are also reachable from here; they
are imported on first access so that ``import ringrail.eval`` stays cheap.
"""

_LAZY = {
    "EvalConfig": "ringrail.eval.evaluate",
    "run_evaluation": "ringrail.eval.evaluate",
    "evaluate_seed": "ringrail.eval.evaluate",
    "run_sweep": "ringrail.eval.sweep",
    "rollout_metrics": "ringrail.eval.metrics",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ringrail.eval' has no attribute {name!r}")


__all__ = sorted(_LAZY)
