"""Training throughput: env steps per second of PPO and SAC on SCurve, 1 and 2 envs.

Each cell is a short :func:`vo_gym.rl.train` run (no evaluations, no checkpoints,
one torch thread) in a temporary directory; the figure is the run's env steps divided by
its training wall time (gradient updates included), as recorded in its metadata.
With two envs PPO steps them in subprocesses (SubprocVecEnv); SAC keeps them in-process
(DummyVecEnv: its time goes to gradient steps, one per vector step).

Usage::

    python tests/benchmarks/bench_training.py           # PPO 8192 steps, SAC 2000 steps per cell
    python tests/benchmarks/bench_training.py --quick   # PPO 2048, SAC 600
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time

ENV_ID = "vo_gym/SCurve-v1"


def run_cell(algo: str, n_envs: int, steps: int, quick: bool) -> tuple[float, float]:
    """(env steps/s, total seconds including set-up) of one short training run."""
    from vo_gym.rl import train

    if algo == "ppo":
        hp = {"n_steps": 512 if quick else 1024}
        vec_env = "auto"
    else:
        hp = {"learning_starts": 100 if quick else 500}
        vec_env = "dummy"
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = train(
            algo,
            ENV_ID,
            steps,
            n_envs=n_envs,
            seed=0,
            out_dir=tmp,
            progress=False,
            eval_freq=0,
            checkpoint_freq=0,
            hyperparameters=hp,
            vec_env=vec_env,
            command="tests/benchmarks/bench_training.py",
        )
        total = time.perf_counter() - t0
        meta = json.loads(path.with_suffix(".json").read_text())
    return float(meta["env_steps_per_s"]), total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    steps = {"ppo": 2048 if args.quick else 8192, "sac": 600 if args.quick else 2000}
    print(f"training throughput on {ENV_ID} ({os.cpu_count()} cores, load-dependent)")
    print(f"{'algo':<5} {'n_envs':>6} {'steps':>6} {'env steps/s':>12} {'wall s':>7}")
    for algo in ("ppo", "sac"):
        for n_envs in (1, 2):
            rate, total = run_cell(algo, n_envs, steps[algo], args.quick)
            print(f"{algo:<5} {n_envs:>6} {steps[algo]:>6} {rate:>12.0f} {total:>7.1f}")


if __name__ == "__main__":
    main()
