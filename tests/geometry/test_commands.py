"""``ringrail rails``: contact sheet and JSON, argument errors, light imports."""

import json

import pytest

from ringrail.cli import main
from ringrail.geometry import Rail, RailSpec, as_rail_spec


@pytest.mark.slow
def test_rails_command_writes_sheet_and_json(tmp_path, capsys):
    out = tmp_path / "new" / "sheet"
    assert (
        main(
            [
                "rails",
                "--family",
                "spatial",
                "--difficulty",
                "hard",
                "--n",
                "2",
                "--first-seed",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    png = (out / "rails.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    doc = json.loads((out / "rails.json").read_text())
    assert [r["name"] for r in doc["rails"]] == ["spatial:hard:3", "spatial:hard:4"]
    for rec in doc["rails"]:
        spec = RailSpec.from_dict(rec["spec"])
        assert spec == as_rail_spec(rec["name"])  # the JSON rebuilds the named rail
        props, summary = rec["properties"], Rail(spec).summary
        assert props["length_m"] == pytest.approx(summary["length"])
        assert props["min_bend_radius_m"] == pytest.approx(summary["min_bend_radius"])
        assert props["reachability_margin"] >= 1.0
        assert props["max_tilt_deg"] > 15.0
    assert "spatial:hard:3" in capsys.readouterr().out
    assert not list(out.glob("*.tmp*"))  # atomic writes leave nothing behind


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--family", "planar", "--difficulty", "brutal"], "--difficulty"),
        (["--family", "planar", "--difficulty", "1.5"], "--difficulty"),
        (["--family", "planar", "--n", "0"], "--n"),
    ],
)
def test_rails_command_argument_errors(tmp_path, capsys, argv, word):
    assert main(["rails", *argv, "--out", str(tmp_path / "o")]) == 2
    assert word in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_rails_command_refuses_a_file_as_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["rails", "--family", "planar", "--n", "1", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err
