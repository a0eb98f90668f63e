"""Env steps per second without rendering, beside a bare pymunk loop as the floor.

Run: python tests/benchmarks/bench_env.py [--steps N]
Prints, for 5, 10, 20 and 50 constant-velocity obstacles: the steps/s of
``gymnasium.make("vo_gym/Crossing-v1")`` (all wrappers), of the unwrapped env, and
of a bare pymunk loop holding the same bodies (one space.step per control step,
velocities set, no sensing, no rewards).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import pymunk

import vo_gym  # noqa: F401


def bench_env(n: int, steps: int, unwrapped: bool) -> float:
    env = gym.make(
        "vo_gym/Crossing-v1",
        n_obstacles_range=(n, n),
        max_obstacles=max(n, 10),
        max_episode_steps=10**9,
    )
    target = env.unwrapped if unwrapped else env
    env.reset(seed=0)
    action = np.zeros(2, dtype=np.float32)  # stand still: no episode ends
    for _ in range(200):
        target.step(action)
    t = time.perf_counter()
    for _ in range(steps):
        target.step(action)
    return steps / (time.perf_counter() - t)


def bench_pymunk(n: int, steps: int) -> float:
    space = pymunk.Space()
    robot = pymunk.Body(1.0, float("inf"))
    shape = pymunk.Circle(robot, 0.4)
    shape.sensor = True
    space.add(robot, shape)
    bodies = []
    for i in range(n):
        b = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        b.position = (i * 2.0, 5.0)
        space.add(b, pymunk.Circle(b, 0.4))
        bodies.append(b)
    vel = [(0.1, -0.1)] * n
    t = time.perf_counter()
    for _ in range(steps):
        robot.velocity = (0.0, 0.0)
        for b, v in zip(bodies, vel, strict=True):
            b.velocity = v
        space.step(0.1)
    return steps / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    args = parser.parse_args()
    print(f"{'obstacles':>9} {'make() steps/s':>15} {'unwrapped':>11} {'bare pymunk':>12}")
    for n in (5, 10, 20, 50):
        wrapped = bench_env(n, args.steps, unwrapped=False)
        raw = bench_env(n, args.steps, unwrapped=True)
        floor = bench_pymunk(n, args.steps)
        print(f"{n:>9} {wrapped:>15,.0f} {raw:>11,.0f} {floor:>12,.0f}")


if __name__ == "__main__":
    main()
