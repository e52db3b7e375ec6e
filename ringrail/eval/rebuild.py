"""``ringrail report DIR``: rebuild a run's tables, figures and reports from its result store.

Nothing is run: ``DIR/run.json`` says which command made the run and which tasks it has,
``DIR/tasks/`` holds their records, and the command's own writer
(:func:`~ringrail.eval.evaluate.write_evaluation`, :func:`~ringrail.eval.sweep.write_sweep`,
:func:`~ringrail.eval.tune.write_tune`, :func:`~ringrail.eval.study2d_run.write_study`)
builds the same files as at the end of the run. An ``evaluate`` run whose staging
directory holds only some seeds (an interrupted run) is reported on the seeds it has.
"""

from __future__ import annotations

import os
from pathlib import Path

from ringrail.errors import OutputPathError
from ringrail.eval.store import ResultStore

__all__ = ["rebuild_report"]


def rebuild_report(directory: str | os.PathLike) -> list[str]:
    """Rewrite the reports of the run in ``directory``.

    Returns:
        Lines describing what was written.

    Raises:
        OutputPathError: ``directory`` is not a run directory, or tasks are missing.
    """
    root = Path(directory)
    if not root.is_dir():
        raise OutputPathError(f"report: {os.fspath(root)!r} is not a directory")
    store = ResultStore(root)
    run = store.read_run()
    keys = list(run.get("tasks", []))
    records = [store.load(k) for k in keys]
    missing = sum(r is None for r in records)
    command = run.get("command")
    if command == "evaluate" and missing < len(keys):
        seeds = [s for s, r in zip(run["seeds"], records) if r is not None]
        run = dict(run, seeds=seeds)
        records = [r for r in records if r is not None]
    elif missing:
        raise OutputPathError(
            f"report: {missing} of {len(keys)} tasks of {os.fspath(root)!r} are not stored; "
            "finish the run with --resume first"
        )
    if command == "evaluate":
        from ringrail.eval.evaluate import write_evaluation

        write_evaluation(root, run, records)
        names = ["results.json", "results.csv", "report.md", "report.html"]
    elif command == "sweep":
        from ringrail.eval.sweep import write_sweep

        write_sweep(root, run, records)
        names = ["sweep.json", "sweep.csv", "sweep.md", "report.html"]
    elif command == "tune":
        from ringrail.eval.tune import write_tune

        write_tune(root, run, records)
        names = ["tune.json", "tune.md", "best.json", "report.html"]
    elif command == "study2d":
        from ringrail.eval.study2d_run import write_study

        names = [Path(p).name for p in write_study(root, run, records)]
    else:
        raise OutputPathError(
            f"report: {os.fspath(root / 'run.json')!r} names an unknown command {command!r}"
        )
    note = f" ({len(records)} of {len(keys)} tasks)" if missing else ""
    return [f"rebuilt {os.fspath(root)}{note}: {', '.join(names)}"]
