"""The runner: result store and --resume, staged commits, interrupts, kill -9, config errors.

Real tasks on a 6.5 cm rail (a seed takes about a second); subprocess tests drive the
``ringrail`` command or a small script and send it real signals. Timeouts here only
guard against hangs; no test asserts on wall-clock time.
"""

import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from ringrail.cli import main
from ringrail.errors import InvalidParameterError, OutputPathError
from ringrail.eval.evaluate import EvalConfig, SeedTask, run_evaluation
from ringrail.eval.progress import Progress
from ringrail.eval.records import (
    CellResult,
    LearnerRecord,
    SeedResult,
    flatten_arrays,
    record_from_dict,
    unflatten_arrays,
)
from ringrail.eval.report import deterministic_part, load_results
from ringrail.eval.runner import run_tasks
from ringrail.eval.store import ResultStore, RunDirectory

from .._signals import process_group, spawn, wait_for
from ._rails import SHORT

FAST = EvalConfig(rail=SHORT.to_dict(), learners=("gmm",), n_demos=2)


def _cli(short_rail_json, out, *extra):
    return [
        sys.executable,
        "-m",
        "ringrail.cli",
        "evaluate",
        "--out",
        str(out),
        "--rail",
        str(short_rail_json),
        "--learners",
        "gmm",
        "--n-demos",
        "2",
        "--no-video",
        "--no-figures",
        *extra,
    ]


def _spawn_pool_run(short_rail_json, out):
    """A 12-seed, 2-job ``ringrail evaluate`` in its own session (stdout discarded)."""
    return spawn(
        _cli(short_rail_json, out, "--seeds", "12", "--jobs", "2"),
        new_session=True,
        stdout=subprocess.DEVNULL,
    )


def _stored(out: Path) -> int:
    tasks = out.parent / f".{out.name}.partial" / "tasks"
    return len(list(tasks.glob("*.json"))) if tasks.is_dir() else 0


# ------------------------------------------------------------------------ records


def test_records_round_trip_exactly_with_nan_and_arrays(tmp_path):
    rec = SeedResult(
        scenario="s",
        seed=3,
        n_demos=2,
        n_failed_demos=1,
        completion_threshold=0.99,
        records=(
            LearnerRecord("gmm", {"success": 1.0, "rmse_demo": float("nan")}, fit_time=0.5),
            LearnerRecord("x", {"success": 0.0}, error="ValueError: no"),
        ),
        mix={"pool": 4},
        arrays={"demos": [{"t": np.arange(3.0)}], "rollouts": {}, "w": 0.25, "none": None},
    )
    store = ResultStore(tmp_path)
    store.save("k", rec)
    back = store.load("k")
    assert json.dumps(back.to_dict()) == json.dumps(rec.to_dict())  # NaN compares unequal to itself
    assert (
        math.isnan(back.records[0].metrics["rmse_demo"])
        and back.records[1].error == "ValueError: no"
    )
    assert np.array_equal(back.arrays["demos"][0]["t"], np.arange(3.0))
    assert (
        back.arrays["w"] == 0.25 and back.arrays["none"] is None and back.arrays["rollouts"] == {}
    )
    assert store.load("missing") is None
    cell = CellResult({"rmse": 0.1}, seconds=2.0)
    assert record_from_dict(cell.to_dict()) == cell
    with pytest.raises(ValueError, match="kind"):
        record_from_dict({"kind": "bogus"})
    flat = flatten_arrays({"a": [np.ones(2), {"b": 3}]})
    assert set(flat) == {"a/#0", "a/#1/b"} and unflatten_arrays(flat)["a"][1]["b"] == 3


def test_progress_without_a_terminal_prints_lines_not_carriage_returns():
    stream = io.StringIO()
    bar = Progress(4, desc="sweep", stream=stream, interval=0.0)
    for _ in range(4):
        bar.update()
    bar.close()
    text = stream.getvalue()
    assert "\r" not in text and "sweep: 4/4 tasks" in text and "ETA" in text
    quiet = io.StringIO()
    Progress(4, stream=quiet, enabled=False).update()
    assert quiet.getvalue() == ""


def test_run_tasks_refuses_bad_arguments_before_running():
    tasks = [SeedTask(FAST, 0), SeedTask(FAST, 0)]
    with pytest.raises(InvalidParameterError, match="unique"):
        run_tasks(tasks, progress=False)
    with pytest.raises(InvalidParameterError, match="backend"):
        run_tasks(tasks[:1], backend="slurm", progress=False)
    with pytest.raises(InvalidParameterError, match="address"):
        run_tasks(tasks[:1], address="auto", progress=False)
    with pytest.raises(InvalidParameterError, match="jobs"):
        run_tasks(tasks[:1], jobs=0, progress=False)


# ------------------------------------------------------------------ store, resume, commit


@pytest.mark.slow
def test_resume_reuses_stored_tasks_and_report_rebuilds_from_the_store(tmp_path, monkeypatch):
    out = tmp_path / "run"
    first = run_evaluation(FAST, [0, 1], out, jobs=1, video=False, figures=True, progress=False)
    stored = sorted((out / "tasks").glob("*.json"))
    assert len(stored) == 2 and (out / "run.json").is_file() and (out / "report.html").is_file()

    # --resume with one more seed: the two stored seeds are not run again.
    from ringrail.eval import evaluate

    ran = []
    real = evaluate.evaluate_seed
    monkeypatch.setattr(
        evaluate, "evaluate_seed", lambda c, s, **kw: ran.append(s) or real(c, s, **kw)
    )
    again = run_evaluation(
        FAST, [0, 1, 2], out, jobs=1, video=False, figures=True, progress=False, resume=True
    )
    assert ran == [2]
    assert again["records"][: len(first["records"])] == first["records"]

    # The report is rebuilt from run.json + tasks/ alone, identically.
    before = deterministic_part(load_results(out / "results.json"))
    for name in ("results.json", "results.csv", "report.md", "report.html", "fig_paths.png"):
        (out / name).unlink()
    assert main(["report", str(out)]) == 0
    assert deterministic_part(load_results(out / "results.json")) == before
    assert (out / "fig_paths.png").is_file() and "<table>" in (out / "report.html").read_text()


def test_failed_run_leaves_the_earlier_complete_out_untouched(tmp_path, monkeypatch):
    out = tmp_path / "run"
    run_evaluation(FAST, [0], out, jobs=1, video=False, figures=False, progress=False)
    snapshot = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    from ringrail.eval import report

    def full_disk(path, *args, **kwargs):
        raise OutputPathError(f"{os.fspath(path)!r}: No space left on device")

    monkeypatch.setattr(report, "write_report", full_disk)
    with pytest.raises(OutputPathError, match="No space left"):
        run_evaluation(FAST, [0, 1], out, jobs=1, video=False, figures=False, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == snapshot
    assert len(list((out / "tasks").glob("*.json"))) == 1
    # the new run's finished tasks wait in the staging directory for --resume
    assert _stored(out) == 2


def test_out_problems_are_found_before_any_task(tmp_path, monkeypatch):
    from ringrail.eval import evaluate

    monkeypatch.setattr(evaluate, "evaluate_seed", lambda *a, **k: pytest.fail("a task ran"))
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(OutputPathError, match="not a directory"):
        run_evaluation(FAST, [0], a_file, progress=False)
    with pytest.raises(OutputPathError, match="cannot be"):
        run_evaluation(FAST, [0], a_file / "sub", progress=False)
    foreign = tmp_path / "home"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("x")
    with pytest.raises(OutputPathError, match="not a ringrail run"):
        run_evaluation(FAST, [0], foreign, progress=False)
    assert (foreign / "thesis.tex").read_text() == "x"
    held = RunDirectory(tmp_path / "busy").open({"command": "evaluate"})
    try:
        with pytest.raises(OutputPathError, match="another ringrail run"):
            run_evaluation(FAST, [0], tmp_path / "busy", progress=False)
    finally:
        held.close()


def test_configuration_errors_exit_before_any_task(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "evaluate",
            "--learners",
            "gmm",
            "--learner-kwargs",
            '{"gmm": {"n_components": -1}}',
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code != 0 and "n_components" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / ".out.partial").exists()

    from ringrail.demos import Demonstration, DemoSet, save_demos

    one = Demonstration(
        t=np.array([0.02]),
        pose=np.array([[0.0, 0, 0.03, 1, 0, 0, 0]]),
        qpos=np.zeros((1, 6)),
        action=np.zeros((1, 7)),
        contact=np.zeros(1, bool),
        clearance=np.full(1, 1e-3),
        progress=np.zeros(1),
    )
    path = save_demos(DemoSet([one, one]), tmp_path / "one_step.h5")
    code = main(
        ["evaluate", "--demos", str(path), "--learners", "gmm", "--out", str(out), "--no-progress"]
    )
    err = capsys.readouterr().err
    assert code != 0 and "one_step.h5" in err and "Traceback" not in err
    assert not out.exists()


# ------------------------------------------------------------------------ the local pool


@pytest.fixture
def pid_task(monkeypatch):
    """``PidTask``, importable by name in the workers (they unpickle tasks by reference)."""
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    from _pid_tasks import PidTask

    return PidTask


@pytest.mark.slow
def test_the_workers_run_every_task_and_outlive_the_thread_that_submitted_them(pid_task):
    metrics = [
        r.metrics for r in run_tasks([pid_task(i) for i in range(12)], jobs=2, progress=False)
    ]
    assert [m["index"] for m in metrics] == list(range(12))
    # Submitted from a thread, the workers are the fork server's children, not this
    # process's, and did not die when that thread ended (the server asks to die with the
    # thread that started it: the main thread).
    assert all(m["pid"] != os.getpid() and m["ppid"] != os.getpid() for m in metrics)


@pytest.mark.slow
def test_a_task_failing_in_a_worker_stops_the_run(pid_task):
    tasks = [pid_task(0, fail=True)] + [pid_task(i) for i in range(1, 6)]
    with pytest.raises(ArithmeticError, match="task 0 failed"):
        run_tasks(tasks, jobs=2, progress=False)


# ------------------------------------------------------------------------ signals


@pytest.mark.slow
def test_sigint_cancels_queued_tasks_and_keeps_finished_ones(tmp_path, short_rail_json):
    out = tmp_path / "run"
    driver = tmp_path / "driver.py"
    # The library API under a __main__ guard; the exit status is the script's own.
    driver.write_text(
        textwrap.dedent(f"""
        import sys
        from ringrail.eval.evaluate import EvalConfig, run_evaluation
        import json
        if __name__ == "__main__":
            rail = json.load(open({str(short_rail_json)!r}))
            config = EvalConfig(rail=rail, learners=("gmm",), n_demos=2)
            try:
                run_evaluation(config, range(12), {str(out)!r}, jobs=2, video=False, figures=False)
            except KeyboardInterrupt:
                sys.exit(130)
    """)
    )
    proc = spawn([sys.executable, str(driver)], new_session=True)
    try:
        wait_for(lambda: _stored(out) >= 1, what="a first finished task")
        proc.send_signal(signal.SIGINT)  # to the parent only, as a supervisor would
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "--resume" in lines[0] and "Traceback" not in err
    kept = _stored(out)
    assert 1 <= kept < 12 and not out.exists()  # queued tasks cancelled; nothing committed
    wait_for(lambda: not process_group(proc.pid), timeout=20, what="the workers to exit")


@pytest.mark.slow
def test_sigint_while_the_fork_server_is_still_importing(tmp_path, short_rail_json):
    # Before any worker exists: the server is killed rather than waited for, and no worker
    # it forks meanwhile is left holding the run open.
    out = tmp_path / "run"
    proc = _spawn_pool_run(short_rail_json, out)
    try:
        wait_for(
            lambda: any("forkserver" in line for line in process_group(proc.pid)),
            what="the fork server to start",
        )
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert sum("interrupted" in line for line in err.splitlines()) == 1
    assert "Traceback" not in err and not out.exists()
    wait_for(lambda: not process_group(proc.pid), timeout=20, what="the children to exit")


@pytest.mark.slow
def test_second_sigint_exits_at_once(tmp_path, short_rail_json):
    out = tmp_path / "run"
    proc = _spawn_pool_run(short_rail_json, out)
    try:
        wait_for(
            lambda: len(process_group(proc.pid)) >= 4, what="the workers to start"
        )  # parent, tracker, server, worker
        proc.send_signal(signal.SIGINT)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode in (-signal.SIGINT, 130)
    wait_for(lambda: not process_group(proc.pid), timeout=20, what="the workers to exit")


@pytest.mark.slow
def test_sigterm_is_handled_like_ctrl_c(tmp_path, short_rail_json):
    out = tmp_path / "run"
    proc = _spawn_pool_run(short_rail_json, out)
    try:
        wait_for(lambda: _stored(out) >= 1, what="a first finished task")
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143  # the ringrail command's status for SIGTERM
    # One line: the runner's, with the resume hint (the command adds none of its own).
    lines = [line for line in err.splitlines() if "terminated" in line]
    assert len(lines) == 1 and "--resume" in lines[0] and "Traceback" not in err, err
    wait_for(lambda: not process_group(proc.pid), timeout=20, what="the workers to exit")


@pytest.mark.slow
def test_kill_9_leaves_no_children_and_resume_finishes_the_run(tmp_path, short_rail_json):
    out = tmp_path / "run"
    proc = spawn(
        _cli(
            short_rail_json, out, "--seeds", "4", "--jobs", "2", "--video", "--video-size", "64x48"
        ),
        new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: _stored(out) >= 1, what="a first finished task")
        assert len(process_group(proc.pid)) >= 3  # parent, fork server, workers (and maybe ffmpeg)
        proc.kill()
        proc.wait(timeout=10)
    finally:
        proc.kill()
    # every child (workers, fork server, resource tracker, ffmpeg) dies with the parent
    wait_for(lambda: not process_group(proc.pid), timeout=20, what="the children to die")
    kept = _stored(out)
    assert not out.exists() and kept >= 1
    resume = _cli(
        short_rail_json,
        out,
        "--seeds",
        "4",
        "--jobs",
        "1",
        "--video",
        "--video-size",
        "64x48",
        "--resume",
        "--no-progress",
    )
    assert main(resume[3:]) == 0
    res = load_results(out / "results.json")
    assert res["seeds"] == [0, 1, 2, 3] and len(list((out / "tasks").glob("*.json"))) == 4
    assert not list(out.rglob(".*"))  # no partial video or temporary left


@pytest.mark.slow
def test_unguarded_script_gets_an_error_naming_the_fix(tmp_path, short_rail_json):
    script = tmp_path / "plain.py"
    script.write_text(
        textwrap.dedent(f"""
        import json
        from ringrail.eval.evaluate import EvalConfig, run_evaluation
        rail = json.load(open({str(short_rail_json)!r}))
        config = EvalConfig(rail=rail, learners=("gmm",), n_demos=2)
        out = {str(tmp_path / "out")!r}
        run_evaluation(config, [0, 1], out, jobs=2, video=False, figures=False, progress=False)
    """)
    )
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=180
    )
    assert done.returncode != 0
    assert 'if __name__ == "__main__":' in done.stderr and "WorkerStartError" in done.stderr
