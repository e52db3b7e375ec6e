"""The Ray backend on a local Ray instance: the same records as a local run.

Skipped when Ray is not installed (``pip install "ringrail[ray]"``; CI installs it). One
Ray instance is started for the module: starting one takes seconds.
"""

import json

import pytest

ray = pytest.importorskip("ray")

from ringrail.eval.evaluate import EvalConfig, SeedTask  # noqa: E402
from ringrail.eval.runner import run_tasks  # noqa: E402
from ringrail.eval.store import ResultStore  # noqa: E402
from ringrail.eval.study2d_run import StudyConfig, study_cells  # noqa: E402

from ._rails import SHORT  # noqa: E402


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def _cells():
    config = StudyConfig(
        seeds=2,
        patterns=("sine",),
        methods=("gmm", "proposed"),
        n_steps=40,
        sensitivity=False,
        ablation=False,
        learner_kwargs={"gmm": {"max_components": 3}, "proposed": {"max_components": 3}},
    )
    return [task for task, _ in study_cells(config)["main"]]


def _same(a, b):
    return [json.dumps(r.deterministic()) for r in a] == [json.dumps(r.deterministic()) for r in b]


@pytest.mark.slow
def test_ray_gives_the_records_of_the_local_pool(ray_instance, tmp_path):
    tasks = _cells() + [SeedTask(EvalConfig(rail=SHORT.to_dict(), learners=("gmm",), n_demos=2), 0)]
    local = run_tasks(tasks, jobs=1, progress=False)
    store = ResultStore(tmp_path)
    on_ray = run_tasks(tasks, backend="ray", store=store, progress=False)
    assert _same(local, on_ray)
    assert all(t.key in store for t in tasks)  # stored as they arrived
    # The local pool gives the records of jobs=1 too: test_study2d's worker test (these
    # cells) and test_evaluate_e2e's any-jobs test (a seed) check it, without Ray.
