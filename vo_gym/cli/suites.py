"""The ``benchmark`` subcommand of ``vo-gym``: run a pre-registered suite, or report on one.

::

    vo-gym benchmark run robustness --out results/robustness --backend ray
    vo-gym benchmark report results/robustness

Usage problems raise ``ValueError`` (:class:`~vo_gym.evaluation.suite.SuiteError` is one),
which ``vo-gym`` turns into exit code 2 with the message.
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vo_gym.evaluation.outputs import check_output_dir

__all__ = ["add_benchmark_parser", "run_benchmark_command"]

Report = Callable[[str], None]
"""Writes one line of the command's output."""


def _write_line(text: str) -> None:
    sys.stdout.write(f"{text}\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def add_benchmark_parser(subparsers: Any, report: Report | None = None) -> argparse.ArgumentParser:
    """Add the ``benchmark`` subcommand to an ``argparse`` subparsers object; its ``func``
    default runs :func:`run_benchmark_command` with ``report`` (default: stdout). The
    help lists the shipped suites as :func:`~vo_gym.evaluation.suite.available_suites`
    finds them."""
    from vo_gym.evaluation.suite import available_suites

    p = subparsers.add_parser(
        "benchmark",
        help="run a pre-registered benchmark suite, or report on one",
        description=f"run: run a suite (a shipped name: {', '.join(available_suites())}; "
        "or a TOML file) into --out, resuming what is there, then write its "
        "report. report: write report.md, report.json and forest.png from a run's --out.",
    )
    p.add_argument("action", choices=["run", "report"], help="run a suite, or report on a run")
    p.add_argument("target", metavar="FILE_OR_NAME|DIR", help="run: suite; report: run dir")
    p.add_argument("--out", help="run: output directory (checked writable before any work)")
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local",
        help="local: worker processes here; ray: a Ray cluster (the [ray] extra)",
    )  # fmt: skip
    p.add_argument(
        "--address", help="ray: address of a running cluster (default: start a local one)"
    )
    p.add_argument(
        "--jobs", "-j", type=_positive_int, default=1,
        help="local: worker processes; ray: actors (default: the cluster's CPUs)",
    )  # fmt: skip
    p.add_argument(
        "--episodes", "-n", type=_positive_int,
        help="seeds per cell instead of the suite's (quick runs; same first seed)",
    )  # fmt: skip
    p.add_argument("--cells", nargs="+", help="run only these cells")
    p.add_argument("--planners", nargs="+", help="run only these planners (and the reference)")
    p.add_argument("--quiet", "-q", action="store_true", help="run: no progress bar")
    p.set_defaults(func=functools.partial(run_benchmark_command, report=report))
    return p


def run_benchmark_command(args: argparse.Namespace, report: Report | None = None) -> int:
    """Run or report on a suite from parsed ``benchmark`` arguments; returns 0.

    Raises:
        ValueError: a usage problem (unknown suite or cell, bad planner option, an
            unwritable or foreign ``--out``), named in the message.
    """
    report = report or _write_line
    if args.action == "report":
        status = _report_on(Path(args.target), report)
        from vo_gym.evaluation.provenance import write_provenance

        write_provenance(Path(args.target))
        return status
    from vo_gym.evaluation.suite import load_suite

    suite = load_suite(args.target)
    suite = suite.select(cells=args.cells, planners=args.planners, episodes=args.episodes)
    if args.out is None:
        raise ValueError("benchmark run needs --out DIR")
    out = check_output_dir(args.out)
    from vo_gym.evaluation.backends import make_backend
    from vo_gym.evaluation.suite_runs import run_suite

    backend = make_backend(args.backend, n_jobs=args.jobs, address=args.address)
    stats = run_suite(suite, out, backend, progress=not args.quiet)
    report(
        f"suite {suite.name} (sha256 {suite.sha256[:12]}…): {stats.episodes_run} episodes run "
        f"on {backend.name} with {stats.workers} worker(s) in {stats.wall_time_s:.1f} s"
        + (f", {stats.episodes_resumed} resumed" if stats.episodes_resumed else "")
    )
    return _report_on(out, report)


def _report_on(out: Path, report: Report) -> int:
    from vo_gym.evaluation.report import load_suite_run, suite_statistics, write_report

    if not (out / "suite.json").exists():
        raise ValueError(f"{str(out)!r} holds no suite run (no suite.json)")
    path = write_report(out)
    for cell, cs in suite_statistics(load_suite_run(out)).items():
        verdicts = ", ".join(
            f"{label} {s.comparison.verdict}"
            for label, s in cs.planners.items()
            if s.comparison is not None
        )
        report(f"  {cell}: {verdicts or 'reference only'}")
    report(f"report in {path}")
    return 0
