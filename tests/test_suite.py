"""Benchmark suites: loading and checking TOML suites, the statistics, the report, the CLI,
and identical records on every backend (local n_jobs=1, n_jobs=2, Ray)."""

from __future__ import annotations

import hashlib
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import scipy.stats

import planners
import vo_gym  # noqa: F401  (registers the ids)
from planners.rl import MODELS_DIR, SHIPPED, model_file
from vo_gym.artifacts import read_metadata
from vo_gym.cli import main
from vo_gym.evaluation import EpisodeRecord, load_results, run_episode
from vo_gym.evaluation.backends import LocalBackend, RayBackend, make_backend
from vo_gym.evaluation.compare import compare_cell, mcnemar_exact, parse_fallback_kinds
from vo_gym.evaluation.metrics import time_optimal_bound
from vo_gym.evaluation.report import load_suite_run, suite_statistics, write_report
from vo_gym.evaluation.suite import (
    STATISTICS,
    SuiteError,
    available_suites,
    load_suite,
    parse_suite,
    suite_path,
)
from vo_gym.evaluation.suite_runs import run_dir, run_suite

# --------------------------------------------------------------------------- suites

MINIMAL = """
[suite]
name = "mini"
reference = "vo"
[suite.seeds]
start = 7
count = 2
[[planners]]
label = "vo"
[[planners]]
label = "fast"
planner = "vo-mpc"
options = { horizon = 5, tracker = { inflation_k = 2.0 } }
[[cells]]
name = "dense"
env = "vo_gym/SCurve-v1"
overrides = { n_obstacles_range = [4, 6] }
seeds = { count = 1 }
"""


def test_shipped_suites_load_and_hash_their_file() -> None:
    assert available_suites() == [
        "ablation",
        "crowd-vo-mpc",
        "crowd-vo-mpc-r2",
        "crowd-vo-mpc-r3",
        "gbm-crowd-frontier",
        "horizon",
        "rl-baselines",
        "robot-model",
        "robustness",
        "smoke",
        "vo-mpc-r10",
        "vo-mpc-r11",
        "vo-mpc-r12",
        "vo-mpc-r13",
        "vo-mpc-r14",
        "vo-mpc-r15",
        "vo-mpc-r16",
        "vo-mpc-r4",
        "vo-mpc-r5",
        "vo-mpc-r6",
        "vo-mpc-r7",
        "vo-mpc-r9",
    ]
    for name in available_suites():
        suite = load_suite(name)
        assert suite.sha256 == hashlib.sha256(suite_path(name).read_bytes()).hexdigest()
        assert suite.reference in [p.label for p in suite.planners]
        assert set(suite.statistics) <= set(STATISTICS)
        if name != "smoke":  # the shipped suites pair at least 200 seeds in every cell
            assert min(c.seeds.count for c in suite.cells) >= 200, name
    smoke = load_suite("smoke")
    assert (len(smoke.cells), len(smoke.planners), smoke.cells[0].seeds.count) == (2, 2, 3)
    robustness = load_suite("robustness")
    assert [p.label for p in robustness.planners] == ["vo", "vo-mpc", "vo-tau2"]
    counts = {c.name: (c.seeds.start, c.seeds.count) for c in robustness.cells}
    assert all(v == (5000, 200) for v in counts.values())
    assert "crossing" in counts
    hard = robustness.cell("scurve-hard").overrides
    assert hard == {
        "obstacle_speed_range": (0.5, 1.0),
        "amplitude_range": (0.5, 1.5),
        "period_range": (4.0, 8.0),
    }
    horizon = load_suite("horizon")
    assert len(horizon.planners) == 18 and [c.env for c in horizon.cells] == [
        "vo_gym/SCurve-v1",
        "vo_gym/Irregular-v1",
    ]


def test_parse_suite_turns_arrays_into_tuples_and_cell_seeds_override() -> None:
    suite = parse_suite(MINIMAL, "mini.toml")
    cell = suite.cell("dense")
    assert cell.overrides == {"n_obstacles_range": (4, 6)}
    assert (cell.seeds.start, cell.seeds.count) == (7, 1)
    fast = suite.planner("fast")
    assert fast.factory().describe() == "vo-mpc(horizon=5, tracker={'inflation_k': 2.0})"
    assert suite.sha256 == hashlib.sha256(MINIMAL.encode()).hexdigest()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace('label = "fast"', 'label = "vo"'), "labels must be unique"),
        (lambda t: t.replace('reference = "vo"', 'reference = "x"'), "reference"),
        (lambda t: t.replace("[[cells]]", "[[cells]]\ncolour = 1"), "unknown key"),
        (lambda t: t.replace("count = 2", "count = 0"), "count must be an integer"),
        (lambda t: t.replace('name = "dense"', 'name = "a/b"'), "name must be"),
        (lambda t: t + "[[[", "not valid TOML"),
    ],
)
def test_parse_suite_rejects_malformed_files(edit: Any, message: str) -> None:
    with pytest.raises(SuiteError, match=message):
        parse_suite(edit(MINIMAL), "mini.toml")


def test_select_keeps_the_reference_and_overrides_the_seed_count() -> None:
    suite = load_suite("horizon").select(cells=["irregular"], planners=["N3-dt0.1"], episodes=2)
    assert [c.name for c in suite.cells] == ["irregular"]
    assert [p.label for p in suite.planners] == ["N3-dt0.1", "N10-dt0.1"]
    assert suite.cells[0].seeds.seeds() == [0, 1]
    assert suite.sha256 == load_suite("horizon").sha256
    with pytest.raises(SuiteError, match="no cell"):
        load_suite("smoke").select(cells=["nowhere"])


def test_planner_options_are_checked_when_the_run_starts(tmp_path: Path) -> None:
    suite = parse_suite(MINIMAL.replace("horizon = 5", "no_such_option = 5"), "mini.toml")
    with pytest.raises(SuiteError, match=r"planner 'fast'.*no_such_option"):
        run_suite(suite, tmp_path / "out")
    assert not (tmp_path / "out" / "suite.json").exists()


GROUPED = """
[suite]
name = "grouped"
reference = "vo"
[suite.seeds]
start = 11
count = 2
[[planners]]
label = "vo"
[[planners]]
label = "mpc-a"
planner = "vo-mpc"
options = { horizon = 5 }
cells = ["s"]
group = "mpc"
[[planners]]
label = "mpc-b"
planner = "vo-mpc"
options = { horizon = 6 }
cells = ["s"]
group = "mpc"
[[cells]]
name = "s"
env = "vo_gym/SCurve-v1"
[[cells]]
name = "c"
env = "vo_gym/Crossing-v1"
"""


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace('cells = ["s"]\ngroup', 'cells = ["x"]\ngroup', 1), "no cell"),
        (lambda t: t.replace('cells = ["s"]', "cells = []", 1), "non-empty list"),
        (lambda t: t.replace('cells = ["s"]', 'cells = "s"', 1), "non-empty list"),
        (lambda t: t.replace('group = "mpc"', 'group = "a b"', 1), "group must be"),
        (lambda t: t.replace('label = "vo"', 'label = "vo"\ncells = ["c"]'), "every cell"),
    ],
)
def test_parse_suite_checks_planner_cells_and_groups(edit: Any, message: str) -> None:
    with pytest.raises(SuiteError, match=message):
        parse_suite(edit(GROUPED), "grouped.toml")


def test_planners_run_on_their_cells_and_groups_report_their_spread(tmp_path: Path) -> None:
    suite = parse_suite(GROUPED, "grouped.toml")
    assert [p.runs_on("c") for p in suite.planners] == [True, False, False]
    assert [p.label for p in suite.select(cells=["c"]).planners] == ["vo"]
    assert [p.label for p in suite.select(cells=["s"]).planners] == ["vo", "mpc-a", "mpc-b"]
    # a suite without cells/group keys keeps its manifest's planner entries as before
    assert parse_suite(MINIMAL).manifest()["planners"][0] == {
        "label": "vo",
        "planner": "vo",
        "options": {},
    }
    out = tmp_path / "grouped"
    stats = run_suite(suite, out)
    assert stats.episodes_run == 2 * 3 + 2  # s: three planners, c: the reference only
    assert (out / "s" / "mpc-b" / "summary.json").exists()
    assert not (out / "c" / "mpc-a").exists()
    cells = suite_statistics(load_suite_run(out))
    assert set(cells["c"].planners) == {"vo"}
    members = [cells["s"].planners[k] for k in ("mpc-a", "mpc-b")]
    rates = np.array([m.success.rate for m in members])
    times = np.array([m.time_to_goal.mean for m in members])
    text = write_report(out, figure=False).read_text()
    assert "Not run yet" not in text  # mpc-a and mpc-b are not missing from cell c
    assert "| mpc | mpc-a, mpc-b |" in text
    group = json.loads((out / "report.json").read_text())["groups"]["s"]["mpc"]
    assert group["members"] == ["mpc-a", "mpc-b"]
    assert group["success"]["mean"] == pytest.approx(rates.mean())
    assert group["success"]["n"] == 2
    finite = times[np.isfinite(times)]
    if finite.size == 2:
        assert group["time_to_goal"]["std"] == pytest.approx(np.std(finite, ddof=1))
    assert json.loads((out / "report.json").read_text())["groups"]["c"] == {}


def test_model_file_takes_shipped_paths_from_the_package_and_others_as_given(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shipped = "runs/ppo_mlp_SCurve-v1/seed_0/best_model.zip"
    own = tmp_path / shipped  # a working directory with a file of the same relative path
    own.parent.mkdir(parents=True)
    own.write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    assert model_file(SHIPPED + shipped) == MODELS_DIR / shipped
    assert model_file(shipped) == Path(shipped)  # relative to the working directory
    assert model_file(SHIPPED + "runs/x/best_model") == MODELS_DIR / "runs/x/best_model.zip"
    assert model_file(tmp_path / "m") == tmp_path / "m.zip"


def test_rl_baselines_suite_names_every_shipped_training_seed() -> None:
    suite = load_suite("rl-baselines")
    assert [p.label for p in suite.planners[:2]] == ["vo-mpc", "vo"]
    agents = suite.planners[2:]
    assert len(agents) == len(suite.cells) * 2 * 3  # MLP and attention, 3 seeds, per cell
    for cell in suite.cells:
        mine = [p for p in agents if p.cells == (cell.name,)]
        assert sorted((p.group, Path(p.options["path"]).parent.name) for p in mine) == [
            (g, f"seed_{s}") for g in ("ppo", "ppo-attention") for s in range(3)
        ], cell.name
        for p in mine:
            assert p.options["path"].startswith(SHIPPED)  # not the working directory's
            model = model_file(p.options["path"])
            assert model.is_file() and MODELS_DIR in model.parents, model
            meta = read_metadata(model)  # trained on this cell's env, options and seed
            # ... or on an earlier version of its env whose dynamics, spaces and rewards
            # the cell's keeps (CHANGELOG: Crowd-v0's models are used for Crowd-v1)
            base, _, version = cell.env.rpartition("-v")
            trained_base, _, trained_version = meta["env_id"].rpartition("-v")
            assert trained_base == base and int(trained_version) <= int(version)
            assert meta["env_kwargs"] == dict(cell.overrides)
            assert meta["policy"] == ("attention" if p.group == "ppo-attention" else "mlp")
            assert f"seed_{meta['seed']}" in p.options["path"]
            held = meta["heldout_eval"]  # scored by `vo-gym rl-heldout` on the suite's seeds
            assert (held["seed"], held["episodes"]) == (cell.seeds.start, cell.seeds.count)


# --------------------------------------------------------------------------- statistics


def test_time_optimal_bound_both_profiles() -> None:
    # trapezoid: 1 s up to 1 m/s (0.5 m), 8 m cruise, 1 s down (0.5 m)
    assert time_optimal_bound(9.0, 1.0, 1.0) == pytest.approx(10.0)
    # triangle: d < v²/a
    assert time_optimal_bound(1.0, 2.0, 1.0) == pytest.approx(2.0)
    # without braking at the end: 1 s up (0.5 m), 8.5 m cruise
    assert time_optimal_bound(9.0, 1.0, 1.0, stop=False) == pytest.approx(9.5)
    assert time_optimal_bound(2.0, 4.0, 1.0, stop=False) == pytest.approx(2.0)
    # continuous where the profiles meet
    v, a = 1.5, 1.5
    assert time_optimal_bound(v * v / a, v, a) == pytest.approx(2 * math.sqrt(v * v / a / a))
    assert time_optimal_bound(0.0, 1.0, 1.0) == 0.0
    with pytest.raises(ValueError, match="max_speed"):
        time_optimal_bound(1.0, 0.0, 1.0)


def test_mcnemar_exact_matches_the_binomial_test() -> None:
    assert mcnemar_exact(0, 0) == (1.0, 1.0)
    two, one = mcnemar_exact(1, 9)
    assert two == pytest.approx(scipy.stats.binomtest(1, 10, 0.5).pvalue)
    assert one == pytest.approx(11 / 1024)  # P(X <= 1), X ~ B(10, 1/2)
    assert mcnemar_exact(9, 1)[1] > 0.99


def _record(seed: int, outcome: str, time: float = math.nan, **kw: Any) -> EpisodeRecord:
    base: dict[str, Any] = dict(
        seed=seed,
        outcome=outcome,
        collision_with="obstacle:1" if outcome == "collision" else "",
        steps=100,
        duration=time if outcome == "success" else 40.0,
        time_to_goal=time if outcome == "success" else math.nan,
        path_length=11.0,
        path_ratio=1.1,
        min_clearance=0.5,
        velocity_change=0.3,
        jerk_rms=0.1,
        latency_mean_ms=1.0,
        latency_p95_ms=2.0,
        latency_max_ms=3.0,
        fallbacks=0,
        episode_return=1.0,
    )
    base.update(kw)
    return EpisodeRecord(**base)


def test_compare_cell_verdicts_censoring_and_fallback_kinds() -> None:
    seeds = range(30)
    ref = [_record(s, "success", 10.0 + 0.1 * (s % 3)) for s in seeds]
    faster = [_record(s, "success", 9.0 + 0.1 * (s % 3)) for s in seeds]
    unsafe = [
        _record(s, "collision", fallbacks=2, fallback_kinds="brake=1;vo=1")
        if s < 12
        else _record(s, "success", 9.0)
        for s in seeds
    ]
    same = [_record(s, "success", 10.0 + 0.1 * ((s + 1) % 3)) for s in seeds]
    stats = compare_cell(
        "c",
        {"ref": ref, "faster": faster, "unsafe": unsafe, "same": same},
        "ref",
        time_limit=40.0,
        max_speed=1.0,
        max_accel=1.0,
    )
    assert list(stats.planners) == ["ref", "faster", "unsafe", "same"]
    assert stats.planners["ref"].comparison is None
    assert stats.planners["faster"].comparison.verdict == "better"
    assert stats.planners["faster"].comparison.time_difference.mean == pytest.approx(-1.0)
    u = stats.planners["unsafe"]
    assert (u.comparison.wins, u.comparison.losses, u.comparison.verdict) == (0, 12, "worse")
    assert u.comparison.p_reference_better < 0.05
    assert u.censored_time.mean == pytest.approx((12 * 40.0 + 18 * 9.0) / 30)
    assert u.fallback_kinds == {"brake": 12, "vo": 12}
    assert stats.planners["same"].comparison.verdict == "same"
    # straight distance 10 m: t* = 10 + 0.5 s (rest to arrival at 1 m/s, 1 m/s^2)
    assert stats.planners["ref"].time_ratio.mean == pytest.approx(
        np.mean([(10.0 + 0.1 * (s % 3)) / 10.5 for s in seeds])
    )


def test_parse_fallback_kinds() -> None:
    assert parse_fallback_kinds("") == {}
    assert parse_fallback_kinds("brake=1;vo=3") == {"brake": 1, "vo": 3}


# --------------------------------------------------------------------------- records


def test_records_written_before_the_new_fields_load_with_defaults(tmp_path: Path) -> None:
    new = _record(3, "success", 9.0, fallback_kinds="vo=2", soft_steps=4)
    old = {k: v for k, v in new.to_dict().items() if k not in ("fallback_kinds", "soft_steps")}
    back = EpisodeRecord.from_dict(old)
    assert (back.fallback_kinds, back.soft_steps) == ("", 0)
    (tmp_path / "episodes.jsonl").write_text(json.dumps(old) + "\n")
    assert load_results(tmp_path).records == [back]
    with pytest.raises(ValueError, match="missing field 'outcome'"):
        EpisodeRecord.from_dict({k: v for k, v in old.items() if k != "outcome"})


def test_run_episode_fills_fallback_kinds_from_the_policy_counter() -> None:
    env = gym.make("vo_gym/SCurve-v1", n_obstacles_range=(6, 8))
    try:
        policy = planners.make("vo", env)
        for seed in range(3):
            record, _ = run_episode(env, policy, seed)
            assert sum(parse_fallback_kinds(record.fallback_kinds).values()) == record.fallbacks
            assert record.fallback_kinds == ";".join(
                f"{k}={n}" for k, n in sorted(policy.fallbacks.items()) if n
            )
            assert record.soft_steps == int(getattr(policy, "soft_steps", 0))
    finally:
        env.close()


# --------------------------------------------------------------------------- backends


def _records(out: Path, suite: Any) -> dict[tuple[str, str], list[dict[str, Any]]]:
    return {
        (c.name, p.label): [
            r.comparable() for r in load_results(run_dir(out, c.name, p.label)).records
        ]
        for c in suite.cells
        for p in suite.planners
    }


class _Terminal(io.StringIO):
    def isatty(self) -> bool:  # tqdm draws its bar on a terminal only
        return True


@pytest.mark.ray
def test_smoke_gives_identical_records_on_every_backend_and_resumes_across_them(
    tmp_path: Path,
) -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail(
            "this test needs Ray (the [ray] extra: pip install 'vo-gym[ray]'); CI installs "
            "every extra, so a missing Ray is a broken environment, not a skip"
        )
    suite = load_suite("smoke")
    serial = run_suite(suite, tmp_path / "l1", LocalBackend(1))
    assert (serial.episodes_run, serial.episodes_resumed) == (12, 0)
    expected = _records(tmp_path / "l1", suite)
    run_suite(suite, tmp_path / "l2", LocalBackend(2))
    assert _records(tmp_path / "l2", suite) == expected
    # half the suite locally, the rest on Ray from the same store
    run_suite(suite.select(cells=["scurve"]), tmp_path / "ray", LocalBackend(1))
    terminal = _Terminal()
    with pytest.MonkeyPatch.context() as patch:  # the progress bar, on a terminal
        patch.setattr(sys, "stderr", terminal)
        stats = run_suite(suite, tmp_path / "ray", RayBackend(num_cpus=2))
    assert (stats.episodes_run, stats.episodes_resumed) == (6, 6)
    assert "suite smoke" in terminal.getvalue() and " 6/6 [" in terminal.getvalue()
    assert _records(tmp_path / "ray", suite) == expected
    # and a finished store resumes with nothing to do, on any backend
    assert run_suite(suite, tmp_path / "ray", LocalBackend(1)).episodes_run == 0


def test_runs_of_some_cells_into_one_store_report_every_cell(tmp_path: Path) -> None:
    out = tmp_path / "smoke"
    smoke = load_suite("smoke")
    run_suite(smoke.select(cells=["crossing"], episodes=1), out)
    run_suite(smoke.select(cells=["scurve"], episodes=1), out)
    manifest = json.loads((out / "suite.json").read_text())
    assert [c["name"] for c in manifest["cells"]] == [c.name for c in smoke.cells]
    assert set(manifest["limits"]) == {c.name for c in smoke.cells}
    assert set(suite_statistics(load_suite_run(out))) == {"scurve", "crossing"}
    text = write_report(out, figure=False).read_text()
    assert "## scurve" in text and "## crossing" in text


def test_store_refuses_another_suite_file(tmp_path: Path) -> None:
    suite = parse_suite(MINIMAL, "mini.toml").select(planners=["vo"])
    run_suite(suite, tmp_path)
    changed = parse_suite(MINIMAL.replace("count = 2", "count = 3"), "mini.toml")
    with pytest.raises(SuiteError, match="sha256"):
        run_suite(changed, tmp_path)


def test_make_backend_names() -> None:
    assert isinstance(make_backend("local", 2), LocalBackend)
    assert isinstance(make_backend("ray", address="auto"), RayBackend)
    with pytest.raises(ValueError, match="backend must be one of"):
        make_backend("dask")
    with pytest.raises(ValueError, match="ray backend only"):
        make_backend("local", address="auto")


# --------------------------------------------------------------------------- report and CLI


def test_cli_run_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "smoke"
    argv = ["benchmark", "run", "smoke", "--out", str(out), "-n", "2", "--cells", "scurve"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "scurve: vo-mpc " in text and "report in" in text
    report = (out / "report.md").read_text()
    assert load_suite("smoke").sha256 in report
    assert "| verdict |" in report and "## scurve" in report
    assert "## crossing" not in report  # --cells ran (and reports) scurve only
    assert (out / "forest.png").stat().st_size > 0
    stats = suite_statistics(load_suite_run(out))
    assert stats["scurve"].planners["vo-mpc"].comparison.pairs == 2
    assert stats["scurve"].planners["vo"].time_ratio.mean >= 1.0
    manifest = json.loads((out / "suite.json").read_text())
    assert manifest["sha256"] == load_suite("smoke").sha256
    run = json.loads((out / "scurve" / "vo" / "run.json").read_text())
    assert run["suite"]["sha256"] == manifest["sha256"]
    (out / "report.md").unlink()
    assert main(["benchmark", "report", str(out)]) == 0
    assert (out / "report.md").exists()
    write_report(out, figure=False)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["benchmark", "run", "nosuch", "--out", "{tmp}/o"], "no suite file"),
        (["benchmark", "run", "smoke"], "needs --out"),
        (["benchmark", "run", "smoke", "--out", "{tmp}/file/o"], "not a writable directory"),
        (["benchmark", "run", "smoke", "--out", "{tmp}/o", "--cells", "x"], "no cell"),
        (["benchmark", "report", "{tmp}"], "holds no suite run"),
        (["benchmark", "run", "{tmp}/bad.toml", "--out", "{tmp}/o"], "nope"),
    ],
)
def test_cli_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    (tmp_path / "file").write_text("")
    (tmp_path / "bad.toml").write_text(MINIMAL.replace("horizon = 5", "nope = 5"))
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o" / "suite.json").exists()
