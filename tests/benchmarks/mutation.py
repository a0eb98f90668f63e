"""Mutation testing of vo-gym's core with mutmut: the score per module and the survivors.

Each module is mutated in a throw-away copy of the tree (``vo_gym``, ``envs``,
``planners``, ``tests``, ``pyproject.toml``) and only the test files that pin it run
against its mutants, so a module takes minutes, not hours. A mutant is *killed* when
a test fails (or times out) under it; it *survives* when every test passes, and has
*no tests* when no selected test reaches the mutated function. The score of a module
is killed / (killed + survived + no tests).

Usage (from the repository root; ``make mutation`` runs every module)::

    python tests/benchmarks/mutation.py                       # every module
    python tests/benchmarks/mutation.py vo_gym/gbm.py envs/rewards.py
    python tests/benchmarks/mutation.py --list                # the module table
    python tests/benchmarks/mutation.py --keep /tmp/mut ...   # keep the copies

Not run in CI: it is slow (the whole table takes about an hour on two cores).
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COPIED = ("vo_gym", "envs", "planners", "tests", "pyproject.toml")

# module -> the test files that pin its behaviour (files not in the tree are left out)
MODULES: dict[str, tuple[str, ...]] = {
    "vo_gym/geometry.py": ("tests/test_geometry.py",),
    "vo_gym/gbm.py": ("tests/test_gbm.py",),
    "vo_gym/prediction.py": ("tests/test_prediction.py",),
    "vo_gym/bench/stats.py": ("tests/test_evaluation.py",),
    "envs/rewards.py": ("tests/test_env.py",),
    "envs/base.py": ("tests/test_env.py", "tests/test_world.py", "tests/test_hardening.py"),
    "planners/vo.py": ("tests/test_vo_planner.py",),
    "planners/vo_mpc/planner.py": ("tests/test_vo_mpc.py",),
    "planners/vo_mpc/solver.py": ("tests/test_vo_mpc.py",),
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
    tests = tuple(t for t in MODULES[module] if (ROOT / t).exists())
    (workdir / "setup.cfg").write_text(_setup_cfg(module, tests))
    start = time.perf_counter()
    run = _mutmut(workdir, "run", "--max-children", str(children))
    if run.returncode != 0:
        raise RuntimeError(f"mutmut run failed for {module}:\n{run.stdout[-3000:]}{run.stderr}")
    listed = _mutmut(workdir, "results", "--all", "true")
    status = dict(re.findall(r"^\s*(\S+): (.+?)\s*$", listed.stdout, flags=re.MULTILINE))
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
            print(f"{module:32s} {' '.join(tests)}")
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
