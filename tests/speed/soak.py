"""Soak: many steps over every id, random actions and episodes; memory must stay flat.

Run: python tests/speed/soak.py [--steps 1000000] [--warmup 20000] [--seed 0]
Cycles through every registered id (one env each, all wrappers), stepping random
actions and resetting at each episode end with a new seed. Prints the resident set
size (RSS, psutil) after the warm-up, at every tenth of the run and at the end, with
the growth since the warm-up [MiB] and the steps per second.
"""

from __future__ import annotations

import argparse
import gc
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import psutil

import vo_gym

gym.register_envs(vo_gym)

MIB = 1024.0 * 1024.0


def rss_mib() -> float:
    """Resident set size of this process [MiB], after a garbage collection."""
    gc.collect()
    return psutil.Process().memory_info().rss / MIB


def soak(steps: int, warmup: int, seed: int) -> tuple[float, float]:
    """Run ``warmup`` then ``steps`` steps; return the RSS after warm-up and at the end [MiB]."""
    envs = [gym.make(env_id) for env_id in sorted(vo_gym.ENV_IDS)]
    rng = np.random.default_rng(seed)
    episodes = 0
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
        env.action_space.seed(seed + i)

    def run(n: int, report_every: int | None, base: float) -> None:
        nonlocal episodes
        t0 = time.perf_counter()
        for k in range(1, n + 1):
            env = envs[k % len(envs)]
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                episodes += 1
                env.reset(seed=int(rng.integers(2**31)))
            if report_every and k % report_every == 0:
                now = rss_mib()
                rate = k / (time.perf_counter() - t0)
                print(
                    f"step {k:>9d}: RSS {now:8.1f} MiB ({now - base:+.1f} since warm-up), "
                    f"{episodes} episodes, {rate:,.0f} steps/s",
                    flush=True,
                )

    run(warmup, None, 0.0)
    after_warmup = rss_mib()
    print(f"after warm-up ({warmup} steps): RSS {after_warmup:.1f} MiB", flush=True)
    run(steps, max(1, steps // 10), after_warmup)
    end = rss_mib()
    for env in envs:
        env.close()
    return after_warmup, end


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="steps after warm-up")
    parser.add_argument("--warmup", type=int, default=20_000, help="steps before the baseline")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    start = time.perf_counter()
    after_warmup, end = soak(args.steps, args.warmup, args.seed)
    print(
        f"end ({args.steps} steps, {time.perf_counter() - start:.0f} s): RSS {end:.1f} MiB, "
        f"growth {end - after_warmup:+.1f} MiB since warm-up "
        f"({(end - after_warmup) * MIB / max(args.steps, 1):.2f} bytes/step)"
    )


if __name__ == "__main__":
    main()
