"""Imported by the runner's fork server before it forks any worker.

Four jobs, in this order:

1. The server dies with the process that started it. Python's fork server outlives a
   parent killed with ``kill -9`` (its workers keep it busy) and would keep the workers
   and the resource tracker alive with it. The runner sets ``RINGRAIL_FORKSERVER_PARENT``
   to its pid before starting the server; imported by a direct child of that pid (the
   server), this module asks for SIGKILL on the parent's death. Imported anywhere else
   it does only the other two.
2. Everything a task imports is imported here once, so that its pages are shared by every
   worker (copy-on-write) instead of loaded again in each: the scientific stack, MuJoCo,
   the env, the learners and what they import lazily (dtaidistance pulls in matplotlib,
   demo files h5py, frames Pillow).
3. The environments of the rails named in ``RINGRAIL_FORKSERVER_RAILS`` (a JSON list of
   ``RailSpec.to_dict()`` or null for the default rail; the runner fills it from the
   tasks' ``shared_rails``) are built once, so that their compiled scenes (cached per
   process by :func:`ringrail.envs.scene.load_scene`) are shared too: measured 26 MB less
   for a two-worker run on the default rail.
4. ``gc.freeze()`` moves every object created so far into the collector's permanent
   generation: a worker's collections then never write to those objects' headers, which
   would copy their pages into the worker one by one (the fork-without-exec advice of
   :func:`gc.freeze`'s documentation).
"""

import contextlib
import gc
import importlib
import os

from ringrail.eval._procs import die_with_parent, release_free_memory

if os.environ.get("RINGRAIL_FORKSERVER_PARENT") == str(os.getppid()):
    die_with_parent(os.getppid())

MODULES = (
    "numpy",
    "scipy.optimize",
    "sklearn.mixture",
    "threadpoolctl",
    "gymnasium",
    "mujoco",
    "h5py",
    "PIL.Image",
    "matplotlib",
    "dtaidistance.dtw",
    "ringrail.envs",
    "ringrail.envs.ring_rail_v0",
    "ringrail.demos",
    "ringrail.demos.io",
    "ringrail.demos.teleop",
    "ringrail.learners",
    "ringrail.learners.preprocess",
    "ringrail.eval.evaluate",
    "ringrail.eval.rollout",
    "ringrail.eval.study2d_run",
)

for _name in MODULES:
    importlib.import_module(_name)


def _build_shared_scenes(text: str) -> None:
    import json

    import gymnasium as gym

    from ringrail.geometry import as_rail_spec

    for rail in json.loads(text):
        # A rail that fails to build is reported by the task that builds it, not here.
        with contextlib.suppress(Exception):
            gym.make("ringrail/RingRail-v0", rail=as_rail_spec(rail)).close()


if os.environ.get("RINGRAIL_FORKSERVER_RAILS"):
    _build_shared_scenes(os.environ["RINGRAIL_FORKSERVER_RAILS"])

gc.collect()
release_free_memory()  # the imports' freed scratch would be inherited by every worker
gc.freeze()
