"""Grid files (validation, expansion), ``sweep --grid`` and ``tune`` end to end on a short rail."""

import json

import pytest

from ringrail.cli import main
from ringrail.errors import GridFileError
from ringrail.eval.evaluate import EvalConfig
from ringrail.eval.grid import load_grid, load_tune_grid
from ringrail.geometry import RailSpec

from ._rails import SHORT

BASE = EvalConfig(learners=("gmm", "proposed"), n_demos=3)


@pytest.fixture
def rail_file(tmp_path):
    path = tmp_path / "short.json"
    path.write_text(json.dumps(SHORT.to_dict()))
    return path


def _grid(tmp_path, text: str):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return path


def test_grid_expands_the_product_with_labels_and_learner_settings(tmp_path, rail_file):
    path = _grid(
        tmp_path,
        """
        seeds = "3:5"
        [base]
        n_demos = 4
        [axes]
        rail = ["short.json", "default"]
        n_failed = [0, 2]
        gmm.n_components = [5, 7]
    """,
    )
    grid = load_grid(path, BASE)
    assert grid.seeds == [3, 4] and len(grid.scenarios) == 8
    first = grid.scenarios[0]
    assert first.scenario == "rail=short.json, n_failed=0, gmm.n_components=5"
    assert first.rail["name"] == "short" and first.n_demos == 4 and first.n_failed == 0
    assert first.learner_kwargs == {"gmm": {"n_components": 5}}
    assert grid.scenarios[-1].rail == RailSpec.default().to_dict()
    assert len({c.scenario for c in grid.scenarios}) == 8


@pytest.mark.parametrize(
    "text, message",
    [
        ("axes = [", "not valid TOML"),
        ("colour = 1", "unknown top-level keys ['colour']"),
        ("[axes]\nspeed = [1]", "unknown axis 'speed'"),
        ("[axes]\noperator = []", "axes.operator must be a non-empty list"),
        ("[axes]\noperator = 'study'", "axes.operator must be a non-empty list"),
        ("[axes]\ntlfsd.alpha = [1]", "axes.tlfsd names a learner that is not evaluated"),
        ("[axes]\nrail = ['no-such-rail']", "axes.rail"),
        ("[axes]\nrail = ['missing.json']", "missing.json"),
        ("seeds = '5:2'", "0 <= A < B"),
        ("seeds = [1, 1]", "must not repeat"),
        ("[base]\nspeed = 3", "[base] has unknown keys ['speed']"),
        ("[axes]\nn_failed = [9]", "scenario 'n_failed=9'"),
        ("[axes]\noperator = ['nope']", "scenario 'operator=nope'"),
        ("[axes]\ngmm.n_components = [-1]", "n_components"),
    ],
)
def test_grid_file_errors_name_the_file_and_the_key(tmp_path, text, message):
    path = _grid(tmp_path, text)
    with pytest.raises(GridFileError, match="grid file") as info:
        load_grid(path, BASE)
    assert message in str(info.value)


def test_tune_grid_lists_the_positional_learners_hyper_parameters(tmp_path):
    # The form: the learner is named on the command line, [tune] lists its space.
    space, config = load_tune_grid(
        _grid(tmp_path, "[axes]\noperator = ['expert']\n[tune]\nn_components = [2, 3]"),
        "gmm",
        BASE,
    )
    assert space == {"n_components": [2, 3]}
    assert config.operator == "expert" and config.learners == ("gmm",)
    # The older per-learner tables still work: the positional learner picks its own.
    two = _grid(tmp_path, "[tune.gmm]\nn_components = [4]\n[tune.proposed]\nalpha3 = [1, 2]")
    assert load_tune_grid(two, "gmm", BASE)[0] == {"n_components": [4]}
    assert load_tune_grid(two, "proposed", BASE)[0] == {"alpha3": [1, 2]}


@pytest.mark.parametrize(
    "text, learner, message",
    [
        ("[base]\nn_demos = 2", "gmm", "no [tune] table; list gmm's hyper-parameters"),
        ("[tune.proposed]\nalpha3 = [1]", "gmm", "no hyper-parameters of 'gmm'"),
        ("[tune]\nn_components = [2]\n[tune.gmm]\nreg = [1]", "gmm", "mixes hyper-parameters"),
        ("[tune]", "gmm", "[tune] is empty"),
        ("tune = 3", "gmm", "[tune] must be a table"),
        ("[tune]\nn_components = 2", "gmm", "tune.n_components must be a non-empty list"),
        ("[tune.gmm]\nn_components = []", "gmm", "tune.gmm.n_components must be a non-empty"),
        (
            "[axes]\noperator = ['study', 'novice']\n[tune]\nn_components = [2]",
            "gmm",
            "one value for tune",
        ),
        ("seeds = [1]\n[tune]\nn_components = [2]", "gmm", "--dev-seeds"),
    ],
)
def test_tune_grid_errors_name_the_file_and_the_key(tmp_path, text, learner, message):
    with pytest.raises(GridFileError, match="grid file") as info:
        load_tune_grid(_grid(tmp_path, text), learner, BASE)
    assert message in str(info.value)


def test_a_missing_grid_file_is_named(tmp_path):
    with pytest.raises(GridFileError, match="does not exist"):
        load_grid(tmp_path / "nope.toml", BASE)


@pytest.mark.slow
def test_sweep_grid_and_tune_end_to_end(tmp_path, rail_file, capsys):
    grid = _grid(
        tmp_path,
        f"""
        seeds = [0]
        [base]
        learners = ["gmm"]
        n_demos = 2
        rail = "{rail_file}"
        [axes]
        gmm.n_components = [2, 3]
    """,
    )
    tune_grid = tmp_path / "tune.toml"
    tune_grid.write_text(
        grid.read_text()
        .replace("seeds = [0]", "")
        .replace("[axes]", "[tune]")
        .replace("gmm.n_components", "n_components")  # the learner is the positional
    )
    out = tmp_path / "sweep"
    assert (
        main(["sweep", "--grid", str(grid), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    )
    text = (out / "sweep.md").read_text()
    assert "gmm.n_components=2" in text and "gmm.n_components=3" in text
    assert len(list((out / "tasks").glob("*.json"))) == 2

    best = tmp_path / "best.json"
    assert (
        main(
            [
                "tune",
                "gmm",
                "--grid",
                str(tune_grid),
                "--dev-seeds",
                "0:2",
                "--out",
                str(tmp_path / "tune"),
                "--best",
                str(best),
                "--jobs",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    settings = json.loads(best.read_text())
    assert list(settings) == ["gmm"] and settings["gmm"]["n_components"] in (2, 3)
    ranking = json.loads((tmp_path / "tune" / "tune.json").read_text())["ranking"]
    assert [r["rank"] for r in ranking] == [1, 2] and ranking[0]["settings"] == settings["gmm"]
    assert ranking[0]["success_rate"] >= ranking[1]["success_rate"]
    # the file is what --learner-kwargs takes
    assert (
        main(
            [
                "evaluate",
                "--learners",
                "gmm",
                "--learner-kwargs",
                best.read_text(),
                "--rail",
                str(rail_file),
                "--seeds",
                "1",
                "--n-demos",
                "2",
                "--no-video",
                "--no-figures",
                "--jobs",
                "1",
                "--out",
                str(tmp_path / "eval"),
                "--no-progress",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "tune",
                "gmm",
                "--grid",
                str(tune_grid),
                "--dev-seeds",
                "999:1001",
                "--out",
                str(tmp_path / "t2"),
                "--no-progress",
            ]
        )
        != 0
    )
    assert "development seeds" in capsys.readouterr().err
