"""Mutation testing of vo-gym's core with mutmut: the score per module and the survivors.

Each module is mutated in a throw-away copy of the tree (``vo_gym``, ``envs``,
``planners``, ``tests``, ``pyproject.toml``) and only the test files that pin it run
against its mutants, so a module takes minutes, not hours. A mutant is *killed* when
a test fails (or times out) under it; it *survives* when every test passes, and has
*no tests* when no selected test reaches the mutated function. The score of a module
is killed / (killed + survived + no tests).

Usage (from the repository root; ``make mutation`` runs every module)::

    python tests/studies/mutation.py                       # every module
    python tests/studies/mutation.py vo_gym/gbm.py envs/rewards.py
    python tests/studies/mutation.py --list                # the module table
    python tests/studies/mutation.py --keep /tmp/mut ...   # keep the copies

Not run in CI: it is slow (the whole table takes a few hours on two shared cores).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

from envs.base import STEP_PIECES  # the step methods, as the vector env names them

ROOT = Path(__file__).resolve().parents[2]
COPIED = ("vo_gym", "envs", "planners", "tests", "pyproject.toml")

# The env's step, termination and reward: the tests that drive step() to its ends (a
# whole test_env.py per mutant, with its subprocess and vector-env tests, takes hours).
_ENV_STEP_TESTS = (
    "tests/test_mutation_env.py",
    "tests/test_env.py::test_goal_reached_is_success",
    "tests/test_env.py::test_collision_names_what_was_hit_and_terminates",
    "tests/test_env.py::test_wall_collision",
    "tests/test_env.py::test_timeout_outcome_at_max_episode_steps",
    "tests/test_env.py::test_reward_is_weighted_sum_of_terms_computed_independently",
    "tests/test_env.py::test_collision_inside_the_goal_tolerance_is_a_collision_not_a_success",
    "tests/test_env.py::test_observed_goal_advances_along_the_waypoints_and_the_last_ends_in_success",
    "tests/test_env.py::test_passing_a_waypoint_inside_the_goal_tolerance_is_no_success",
    "tests/test_env.py::test_out_of_range_action_is_clipped_to_top_speed",
    "tests/test_env.py::test_other_action_modes",
    "tests/test_env.py::test_translation_keeps_heading",
    "tests/test_env.py::test_observation_holds_no_future_and_matches_truth",
    "tests/test_env.py::test_info_contract_keys",
    "tests/test_env.py::test_rejected_action_loses_nothing",
    "tests/test_world.py",
    "tests/test_hardening.py::test_d12_obstacles_beyond_the_observation_bound_are_clipped",
)
# VO-MPC's fallback chain and plan checks: the tests that drive a failing solver
_FALLBACK_TESTS = (
    "tests/test_mutation_planners.py",
    "tests/test_vo_mpc.py::test_failed_first_solve_falls_back_to_vo",
    "tests/test_vo_mpc.py::test_failed_solve_reuses_the_shifted_plan",
    "tests/test_vo_mpc.py::test_no_safe_motion_takes_the_least_bad",
    "tests/test_vo_mpc.py::test_closed_loop_survives_a_solver_that_always_fails",
    "tests/test_vo_mpc.py::test_failing_solver_gives_the_documented_fallback_sequence",
    "tests/test_vo_mpc.py::test_no_shifted_plan_is_accepted_without_its_constraint_check",
    "tests/test_vo_mpc.py::test_solvers_can_be_injected_at_construction",
    "tests/test_vo_mpc.py::test_soft_constraints_plan_through_an_infeasible_scene",
    "tests/test_vo_mpc.py::test_within_limits_meets_both_limits",
)
# module -> the test files (or test ids) that pin its behaviour (files not in the tree are
# left out)
MODULES: dict[str, tuple[str, ...]] = {
    "vo_gym/geometry.py": ("tests/test_geometry.py", "tests/test_mutation_geometry.py"),
    "vo_gym/gbm.py": ("tests/test_gbm.py",),
    "vo_gym/prediction.py": ("tests/test_prediction.py", "tests/test_mutation_prediction.py"),
    "vo_gym/kalman.py": ("tests/test_mutation_kalman.py", "tests/test_prediction.py"),
    "vo_gym/evaluation/stats.py": ("tests/test_evaluation.py",),
    "envs/rewards.py": ("tests/test_env.py",),
    "envs/base.py": _ENV_STEP_TESTS,
    "envs/episode.py": _ENV_STEP_TESTS,
    "planners/vo/planner.py": (
        "tests/test_mutation_planners.py",
        "tests/test_vo_planner.py::test_closest_reachable_point_beats_dense_sampling",
        "tests/test_vo_planner.py::test_rav_membership_matches_brute_force",
        "tests/test_vo_planner.py::test_without_obstacles_takes_the_ideal_velocity_when_reachable",
        "tests/test_vo_planner.py::test_empty_rav_brakes_when_nothing_penetrates_less",
    ),
    "planners/vo_mpc/plans.py": _FALLBACK_TESTS,
    "planners/vo_mpc/planner.py": _FALLBACK_TESTS,
    "planners/vo_mpc/solver.py": ("tests/test_mutation_solver.py", *_FALLBACK_TESTS),
}
# module -> the only functions (or methods) mutated in it; a module not listed here is
# mutated whole. The rest of these modules (space and config building, solver options,
# rendering) is not the behaviour the mutation table is about.
FUNCTIONS: dict[str, tuple[str, ...]] = {
    "envs/base.py": STEP_PIECES,
    "planners/vo/planner.py": ("_limit_speed", "_closest_reachable", "reachable_velocities"),
    "planners/vo_mpc/planner.py": ("_fallback", "_solve", "_attempt"),
    "planners/vo_mpc/solver.py": ("solve", "_slack_bound_duals"),
}
# a mutant's status as mutmut names it -> counted as
KILLED = {"killed", "timeout", "caught by type check", "segfault"}
NOT_KILLED = {"survived", "no tests"}


@dataclass
class Score:
    """The outcome of one module's mutants."""

    module: str
    status: dict[str, str]  # mutant name -> mutmut status
    seconds: float

    @property
    def killed(self) -> int:
        return sum(s in KILLED for s in self.status.values())

    @property
    def counted(self) -> int:
        return sum(s in KILLED | NOT_KILLED for s in self.status.values())

    @property
    def percent(self) -> float:
        return 100.0 * self.killed / self.counted if self.counted else 100.0

    def survivors(self) -> list[str]:
        return sorted(name for name, s in self.status.items() if s in NOT_KILLED)


def _setup_cfg(module: str, tests: tuple[str, ...]) -> str:
    lines = "\n    ".join
    return (
        "[mutmut]\n"
        f"source_paths =\n    {lines(('vo_gym', 'envs', 'planners'))}\n"
        f"only_mutate =\n    {module}\n"
        f"pytest_add_cli_args =\n    {lines(('-p', 'no:cacheprovider', '-q', '-m', 'not slow'))}\n"
        f"pytest_add_cli_args_test_selection =\n    {lines(tests)}\n"
        "timeout_multiplier = 5.0\n"
    )


def _patterns(module: str) -> tuple[str, ...]:
    """mutmut's mutant-name globs for the functions of ``module`` in :data:`FUNCTIONS`.

    mutmut names a mutant ``<dotted module>.x_<function>__mutmut_<n>``, or for a method
    ``<dotted module>.xǁ<Class>ǁ<method>__mutmut_<n>``; () when the module is mutated whole.
    """
    dotted = module.removesuffix(".py").replace("/", ".")
    return tuple(
        pattern
        for name in FUNCTIONS.get(module, ())
        for pattern in (f"{dotted}.x_{name}__mutmut_*", f"{dotted}.x\u01c1*\u01c1{name}__mutmut_*")
    )


def _mutmut(workdir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("mutmut")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "mutmut"]
    return subprocess.run(
        [*command, *args], cwd=workdir, capture_output=True, text=True, check=False
    )


def run_module(module: str, base: Path, children: int) -> Score:
    """Mutate ``module`` in a copy under ``base`` and run its test files on each mutant."""
    workdir = base / module.replace("/", "_").removesuffix(".py")
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    for name in COPIED:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, workdir / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(source, workdir / name)
    tests = tuple(t for t in MODULES[module] if (ROOT / t.partition("::")[0]).exists())
    (workdir / "setup.cfg").write_text(_setup_cfg(module, tests))
    start = time.perf_counter()
    run = _mutmut(workdir, "run", "--max-children", str(children), *_patterns(module))
    if run.returncode != 0:
        raise RuntimeError(f"mutmut run failed for {module}:\n{run.stdout[-3000:]}{run.stderr}")
    listed = _mutmut(workdir, "results", "--all", "true")
    status = dict(re.findall(r"^\s*(\S+): (.+?)\s*$", listed.stdout, flags=re.MULTILINE))
    patterns = _patterns(module)
    if patterns:  # mutants of the other functions are listed as not checked: leave them out
        status = {k: v for k, v in status.items() if any(fnmatch(k, p) for p in patterns)}
    return Score(module, status, time.perf_counter() - start)


def show(workdir: Path, name: str) -> str:
    """The changed lines of mutant ``name``."""
    diff = _mutmut(workdir, "show", name).stdout
    return "\n".join(
        line
        for line in diff.splitlines()
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help="modules to mutate (default: all)")
    parser.add_argument("--list", action="store_true", help="print the module table and exit")
    parser.add_argument("--keep", type=Path, help="directory for the copies (kept)")
    parser.add_argument("--children", type=int, default=2, help="mutants run in parallel")
    args = parser.parse_args(argv)
    if args.list:
        for module, tests in MODULES.items():
            only = f" (only {', '.join(FUNCTIONS[module])})" if module in FUNCTIONS else ""
            print(f"{module:32s} {' '.join(tests)}{only}")
        return 0
    unknown = sorted(set(args.modules) - set(MODULES))
    if unknown:
        parser.error(f"unknown module(s) {unknown}; known: {sorted(MODULES)}")
    modules = args.modules or list(MODULES)
    base = args.keep or Path(tempfile.mkdtemp(prefix="vo-gym-mutation-"))
    scores = []
    for module in modules:
        score = run_module(module, base, args.children)
        scores.append(score)
        print(
            f"{module}: {score.percent:.1f}% ({score.killed}/{score.counted} killed, "
            f"{score.seconds:.0f} s)",
            flush=True,
        )
        workdir = base / module.replace("/", "_").removesuffix(".py")
        for name in score.survivors():
            print(f"  {score.status[name]}: {name}")
            for line in show(workdir, name).splitlines():
                print(f"      {line}")
    print("\n| module | mutants | killed | score |\n|---|---|---|---|")
    for s in scores:
        print(f"| `{s.module}` | {s.counted} | {s.killed} | {s.percent:.1f}% |")
    if not args.keep:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
