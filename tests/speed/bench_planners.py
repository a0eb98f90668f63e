"""Planner latency: act() time of VO and VO-MPC over closed-loop episodes.

Run: python tests/speed/bench_planners.py [--quick] [--calls N] [--repeat R]
[--no-baselines] [--jit] [--solvers] [--models] [--out FILE]

Each row drives ``vo_gym/Crossing-v1`` (GBM robot, constant-velocity traffic crossing its
path) with ``n`` obstacles in closed loop for ``--calls`` act() calls, resetting on
episode end with the next seed, so obstacles move and warm starts are realistic. Timed:
``policy.act(obs)`` alone (tracker, forecast, solve, fallbacks), not the env step.
Printed per row: median, p95 and max wall-clock latency [ms], median and p95 CPU time of
the calling thread [ms] (what the call costs when other processes share the cores), the
fallback rate and (VO-MPC) the share of steps whose accepted plan has non-zero slack
[% of calls], both read from the planner's per-episode counters at each episode's end,
and the episode outcomes. Rows: VO at 1, 5, 10, 20, 50 obstacles; VO-MPC (default
options: soft constraints, 10 constraint slots) at horizons 5, 10, 20 x obstacles 1, 5,
10, 20, and beside N = 10 with 10 obstacles the hard constraints
(``soft_constraints=False``) in the same run. Then the crowd table (:data:`CROWD`): 5
obstacles at speeds near the robot's own, dt = 0.25 s, robot radius 0.3 m and top speed
1 m/s, for VO and VO-MPC soft and hard, with the latencies also as percentages of the
control period. Then the robot models (:func:`model_rows`): VO and VO-MPC (N = 10) with
``robot_model="point"`` and ``"gbm"`` side by side at 1 and 10 obstacles. With
``--solvers``, VO-MPC's solver options at N = 10 with 10 obstacles instead; with
``--models``, only the robot-model table. ``--jit`` builds every VO-MPC row with
``jit=True`` (the compiled problem is cached, so only the first run of a configuration
pays gcc's compile time, outside the timed calls). ``--repeat R`` runs each row R times (the same
seeds) and pools the calls: on a loaded machine the figures of one run swing from row
to row.

With ``--out FILE.json`` the rows are also written there, with the date, the command, the
load average and the machine: ``docs/results/latency/latency.json`` is that file, committed, and the
documentation's planner pages show its rows (the site never re-measures).

One process, one thread for the BLAS and OpenMP pools (set below, before numpy loads).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import datetime
import json
import platform
import shlex
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import planners
import vo_gym
from vo_gym.evaluation.provenance import provenance

gym.register_envs(vo_gym)

ENV_ID = "vo_gym/Crossing-v1"

CROWD: dict[str, Any] = {
    "dt": 0.25,
    "robot_radius": 0.3,
    "max_speed": 1.0,
    "obstacle_speed_range": (0.8, 1.2),
}
"""The crowd row's env options: 5 obstacles (set by the row) at 0.8-1.2 m/s around a robot
of top speed 1 m/s, radius 0.3 m, control period 0.25 s."""

SOLVER_VARIANTS: tuple[tuple[str, dict[str, Any], int | None], ...] = (
    ("sqp daqp convex+exact retry (default)", {}, None),
    ("sqp daqp convex, no retry", {"retry_exact": False}, None),
    ("sqp daqp, no dual warm start", {"warm_start_duals": False}, None),
    ("sqp daqp jit", {"jit": True}, None),
    ("sqp daqp exact (eigen-clip)", {"hessian": "exact"}, None),
    ("sqp daqp limited-memory", {"hessian": "limited-memory"}, None),
    ("sqp qpoases", {"qp_solver": "qpoases"}, None),
    ("sqp osqp", {"qp_solver": "osqp"}, None),
    ("sqp qrqp", {"qp_solver": "qrqp"}, 40),
    ("ipopt exact", {"solver": "ipopt", "hessian": "exact", "retry_exact": False}, None),
    ("ipopt exact jit", {"solver": "ipopt", "hessian": "exact", "jit": True}, None),
    ("ipopt convex+exact retry", {"solver": "ipopt"}, None),
    ("ipopt limited-memory", {"solver": "ipopt", "hessian": "limited-memory"}, None),
)
"""(label, VO-MPC options, call cap) compared by ``--solvers``; qrqp takes seconds on
some steps, so its row is capped."""


@dataclass
class Row:
    """Latency [ms] and outcomes of one closed-loop run."""

    label: str
    obstacles: int
    times_ms: np.ndarray
    cpu_ms: np.ndarray
    fallbacks: int
    soft_steps: int
    outcomes: Counter[str]
    dt: float

    def cells(self) -> list[str]:
        t, cpu = self.times_ms, self.cpu_ms
        period = 1e3 * self.dt
        ends = " ".join(f"{k}:{v}" for k, v in sorted(self.outcomes.items()))
        numbers = (
            np.median(t),
            np.percentile(t, 95),
            t.max(),
            np.median(cpu),
            np.percentile(cpu, 95),
            100.0 * np.median(t) / period,
            100.0 * np.percentile(t, 95) / period,
            100.0 * self.fallbacks / len(t),
            100.0 * self.soft_steps / len(t),
        )
        return [self.label, str(self.obstacles), str(len(t)), *(f"{x:.2f}" for x in numbers), ends]


COLUMNS = ("planner", "obst", "calls", "median ms", "p95 ms", "max ms", "cpu med", "cpu p95",
           "med % dt", "p95 % dt", "fallback %", "slack %", "episodes")  # fmt: skip


def print_header(title: str, label_width: int) -> None:
    """Print a table title and header; rows follow with :func:`print_row` as they finish."""
    print(f"\n{title}")
    print(_line(list(COLUMNS), label_width))
    print(_line(["-" * len(c) for c in COLUMNS], label_width))


RECORDED: list[tuple[str, Row]] = []
"""(table, row) of every row printed, for ``--out``."""


def print_row(row: Row, label_width: int, table: str = "Crossing-v1") -> None:
    print(_line(row.cells(), label_width), flush=True)
    RECORDED.append((table, row))


def row_record(table: str, row: Row) -> dict[str, Any]:
    """One row of the ``--out`` file: the planners.make name, the row label and its figures."""
    t, cpu = row.times_ms, row.cpu_ms
    return {
        "planner": row.label.split()[0],
        "label": row.label,
        "table": table,
        "obstacles": row.obstacles,
        "calls": len(t),
        "median_ms": float(np.median(t)),
        "p95_ms": float(np.percentile(t, 95)),
        "max_ms": float(t.max()),
        "cpu_median_ms": float(np.median(cpu)),
        "cpu_p95_ms": float(np.percentile(cpu, 95)),
        "fallback_pct": 100.0 * row.fallbacks / len(t),
        "slack_pct": 100.0 * row.soft_steps / len(t),
        "dt_s": row.dt,
        "outcomes": dict(sorted(row.outcomes.items())),
    }


def write_results(path: Path, calls: int, load_average: float) -> None:
    """Write :data:`RECORDED` with when, how and where it was measured to ``path`` (JSON)."""
    argv = ["python", "tests/speed/bench_planners.py", *sys.argv[1:]]
    data = {
        "date": datetime.date.today().isoformat(),
        "command": shlex.join(argv),
        "calls": calls,
        "load_average": load_average,
        "machine": (
            f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
        ),
        "rows": [row_record(table, row) for table, row in RECORDED],
        "provenance": {"steps": [provenance(shlex.join(argv))]},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def _line(cells: list[str], label_width: int) -> str:
    first, *middle, last = cells
    numbers = [c.rjust(len(h)) for c, h in zip(middle, COLUMNS[1:-1], strict=True)]
    return "  ".join([first.ljust(label_width), *numbers, last])


def episode_counts(policy: Any) -> tuple[int, int]:
    """(fallbacks, steps with non-zero slack) of the policy's episode so far."""
    counters = getattr(policy, "counters", None)
    if counters is None:
        return policy.total_fallbacks, 0
    return counters["fallbacks"], counters["soft_steps"]


def run_row(
    label: str,
    make_policy: Callable[[Any], Any],
    n_obstacles: int,
    calls: int,
    seed: int = 0,
    env_options: dict[str, Any] | None = None,
) -> Row:
    """Drive ``ENV_ID`` with ``n_obstacles`` (and ``env_options``) for ``calls`` act()
    calls; time each call."""
    env = gym.make(
        ENV_ID,
        n_obstacles_range=(n_obstacles, n_obstacles),
        max_obstacles=max(n_obstacles, 10),
        **(env_options or {}),
    )
    policy = make_policy(env)
    times, cpu = np.empty(calls), np.empty(calls)
    fallbacks, soft, outcomes, episode = 0, 0, Counter(), 0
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
            fallbacks, soft = np.add((fallbacks, soft), episode_counts(policy))
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            policy.reset(seed=seed + episode)
    fallbacks, soft = np.add((fallbacks, soft), episode_counts(policy))
    dt = env.unwrapped.dt
    env.close()
    return Row(label, n_obstacles, 1e3 * times, 1e3 * cpu, int(fallbacks), int(soft), outcomes, dt)


def pooled(rows: list[Row]) -> Row:
    """One row from repeated runs of the same row: calls, counts and outcomes pooled."""
    first = rows[0]
    outcomes: Counter[str] = Counter()
    for r in rows:
        outcomes.update(r.outcomes)
    return Row(
        first.label,
        first.obstacles,
        np.concatenate([r.times_ms for r in rows]),
        np.concatenate([r.cpu_ms for r in rows]),
        sum(r.fallbacks for r in rows),
        sum(r.soft_steps for r in rows),
        outcomes,
        first.dt,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and rows (smoke run)")
    parser.add_argument("--calls", type=int, default=None, help="act() calls per row (default 300)")
    parser.add_argument("--solvers", action="store_true", help="compare VO-MPC solver options")
    parser.add_argument("--models", action="store_true", help="only robot_model point vs gbm")
    parser.add_argument("--repeat", type=int, default=1, help="runs per row, pooled (default 1)")
    parser.add_argument("--no-baselines", action="store_true", help="skip the baselines' rows")
    parser.add_argument("--jit", action="store_true", help="VO-MPC rows with jit=True")
    parser.add_argument("--out", type=Path, help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    calls = args.calls or (60 if args.quick else 300)
    load_average = os.getloadavg()[0]
    RECORDED.clear()
    run(args, calls)
    if args.out is not None:
        write_results(args.out, calls, load_average)
        print(f"\nwrote {args.out}")


def run(args: argparse.Namespace, calls: int) -> None:
    """Print (and record) the tables the options ask for."""
    repeat = max(1, args.repeat)
    jit = {"jit": True} if args.jit else {}
    if args.models:
        model_rows(calls, 17, repeat, jit)
        return

    def vo(env: Any) -> Any:
        return planners.make("vo", env)

    def vo_mpc(**options: Any) -> Callable[[Any], Any]:
        return lambda env: planners.make("vo-mpc", env, **{**options, **jit})

    if args.solvers:
        variants = SOLVER_VARIANTS[:3] if args.quick else SOLVER_VARIANTS
        width = max(len(label) for label, _, _ in variants)
        print_header(f"VO-MPC solver options, N = 10, 10 obstacles, {calls} calls", width)
        for label, opts, cap in variants:
            row = closed_loop(label, vo_mpc(**opts), 10, min(calls, cap or calls), repeat=repeat)
            print_row(row, width, "solvers")
        return
    print_header(f"classic VO, {calls} calls each", 12)
    for n in (1, 10) if args.quick else (1, 5, 10, 20, 50):
        print_row(closed_loop("vo", vo, n, calls, repeat=repeat), 12)
    width = 17
    print_header(f"VO-MPC (default options, 10 slots), {calls} calls each", width)
    for horizon in (10,) if args.quick else (5, 10, 20):
        for n in (1, 10) if args.quick else (1, 5, 10, 20):
            label = f"vo-mpc N={horizon}"
            print_row(closed_loop(label, vo_mpc(horizon=horizon), n, calls, repeat=repeat), width)
            if horizon == 10 and n == 10:
                hard = vo_mpc(horizon=horizon, soft_constraints=False)
                print_row(closed_loop(f"{label} hard", hard, n, calls, repeat=repeat), width)
    print_header(f"crowd: 5 obstacles, {CROWD}, {calls} calls each", width)
    crowd = (
        ("vo", vo),
        ("vo-mpc N=10", vo_mpc()),
        ("vo-mpc N=10 hard", vo_mpc(soft_constraints=False)),
    )
    for label, make in crowd:
        print_row(
            closed_loop(label, make, 5, calls, env_options=CROWD, repeat=repeat), width, "crowd"
        )
    model_rows(calls, width, repeat, jit)
    if not args.no_baselines:
        baseline_rows(calls, args.quick, width, repeat)


def closed_loop(
    label: str,
    make_policy: Callable[[Any], Any],
    n_obstacles: int,
    calls: int,
    seed: int = 0,
    env_options: dict[str, Any] | None = None,
    repeat: int = 1,
) -> Row:
    """:func:`run_row` ``repeat`` times, :func:`pooled`."""
    runs = [
        run_row(label, make_policy, n_obstacles, calls, seed, env_options)
        for _ in range(max(1, repeat))
    ]
    return pooled(runs)


def model_rows(calls: int, width: int, repeat: int = 1, jit: dict[str, Any] | None = None) -> None:
    """VO and VO-MPC (N = 10) with ``robot_model`` "point" and "gbm", at 1 and 10 obstacles,
    interleaved so both models of a row pair see the same machine load; ``jit``: extra
    VO-MPC options (``{"jit": True}`` with ``--jit``)."""
    print_header(f"robot_model point vs gbm, {calls} calls each", width)
    for n in (1, 10):
        for name, short in (("vo", "vo"), ("vo-mpc", "vo-mpc N=10")):
            extra = (jit or {}) if name == "vo-mpc" else {}
            for model in ("point", "gbm"):
                make = lambda env, name=name, model=model, extra=extra: planners.make(  # noqa: E731
                    name, env, robot_model=model, **extra
                )
                row = closed_loop(f"{short} {model}", make, n, calls, repeat=repeat)
                print_row(row, width, "robot models")


def baseline_rows(calls: int, quick: bool, width: int, repeat: int = 1) -> None:
    """One latency row per classic baseline (planners.baselines) on ``ENV_ID``."""
    print_header(f"baselines, {calls} calls each", width)
    for name in ("orca", "apf", "dwa", "mpc", "straight"):
        for n in (10,) if quick else (5, 20):
            print_row(
                closed_loop(
                    name, lambda env, name=name: planners.make(name, env), n, calls, repeat=repeat
                ),
                width,
            )


if __name__ == "__main__":
    main()
