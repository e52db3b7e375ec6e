"""Tests of the 2-D sine/cosine study (ringrail.eval.study2d)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ringrail.eval import study2d
from ringrail.eval.study2d import (
    ScenarioConfig,
    StudyConfig,
    band_labels,
    generate_scenario,
    reproduction_metrics,
    run_study,
)

EXPECTED_FILES = {
    "study2d_figure.png",
    "study2d_sensitivity.png",
    "table.md",
    "results.json",
    "sensitivity.md",
    "sensitivity.json",
    "ablation.md",
    "ablation.json",
    "report.html",
    "run.json",
    "tasks",
}


class _MeanOfSuccesses:
    """Stand-in learner for the output plumbing: mean of the demos with no failed step."""

    def __init__(self, name, random_state=None, **kwargs):
        self.name, self.kwargs = name, kwargs

    def fit(self, X, labels):
        grid = np.linspace(0.0, 1.0, max(len(x) for x in X))
        ok = [
            np.interp(grid, np.linspace(0.0, 1.0, len(x)), x[:, 0])
            for x, lab in zip(X, labels)
            if not np.any(lab)
        ]
        if not ok:
            raise ValueError("labels: no successful demonstration")
        self.mean_ = np.mean(ok, axis=0)[:, None]
        return self

    def reproduce(self, n_steps):
        src = np.linspace(0.0, 1.0, self.mean_.shape[0])
        return np.interp(np.linspace(0.0, 1.0, n_steps), src, self.mean_[:, 0])[:, None]


@pytest.mark.parametrize("pattern", ["sine", "cosine"])
def test_scenario_is_deterministic_per_seed(pattern):
    a = generate_scenario(pattern, random_state=7)
    b = generate_scenario(pattern, random_state=7)
    c = generate_scenario(pattern, random_state=8)
    assert a.failed_demos == b.failed_demos
    for xa, xb, la, lb in zip(a.X, b.X, a.labels, b.labels):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(la, lb)
    assert not all(np.array_equal(xa, xc) for xa, xc in zip(a.X, c.X))
    # A Generator is used as given: two draws from one generator differ.
    rng = np.random.default_rng(7)
    first, second = generate_scenario(pattern, rng), generate_scenario(pattern, rng)
    np.testing.assert_array_equal(first.X[0], a.X[0])
    assert not np.array_equal(first.X[0], second.X[0])


@pytest.mark.parametrize("pattern", ["sine", "cosine"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_labels_are_exactly_outside_the_band(pattern, seed):
    sc = generate_scenario(pattern, random_state=seed)
    cfg = sc.config
    assert len(sc.X) == cfg.n_demos == 6 and len(sc.failed_demos) == cfg.n_failed == 3
    for i, (t, x, lab) in enumerate(zip(sc.t, sc.X, sc.labels)):
        assert x.shape == (cfg.n_steps, 1) and lab.shape == (cfg.n_steps,) and lab.dtype == bool
        np.testing.assert_array_equal(t, np.linspace(0.0, 1.0, cfg.n_steps))
        np.testing.assert_array_equal(sc.phase[i], t)  # no time warp by default
        dev = np.abs(x[:, 0] - cfg.ground_truth(t))
        np.testing.assert_array_equal(lab, dev > cfg.band)
        # The generator's promise: failed demos leave the band, the others stay inside.
        assert lab.any() == (i in sc.failed_demos)
    # The failure segment is where the docs say: around the pattern's hard segment.
    t = sc.t[0]
    for i in sc.failed_demos:
        centre = np.mean(t[sc.labels[i]])
        assert abs(centre - cfg.centre) < 0.15


def test_band_labels_boundary_is_strict():
    cfg = ScenarioConfig("cosine", band=0.25)
    t = np.array([0.0, 0.5, 1.0])
    g = cfg.ground_truth(t)
    y = g + np.array([0.25, -0.2500001, 0.0])
    np.testing.assert_array_equal(band_labels(y, t, cfg), [False, True, False])


def test_failure_direction_overshoot_and_undershoot():
    sine = generate_scenario("sine", random_state=0)
    cos = generate_scenario("cosine", random_state=0)
    for sc, sign in ((sine, +1.0), (cos, +1.0)):
        # sine crest (g = +1) pushed up; cosine trough (g = -1) pushed up towards zero.
        for i in sc.failed_demos:
            dev = sc.X[i][:, 0] - sc.ground_truth(sc.t[i])
            assert np.sign(dev[sc.labels[i]]).mean() == sign


def test_failed_sets_are_nested_and_noise_is_shared():
    base = [generate_scenario("sine", random_state=3, n_failed=k) for k in range(7)]
    for k in range(6):
        assert set(base[k].failed_demos) < set(base[k + 1].failed_demos)
    # A demo that is fine in both scenarios is the same array.
    clean = set(range(6)) - set(base[2].failed_demos)
    for i in clean:
        np.testing.assert_array_equal(base[0].X[i], base[2].X[i])
    assert not any(lab.any() for lab in base[0].labels)
    assert all(lab.any() for lab in base[6].labels)


def test_metrics_known_answers():
    cfg = ScenarioConfig("sine", band=0.15)
    t = np.linspace(0.0, 1.0, 101)
    g = cfg.ground_truth(t)[:, None]
    m = reproduction_metrics(g + 0.1, cfg)
    assert m["rmse"] == pytest.approx(0.1, abs=1e-12)
    assert m["violation"] == 0.0 and m["max_excursion"] == pytest.approx(0.1, abs=1e-12)
    dev = np.zeros_like(g)
    dev[:25] = 0.3  # a quarter of the steps outside the band
    m = reproduction_metrics(g + dev, cfg)
    assert m["violation"] == pytest.approx(25 / 101)
    assert m["rmse"] == pytest.approx(np.sqrt(25 * 0.09 / 101))
    assert m["max_excursion"] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="Y"):
        reproduction_metrics(np.full((5, 1), np.nan), cfg)
    with pytest.raises(ValueError, match="Y"):
        reproduction_metrics(np.zeros((5, 2)), cfg)


def test_bad_arguments_raise_value_error_naming_them(tmp_path):
    with pytest.raises(ValueError, match="seeds.*0"):
        run_study(seeds=0, learner_factory=_MeanOfSuccesses, jobs=1)
    with pytest.raises(ValueError, match="pattern.*'tan'"):
        run_study(seeds=1, patterns=("sine", "tan"), learner_factory=_MeanOfSuccesses, jobs=1)
    with pytest.raises(ValueError, match="pattern.*'tan'"):
        generate_scenario("tan", random_state=0)
    with pytest.raises(ValueError, match="n_failed.*7"):
        generate_scenario("sine", random_state=0, n_failed=7)
    with pytest.raises(ValueError, match="n_failed.*9"):
        run_study(seeds=2, n_failed=9, learner_factory=_MeanOfSuccesses, jobs=1)
    with pytest.raises(ValueError, match="random_state"):
        generate_scenario("sine", random_state=-1)
    with pytest.raises(ValueError, match="band"):
        ScenarioConfig("sine", band=0.0)
    with pytest.raises(ValueError, match="jobs"):
        run_study(seeds=1, jobs=0, learner_factory=_MeanOfSuccesses)
    # With the real learners, names and constructor keywords are checked before any fit
    # (a fit's ValueError is otherwise recorded as "raised" in every cell, exit 0).
    with pytest.raises(ValueError, match="unknown learner 'nope'"):
        run_study(seeds=1, methods=("gmm", "nope"), sensitivity=False, ablation=False)
    with pytest.raises(ValueError, match=r"learner_kwargs\['gmm'\].*'bogus'"):
        run_study(seeds=1, methods=("gmm",), learner_kwargs={"gmm": {"bogus": 1}}, ablation=False)
    with pytest.raises(ValueError, match=r"ablations\['x'\].*'bogus'"):
        run_study(seeds=1, methods=("gmm",), ablations={"x": {"bogus": 1}})
    with pytest.raises(ValueError, match="not run.*'tlfsd'"):
        run_study(seeds=1, methods=("gmm",), learner_kwargs={"tlfsd": {}}, ablation=False)
    from ringrail.cli import main

    assert main(["study2d", "--seeds", "0", "--out", str(tmp_path / "x")]) == 2
    assert main(["study2d", "--seeds", "1", "--methods", "nope", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_study_writes_every_file_with_a_stand_in(tmp_path):
    out = run_study(
        StudyConfig(seeds=2, n_steps=40, sensitivity_seeds=1, ablation_seeds=1),
        tmp_path / "run",
        learner_factory=_MeanOfSuccesses,
        jobs=1,
    )
    assert {p.name for p in (tmp_path / "run").iterdir()} == EXPECTED_FILES
    res = json.loads((tmp_path / "run" / "results.json").read_text())
    assert res["study_like"]["seed"] == study2d.STUDY_SEED
    assert {(a["pattern"], a["method"]) for a in res["aggregate"]} == {
        (p, m) for p in ("sine", "cosine") for m in ("gmm", "tlfsd", "proposed")
    }
    assert len(res["per_seed"]) == 2 * 2 * 3
    sens = json.loads((tmp_path / "run" / "sensitivity.json").read_text())
    cells = {(a["pattern"], a["n_failed"], a["method"]) for a in sens["aggregate"]}
    assert len(cells) == 2 * 6 * 3
    # With all six demos failed the stand-in has nothing to imitate: recorded, not fatal.
    six = [a for a in sens["aggregate"] if a["n_failed"] == 6 and a["method"] == "proposed"]
    assert all(a["rmse"]["n"] == 0 and a["errors"] for a in six)
    sens_md = (tmp_path / "run" / "sensitivity.md").read_text()
    assert "raised" in sens_md
    assert "Errors raised by learners (cells marked 'raised'):" in sens_md  # the footer lists them
    # one seed has no spread: the mean alone, never "± 0.000"
    assert "(n = 1)" in sens_md and "± 0.000 " not in sens_md
    assert all(a["rmse"]["std"] is None for a in sens["aggregate"] if a["rmse"]["n"] == 1)
    abl = json.loads((tmp_path / "run" / "ablation.json").read_text())
    assert {a["variant"] for a in abl["aggregate"]} == set(study2d.ABLATIONS)
    table = (tmp_path / "run" / "table.md").read_text()
    assert "0.202" in table and "mean ± std over 2 seeds".lower() in table.lower()
    # The stand-in (mean of the three good demos) matches its own metrics in the table.
    Y = out["results"]["study_like"]["reproductions"]["sine"]["proposed"]
    sc = generate_scenario("sine", random_state=0, n_steps=40)
    ok = np.mean([x for x, lab in zip(sc.X, sc.labels) if not lab.any()], axis=0)
    np.testing.assert_allclose(Y, ok)
    rmse = res["study_like"]["patterns"]["sine"]["methods"]["proposed"]["rmse"]
    assert rmse == pytest.approx(reproduction_metrics(ok, sc.config)["rmse"])
    assert not list((tmp_path / "run").glob(".*"))  # no temp files left behind
    # The writers moved to study2d_report; the old names still resolve.
    from ringrail.eval import study2d_report

    assert study2d.results_markdown is study2d_report.results_markdown
    assert study2d.write_outputs is study2d_report.write_outputs


@pytest.mark.slow
def test_cli_runs_the_real_learners_end_to_end(tmp_path, capsys):
    from ringrail.cli import main

    # Small T and few mixture components keep this a plumbing test of the real learners
    # (about 10 s on 2 cores); the measured study uses the learners' defaults.
    small = '{"max_components": 3}'
    argv = ["study2d", "--seeds", "1", "--n-steps", "40", "--out", str(tmp_path / "cli"), "--quiet"]
    argv += ["--gmm-kwargs", small, "--tlfsd-kwargs", small, "--proposed-kwargs", small]
    assert main(argv) == 0
    assert {p.name for p in (tmp_path / "cli").iterdir()} == EXPECTED_FILES
    printed = capsys.readouterr().out
    assert "| sine | proposed |" in printed and "wrote " in printed
    res = json.loads((tmp_path / "cli" / "results.json").read_text())
    assert res["config"]["learner_kwargs"]["proposed"] == {"max_components": 3}
    for p in ("sine", "cosine"):
        methods = res["study_like"]["patterns"][p]["methods"]
        assert set(methods) == {"gmm", "tlfsd", "proposed"}
        for m, r in methods.items():
            assert r["error"] is None, (p, m, r["error"])
            assert 0.0 <= r["violation"] <= 1.0 and 0.0 <= r["rmse"] <= r["max_excursion"]
        Y = np.asarray(res["study_like"]["reproductions"][p]["proposed"])
        assert Y.shape == (40, 1) and np.all(np.isfinite(Y))
    abl = json.loads((tmp_path / "cli" / "ablation.json").read_text())
    assert {a["variant"] for a in abl["aggregate"]} == set(study2d.ABLATIONS)
    assert all(not a["errors"] for a in abl["aggregate"]), [a["errors"] for a in abl["aggregate"]]


def test_paired_comparison_counts_wins_and_ratios():
    rows = [
        {"pattern": "sine", "seed": s, "method": m, "rmse": v}
        for s, (a, b) in enumerate([(0.1, 0.2), (0.1, 0.4), (0.3, 0.15)])
        for m, v in (("proposed", a), ("gmm", b))
    ]
    (c,) = study2d.paired_comparison(rows)
    assert (c["other"], c["wins"], c["n"]) == ("gmm", 2, 3)
    assert c["median_ratio"] == pytest.approx(2.0)
    assert c["geomean_ratio"] == pytest.approx((2.0 * 4.0 * 0.5) ** (1 / 3))


def test_success_mean_reference_is_the_mean_of_clean_demos():
    sc = generate_scenario("cosine", random_state=4)
    clean = [x for i, x in enumerate(sc.X) if i not in sc.failed_demos]
    expected = reproduction_metrics(np.mean(clean, axis=0), sc.config)
    got = study2d.success_mean_metrics(sc)
    assert got["rmse"] == pytest.approx(expected["rmse"]) and got["error"] is None
    none_ok = study2d.success_mean_metrics(generate_scenario("cosine", random_state=4, n_failed=6))
    assert np.isnan(none_ok["rmse"]) and none_ok["error"]


@pytest.mark.slow
def test_worker_processes_give_the_same_numbers():
    kw = {"gmm": {"max_components": 3}, "proposed": {"max_components": 3}}
    common = dict(
        seeds=2,
        patterns=("sine",),
        methods=("gmm", "proposed"),
        n_steps=40,
        sensitivity=False,
        ablation=False,
        learner_kwargs=kw,
    )
    one = run_study(jobs=1, **common)["results"]["per_seed"]  # in this process
    two = run_study(jobs=2, **common)["results"]["per_seed"]
    for a, b in zip(one, two, strict=True):
        assert (a["seed"], a["method"]) == (b["seed"], b["method"])
        assert a["rmse"] == b["rmse"] and a["max_excursion"] == b["max_excursion"]


def test_scenario_overrides_reach_the_generator_and_the_table(tmp_path):
    out = run_study(
        seeds=1,
        patterns=("cosine",),
        methods=("gmm",),
        n_steps=30,
        sensitivity=False,
        ablation=False,
        scenario={"band": 0.3, "failure_direction": "out"},
        learner_factory=_MeanOfSuccesses,
        jobs=1,
        out=tmp_path,
    )
    table = (tmp_path / "table.md").read_text()
    assert "band=0.3" in table and "failure_direction='out'" in table
    assert out["results"]["config"]["scenario_defaults"]["cosine"]["band"] == 0.3
    with pytest.raises(ValueError, match="scenario.*'bandd'"):
        run_study(seeds=1, scenario={"bandd": 0.3}, learner_factory=_MeanOfSuccesses, jobs=1)


def test_time_warp_and_lengths_are_opt_in_and_labelled_in_task_phase():
    plain = generate_scenario("sine", random_state=5)
    warped = generate_scenario("sine", random_state=5, time_warp=0.3, length_jitter=0.2)
    assert plain.failed_demos == warped.failed_demos
    lengths = {len(x) for x in warped.X}
    assert len(lengths) > 1 and all(160 <= n <= 240 for n in lengths)
    for t, ph, x, lab in zip(warped.t, warped.phase, warped.X, warped.labels):
        assert x.shape == (len(t), 1) and ph.shape == t.shape and lab.shape == t.shape
        assert ph[0] == 0.0 and ph[-1] == pytest.approx(1.0) and np.all(np.diff(ph) > 0)
        np.testing.assert_array_equal(
            lab, np.abs(x[:, 0] - warped.ground_truth(ph)) > warped.config.band
        )
    assert any(not np.allclose(ph, t) for t, ph in zip(warped.t, warped.phase))
    assert [lab.any() for lab in warped.labels] == [i in warped.failed_demos for i in range(6)]
    # The reference floor and the runner take demos of different lengths.
    assert np.isfinite(study2d.success_mean_metrics(warped)["rmse"])
    res = study2d.run_method("proposed", warped, learner_factory=_MeanOfSuccesses)
    assert res["error"] is None and res["Y"].shape == (200, 1)
    with pytest.raises(ValueError, match="time_warp"):
        ScenarioConfig("sine", time_warp=1.0)


def test_proposed_registers_time_warped_failed_demos_to_the_successes_clock():
    from ringrail.learners import make_learner

    sc = generate_scenario("cosine", random_state=4, time_warp=0.2)
    learner = make_learner("proposed", random_state=4).fit(sc.X, sc.labels)
    assert set(learner.warps_) == set(sc.failed_demos)
    # The successes' own clocks average to the prior's: compare each registered demo's
    # warp with its true phase relative to that average.
    succ = [n for n in range(len(sc.X)) if n not in sc.failed_demos]
    s = np.linspace(0.0, 1.0, len(next(iter(learner.warps_.values()))))
    mean_succ = np.mean([np.interp(s, sc.t[n], sc.phase[n]) for n in succ], axis=0)
    before, after = [], []
    for n, g in learner.warps_.items():
        phase = np.interp(s, sc.t[n], sc.phase[n])
        target = np.interp(phase, mean_succ, s)  # the prior's time of that phase
        before.append(np.abs(s - target).max())
        after.append(np.abs(g - target).max())
    assert max(after) < 0.015 and max(before) > 0.03, (before, after)
    assert sum(after) < 0.4 * sum(before), (before, after)
    unregistered = make_learner("proposed", random_state=4, register_failed=False)
    assert unregistered.fit(sc.X, sc.labels).warps_ is None
    # Paths in Q >= 2 are DTW-aligned to a successful demo already: no registration.
    paths = [np.hstack([t[:, None], x]) for t, x in zip(sc.t, sc.X)]
    assert make_learner("proposed", random_state=4).fit(paths, sc.labels).warps_ is None
