"""The 2-D study's main table (docs/study2d.md) regenerated on two of its test seeds.

The same call as ``ringrail study2d --first-seed 1000 --no-sensitivity --no-ablation``
with 2 seeds instead of 20: the written table has every row, and the learners keep the
order the documented table reports (proposed at or below TLFSD and far below GMM, close
to the mean of the successful demos, every run inside the band).
"""

from __future__ import annotations

import json

import pytest

from ringrail.eval.study2d import run_study

pytestmark = pytest.mark.slow  # ~5 s idle: 12 fits


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study2d")
    run_study(seeds=2, first_seed=1000, sensitivity=False, ablation=False, jobs=1, out=out)
    return out


def _rmse(results, pattern, method):
    rows = results["aggregate"] + results["reference_success_mean"]
    (row,) = [r for r in rows if r["pattern"] == pattern and r["method"] == method]
    return row


def test_the_table_has_every_row(study):
    table = (study / "table.md").read_text()
    for pattern in ("sine", "cosine"):
        for label in ("GMM (all demos)", "TLFSD", "proposed", "*mean of the successful demos"):
            assert f"| {pattern} | {label}" in table
    assert "Mean ± std over 2 seeds (1000..1001)" in table


@pytest.mark.parametrize("pattern", ["sine", "cosine"])
def test_the_learners_keep_the_documented_order(study, pattern):
    results = json.loads((study / "results.json").read_text())
    proposed = _rmse(results, pattern, "proposed")
    tlfsd = _rmse(results, pattern, "tlfsd")["rmse"]["mean"]
    gmm = _rmse(results, pattern, "gmm")["rmse"]["mean"]
    floor = _rmse(results, pattern, "success_mean")["rmse"]["mean"]
    assert proposed["rmse"]["n_failed_runs"] == 0
    assert proposed["inside_band_fraction"] == 1.0
    assert proposed["rmse"]["mean"] <= tlfsd
    assert proposed["rmse"]["mean"] < gmm / 3
    assert proposed["rmse"]["mean"] < 1.3 * floor
