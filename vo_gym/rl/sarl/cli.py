"""``vo-gym train --algo sarl``: the SARL branch of the ``train`` subcommand."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from vo_gym.evaluation.outputs import check_output_dir

__all__ = ["run_sarl_command"]

SARL_ENVS = ("vo_gym/Crowd-v1",)
"""The ids SARL trains on (CrowdNav's scenes)."""


def run_sarl_command(
    args: argparse.Namespace,
    settings: dict[str, Any],
    env_kwargs: dict[str, Any],
    report: Callable[[str], None],
) -> int:
    """Train SARL from parsed ``train`` arguments: ``--hyperparameters`` holds the
    :class:`vo_gym.rl.sarl.SARLTrainConfig` overrides (the budget: ``il_episodes``,
    ``rl_episodes``, ...), ``--seeds`` trains one model per seed in turn into
    ``--out/seed_<s>``. Returns 0.

    Raises:
        ValueError: a bad argument (named in the message).
    """
    from vo_gym.evaluation.provenance import command_line
    from vo_gym.rl.sarl.train import SARLTrainConfig

    if args.env_id not in SARL_ENVS:
        raise ValueError(f"--algo sarl trains on {list(SARL_ENVS)}, got --env {args.env_id!r}")
    if env_kwargs:
        raise ValueError(
            "--algo sarl takes no --env-kwargs (CrowdNav's scene and rules are fixed; "
            "--robot-model picks the robot, --hyperparameters '{\"scene\": ...}' the scene)"
        )
    if args.policy != "mlp" or args.n_envs != 1 or args.backend != "local":
        raise ValueError("--algo sarl takes none of --policy, --n-envs, --backend")
    try:
        config = SARLTrainConfig.from_dict(settings)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--hyperparameters: {exc}") from None
    robot = args.robot_model or "holonomic"
    suffix = "" if robot == "holonomic" else "-gbm"
    out = args.out or f"runs/sarl_Crowd-v1{suffix}"
    check_output_dir(out)
    from vo_gym.rl.sarl.train import train_sarl

    seeds = [args.seed] if args.seeds is None else list(args.seeds)
    for s in seeds:
        folder = out if args.seeds is None else f"{out}/seed_{s}"
        path = train_sarl(
            folder,
            robot_model=robot,
            seed=s,
            config=config,
            resume=args.resume,
            progress=not args.no_progress,
            time_limit_s=args.time_limit,
            command=command_line(),
        )
        from vo_gym.artifacts import read_metadata

        meta = read_metadata(path) or {}
        runs = meta.get("episodes_run", {})
        last = meta.get("last_eval", {})
        report(f"model: {path}")
        report(
            f"sarl ({robot}, seed {s}): {runs.get('il')} IL + {runs.get('rl')} RL episodes, "
            f"{sum(meta.get('env_steps', {}).values())} env steps, "
            f"{meta.get('wall_time_total_s', 0.0):.0f} s; last evaluation success "
            f"{last.get('success_rate')}"
        )
    return 0
