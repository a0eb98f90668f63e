"""The vo-gym command line (through main() and one subprocess) and the experiments' helpers."""

from __future__ import annotations

import argparse
import csv
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import vo_gym
from vo_gym import cli
from vo_gym.evaluation import EpisodeTrace
from vo_gym.experiments import common, highway
from vo_gym.experiments import seed as experiments


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_names_envs_and_planners(capsys) -> None:
    code, out, _ = run(capsys, "list")
    assert code == 0
    for name in ("vo_gym/SCurve-v1", "vo_gym/HighwayRamp-v1", "vo", "vo-mpc"):
        assert f"  {name}\n" in out


def test_list_through_the_interpreter() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "vo_gym.cli", "list"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "vo_gym/Crossing-v1" in done.stdout and "planners:" in done.stdout


def test_help_exits_zero(capsys) -> None:
    code, out, _ = run(capsys, "eval", "--help")
    assert code == 0 and "--planner" in out and "--resume" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "--planner", "nope", "--env", "vo_gym/SCurve-v1"], "known planners: "),
        (["eval", "--planner", "vo", "--env", "vo_gym/Nope-v0"], "known envs: vo_gym/"),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-o", "bogus=1"], "bogus"),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "0"], "positive"),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-o", "novalue"], "key=value"),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "--resume"], "--out"),
        (["render", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "--out", "x.txt"], ".gif"),
        (["experiment", "nope"], "invalid choice"),
        (["experiment", "seed", "-n", "0"], "--episodes"),
        ([], "COMMAND"),
    ],
)
def test_usage_errors_exit_2_with_a_clear_message(capsys, argv, message) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert message in err


def test_key_value_parses_literals_else_strings() -> None:
    assert cli._key_value("horizon=12") == ("horizon", 12)
    assert cli._key_value("tau=2.5") == ("tau", 2.5)
    assert cli._key_value("heuristic=mv+tg") == ("heuristic", "mv+tg")
    assert cli._key_value("flag=False") == ("flag", False)
    assert cli._key_value("lanes=(1.0, 1.4)") == ("lanes", (1.0, 1.4))


def test_eval_writes_results_and_resumes(capsys, tmp_path) -> None:
    out = tmp_path / "eval"
    argv = ["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "2", "-q"]
    code, stdout, _ = run(capsys, *argv, "-o", "heuristic=tg", "--out", str(out))
    assert code == 0
    assert "vo(heuristic='tg') on vo_gym/SCurve-v1, seeds 0..1" in stdout
    assert "success" in stdout and "time to goal" in stdout
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["seed"]) for r in rows] == [0, 1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["episodes"] == 2
    assert summary["config"]["policy"] == "vo(heuristic='tg')"
    # Resuming with one more episode runs only seed 2.
    code, _, _ = run(capsys, *argv[:-3], "-n", "3", "-q", "-o", "heuristic=tg", "--out",
                     str(out), "--resume")  # fmt: skip
    assert code == 0
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["seed"] for line in lines) == [0, 1, 2]


def test_render_figure_and_gif(capsys, tmp_path) -> None:
    base = ["render", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "--canonical"]
    code, out, _ = run(capsys, *base, "--out", str(tmp_path / "ep.png"))
    assert code == 0 and "wrote" in out
    assert (tmp_path / "ep.png").stat().st_size > 10_000
    code, _, _ = run(capsys, *base, "--out", str(tmp_path / "ep.gif"), "--max-frames", "8")
    assert code == 0
    with Image.open(tmp_path / "ep.gif") as gif:
        assert gif.n_frames > 1


def test_compare_table_csv_and_plot(capsys, tmp_path) -> None:
    code, out, _ = run(
        capsys, "compare", "--planners", "vo", "--envs", "vo_gym/SCurve-v1", "vo_gym/Crossing-v1",
        "-n", "1", "-q", "--out", str(tmp_path),
    )  # fmt: skip
    assert code == 0
    assert out.splitlines()[0].startswith("planner")
    with (tmp_path / "compare.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["planner"], r["env"]) for r in rows] == [
        ("vo", "vo_gym/SCurve-v1"),
        ("vo", "vo_gym/Crossing-v1"),
    ]
    assert (tmp_path / "compare.png").stat().st_size > 10_000


def test_bench_is_the_old_name_of_compare(capsys, tmp_path) -> None:
    code, _, err = run(
        capsys, "bench", "--planners", "straight", "--envs", "vo_gym/SCurve-v1",
        "-n", "1", "-q", "--out", str(tmp_path),
    )  # fmt: skip
    assert code == 0
    assert "vo-gym bench is now vo-gym compare" in err
    assert (tmp_path / "compare.csv").is_file()


class _FakeSeedExperiment:
    def __init__(self, holds: bool) -> None:
        self.claims_hold = holds

    def report(self) -> str:
        return "claims " + ("hold" if self.claims_hold else "fail")


@pytest.mark.parametrize(("holds", "code"), [(True, 0), (False, 1)])
def test_experiment_exit_code_follows_the_claims(capsys, monkeypatch, holds, code) -> None:
    seen = {}

    def fake(out_dir, **kwargs):
        seen.update(kwargs, out_dir=out_dir)
        return _FakeSeedExperiment(holds)

    monkeypatch.setattr(experiments, "run_seed_experiment", fake)
    got, out, _ = run(capsys, "experiment", "seed", "-n", "4", "--jobs", "1", "--out", "x")
    assert got == code and out.strip() == _FakeSeedExperiment(holds).report()
    assert seen["episodes"] == 4 and seen["n_jobs"] == 1 and seen["out_dir"] == "x"


# --------------------------------------------------------------------------- experiments


def test_format_table_aligns_columns() -> None:
    text = common.format_table([{"a": "1", "bb": "x"}, {"a": "333", "bb": "yy"}])
    assert text.splitlines() == ["a    bb", "---  --", "1    x ", "333  yy"]


def _crossing_trace() -> EpisodeTrace:
    """Robot up the y axis at 1 m/s; vehicle 0 along y=0 arrives after the robot passed
    (robot in front), vehicle 1 along y=1 passed just before (robot behind)."""
    t = np.arange(0.0, 6.0001, 0.05)
    n = t.size
    robot = np.column_stack([np.zeros(n), t - 3.0])
    obstacles = np.stack(
        [np.column_stack([t - 4.0, np.zeros(n)]), np.column_stack([t - 3.5, np.ones(n)])], axis=1
    )
    velocity = np.broadcast_to([1.0, 0.0], obstacles.shape).copy()
    empty = np.zeros((n - 1, 0, 2))
    return EpisodeTrace(
        seed=0, env_id="test", reset_options={}, dt=0.05, robot_radius=0.3, max_speed=1.5,
        max_accel=1.5, time=t, robot_position=robot, robot_velocity=np.tile([0.0, 1.0], (n, 1)),
        robot_heading=np.zeros(n), steer=np.zeros((n, 2)), obstacle_ids=np.array([0, 1]),
        obstacle_radii=np.array([0.3, 0.3]), obstacle_positions=obstacles,
        obstacle_velocities=velocity, goal=robot[-1], start=robot[0], walls=np.zeros((0, 2, 2)),
        static_circles=np.zeros((0, 3)), actions=np.zeros((n - 1, 2)), rewards=np.zeros(n - 1),
        clearance=np.ones(n - 1), chosen_velocity=np.zeros((n - 1, 2)), planned_positions=empty,
        forecast_ids=np.zeros((n - 1, 0), int), forecast_positions=np.zeros((n - 1, 0, 0, 2)),
        forecast_cov=np.zeros((n - 1, 0, 0, 2, 2)), forecast_radii=np.zeros((n - 1, 0, 0)),
        outcome="success", collision_with="",
    )  # fmt: skip


def test_passing_strategy_front_then_rear() -> None:
    trace = _crossing_trace()
    assert common.passing_strategy(trace) == "S_fr"
    # Only vehicles approached within max_clearance count: vehicle 0's gap is ~0.107 m,
    # vehicle 1's is negative (its closest approach overlaps).
    assert common.passing_strategy(trace, max_clearance=0.0) == "S_r"


def test_paper_reference_numbers() -> None:
    # the 1998 paper's numbers in the committed highway result (the docs' highway page is
    # generated from it) are the experiment's reference
    report = Path(__file__).resolve().parents[1] / "docs" / "results" / "highway" / "report.json"
    rows = {r["method"]: r for r in json.loads(report.read_text())["rows"]}
    paper = {m: (t, s) for m, t, s in highway.PAPER_HIGHWAY}
    assert list(paper) == ["global search", "TG", "MV", "MV+TG"]
    for label, paper_row, *_ in highway.HIGHWAY_METHODS:
        row = rows[label]
        if paper_row:
            assert (float(row["paper [s]"]), row["paper manoeuvre"]) == paper[paper_row], label
        else:
            assert (row["paper [s]"], row["paper manoeuvre"]) == ("", ""), label


def test_experiment_seed_tiny_run(capsys, tmp_path) -> None:
    code, out, _ = run(
        capsys, "experiment", "seed", "-n", "2", "--jobs", "1", "-q", "--no-animation",
        "--out", str(tmp_path),
    )  # fmt: skip
    report = json.loads((tmp_path / "report.json").read_text())
    assert code == (0 if report["claims_hold"] else 1)
    assert [row["method"] for row in report["rows"]] == ["VO", "VO-MPC"]
    assert report["paired_time_difference"]["n"] <= 2
    assert "claim 1:" in out and "claim 2:" in out and "paired travel time" in out
    assert (tmp_path / "canonical.png").exists() and (tmp_path / "table.csv").exists()
    for planner in ("vo", "vo-mpc"):
        assert len((tmp_path / planner / "episodes.jsonl").read_text().splitlines()) == 2


def test_experiment_highway_canonical_only(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "experiment", "highway", "-n", "0", "-q", "--out", str(tmp_path))
    assert code == 0
    report = json.loads((tmp_path / "report.json").read_text())
    methods = [r["method"] for r in report["rows"]]
    assert methods == [label for label, *_ in highway.HIGHWAY_METHODS]
    assert methods[0] == "global search (vo-tree)" and methods[-1] == "VO-MPC"
    assert all(len(r["manoeuvre"]) == 4 and r["manoeuvre"].startswith("S_") for r in report["rows"])
    assert [c["name"] for c in report["claims"]] == [
        "time ordering", "global S_ff", "MV S_ff", "TG S_rr"
    ]  # fmt: skip
    mv_tg = [line for line in out.splitlines() if line.startswith("VO MV+TG ")][:1]  # paper scene
    assert len(mv_tg) == 1 and mv_tg[0].split()[4:6] == ["5.31", "S_fr"]
    assert "time ordering: HOLDS" in out or "time ordering: FAILS" in out
    assert "planning time per decision" in out
    assert [r["method"] for r in report["ramp_rows"]] == methods
    assert (tmp_path / "highway.png").exists()


# --------------------------------------------------------------------------- niceties


def test_every_subcommand_has_a_description() -> None:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(sub.choices) >= {"list", "eval", "compare", "render", "experiment", "train"}
    for name, command in sub.choices.items():
        assert command.description, name


def test_version(capsys) -> None:
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out == f"vo-gym {vo_gym.__version__}\n"


@pytest.mark.parametrize(
    ("argv", "verbose"),
    [
        (["list"], False),
        (["-v", "list"], True),
        (["list", "-v"], True),
        (["list", "--verbose"], True),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-v"], True),
        (["--verbose", "experiment", "seed"], True),
    ],
)
def test_verbose_before_or_after_the_subcommand(argv, verbose) -> None:
    assert cli.build_parser().parse_args(argv).verbose is verbose


def test_list_offers_rl_algorithms_only_with_a_shipped_model(capsys) -> None:
    from planners.rl import ALGOS, MODELS_DIR

    _, out, _ = run(capsys, "list")
    for algo in ALGOS:
        shipped = sorted(MODELS_DIR.glob(f"{algo}_*.zip"))
        assert (f"  {algo}\n" in out) == bool(shipped), algo
    assert "  td3\n" not in out  # no TD3 model is shipped
    assert (
        "  ppo\n    shipped models: Crossing-v0, Crossing-v1, Crowd-v0, SCurve-v0, SCurve-v1\n"
        in out
    )
    assert "  ppo-attention\n    shipped models: Crossing-v1, Crowd-v0, SCurve-v1\n" in out
    assert "  sac-attention\n" not in out and "  td3-attention\n" not in out


def test_no_progress_bars_when_stderr_is_not_a_terminal(capsys, tmp_path) -> None:
    argv = ["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "1"]
    code, out, err = run(capsys, *argv, "--out", str(tmp_path))  # progress on, no -q
    assert code == 0 and "success" in out
    assert err == ""  # capsys' stderr is not a terminal


def test_results_are_written_with_normal_file_modes(capsys, tmp_path) -> None:
    old = os.umask(0o022)
    try:
        argv = ["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "1", "-q"]
        code, _, _ = run(capsys, *argv, "--out", str(tmp_path))
    finally:
        os.umask(old)
    assert code == 0
    for name in ("episodes.csv", "summary.json", "run.json", "episodes.jsonl"):
        mode = stat.S_IMODE((tmp_path / name).stat().st_mode)
        assert mode == 0o644, (name, oct(mode))  # 0666 less the umask, not mkstemp's 0600


def test_commands_run_torch_on_one_thread_unless_told_otherwise(monkeypatch, capsys) -> None:
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    assert cli.main(["list"]) == 0
    assert os.environ["OMP_NUM_THREADS"] == os.environ["MKL_NUM_THREADS"] == "1"
    monkeypatch.setenv("OMP_NUM_THREADS", "2")  # the user's own choice is kept
    assert cli.main(["list"]) == 0
    assert os.environ["OMP_NUM_THREADS"] == "2"
