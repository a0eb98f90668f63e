"""The forecast-accuracy benchmark: scoring, result files, figure and command line."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pyrvo")

from vo_gym.experiments import forecast

ORCA_UNSEEN = forecast.Variant("circle_crossing", "orca", False, 5)


@pytest.fixture(scope="module")
def rows():
    return forecast.run_forecast_benchmark(
        cases=1, crowd=[ORCA_UNSEEN], names=["cv", "orca/current", "orca/true-goals"]
    )


def test_true_goals_replay_unseen_orca_people_exactly(rows):
    """The scoring lines up forecasts and truth: ORCA people who ignore the robot, rolled
    out toward their true goals from their measured state, are where they will be."""
    by_name = {r.forecaster: r for r in rows}
    oracle, cv = by_name["orca/true-goals"], by_name["cv"]
    assert oracle.samples == cv.samples > 0
    for field in ("ade_1", "fde_1", "ade_2", "fde_2", "ade_3", "fde_3"):
        assert getattr(oracle, field) < 1e-3
        assert getattr(cv, field) > 0.01
    assert cv.fde_1 < cv.fde_2 < cv.fde_3


def test_unknown_forecasters_are_named(rows):
    with pytest.raises(ValueError, match="unknown forecasters \\['kalman'\\]"):
        forecast.run_forecast_benchmark(cases=1, crowd=[ORCA_UNSEEN], names=["kalman"])


def test_result_files_carry_command_date_and_commit(rows, tmp_path):
    paths = forecast.write_results(tmp_path, rows, ["vo-gym", "experiment", "forecast"])
    assert sorted(p.name for p in paths) == [
        "forecast.csv", "forecast.json", "forecast.png", "forecast.txt"
    ]  # fmt: skip
    doc = json.loads((tmp_path / "forecast.json").read_text())
    assert doc["command"] == "vo-gym experiment forecast"
    assert doc["date"] and "git_commit" in doc
    assert [r["forecaster"] for r in doc["rows"]] == ["cv", "orca/current", "orca/true-goals"]
    text = (tmp_path / "forecast.txt").read_text()
    assert text.startswith("# vo-gym experiment forecast\n")
    assert "circle, orca, invisible, 5 (1 cases" in text
    assert (tmp_path / "forecast.csv").read_text().count("\n") == 2 + 1 + 3


@pytest.mark.slow
def test_the_command_line_runs_the_quick_mode(tmp_path):
    from vo_gym.cli import main

    out = tmp_path / "forecast"
    assert main(["experiment", "forecast", "--quick", "--jobs", "1", "--quiet",
                 "--out", str(out)]) == 0  # fmt: skip
    doc = json.loads((out / "forecast.json").read_text())
    assert doc["command"].startswith("vo-gym experiment forecast --quick")
    variants = {(r["scene"], r["people"], r["visible"], r["n_people"]) for r in doc["rows"]}
    assert len(variants) == 4
    assert {r["cases"] for r in doc["rows"]} == {forecast.QUICK_CASES}
    names = set(forecast.FORECASTERS) | set(forecast.ORACLES)
    assert {r["forecaster"] for r in doc["rows"]} == names
