"""Issue #13 D11: every bad command line ends in one line on stderr and exit 2.

Never a traceback, never exit 1 (reserved for "an experiment's claims failed"), and
nothing half-written where the output was to go.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from vo_gym import cli

PROC_OUT = "/proc/vo-gym-out"
EVAL = ["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "1", "-q"]
RENDER = ["render", "--planner", "vo", "--env", "vo_gym/SCurve-v1"]
HIGHWAY = ["eval", "--planner", "vo", "--env", "vo_gym/HighwayRamp-v1", "-n", "1", "-q"]

# Output locations no process can write, even as root: under a file, a file, /proc.
BAD_DIRS = ["{file}/sub", "{file}", PROC_OUT]
DIR_COMMANDS = {
    "eval": [*EVAL, "--out"],
    "compare": [
        "compare",
        "--planners",
        "vo",
        "--envs",
        "vo_gym/SCurve-v1",
        "-n",
        "1",
        "-q",
        "--out",
    ],
    "experiment-seed": ["experiment", "seed", "-n", "1", "-q", "--out"],
    "experiment-highway": ["experiment", "highway", "-n", "1", "-q", "--out"],
    "experiment-crowdnav": ["experiment", "crowdnav", "-n", "1", "--planners", "straight", "--out"],
    "train": ["train", "ppo", "vo_gym/SCurve-v1", "--timesteps", "64", "--out"],
    "benchmark-run": ["benchmark", "run", "smoke", "-n", "1", "--out"],
}
CASES = {
    **{
        f"{name}-out={bad.replace('{file}', 'FILE')}": [*argv, bad]
        for name, argv in DIR_COMMANDS.items()
        for bad in BAD_DIRS
    },
    "render-out-under-a-file": [*RENDER, "--out", "{file}/x.gif"],
    "render-out-a-directory": [*RENDER, "--out", "{folder}"],
    "render-out-in-proc": [*RENDER, "--out", f"{PROC_OUT}/x.gif"],
    "render-bad-env-option": [*RENDER, "-e", "robot_radius=9", "--out", "{out}.gif"],
    "robot_radius=9": [*EVAL, "-e", "robot_radius=9", "--out", "{out}"],
    "highway-robot_radius=9": [*HIGHWAY, "-e", "robot_radius=9", "--out", "{out}"],
    "replay-missing-file": [
        *["eval", "--planner", "vo", "--env", "vo_gym/Replay-v1", "-n", "1", "-q"],
        *["-e", "replay='/nonexistent.npz'", "--out", "{out}"],
    ],
    "highway-exit-inf": [*HIGHWAY, "-e", "exit=(1e999,0)", "--out", "{out}"],
    "highway-exit-nan": [*HIGHWAY, "-e", "exit=(float('nan'),0)", "--out", "{out}"],
    "highway-start-string": [*HIGHWAY, "-e", "start='ab'", "--out", "{out}"],
    "dt-string": [*EVAL, "-e", "dt='0.1'", "--out", "{out}"],
    "goal_tolerance-string": [*EVAL, "-e", "goal_tolerance='0.3'", "--out", "{out}"],
    "unknown-env-option": [*EVAL, "-e", "no_such_field=1", "--out", "{out}"],
    "planner-option-string": [
        *["eval", "--planner", "vo-mpc", "--env", "vo_gym/SCurve-v1", "-n", "1", "-q"],
        *["-o", "horizon='a'", "--out", "{out}"],
    ],
    "ppo-no-shipped-model": [
        *["eval", "--planner", "ppo", "--env", "vo_gym/Crowd-v1", "-n", "1", "-q"],
        *["--out", "{out}"],
    ],
    "ppo-missing-path": [
        *["eval", "--planner", "ppo", "--env", "vo_gym/SCurve-v1", "-n", "1", "-q"],
        *["-o", "path='/nonexistent/model.zip'", "--out", "{out}"],
    ],
    "crowdnav-sac": ["experiment", "crowdnav", "-n", "1", "--planners", "sac", "--out", "{out}"],
    "crowdnav-unknown-planner": [
        *["experiment", "crowdnav", "-n", "1", "--planners", "straight,nope"],
        *["--out", "{out}"],
    ],
    "crowdnav-unknown-scene": [
        *["experiment", "crowdnav", "-n", "1", "--planners", "straight"],
        *["--scenes", "square", "--out", "{out}"],
    ],
}


@pytest.fixture
def places(tmp_path: Path) -> dict[str, Path]:
    """A file to write under, a directory named like a figure, and a fresh output path."""
    blocker = tmp_path / "blocker"
    blocker.write_bytes(b"keep")
    folder = tmp_path / "taken.gif"
    folder.mkdir()
    return {"file": blocker, "folder": folder, "out": tmp_path / "out"}


@pytest.mark.parametrize("argv", list(CASES.values()), ids=list(CASES))
def test_bad_command_lines_exit_2_with_one_line_and_write_nothing(
    capsys, places: dict[str, Path], argv: list[str]
) -> None:
    code = cli.main([arg.format(**places) for arg in argv])
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert err.strip() and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("vo-gym "), err
    # Nothing half-written: the fixture's places are as they were, nothing beside them.
    root = places["out"].parent
    assert sorted(p.name for p in root.iterdir()) == ["blocker", "taken.gif"]
    assert places["file"].read_bytes() == b"keep"
    assert not any(places["folder"].iterdir())
    assert not Path(PROC_OUT).exists()


def test_sac_without_a_model_gives_the_cli_hint(capsys) -> None:
    code = cli.main(["eval", "--planner", "sac", "--env", "vo_gym/Crowd-v1", "-n", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "-o path=DIR/model.zip" in err and "vo-gym train sac vo_gym/Crowd-v1" in err
    assert "path='" not in err and "vo_gym.rl.train(" not in err  # not Python syntax


def test_a_model_on_an_env_of_other_slots_says_what_it_was_trained_with(capsys) -> None:
    pytest.importorskip("stable_baselines3")
    # the shipped crowd model (trained on Crowd-v0, used for Crowd-v1) is CrowdNav's
    # setting (5 slots); plain Crowd-v1 has 20
    code = cli.main(["eval", "--planner", "ppo", "--env", "vo_gym/Crowd-v1", "-n", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "incompatible observation space" in err
    assert "trained on vo_gym/Crowd-v0 with" in err and "'max_obstacles': 5" in err


def test_env_option_errors_name_what_was_built(capsys) -> None:
    code = cli.main([*EVAL, "-e", "dt='0.1'"])
    err = capsys.readouterr().err
    assert code == 2 and "bad --env-option for vo_gym/SCurve-v1" in err and "dt" in err


def test_render_checks_its_output_before_running_the_episode(capsys, monkeypatch) -> None:
    from vo_gym.evaluation import rollout

    def must_not_run(*args, **kwargs):
        raise AssertionError("the episode ran before --out was checked")

    monkeypatch.setattr(rollout, "run_episode", must_not_run)
    code = cli.main([*RENDER, "--out", f"{PROC_OUT}/x.gif"])
    assert code == 2 and "--out" in capsys.readouterr().err


def test_train_module_exits_2_on_an_unwritable_out(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_bytes(b"")
    done = subprocess.run(
        [sys.executable, "-m", "vo_gym.rl.cli", "ppo", "vo_gym/SCurve-v1", "--out", str(blocker)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and "--out" in done.stderr


def test_crowdnav_writes_its_table_into_out(capsys, tmp_path: Path) -> None:
    out = tmp_path / "crowdnav"
    code = cli.main(
        ["experiment", "crowdnav", "-n", "1", "--planners", "straight", "--out", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    with open(out / "crowdnav.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["scene"] for r in rows} == {"circle_crossing", "square_crossing"}
    assert all(r["planner"] == "straight" and r["cases"] == "1" for r in rows)
    assert "straight" in (out / "crowdnav.txt").read_text()
    only = tmp_path / "square"
    argv = ["experiment", "crowdnav", "-n", "1", "--planners", "straight", "--out", str(only)]
    assert cli.main([*argv, "--scenes", "square_crossing"]) == 0
    with open(only / "crowdnav.csv", newline="") as fh:
        assert [r["scene"] for r in csv.DictReader(fh)] == ["square_crossing"]
