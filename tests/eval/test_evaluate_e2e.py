"""End-to-end: `ringrail evaluate` and `ringrail sweep` on a short rail with the real parts.

The short rail of ``_rails.py`` (6 cm) keeps each seed to about a second; the checks are on
what the run writes and on determinism (same seed, any --jobs, same results).
"""

import csv
import json

import imageio.v3 as iio
import pytest

from ringrail.cli import main
from ringrail.eval.evaluate import EvalConfig, run_evaluation
from ringrail.eval.report import deterministic_part, load_results
from ringrail.geometry import RailSpec

from ._rails import SHORT

W, H, STRIDE = 64, 48, 10


@pytest.fixture(scope="module")
def cli_run(short_rail_json, tmp_path_factory):
    rail_json = short_rail_json
    out = tmp_path_factory.mktemp("eval") / "run"
    code = main(
        [
            "evaluate",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--out",
            str(out),
            "--rail",
            str(rail_json),
            "--video-size",
            f"{W}x{H}",
            "--frame-stride",
            str(STRIDE),
            "--no-progress",
        ]
    )
    assert code == 0
    return out


@pytest.mark.slow
def test_cli_writes_every_file(cli_run):
    expected = [
        "results.json",
        "results.csv",
        "report.md",
        "fig_paths.png",
        "fig_quaternion.png",
        "fig_rpy.png",
        "fig_clearance.png",
        "fig_success_rate.png",
        "videos/gmm.mp4",
        "videos/tlfsd.mp4",
        "videos/proposed.mp4",
        "videos/comparison.mp4",
    ]
    for name in expected:
        assert (cli_run / name).is_file() and (cli_run / name).stat().st_size > 0, name
    res = load_results(cli_run / "results.json")
    assert res["seeds"] == [0, 1]
    assert [r["learner"] for r in res["records"]] == ["gmm", "tlfsd", "proposed"] * 2
    assert set(res["summary"]) == {"gmm", "tlfsd", "proposed"}
    rows = list(csv.DictReader((cli_run / "results.csv").read_text().splitlines()))
    assert len(rows) == 6 and {"success", "min_clearance", "angular_jerk"} <= set(rows[0])
    report = (cli_run / "report.md").read_text()
    assert "Wilson" in report and "fig_paths.png" in report and "videos/comparison.mp4" in report
    assert not list(cli_run.rglob(".*"))  # no temporary files left


@pytest.mark.slow
def test_videos_decode_with_expected_frames_and_size(cli_run):
    res = load_results(cli_run / "results.json")
    for learner in ("gmm", "tlfsd", "proposed"):
        n_steps = int(
            next(r for r in res["records"] if r["seed"] == 0 and r["learner"] == learner)[
                "metrics"
            ]["n_steps"]
        )
        expected = len(range(0, n_steps, STRIDE)) + (0 if (n_steps - 1) % STRIDE == 0 else 1)
        frames = iio.imread(cli_run / "videos" / f"{learner}.mp4")
        assert frames.shape == (expected, H, W, 3), learner
    comp = iio.imread(cli_run / "videos" / "comparison.mp4")
    assert comp.shape[1:] == (H, 3 * W, 3)


@pytest.mark.slow
def test_report_renders_the_videos_again_from_the_store(cli_run):
    # The videos come from the first seed's stored arrays, not from a worker's state.
    videos = cli_run / "videos"
    before = {p.name: iio.imread(p).shape for p in videos.glob("*.mp4")}
    for p in videos.glob("*.mp4"):
        p.unlink()
    assert main(["report", str(cli_run)]) == 0
    assert {p.name: iio.imread(p).shape for p in videos.glob("*.mp4")} == before
    assert len(before) == 4


@pytest.mark.slow
def test_same_seed_same_results_for_any_jobs(cli_run, tmp_path):
    spec = SHORT
    config = EvalConfig(rail=spec.to_dict())
    again = run_evaluation(
        config, [0, 1], tmp_path / "j2", jobs=2, video=False, figures=False, progress=False
    )
    first = load_results(cli_run / "results.json")
    # The CLI run's config has the video settings it was given; compare what they cannot change.
    a = deterministic_part(first)
    b = deterministic_part(load_results(tmp_path / "j2" / "results.json"))
    assert a["records"] == b["records"] and a["summary"] == b["summary"]
    assert again["timing"]["jobs"] == 2
    # A seed's result does not depend on which other seeds run with it.
    alone = run_evaluation(
        config, [1], tmp_path / "one", jobs=1, video=False, figures=False, progress=False
    )
    alone_recs = load_results(tmp_path / "one" / "results.json")["records"]
    assert alone_recs == [r for r in a["records"] if r["seed"] == 1]
    assert alone["seeds"] == [1]


@pytest.mark.slow
def test_sweep_writes_one_table(short_rail_json, tmp_path):
    rail_json = short_rail_json
    code = main(
        [
            "sweep",
            "--seeds",
            "1",
            "--out",
            str(tmp_path),
            "--rail",
            str(rail_json),
            "--mixes",
            "0",
            "1",
            "--operators",
            "expert",
            "--n-demos",
            "2",
            "--jobs",
            "1",  # in this process (pools: test_same_seed_same_results_for_any_jobs)
            "--no-progress",
        ]
    )
    assert code == 0
    text = (tmp_path / "sweep.md").read_text()
    for label in ("mix 0/2 failed (study)", "mix 1/2 failed (study)", "operator expert"):
        assert label in text
    data = json.loads((tmp_path / "sweep.json").read_text())
    mixes = {
        s["config"]["scenario"]: [r["n_failed_demos"] for r in s["records"]]
        for s in data["scenarios"]
    }
    assert set(mixes["mix 1/2 failed (study)"]) == {1}
    assert set(mixes["mix 0/2 failed (study)"]) == {0}
    assert (tmp_path / "fig_sweep_mix.png").is_file()
    # on this rail the study operator never fails: the failed demo came from the fallback,
    # and says so
    mix1 = next(s for s in data["scenarios"] if s["config"]["scenario"] == "mix 1/2 failed (study)")
    assert mix1["mix"][0]["fallback_failed"] + mix1["mix"][0]["pool_failed"] >= 1


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", "--learners", "nope"], "unknown learner"),
        (["evaluate", "--operator", "nope"], "--operator"),
        (["sweep", "--mixes", "9"], "--mixes"),
        (["evaluate", "--learner-kwargs", '{"x": {}}'], "--learner-kwargs"),
        (["evaluate", "--learner-kwargs", "{bad"], "not valid JSON"),
        (["evaluate", "--learners", "gmm", "--learner-kwargs", '{"gmm": {"bogus": 1}}'], "'bogus'"),
        (["sweep", "--learners", "gmm", "--learner-kwargs", '{"gmm": {"bogus": 1}}'], "'bogus'"),
        (["evaluate", "--completion", "1.5"], "--completion"),
        (["evaluate", "--end-tolerance", "-1"], "--end-tolerance"),
        (["evaluate", "--rail", "/nonexistent/rail.json"], "--rail '/nonexistent/rail.json'"),
        (["evaluate", "--rail", "spatial:hard:x"], "--rail must be"),
        (
            ["evaluate", "--demos", "/nonexistent/demos.h5"],
            "'/nonexistent/demos.h5' does not exist",
        ),
        (["evaluate", "--demos", "/"], "'/' is a directory"),
        (["evaluate", "--out", "/dev/null"], "'/dev/null' is a file, expected a directory"),
        (["tune", "nope", "--grid", "g.toml", "--dev-seeds", "0:2"], "unknown learner 'nope'"),
        (
            ["evaluate", "--demos", __file__, "--rail-seed", "3"],
            "demos and rail cannot be combined",
        ),
    ],
)
def test_cli_bad_input_is_reported(argv, message, capsys, tmp_path):
    out = tmp_path / "out"
    if "--out" not in argv:
        argv = argv + ["--out", str(out)]
    assert main(argv + ["--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # rejected before any seed ran or any file was written


@pytest.mark.slow
def test_demos_file_is_used_for_every_seed(tmp_path):
    from ringrail.demos import ScriptedTeleoperator, save_demos
    from ringrail.eval import evaluate

    spec = SHORT
    base = EvalConfig(rail=spec.to_dict())
    env = evaluate._make_env(base, spec, render=False)
    try:
        demo_set = evaluate.collect(
            env, ScriptedTeleoperator.from_preset("study", random_state=1), 3, seed=2
        )
    finally:
        env.close()
    path = save_demos(demo_set, tmp_path / "demos.h5")
    n_failed = sum(d.failed for d in demo_set)
    res = run_evaluation(
        EvalConfig(demos=str(path), learners=("gmm", "proposed")),
        [0, 1],
        tmp_path / "out",
        jobs=1,
        video=False,
        figures=False,
        progress=False,
    )
    assert [(r["seed"], r["n_demos"], r["n_failed_demos"]) for r in res["records"]] == [
        (0, 3, n_failed),
        (0, 3, n_failed),
        (1, 3, n_failed),
        (1, 3, n_failed),
    ]
    assert not any(r.get("error") for r in res["records"])
    assert res["config"]["rail_name"] == "from demos.h5"
    # the rollouts ran on the file's (short) rail, not on the built-in default
    from ringrail.geometry import Rail

    assert res["completion_threshold"] == pytest.approx(
        evaluate.completion_threshold(base, Rail(spec))
    )
    assert res["completion_threshold"] != pytest.approx(
        evaluate.completion_threshold(base, Rail(RailSpec.default()))
    )
    assert "loaded from" in (tmp_path / "out" / "report.md").read_text()


def test_rail_options_name_one_rail_the_same_way():
    from ringrail.cli import build_parser
    from ringrail.eval.commands import _base_config
    from ringrail.geometry import RailSpec, as_rail_spec

    def rail(*argv):
        return _base_config(build_parser().parse_args(["evaluate", *argv])).rail

    assert rail() is None  # the built-in default rail
    by_seed = rail("--rail-seed", "7")
    assert by_seed == rail("--rail", "planar:medium:7") == RailSpec.random(7).to_dict()
    assert rail("--rail", "spatial:hard:7") == as_rail_spec("spatial:hard:7").to_dict()
