"""The provenance record every experiment and suite writes beside its results."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import vo_gym
from vo_gym.evaluation import provenance as prov

ROOT = Path(__file__).resolve().parents[1]


def test_a_step_records_command_date_commit_and_version(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "argv", ["/opt/venv/bin/vo-gym", "experiment", "seed", "--out", "a b"])
    path = prov.write_provenance(tmp_path, episodes=20)
    assert path == tmp_path / "provenance.json"
    (step,) = json.loads(path.read_text())["steps"]
    assert step["command"] == "vo-gym experiment seed --out 'a b'"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", step["date"])
    assert step["vo_gym_version"] == vo_gym.__version__
    assert step["episodes"] == 20
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    if head:  # a checkout: the commit is HEAD's, marked when the tree has changes
        assert step["commit"].split("+")[0] == head


def test_later_steps_are_appended_oldest_first(tmp_path: Path) -> None:
    prov.write_provenance(tmp_path, command="vo-gym benchmark run smoke --out d")
    prov.write_provenance(tmp_path, command="vo-gym benchmark report d")
    steps = prov.read_provenance(tmp_path)
    assert [s["command"] for s in steps] == [
        "vo-gym benchmark run smoke --out d",
        "vo-gym benchmark report d",
    ]
    assert prov.read_provenance(tmp_path / "provenance.json") == steps
    assert prov.read_provenance(tmp_path / "nothing") == []


def test_a_foreign_file_is_refused_on_reading(tmp_path: Path) -> None:
    (tmp_path / "provenance.json").write_text('{"command": "x"}')
    with pytest.raises(ValueError, match="no 'steps' list"):
        prov.read_provenance(tmp_path)


def test_benchmark_run_and_report_write_provenance(tmp_path: Path) -> None:
    from vo_gym.cli import main

    out = tmp_path / "smoke"
    args = ["benchmark", "run", "smoke", "--out", str(out), "--episodes", "1", "--cells", "scurve"]
    assert main(args) == 0
    assert main(["benchmark", "report", str(out)]) == 0
    run, report = prov.read_provenance(out)
    assert run["suite"] == "smoke" and run["cells"] == ["scurve"]
    assert run["episodes_run"] == 2 and run["episodes_resumed"] == 0
    assert run["command"] == shlex.join(["vo-gym", *args])  # main's argv, not pytest's
    assert report["command"] == f"vo-gym benchmark report {out}"
