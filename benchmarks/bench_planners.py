"""Planner latency: act() time of VO and VO-MPC over closed-loop episodes.

Run: python benchmarks/bench_planners.py [--quick] [--calls N] [--solvers]

Each row drives ``vo_gym/Crossing-v0`` (GBM robot, constant-velocity traffic crossing its
path) with ``n`` obstacles in closed loop for ``--calls`` act() calls, resetting on
episode end with the next seed, so obstacles move and warm starts are realistic. Timed:
``policy.act(obs)`` alone (tracker, forecast, solve, fallbacks), not the env step.
Printed per row: median, p95 and max wall-clock latency [ms], median and p95 CPU time of
the calling thread [ms] (what the call costs when other processes share the cores), the
fallback rate [% of calls] and the episode outcomes. Rows: VO at 1, 5, 10, 20, 50
obstacles; VO-MPC (default options, 10 constraint slots) at horizons 5, 10, 20 x obstacles
1, 5, 10, 20. With ``--solvers``,
VO-MPC's solver options at N = 10 with 10 obstacles instead.

One process, one thread for the BLAS and OpenMP pools (set below, before numpy loads).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import planners
import vo_gym

gym.register_envs(vo_gym)

ENV_ID = "vo_gym/Crossing-v0"

SOLVER_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("sqp daqp convex (default)", {}),
    ("sqp daqp convex, no dual warm start", {"warm_start_duals": False}),
    ("sqp daqp convex jit", {"jit": True}),
    ("sqp qpoases convex", {"qp_solver": "qpoases"}),
    ("sqp osqp convex", {"qp_solver": "osqp"}),
    ("sqp qrqp convex", {"qp_solver": "qrqp"}),
    ("sqp daqp exact (eigen-clip)", {"hessian": "exact"}),
    ("sqp daqp limited-memory", {"hessian": "limited-memory"}),
    ("ipopt exact", {"solver": "ipopt", "hessian": "exact"}),
    ("ipopt exact jit", {"solver": "ipopt", "hessian": "exact", "jit": True}),
    ("ipopt convex", {"solver": "ipopt"}),
    ("ipopt limited-memory", {"solver": "ipopt", "hessian": "limited-memory"}),
)
"""(label, VO-MPC options) compared by ``--solvers``."""


@dataclass
class Row:
    """Latency [ms] and outcomes of one closed-loop run."""

    label: str
    obstacles: int
    times_ms: np.ndarray
    cpu_ms: np.ndarray
    fallbacks: int
    outcomes: Counter[str]

    def cells(self) -> list[str]:
        t, cpu = self.times_ms, self.cpu_ms
        rate = 100.0 * self.fallbacks / len(t)
        ends = " ".join(f"{k}:{v}" for k, v in sorted(self.outcomes.items()))
        return [
            self.label,
            str(self.obstacles),
            f"{np.median(t):.2f}",
            f"{np.percentile(t, 95):.2f}",
            f"{t.max():.2f}",
            f"{np.median(cpu):.2f}",
            f"{np.percentile(cpu, 95):.2f}",
            f"{rate:.2f}",
            ends,
        ]


def closed_loop(
    label: str, make_policy: Callable[[Any], Any], n_obstacles: int, calls: int, seed: int = 0
) -> Row:
    """Drive ``ENV_ID`` with ``n_obstacles`` for ``calls`` act() calls; time each call."""
    env = gym.make(
        ENV_ID,
        n_obstacles_range=(n_obstacles, n_obstacles),
        max_obstacles=max(n_obstacles, 10),
    )
    policy = make_policy(env)
    times, cpu = np.empty(calls), np.empty(calls)
    fallbacks, outcomes, episode = 0, Counter(), 0
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    for i in range(calls):
        start, start_cpu = time.perf_counter(), time.thread_time()
        action = policy.act(obs)
        times[i] = time.perf_counter() - start
        cpu[i] = time.thread_time() - start_cpu
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            outcomes[info.get("outcome", "timeout")] += 1
            fallbacks += policy.total_fallbacks
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            policy.reset(seed=seed + episode)
    fallbacks += policy.total_fallbacks
    env.close()
    return Row(label, n_obstacles, 1e3 * times, 1e3 * cpu, fallbacks, outcomes)


def print_table(title: str, rows: list[Row]) -> None:
    head = [
        "planner",
        "obstacles",
        "median ms",
        "p95 ms",
        "max ms",
        "cpu med",
        "cpu p95",
        "fallback %",
        "episodes",
    ]
    cells = [head] + [r.cells() for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    print(f"\n{title}")
    for j, c in enumerate(cells):
        print(
            "  ".join(
                x.ljust(w) if i in (0, len(head) - 1) else x.rjust(w)
                for i, (x, w) in enumerate(zip(c, widths, strict=True))
            )
        )
        if j == 0:
            print("  ".join("-" * w for w in widths))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and rows (smoke run)")
    parser.add_argument("--calls", type=int, default=None, help="act() calls per row (default 300)")
    parser.add_argument("--solvers", action="store_true", help="compare VO-MPC solver options")
    args = parser.parse_args(argv)
    calls = args.calls or (60 if args.quick else 300)

    def vo(env: Any) -> Any:
        return planners.make("vo", env)

    def vo_mpc(**options: Any) -> Callable[[Any], Any]:
        return lambda env: planners.make("vo-mpc", env, **options)

    if args.solvers:
        variants = SOLVER_VARIANTS[:3] if args.quick else SOLVER_VARIANTS
        rows = [closed_loop(label, vo_mpc(**opts), 10, calls) for label, opts in variants]
        print_table(f"VO-MPC solvers, N = 10, 10 obstacles, {calls} calls each", rows)
        return
    vo_counts = (1, 10) if args.quick else (1, 5, 10, 20, 50)
    rows = [closed_loop("vo", vo, n, calls) for n in vo_counts]
    print_table(f"classic VO, {calls} calls each", rows)
    horizons = (10,) if args.quick else (5, 10, 20)
    mpc_counts = (1, 10) if args.quick else (1, 5, 10, 20)
    rows = [
        closed_loop(f"vo-mpc N={n}", vo_mpc(horizon=n), k, calls)
        for n in horizons
        for k in mpc_counts
    ]
    print_table(f"VO-MPC (sqp/daqp, 10 slots), {calls} calls each", rows)


if __name__ == "__main__":
    main()
