"""The one experiment runner: tasks in, typed records out, on a local pool or on Ray.

A **task** is any picklable object with a ``key`` (a unique, file-name-safe string,
:func:`ringrail.eval.store.task_key`) and a ``run()`` method returning a record of
:mod:`ringrail.eval.records`. ``evaluate``, ``sweep``, ``study2d`` and ``tune`` build
their tasks and call :func:`run_tasks`; nothing else in ``ringrail.eval`` starts
processes.

Backends:

* ``"local"`` (default): ``jobs`` worker processes (default: every usable core,
  ``len(os.sched_getaffinity(0))``) from a ``forkserver`` (a fresh interpreter, no MuJoCo
  or GL state inherited; the heavy modules are imported once in the server). Tasks are
  submitted from a thread, so that an interrupt during the server's start-up (1.5-2 s of
  imports) is handled at once. ``jobs=1`` runs in this process.
* ``"ray"`` (``pip install "ringrail[ray]"``): one Ray task per task on the cluster at
  ``address`` (``ray.init(address=...)``), or on a local Ray instance started for the run.

Results do not depend on the backend or the number of jobs: each task builds its own
environment and random streams from its own seed, workers use one BLAS thread, and every
record returned passes through the same ``to_dict``/``from_dict`` round trip as a stored
one.

Interrupts: the first Ctrl-C or SIGTERM cancels queued tasks, waits at most ``grace``
seconds for running ones (storing those that finish), stops the workers, prints one line
and re-raises the interrupt marked ``reported = True`` (the ``ringrail`` command then exits
130 or 143 without a line of its own); a second one exits at once.
Every child process dies with its parent, also on ``kill -9``
(:mod:`ringrail.eval._procs`).
"""

from __future__ import annotations

import collections
import contextlib
import numbers
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError, WorkerStartError
from ringrail.eval._procs import (
    init_worker,
    interrupt_handling,
    release_free_memory,
    restore_default_signals,
)
from ringrail.eval.machine import usable_cores

__all__ = ["BACKENDS", "Task", "WorkerStartError", "resolve_jobs", "run_tasks"]

BACKENDS = ("local", "ray")

# The fork server imports what the workers need once (shared by every worker), dies with
# this process and freezes the garbage collector: see the module.
_PRELOAD = ("ringrail.eval._forkserver_preload",)


class Task(Protocol):
    """What the runner executes.

    A task may also have a ``shared_rails`` attribute: the rails (``RailSpec.to_dict()``,
    or None for the default rail) of the environments it builds, if known in advance. The
    local backend's fork server then builds each once, so that every worker shares its
    compiled scene instead of compiling its own.
    """

    key: str

    def run(self) -> Any:  # pragma: no cover - protocol
        """Compute the task's record."""


def run_and_commit(
    run_dir,
    run: dict,
    tasks: Sequence[Task],
    write: Callable[[Any, dict, list], Any],
    *,
    backend: str,
    jobs: int,
    address: str | None,
    progress: bool,
    desc: str,
) -> Any:
    """The one sequence behind every command: run, time, write the outputs, commit.

    Args:
        run_dir: an opened :class:`~ringrail.eval.store.RunDirectory`; closed on return.
        run: the run's description (``run.json``); gains ``"timing"``.
        tasks: as for :func:`run_tasks`.
        write: ``write(path, run, records)`` writes the outputs into the staging
            directory and returns what the command returns.
        backend, jobs, address, progress, desc: as for :func:`run_tasks`.

    Returns:
        What ``write`` returned.
    """
    from ringrail.eval.machine import machine_description

    try:
        t0 = time.perf_counter()
        records = run_tasks(
            tasks,
            backend=backend,
            jobs=jobs,
            address=address,
            store=run_dir.store,
            progress=progress,
            desc=desc,
        )
        run["timing"] = {
            "wall_time": time.perf_counter() - t0,
            "jobs": jobs,
            "backend": backend,
            "machine": machine_description(),
        }
        result = write(run_dir.path, run, records)
        run_dir.commit(run["tasks"])
    finally:
        run_dir.close()
    return result


def resolve_jobs(jobs: int | None) -> int:
    """``jobs`` checked, or every usable core when None."""
    if jobs is None:
        return usable_cores()
    return check_scalar(jobs, "jobs", target_type=numbers.Integral, min_val=1)


def _roundtrip(record):
    """The record as the store would give it back (identical for every backend)."""
    from ringrail.eval.records import record_from_dict

    return record_from_dict(record.to_dict(), getattr(record, "arrays", None))


def run_tasks(
    tasks: Sequence[Task],
    *,
    backend: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    store=None,
    progress: bool = True,
    desc: str = "tasks",
    grace: float = 3.0,
    log: Callable[[str], None] | None = None,
    placement: dict[str, int] | None = None,
) -> list:
    """Run every task (skipping those already in ``store``) and return their records.

    Args:
        tasks: objects with ``key`` and ``run()``; keys must be unique.
        backend: ``"local"`` or ``"ray"``.
        jobs: local worker processes (default: every usable core); with Ray, the CPUs of
            the local instance it starts (a joined cluster has its own).
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``);
            None starts a local Ray instance. Only with ``backend="ray"``.
        store: a :class:`~ringrail.eval.store.ResultStore`; finished tasks found there are
            not run again, and each new record is saved the moment it arrives.
        progress: one progress bar over all tasks (stderr).
        desc: the bar's label.
        grace: seconds to wait for running tasks after an interrupt.
        log: where the one-line interrupt message goes (default: stderr).
        placement: if given, filled with Ray node id → tasks it ran (``backend="ray"``).

    Returns:
        The records, in the order of ``tasks``.

    Raises:
        InvalidParameterError: a bad argument, before any task runs.
        WorkerStartError: local workers could not start.
        KeyboardInterrupt: after an interrupt (``TerminationRequested`` for SIGTERM), once
            finished tasks are stored.
    """
    from ringrail.eval.progress import Progress

    tasks = list(tasks)
    if backend not in BACKENDS:
        raise InvalidParameterError(f"backend must be one of {BACKENDS!r}, got {backend!r}")
    if address is not None and backend != "ray":
        raise InvalidParameterError(f"address={address!r} needs backend='ray', got {backend!r}")
    jobs = resolve_jobs(jobs)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise InvalidParameterError(f"task keys must be unique, repeated: {dup[:3]!r}")
    results: list = [None] * len(tasks)
    todo = []
    for i, t in enumerate(tasks):
        done = store.load(t.key) if store is not None else None
        if done is not None:
            results[i] = done
        else:
            todo.append(i)
    bar = Progress(len(tasks), desc=desc, enabled=progress, initial=len(tasks) - len(todo))

    def finish(i: int, record) -> None:
        record = _roundtrip(record)
        if store is not None:
            store.save(tasks[i].key, record)
        results[i] = record
        bar.update()

    try:
        with interrupt_handling():
            try:
                if todo and backend == "ray":
                    from ringrail.eval.ray_backend import run_on_ray

                    nodes = run_on_ray(
                        [(i, tasks[i]) for i in todo],
                        finish,
                        address=address,
                        jobs=jobs,
                        grace=grace,
                    )
                    if placement is not None:
                        placement.update(nodes)
                elif jobs == 1 or len(todo) == 1:
                    _run_here([(i, tasks[i]) for i in todo], finish)
                else:
                    _run_pool([(i, tasks[i]) for i in todo], finish, jobs, grace)
            except KeyboardInterrupt as exc:
                restore_default_signals()
                bar.close()
                n_done = sum(r is not None for r in results)
                kind = (
                    "terminated" if type(exc).__name__ == "TerminationRequested" else "interrupted"
                )
                where = (
                    f" (kept in {os.fspath(store.root)!r}; rerun with --resume)" if store else ""
                )
                (log or _stderr)(f"{desc}: {kind}; {n_done} of {len(tasks)} tasks finished{where}")
                exc.reported = True  # the ``ringrail`` command prints no second line
                raise
    finally:
        bar.close()
    return results


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _run_here(items: list[tuple[int, Task]], finish) -> None:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        for i, task in items:
            finish(i, _run_in_process(task))


def _run_in_process(task: Task):
    """``task.run()`` in this process; an interrupt an import turned into an error re-raised.

    A Ctrl-C while a pybind11 extension initialises (MuJoCo's, during a first task's
    imports) comes out as ``ImportError: initialization failed``, its cause the
    ``KeyboardInterrupt``: that interrupt is what the runner must handle.
    """
    try:
        return task.run()
    except Exception as exc:
        cause: BaseException | None = exc
        while cause is not None and not isinstance(cause, KeyboardInterrupt):
            cause = cause.__cause__ or cause.__context__
        if cause is None:
            raise
        raise cause from None


def _check_not_bootstrapping() -> None:
    """Inside a worker that is re-running an unguarded script: say what to do."""
    import multiprocessing as mp

    if (
        mp.parent_process() is not None
        and getattr(sys.modules.get("__main__"), "__name__", "") == "__mp_main__"
    ):
        raise WorkerStartError(_GUARD_HINT)


_GUARD_HINT = (
    "worker processes re-run the main script when they start; put the call under "
    '`if __name__ == "__main__":` in your script, or pass jobs=1'
)


def _run_pool(items: list[tuple[int, Task]], finish, jobs: int, grace: float) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing import forkserver

    _check_not_bootstrapping()
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        # The preload module reads these: its process is our fork server, and which
        # environments to build for every worker to share.
        os.environ["RINGRAIL_FORKSERVER_PARENT"] = str(os.getpid())
        os.environ["RINGRAIL_FORKSERVER_RAILS"] = _shared_rails([t for _, t in items])
        ctx.set_forkserver_preload(list(_PRELOAD))
        # Started here, not by the first submit in the starter thread: the server asks to
        # die with its parent, and the kernel's "parent" is the thread that forked it.
        forkserver.ensure_running()
    release_free_memory()  # what the parent's checks freed, before the workers join it
    pool = ProcessPoolExecutor(
        max_workers=min(jobs, len(items)), mp_context=ctx, initializer=init_worker
    )
    starter = _PoolStarter(pool, items)
    pending: set | None = None  # once collecting: the futures not yet returned by wait
    try:
        # This process does not run tasks while the server starts: importing the learners'
        # stack here too made the default `ringrail evaluate` run's process tree 50 MB
        # larger (PSS 416 against 367 MB) and did not make it faster (37.2 against 36.6 s).
        starter.start()
        futures = starter.futures()
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                finish(futures[fut], fut.result())
        pool.shutdown(wait=True)
    except BrokenProcessPool as exc:
        _stop_starter(starter, method)
        _stop_pool(pool, *starter.submitted(pending), finish, 0.0)
        raise WorkerStartError(
            f"a worker process died ({exc}); if this was called from a script, {_GUARD_HINT}"
        ) from None
    except KeyboardInterrupt:
        restore_default_signals()
        _stop_starter(starter, method)
        _stop_pool(pool, *starter.submitted(pending), finish, grace)
        raise
    except BaseException:
        _stop_starter(starter, method)
        _stop_pool(pool, *starter.submitted(pending), finish, 0.0)
        raise
    finally:
        if method == "forkserver":
            _stop_fork_server()
        starter.join(timeout=5.0)


class _PoolStarter(threading.Thread):
    """Submits the tasks to the pool from a thread.

    The first ``submit`` returns only once the fork server has started and forked the
    first worker (seconds); waiting for the thread instead (:meth:`futures`) keeps this
    process interruptible meanwhile, and :func:`_stop_starter` can kill a server that is
    still importing.
    """

    def __init__(self, pool, items: list[tuple[int, Task]]) -> None:
        super().__init__(name="ringrail-pool-starter", daemon=True)
        self._pool = pool
        self._queue = collections.deque(items)
        self._lock = threading.Lock()
        self._futures: dict = {}
        self._stopped = False
        self._error: BaseException | None = None

    def run(self) -> None:
        try:
            while True:
                with self._lock:
                    if self._stopped or not self._queue:
                        return
                    item = self._queue.popleft()
                fut = self._pool.submit(_run_task, item[1])
                with self._lock:
                    self._futures[fut] = item[0]
        except BaseException as exc:  # re-raised in the parent by futures()
            with self._lock:
                self._error = exc

    def futures(self) -> dict:
        """Future → task index, once every task is submitted (the starter's error raised)."""
        while self.is_alive():
            self.join(timeout=0.1)  # a timeout keeps the wait interruptible
        if self._error is not None and not self._stopped:
            raise self._error
        return dict(self._futures)

    def submitted(self, pending: set | None) -> tuple[set, dict]:
        """The futures not yet collected (``pending``, or those not done if None), and
        future → task index, for :func:`_stop_pool`."""
        with self._lock:
            futures = dict(self._futures)
        if pending is None:
            pending = {f for f in futures if not f.done()}
        return pending, futures

    def stop(self) -> bool:
        """Submit nothing more (after an interrupt or an error).

        Returns:
            Whether the first submit was still waiting for the fork server.
        """
        with self._lock:
            self._stopped = True
            self._queue.clear()
            return self.is_alive() and not self._futures


def _stop_starter(starter: _PoolStarter, method: str) -> None:
    """Stop the starter; if no worker exists yet, kill the fork server still importing.

    Otherwise the first submit would hold the pool's lock until the server has finished
    its imports (seconds), and an interrupt right after the start would wait for them.
    Killing it makes that submit fail at once; a worker it had just forked dies with it.
    """
    import signal
    from multiprocessing import forkserver

    if starter.stop() and method == "forkserver":
        pid = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
        if pid is not None:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def _shared_rails(tasks: list[Task], limit: int = 4) -> str:
    """The JSON list of the tasks' distinct ``shared_rails`` (none if more than ``limit``)."""
    import json

    rails: list = []
    for t in tasks:
        for rail in getattr(t, "shared_rails", ()):
            if rail not in rails:
                rails.append(rail)
    return json.dumps(rails if len(rails) <= limit else [])


def _stop_fork_server() -> None:
    """End the fork server once the pool is done, rather than at interpreter exit.

    It holds a full copy of the preloaded modules (~150 MB once no worker shares its
    pages), which would otherwise sit beside the videos and figures written next. A later
    pool starts a new one. ``ForkServer._stop`` is CPython's own (used by its tests);
    without it the server simply lives on.
    """
    from multiprocessing import forkserver

    stop = getattr(getattr(forkserver, "_forkserver", None), "_stop", None)
    if stop is not None:
        stop()


def _run_task(task: Task):
    record = task.run()
    release_free_memory()  # the task's freed heap, before the next task's peak
    return record


def _stop_pool(pool, pending, futures, finish, grace: float) -> None:
    """Cancel queued tasks, keep what finishes within ``grace`` s, then kill the workers."""
    from concurrent.futures import wait

    for fut in pending:
        fut.cancel()
    running = [f for f in pending if not f.cancelled()]
    if running and grace > 0:
        deadline = time.monotonic() + grace
        left = set(running)
        while left and time.monotonic() < deadline:
            done, left = wait(left, timeout=max(0.0, deadline - time.monotonic()))
            for fut in done:
                with contextlib.suppress(Exception):  # incl. BrokenProcessPool
                    finish(futures[fut], fut.result())
    # Kill rather than wait: a task may take minutes, and the user asked to stop.
    processes = list(getattr(pool, "_processes", {}).values())
    for p in processes:
        if p.is_alive():
            p.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.join(timeout=2.0)
