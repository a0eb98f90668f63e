"""The ``train`` subcommand of ``vo-gym`` (also ``python -m vo_gym.rl.cli``).

::

    vo-gym train ppo vo_gym/SCurve-v1 --timesteps 200000 --out runs/ppo_scurve
    vo-gym train --algo sac --env vo_gym/Crossing-v1 --resume --out runs/sac_crossing
    vo-gym train ppo vo_gym/SCurve-v1 --seeds 0 1 2 --backend ray --out runs/ppo_seeds
    vo-gym rl-curves runs/ppo_seeds --out runs/ppo_seeds/curves.png
    vo-gym rl-heldout runs/ppo_seeds -n 100 --jobs 2

Parsing needs neither torch nor stable-baselines3; a run does.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.artifacts import ALGOS, read_metadata
from vo_gym.evaluation.outputs import check_output_dir
from vo_gym.rl.environments import VEC_ENVS
from vo_gym.rl.hyperparameters import POLICIES

__all__ = [
    "add_curves_parser",
    "add_heldout_parser",
    "add_train_parser",
    "main",
    "run_curves_command",
    "run_heldout_command",
    "run_train_command",
]

TRAIN_ALGOS: tuple[str, ...] = (*ALGOS, "sarl")
"""What ``train`` trains: the stable-baselines3 algorithms and SARL."""

Report = Callable[[str], None]
"""Writes one line of the command's output."""

DESCRIPTION = (
    "Train a stable-baselines3 agent (PPO, SAC or TD3; a flat MLP or the crowd-aware "
    "attention extractor of vo_gym.rl.attention) on a vo_gym env: the "
    "network sees the robot-centred encoding of vo_gym.encoding, PPO's observations and "
    "rewards are normalized by VecNormalize. Writes the model, its metadata JSON, "
    "checkpoints and the evaluation log into --out, and prints the model's path and "
    "figures. Needs the [rl] extra. Python API: vo_gym.rl.train."
)


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows an option's default in ``--help``, except where it says nothing: None, and
    flags (options without a value)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.nargs == 0:
            return action.help
        return super()._get_help_string(action)


def _write_line(text: str) -> None:
    sys.stdout.write(f"{text}\n")


def add_train_parser(subparsers: Any, report: Report | None = None) -> argparse.ArgumentParser:
    """Add the ``train`` subcommand to an ``argparse`` subparsers object.

    Args:
        subparsers: what ``ArgumentParser.add_subparsers`` returned.
        report: writes one line of the command's output (default: stdout).

    Returns:
        The subcommand's parser. Its ``func`` default runs :func:`run_train_command`
        with ``report``, so a CLI can call ``args.func(args)`` after parsing.
    """
    p = subparsers.add_parser(
        "train",
        help="train a PPO/SAC/TD3 baseline (needs the [rl] extra)",
        description=DESCRIPTION,
        formatter_class=_DefaultsFormatter,
    )
    p.add_argument("algo", nargs="?", choices=TRAIN_ALGOS, help="algorithm (or --algo)")
    p.add_argument("env_id", nargs="?", help="registered id, e.g. vo_gym/SCurve-v1 (or --env)")
    p.add_argument(
        "--algo", dest="algo_option", choices=TRAIN_ALGOS,
        help="algorithm; sarl: CrowdNav's SARL (ORCA imitation, then value RL; "
        "vo_gym.rl.sarl), budget in episodes via --hyperparameters",
    )  # fmt: skip
    p.add_argument(
        "--robot-model", choices=["holonomic", "gbm"], default=None,
        help="sarl: the robot (default holonomic, CrowdNav's)",
    )  # fmt: skip
    p.add_argument("--env", dest="env_option", metavar="ENV_ID", help="registered env id")
    p.add_argument(
        "--policy", choices=POLICIES, default="mlp",
        help="mlp: MlpPolicy on the flat encoding; attention: with the set-attention "
        "features extractor over the obstacle slots (vo_gym.rl.attention); sizes in "
        "vo_gym/rl/hyperparameters/<algo>.toml",
    )  # fmt: skip
    p.add_argument("--timesteps", type=int, default=200_000, help="total env steps")
    p.add_argument("--n-envs", type=int, default=1, help="parallel training envs")
    p.add_argument("--seed", type=int, default=0, help="seeds the algorithm and the envs")
    p.add_argument(
        "--out", default=None,
        help="output dir (default runs/<algo>_<env>, runs/<algo>_attention_<env>)",
    )  # fmt: skip
    p.add_argument(
        "--env-kwargs", default="{}", help="JSON dict of env overrides, e.g. '{\"dt\": 0.2}'"
    )
    p.add_argument(
        "--hyperparameters", default="{}", help="JSON dict of algorithm constructor overrides"
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evals")
    p.add_argument("--eval-episodes", type=int, default=20, help="episodes per evaluation")
    p.add_argument(
        "--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints"
    )
    norm = p.add_mutually_exclusive_group()
    norm.add_argument(
        "--normalize", dest="normalize", action="store_true", default=None,
        help="VecNormalize observations and rewards (default: PPO only)",
    )  # fmt: skip
    norm.add_argument(
        "--no-normalize", dest="normalize", action="store_false", help="do not normalize"
    )
    p.add_argument(
        "--vec-env", choices=VEC_ENVS, default="auto",
        help="auto: one process for one env, subprocesses for more; native: the copies "
        "stepped as one numpy batch (SCurve, Crossing, Irregular, HighwayRamp)",
    )  # fmt: skip
    p.add_argument(
        "--time-limit", type=float, default=None, help="stop after this many wall seconds"
    )
    p.add_argument(
        "--seeds", type=int, nargs="+", default=None, metavar="SEED",
        help="train one model per seed (into --out/seed_<s>, replaces --seed) and report "
        "mean ± std over seeds",
    )  # fmt: skip
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local",
        help="with --seeds: local worker processes, or Ray tasks (the [ray] extra)",
    )  # fmt: skip
    p.add_argument("--address", default=None, help="with --backend ray: a running cluster")
    p.add_argument(
        "--jobs", type=int, default=None,
        help="with --seeds: seeds trained at once (default: all of them, local backend)",
    )  # fmt: skip
    p.set_defaults(func=functools.partial(run_train_command, report=report))
    return p


def _json_object(args: argparse.Namespace, name: str) -> dict[str, Any]:
    """The JSON dict given as ``--<name>``."""
    flag = f"--{name.replace('_', '-')}"
    try:
        value = json.loads(getattr(args, name))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{flag} must be a JSON object: {exc}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{flag} must be a JSON object, got {value!r}")
    return value


def run_train_command(args: argparse.Namespace, report: Report | None = None) -> int:
    """Run :func:`vo_gym.rl.train` from parsed ``train`` arguments.

    Reports the model's path, its timesteps, wall time and throughput, and its last
    evaluation through ``report`` (default: stdout). Returns 0.

    Raises:
        ValueError: a bad argument (named in the message).
    """
    report = report or _write_line
    for positional, option, flag in (
        ("algo", "algo_option", "--algo"),
        ("env_id", "env_option", "--env"),
    ):
        given = {getattr(args, positional, None), getattr(args, option, None)} - {None}
        if len(given) != 1:
            raise ValueError(f"train needs exactly one {positional} (positional or {flag})")
        setattr(args, positional, given.pop())
    env_kwargs = _json_object(args, "env_kwargs")
    hyperparameters = _json_object(args, "hyperparameters")
    if args.algo == "sarl":
        from vo_gym.rl.sarl.cli import run_sarl_command

        return run_sarl_command(args, hyperparameters, env_kwargs, report)
    if getattr(args, "robot_model", None) is not None:
        raise ValueError("--robot-model goes with --algo sarl (else use --env-kwargs)")
    kind = "" if args.policy == "mlp" else f"_{args.policy}"
    out = args.out or f"runs/{args.algo}{kind}_{args.env_id.split('/')[-1]}"
    if args.seeds is None and (
        args.backend != "local" or args.address is not None or args.jobs is not None
    ):
        raise ValueError("--backend, --address and --jobs go with --seeds")
    check_output_dir(out)  # before torch is imported and any step is taken
    from vo_gym.rl.hyperparameters import check_hyperparameters

    check_hyperparameters(args.algo, hyperparameters, "--hyperparameters")  # before any worker
    if args.seeds is not None:
        return _run_seeds(args, out, env_kwargs, hyperparameters, report)
    from vo_gym.rl.train import train

    path = train(
        args.algo,
        args.env_id,
        args.timesteps,
        seed=args.seed,
        out_dir=out,
        **_run_options(args, env_kwargs, hyperparameters),
    )
    for line in _summary(path):
        report(line)
    return 0


def _run_options(
    args: argparse.Namespace, env_kwargs: dict[str, Any], hyperparameters: dict[str, Any]
) -> dict[str, Any]:
    """The keyword arguments one training run and a run of several seeds share."""
    return {
        "policy": args.policy,
        "n_envs": args.n_envs,
        "env_kwargs": env_kwargs,
        "resume": args.resume,
        "progress": not args.no_progress,
        "eval_freq": args.eval_freq,
        "eval_episodes": args.eval_episodes,
        "checkpoint_freq": args.checkpoint_freq,
        "normalize": args.normalize,
        "hyperparameters": hyperparameters,
        "vec_env": args.vec_env,
        "time_limit_s": args.time_limit,
    }


def _run_seeds(
    args: argparse.Namespace,
    out: str,
    env_kwargs: dict[str, Any],
    hyperparameters: dict[str, Any],
    report: Report,
) -> int:
    """``--seeds``: one model per seed through the benchmark engine's backends."""
    from vo_gym.evaluation.backends import make_backend
    from vo_gym.rl.seeds import train_seeds

    jobs = len(args.seeds) if args.jobs is None and args.backend == "local" else args.jobs or 1
    if jobs < 1:
        raise ValueError(f"--jobs must be ≥ 1, got {jobs}")
    backend = make_backend(args.backend, n_jobs=jobs, address=args.address)
    summary = train_seeds(
        args.algo,
        args.env_id,
        args.timesteps,
        args.seeds,
        out,
        backend=backend,
        **_run_options(args, env_kwargs, hyperparameters),
    )
    for line in summary.lines():
        report(line)
    return 0


def _summary(path: Path) -> list[str]:
    """The lines that report a trained model: path, timesteps, time, last evaluation."""
    meta = read_metadata(path) or {}
    lines = [f"model: {path}"]
    if "num_timesteps" in meta:
        lines.append(
            f"{meta['algo']} on {meta['env_id']}: {meta['num_timesteps']} timesteps, "
            f"{meta.get('wall_time_s', 0.0):.1f} s of training, "
            f"{meta.get('env_steps_per_s') or 0.0:.0f} env steps/s"
        )
    last = meta.get("last_eval")
    if last:
        success = last.get("success_rate")
        lines.append(
            f"last evaluation at {last['timestep']} timesteps: mean return "
            f"{last['mean_reward']:.2f}"
            + ("" if success is None else f", success rate {success:.0%}")
        )
    return lines


def add_curves_parser(subparsers: Any, report: Report | None = None) -> argparse.ArgumentParser:
    """Add the ``rl-curves`` subcommand (learning curves of a run's seeds in one figure).

    Its ``func`` default runs :func:`run_curves_command` with ``report``.
    """
    p = subparsers.add_parser(
        "rl-curves",
        help="draw the learning curves of a `train --seeds` run (needs the [viz] extra)",
        description="Draw the evaluation success rate and mean return against env steps "
        "of every seed of a `vo-gym train ... --seeds ... --out RUN_DIR` run (its "
        "seed_<s>/evaluations.npz), one line per seed and their mean, in one figure. "
        "Python API: vo_gym.rl.curves.plot_learning_curves.",
        formatter_class=_DefaultsFormatter,
    )
    p.add_argument("run_dir", help="the --out folder of a `vo-gym train --seeds` run")
    p.add_argument("--out", required=True, help="figure file (format from its suffix)")
    p.add_argument("--title", default=None, help="figure title (default: the folder name)")
    p.set_defaults(func=functools.partial(run_curves_command, report=report))
    return p


def run_curves_command(args: argparse.Namespace, report: Report | None = None) -> int:
    """Draw :func:`vo_gym.rl.curves.plot_learning_curves` of ``args.run_dir`` into
    ``args.out``; reports the figure's path and each seed's last evaluation. Returns 0.

    Raises:
        ValueError: no evaluation log under the folder, or ``--out`` cannot be written.
    """
    from vo_gym.evaluation.outputs import check_output_file
    from vo_gym.rl.curves import learning_curves, mean_curve, plot_learning_curves

    report = report or _write_line
    check_output_file(args.out)
    try:
        curves = learning_curves(args.run_dir)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    plot_learning_curves(curves, args.out, title=args.title or Path(args.run_dir).name)
    named = [("run" if c.seed < 0 else f"seed {c.seed}", c) for c in curves]
    if len(curves) > 1:
        named.append((f"mean of {len(curves)} seeds", mean_curve(curves)))
    for name, c in named:
        success = c.success_rate[-1]
        report(
            f"{name}: {len(c.timesteps)} evaluations up to {c.timesteps[-1]} steps, last "
            f"return {c.mean_reward[-1]:.2f}"
            + ("" if np.isnan(success) else f", success {success:.0%}")
        )
    report(f"figure: {Path(args.out)}")
    return 0


def add_heldout_parser(subparsers: Any, report: Report | None = None) -> argparse.ArgumentParser:
    """Add the ``rl-heldout`` subcommand (score every seed of a run on held-out seeds).

    Its ``func`` default runs :func:`run_heldout_command` with ``report``.
    """
    from vo_gym.rl.environments import TEST_SEED_BASE
    from vo_gym.rl.seeds import MODEL_CHOICES

    p = subparsers.add_parser(
        "rl-heldout",
        help="score every seed of a `train --seeds` run on held-out seeds",
        description="Score each seed's model of a `vo-gym train ... --seeds ... --out "
        "RUN_DIR` run on the held-out seeds (the episodes of `vo-gym bench -n N --seed "
        "SEED`), write the figures into each model's metadata (heldout_eval) and report "
        "mean ± std over the training seeds. Python API: vo_gym.rl.seeds.score_seeds.",
        formatter_class=_DefaultsFormatter,
    )
    p.add_argument("run_dir", help="the --out folder of a `vo-gym train --seeds` run")
    p.add_argument("--episodes", "-n", type=int, default=100, help="held-out episodes")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE, help="first held-out seed")
    p.add_argument(
        "--model", choices=tuple(MODEL_CHOICES), default="best",
        help="best: the evaluation callback's best model (the final one if none); final",
    )  # fmt: skip
    p.add_argument("--jobs", "-j", type=int, default=1, help="worker processes")
    p.set_defaults(func=functools.partial(run_heldout_command, report=report))
    return p


def run_heldout_command(args: argparse.Namespace, report: Report | None = None) -> int:
    """Run :func:`vo_gym.rl.seeds.score_seeds` from parsed ``rl-heldout`` arguments and
    report its lines. Returns 0.

    Raises:
        ValueError: a bad argument, or no trained seed under the folder.
    """
    from vo_gym.rl.seeds import score_seeds

    report = report or _write_line
    if args.jobs < 1:
        raise ValueError(f"--jobs must be ≥ 1, got {args.jobs}")
    if args.episodes < 1 or args.seed < 0:
        raise ValueError(f"--episodes must be ≥ 1 and --seed ≥ 0, got {args.episodes}, {args.seed}")
    try:
        summary = score_seeds(
            args.run_dir, episodes=args.episodes, seed=args.seed, model=args.model,
            n_jobs=args.jobs,
        )  # fmt: skip
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    for line in summary.lines():
        report(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vo_gym.rl.cli ALGO ENV_ID [options]`` (the options of ``vo-gym train``)."""
    parser = argparse.ArgumentParser(prog="python -m vo_gym.rl.cli")
    sub = parser.add_subparsers(dest="command", required=True)
    add_train_parser(sub)
    args = parser.parse_args(["train", *(sys.argv[1:] if argv is None else argv)])
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    try:
        return int(args.func(args))
    except ValueError as exc:  # a usage problem, named in the message: exit 2, as vo-gym
        sys.stderr.write(f"{parser.prog}: error: {exc}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
