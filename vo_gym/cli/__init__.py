"""The ``vo-gym`` command line.

::

    vo-gym list
    vo-gym eval --planner vo-mpc --env vo_gym/SCurve-v1 -n 100 --jobs 2 --out results/eval
    vo-gym compare --planners vo vo-mpc -n 10 --out results/compare
    vo-gym render --planner vo-mpc --env vo_gym/SCurve-v1 --canonical --out scurve.gif
    vo-gym experiment seed --out results/seed
    vo-gym experiment highway --out results/highway
    vo-gym experiment crowdnav --planners orca,straight
    vo-gym benchmark run robustness --out results/robustness --backend ray
    vo-gym benchmark report results/robustness

Exit codes: 0 success; 1 ``experiment``: a claim of the experiment failed; 2 usage
error (bad option or option value, unknown env or planner, missing model or recording,
an ``--out`` that cannot be written), reported as one line on stderr before any work,
or a missing extra (the line says what to ``pip install``).

Torch threads. Every command but ``train`` (which has its own ``torch_threads``) runs
torch, where a planner uses it (SARL, the stable-baselines3 agents), on one thread per
process: ``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` default to 1 unless already set. The
networks are small and the episodes run in parallel processes, so more threads only
oversubscribe the cores (SARL on 20 CrowdNav cases, this 2-core machine under load:
61 s wall with torch's default threads, 12 s with one).
"""

from __future__ import annotations

import argparse
import ast
import logging
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from vo_gym.cli import checks
from vo_gym.evaluation.outputs import check_output_dir, check_output_file

__all__ = ["main"]

EXIT_OK = 0
EXIT_CLAIMS_FAILED = 1
EXIT_USAGE = 2
_TORCH_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS")  # one thread (module docstring)
ENV_PREFIX = checks.ENV_PREFIX


# --------------------------------------------------------------------------- helpers


def _key_value(text: str) -> tuple[str, Any]:
    """``key=value`` -> (key, value); the value is a Python literal if it parses as one
    (number, True/False/None, tuple, quoted string), else the raw string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(
            f"expected key=value with a Python name as key, got {text!r}"
        )
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        value = raw
    return key, value


def _number(cast: type, low: float, strict: bool, what: str) -> Any:
    """An argparse ``type`` that parses ``cast(text)`` and requires it > or ≥ ``low``."""

    def parse(text: str) -> Any:
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (value > low if strict else value >= low):
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    return parse


_positive_int = _number(int, 0, True, "a positive integer")
_non_negative_int = _number(int, 0, False, "an integer ≥ 0")
_positive_float = _number(float, 0.0, True, "a positive number")


def _add_run_options(p: argparse.ArgumentParser, jobs_default: int = 1) -> None:
    p.add_argument("--seed", type=_non_negative_int, default=0, help="first seed (default 0)")
    p.add_argument(
        "--jobs", "-j", type=_positive_int, default=jobs_default,
        help=f"worker processes (default {jobs_default})",
    )  # fmt: skip
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars")


def _add_policy_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", required=True, help="planner name (see `vo-gym list`)")
    p.add_argument("--env", required=True, help="env id, e.g. vo_gym/SCurve-v1")
    p.add_argument(
        "--option", "-o", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
        help="planner option, repeatable (e.g. -o heuristic=tg -o horizon=12)",
    )  # fmt: skip
    p.add_argument(
        "--env-option", "-e", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
        help="gymnasium.make keyword, repeatable (e.g. -e sensor_range=6.0)",
    )  # fmt: skip
    p.add_argument(
        "--canonical", action="store_true",
        help="reset with options={'canonical': True} (the scenario's figure instance)",
    )  # fmt: skip


# --------------------------------------------------------------------------- commands


def _report(text: str, stream: TextIO | None = None) -> None:
    """Write one line of the command's output (stdout by default): the user's result,
    not a log record, so it goes to the terminal whatever the logging level."""
    (stream or sys.stdout).write(f"{text}\n")


def _cmd_list(args: argparse.Namespace) -> int:
    _report("environments:")
    for env_id in checks.env_ids():
        _report(f"  {env_id}")
    _report("planners:")
    shipped = checks.shipped_models()
    for name in checks.listed_planners():
        _report(f"  {name}")
        if shipped.get(name):
            _report(f"    shipped models: {', '.join(shipped[name])}")
    return EXIT_OK


def _cmd_eval(args: argparse.Namespace) -> int:
    from vo_gym.evaluation.runner import PlannerFactory, evaluate

    env_id = checks.check_env(args.env)
    planner = checks.check_planner(args.planner)
    options, env_kwargs = dict(args.option), dict(args.env_option)
    if args.resume and args.out is None:
        raise checks.UsageError("--resume needs --out (the directory to resume from)")
    checks.build_check(planner, options, env_id, env_kwargs).close()
    if args.out is not None:
        check_output_dir(args.out)
    result = evaluate(
        PlannerFactory(planner, options),
        env_id,
        episodes=args.episodes,
        seed=args.seed,
        n_jobs=args.jobs,
        env_kwargs=env_kwargs,
        reset_options={"canonical": True} if args.canonical else None,
        record=args.record,
        out_dir=args.out,
        resume=args.resume,
        progress=not args.quiet,
    )
    _report(f"{PlannerFactory(planner, options).describe()} on {env_id}, seeds "
          f"{args.seed}..{args.seed + args.episodes - 1}")  # fmt: skip
    _report(str(result.summary))
    if args.out is not None:
        _report(f"results in {args.out}")
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from vo_gym.evaluation.runner import PlannerFactory, evaluate
    from vo_gym.evaluation.store import csv_text, write_atomic
    from vo_gym.experiments.common import format_table

    envs = [checks.check_env(e) for e in (args.envs or checks.env_ids())]
    planners_ = [checks.check_planner(p) for p in args.planners]
    for planner in planners_:
        for env_id in envs:
            checks.build_check(planner, {}, env_id, {}).close()
    out = check_output_dir(args.out)
    summaries = {}
    rows = []
    for planner in planners_:
        for env_id in envs:
            result = evaluate(
                PlannerFactory(planner),
                env_id,
                episodes=args.episodes,
                seed=args.seed,
                n_jobs=args.jobs,
                out_dir=out / planner / env_id.replace("/", "_"),
                progress=not args.quiet,
            )
            s = result.summary
            summaries[(planner, env_id)] = s
            rows.append(
                {
                    "planner": planner,
                    "env": env_id,
                    "success": s.success.format(),
                    "collision": f"{100 * s.collision.rate:.1f}%",
                    "timeout": f"{100 * s.timeout.rate:.1f}%",
                    "time to goal [s]": s.time_to_goal.format(),
                    "path ratio": s.path_ratio.format(3),
                    "Σ|Δv| [m/s]": s.velocity_change.format(),
                    "act [ms]": s.latency_mean_ms.format(1),
                    "fallbacks": f"{100 * s.fallback_rate:.1f}%",
                }
            )
    _report(format_table(rows))
    write_atomic(out / "compare.csv", csv_text(rows))
    from vo_gym.evaluation import viz

    plt = viz.pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    viz.plot_bench(summaries, "success", ax=left)
    viz.plot_bench(summaries, "time_to_goal", ax=right)
    viz.save_figure(fig, out / "compare.png")
    _report(f"wrote {out / 'compare.csv'} and {out / 'compare.png'}")
    return EXIT_OK


_ANIMATION_SUFFIXES = (".gif", ".mp4")
_FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _cmd_render(args: argparse.Namespace) -> int:
    from vo_gym.evaluation import viz
    from vo_gym.evaluation.rollout import run_episode
    from vo_gym.evaluation.runner import PlannerFactory

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in _ANIMATION_SUFFIXES + _FIGURE_SUFFIXES:
        raise checks.UsageError(
            f"--out must end in one of {', '.join(_ANIMATION_SUFFIXES + _FIGURE_SUFFIXES)}, "
            f"got {args.out!r}"
        )
    if suffix == ".mp4" and viz.ffmpeg_path() is None:
        raise checks.UsageError("--out .mp4 needs ffmpeg, which was not found on PATH; use .gif")
    env_id = checks.check_env(args.env)
    planner = checks.check_planner(args.planner)
    options, env_kwargs = dict(args.option), dict(args.env_option)
    env = checks.build_check(planner, options, env_id, env_kwargs)
    try:
        check_output_file(out)
        policy = PlannerFactory(planner, options)(env)
        reset_options = {"canonical": True} if args.canonical else None
        record, trace = run_episode(env, policy, args.seed, reset_options, record=True)
    finally:
        env.close()
    title = f"{planner} on {env_id.removeprefix(ENV_PREFIX)}, seed {args.seed}"
    if suffix in _ANIMATION_SUFFIXES:
        viz.animate_episode(trace, out, fps=args.fps, max_frames=args.max_frames, title=title)
    else:
        viz.save_figure(viz.plot_episode(trace, title=title, focus=args.focus), out)
    time = f" in {record.time_to_goal:.2f} s" if record.outcome == "success" else ""
    _report(f"{record.outcome}{time} ({record.steps} steps); wrote {out}")
    return EXIT_OK


def _cmd_experiment(args: argparse.Namespace) -> int:
    from vo_gym.experiments import seed as experiments

    if args.name == "forecast":
        return _cmd_forecast(args)
    if args.name == "crowdnav":
        from vo_gym.experiments import crowdnav

        scenes = [scene.strip() for scene in args.scenes.split(",")]
        if args.variants is not None:
            try:
                names = crowdnav.load_variants(args.variants)
            except (OSError, ValueError) as exc:
                raise checks.UsageError(f"--variants: {exc}") from None
            for v in names:
                checks.check_planner(v.planner)
            checks.crowdnav_check(
                list(names), args.people, args.people_model, args.visible, scenes,
                args.robot_model,
            )  # fmt: skip
        else:
            names = [checks.check_planner(name.strip()) for name in args.planners.split(",")]
            checks.crowdnav_check(
                names, args.people, args.people_model, args.visible, scenes, args.robot_model
            )
        out = None if args.out is None else check_output_dir(args.out)
        per_case: list[dict[str, object]] = []
        rows = crowdnav.run_crowdnav(
            planners=names,
            scenes=scenes,
            cases=args.episodes or crowdnav.CASES,
            n_people=args.people,
            people=args.people_model,
            robot_visible=args.visible,
            robot_model=args.robot_model,
            n_jobs=args.jobs,
            progress=not args.quiet,
            first_case=args.seed,
            on_cases=lambda scene, name, results: per_case.extend(
                crowdnav.case_rows(scene, name, results)
            ),
        )
        default_test = (
            args.people == 5
            and args.people_model == "orca"
            and not args.visible
            and args.robot_model == "holonomic"
        )
        table = crowdnav.format_crowdnav_table(
            rows,
            published=default_test,
            variants=names if args.variants is not None else None,
        )
        _report(table)
        if out is not None:
            from dataclasses import asdict

            from vo_gym.evaluation.provenance import write_provenance
            from vo_gym.evaluation.store import csv_text, write_atomic

            write_atomic(out / "crowdnav.csv", csv_text([asdict(row) for row in rows]))
            write_atomic(out / "crowdnav.txt", f"{table}\n")
            columns = list(dict.fromkeys(k for row in per_case for k in row))
            write_atomic(out / "crowdnav_cases.csv", csv_text(per_case, columns))
            write_provenance(out, cases=args.episodes or crowdnav.CASES)
            _report(
                f"wrote {out / 'crowdnav.csv'}, {out / 'crowdnav.txt'} and "
                f"{out / 'crowdnav_cases.csv'}"
            )
        return EXIT_OK
    out = args.out or f"results/{args.name}"
    check_output_dir(out)
    if args.name == "seed":
        seed_result = experiments.run_seed_experiment(
            out,
            episodes=args.episodes or experiments.SEED_EPISODES,
            seed=args.seed,
            n_jobs=args.jobs,
            progress=not args.quiet,
            resume=args.resume,
            animate=not args.no_animation,
        )
        _report(seed_result.report())
        return EXIT_OK if seed_result.claims_hold else EXIT_CLAIMS_FAILED
    from vo_gym.experiments import highway as highway_experiment

    highway = highway_experiment.run_highway_experiment(
        out,
        episodes=highway_experiment.VARIANTS if args.episodes is None else args.episodes,
        seed=args.seed,
        n_jobs=args.jobs,
        progress=not args.quiet,
    )
    _report(highway.report())
    return EXIT_OK


def _cmd_forecast(args: argparse.Namespace) -> int:
    from vo_gym.experiments import forecast

    out = check_output_dir(args.out or "results/forecast")
    rows = forecast.run_forecast_benchmark(
        cases=forecast.QUICK_CASES if args.quick else args.episodes or forecast.CASES,
        crowd=forecast.quick_variants() if args.quick else None,
        n_jobs=args.jobs,
        progress=not args.quiet,
    )
    _report(forecast.format_forecast_table(rows))
    paths = forecast.write_results(out, rows, ["vo-gym", *args.argv])
    _report("wrote " + ", ".join(str(p) for p in paths))
    return EXIT_OK


# --------------------------------------------------------------------------- parser


def _add_verbose(p: argparse.ArgumentParser, top: bool) -> None:
    # After the subcommand the flag is SUPPRESSed when absent, so it never resets a
    # --verbose given before the subcommand.
    p.add_argument(
        "--verbose", "-v", action="store_true", default=False if top else argparse.SUPPRESS,
        help="log at INFO level",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The ``vo-gym`` argument parser."""
    from vo_gym import __version__
    from vo_gym.experiments.crowdnav import CASES
    from vo_gym.experiments.highway import VARIANTS as HIGHWAY_VARIANTS
    from vo_gym.experiments.seed import SEED_EPISODES

    parser = argparse.ArgumentParser(
        prog="vo-gym",
        description="Evaluate, benchmark and render VO / VO-MPC planners on the vo_gym envs.",
        epilog="Exit codes: 0 ok, 1 an experiment's claims failed, 2 usage error.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    _add_verbose(parser, top=True)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "list",
        help="list env ids and planner names",
        description="List the registered vo_gym env ids and the planner names that "
        "planners.make accepts; RL algorithms are listed with the envs they have a shipped "
        "model for (and left out when none is shipped).",
    )
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser(
        "eval",
        help="evaluate a planner on seeded episodes",
        description="Run a planner for N seeded episodes (episode i uses seed SEED+i) and "
        "print success/collision/timeout rates with Wilson 95% intervals and mean metrics "
        "with t 95% intervals. With --out, results are written there as they finish "
        "(episodes.jsonl), then as episodes.csv and summary.json.",
    )
    _add_policy_options(p)
    p.add_argument("--episodes", "-n", type=_positive_int, default=20, help="episodes (default 20)")
    _add_run_options(p)
    p.add_argument("--out", help="output directory")
    p.add_argument("--resume", action="store_true", help="keep finished episodes in --out")
    p.add_argument("--record", action="store_true", help="save every episode's trace (.npz)")
    p.set_defaults(func=_cmd_eval)

    p = sub.add_parser(
        "compare",
        help="planners x scenarios table, CSV and bar plot",
        description="Evaluate each planner on each scenario; print a table and write "
        "compare.csv and compare.png (success rate and time to goal) into --out. "
        "(Called bench before 0.2; that name still works.)",
    )
    p.add_argument("--planners", nargs="+", default=["vo", "vo-mpc"], help="default: vo vo-mpc")
    p.add_argument("--envs", nargs="+", help="env ids (default: every vo_gym env)")
    p.add_argument(
        "--episodes", "-n", type=_positive_int, default=10, help="episodes per cell (default 10)"
    )
    _add_run_options(p)
    p.add_argument("--out", default="results/compare", help="output directory (results/compare)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "render",
        help="run one episode and draw it (GIF/MP4 animation or PNG/PDF/SVG figure)",
        description="Run one seeded episode of a planner and write it as an animation "
        "(.gif with Pillow, .mp4 with ffmpeg) or as a figure of the paths (.png, .pdf, .svg).",
    )
    _add_policy_options(p)
    p.add_argument("--seed", type=_non_negative_int, default=0, help="episode seed (default 0)")
    p.add_argument("--out", required=True, help="output file: .gif, .mp4, .png, .pdf or .svg")
    p.add_argument("--fps", type=_positive_float, help="animation frame rate (default real time)")
    p.add_argument(
        "--max-frames", type=_positive_int, default=200, help="animation frames (default 200)"
    )
    p.add_argument(
        "--focus", type=_positive_float, metavar="M",
        help="figure: view only the robot's path, start and goal, plus M metres",
    )  # fmt: skip
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser(
        "experiment",
        help="run the seed, highway, crowdnav or forecast experiment",
        description="seed: VO against VO-MPC on SCurve, table + figure + GIF, and whether "
        "its two claims hold (exit 1 if not). highway: the 1998 paper's highway "
        "example (HighwayPaper-v0): the global search (vo-tree), the VO heuristics and "
        "VO-MPC beside the paper's rows, its qualitative result checked, on the paper's "
        "scene and randomised variants. crowdnav: every planner on CrowdNav's "
        "500 test cases of both scenes, CrowdNav's table beside its published rows. "
        "forecast: ADE and FDE at 1, 2 and 3 s of every obstacle forecaster on Crowd's "
        "test cases (ORCA and social-force people, seen and unseen, 5 and 10 people).",
    )
    p.add_argument(
        "name", choices=["seed", "highway", "crowdnav", "forecast"], help="which experiment"
    )
    p.add_argument(
        "--out",
        help="output directory (default results/<name>; crowdnav: none, with --out it "
        "writes crowdnav.csv, crowdnav.txt and the per-case crowdnav_cases.csv; forecast: "
        "forecast.json, .csv, .txt, .png)",
    )
    p.add_argument(
        "--episodes", "-n", "--cases", type=_non_negative_int, default=None,
        help=f"randomized seeds (default: seed {SEED_EPISODES}, highway {HIGHWAY_VARIANTS} "
        f"variants; highway accepts 0); crowdnav, forecast: test cases per scene (default "
        f"{CASES}; crowdnav: from case --seed on)",
    )  # fmt: skip
    p.add_argument(
        "--quick", action="store_true",
        help="forecast: 2 cases of the circle's 5-person variants, to check that it runs",
    )  # fmt: skip
    _add_run_options(p, jobs_default=2)
    p.add_argument("--resume", action="store_true", help="seed: keep finished episodes in --out")
    p.add_argument("--no-animation", action="store_true", help="seed: skip the GIF")
    p.add_argument(
        "--planners", default="vo,vo-mpc,orca,apf,dwa,mpc,straight",
        help="crowdnav: comma-separated planners (default: all seven)",
    )  # fmt: skip
    p.add_argument(
        "--scenes", default="circle_crossing,square_crossing",
        help="crowdnav: comma-separated scenes (default: both)",
    )  # fmt: skip
    p.add_argument("--people", type=int, default=5, help="crowdnav: number of people")
    p.add_argument(
        "--people-model", choices=["orca", "social_force"], default="orca",
        help="crowdnav: how the people move",
    )  # fmt: skip
    p.add_argument("--visible", action="store_true", help="crowdnav: the people see the robot")
    p.add_argument(
        "--robot-model", choices=["holonomic", "gbm"], default="holonomic",
        help="crowdnav: the robot (holonomic: CrowdNav's; gbm: the GBM among the same people)",
    )  # fmt: skip
    p.add_argument(
        "--variants", default=None, metavar="TOML",
        help="crowdnav: run the [[variants]] (label, planner, options) of this file "
        "instead of --planners, e.g. a pre-registered comparison of option sets",
    )  # fmt: skip
    p.set_defaults(func=_cmd_experiment)

    from vo_gym.cli.suites import add_benchmark_parser

    add_benchmark_parser(sub, report=_report)

    from vo_gym.rl import cli as rl_cli  # torch-free until a run starts

    rl_cli.add_train_parser(sub, report=_report)
    rl_cli.add_curves_parser(sub, report=_report)
    rl_cli.add_heldout_parser(sub, report=_report)
    for command in sub.choices.values():
        _add_verbose(command, top=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vo-gym``; returns the exit code (see the module docstring)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bench"]:  # the command's name before 0.2
        _report("vo-gym bench is now vo-gym compare", stream=sys.stderr)
        argv[0] = "compare"
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what a result file records
    if args.command != "train":  # before torch is imported; the workers inherit it
        for name in _TORCH_THREAD_VARS:
            os.environ.setdefault(name, "1")
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if getattr(args, "name", None) == "seed" and args.episodes == 0:
        _report("vo-gym experiment: error: seed needs --episodes ≥ 1", stream=sys.stderr)
        return EXIT_USAGE
    from vo_gym.evaluation.provenance import recorded_command

    try:
        with recorded_command(shlex.join(["vo-gym", *argv])):
            return int(args.func(args))
    except ValueError as exc:  # UsageError is one
        _report(f"vo-gym {args.command}: error: {exc}", stream=sys.stderr)
        return EXIT_USAGE
    except ImportError as exc:  # a missing extra; our messages say what to install
        if "pip install" not in str(exc):
            raise
        _report(f"vo-gym {args.command}: error: {exc}", stream=sys.stderr)
        return EXIT_USAGE
