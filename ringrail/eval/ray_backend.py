"""The Ray backend of :func:`ringrail.eval.runner.run_tasks` (``pip install "ringrail[ray]"``).

Each task is one Ray task (one CPU, no retries: a task that raises is a bug to see, and a
learner's failure is already a result inside the record). With ``address`` the run
joins an existing cluster (``ray.init(address=...)``: ``"auto"``, ``"host:6379"`` or a Ray
Client ``"ray://host:10001"``); without, it starts a local Ray instance with ``jobs`` CPUs
and shuts it down at the end. Every node needs the same ringrail installed (the tasks
are pickled by reference to its modules); tasks write no files (the driver stores the
records and renders the videos afterwards), so ``--out`` need not be shared.

Records come back to the driver, which stores each one as it arrives, exactly as for the
local pool. Ray supervises its own workers: they stop with the driver, also on
``kill -9`` (the raylet notices the driver's death) — and a local instance's raylet and
GCS stop with it.
"""

from __future__ import annotations

import contextlib
import os
import time

from ringrail.errors import RingRailError
from ringrail.eval._procs import restore_default_signals

__all__ = ["run_on_ray"]


def _import_ray():
    try:
        import ray
    except ImportError:
        raise RingRailError("--backend ray needs Ray: pip install 'ringrail[ray]'") from None
    return ray


def _run_one(task):
    # One BLAS thread, as in the local pool: identical floating-point reductions.
    import ray
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return task.run(), ray.get_runtime_context().get_node_id()


def run_on_ray(items, finish, *, address: str | None, jobs: int, grace: float) -> dict[str, int]:
    """Run ``(index, task)`` items on Ray; ``finish(index, record)`` as each one completes.

    Returns:
        Ray node id → number of tasks it ran.
    """
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if address is None:
            kwargs["num_cpus"] = jobs
        else:
            kwargs["address"] = address
        # Ray's workers import ringrail from the driver's environment; MUJOCO_GL must be set
        # for them before they start (the driver's value is inherited on a local instance).
        kwargs["runtime_env"] = {"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
        try:
            ray.init(**kwargs)
        except ConnectionError as exc:
            raise RingRailError(
                f"--address {address!r}: cannot connect to a Ray cluster ({exc})"
            ) from None
        started = True
    remote = ray.remote(num_cpus=1, max_retries=0)(_run_one)
    refs = {remote.remote(task): i for i, task in items}
    pending = list(refs)
    nodes: dict[str, int] = {}

    def arrived(ref) -> None:
        record, node = ray.get(ref)
        nodes[node] = nodes.get(node, 0) + 1
        finish(refs[ref], record)

    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                arrived(ref)
    except KeyboardInterrupt:
        restore_default_signals()
        # Queued tasks are cancelled at once; running ones get ``grace`` seconds.
        deadline = time.monotonic() + grace
        while pending and time.monotonic() < deadline:
            done, pending = ray.wait(
                pending, num_returns=1, timeout=max(0.0, deadline - time.monotonic())
            )
            for ref in done:
                with contextlib.suppress(Exception):
                    arrived(ref)
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    else:
        return nodes
    finally:
        if started:
            ray.shutdown()
