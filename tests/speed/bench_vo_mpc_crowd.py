"""VO-MPC's act() latency on CrowdNav's test cases (``vo_gym/Crowd-v1``, holonomic robot,
CrowdNav's rules, 5 invisible ORCA people), per scene, beside classic VO.

Usage::

    python tests/speed/bench_vo_mpc_crowd.py [--cases 20] [-o key=json ...] [--out FILE]

``-o`` sets a VO-MPC option (the value read as JSON, else as a string), e.g. ``-o
shield=true -o 'tracker={"inflation_k": 0.5}'``; without any, VO-MPC's defaults. Timed:
``policy.act(obs)`` alone (tracker, forecast, solve, shield, fallbacks), in closed loop
over cases 0 … ``--cases`` − 1. Printed per scene and planner: median, p95 and max
wall-clock latency [ms], median and p95 CPU time of this thread [ms] (what a call costs
when other processes share the cores) and the p95 as a share of the 0.25 s control
period. One thread for the BLAS and OpenMP pools (set before numpy loads). ``--out``
also writes the rows as JSON, with the command, commit, date and load average (e.g.
``docs/results/latency-crowd/latency.json``, which the docs read).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

import planners
from vo_gym.experiments.crowdnav import SCENES, crowdnav_env, run_case


def _option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected key=value, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def timed_cases(name: str, options: dict[str, Any], scene: str, cases: int) -> dict[str, Any]:
    """act() wall and thread-CPU times [ms] of ``name`` over ``cases`` cases of ``scene``."""
    env = crowdnav_env(scene)
    policy = planners.make(name, env, **options)
    wall: list[float] = []
    cpu: list[float] = []
    act = policy.act

    def timed(obs: Any) -> Any:
        t0, c0 = time.perf_counter(), time.thread_time()
        out = act(obs)
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.thread_time() - c0))
        return out

    policy.act = timed
    outcomes = [run_case(env, policy, case).outcome for case in range(cases)]
    dt = env.unwrapped.config.dt
    env.close()
    w, c = np.array(wall), np.array(cpu)
    return {
        "median": float(np.median(w)),
        "p95": float(np.percentile(w, 95)),
        "max": float(w.max()),
        "cpu_median": float(np.median(c)),
        "cpu_p95": float(np.percentile(c, 95)),
        "calls": len(w),
        "p95_share": float(np.percentile(w, 95)) / (1e3 * dt),
        "success": outcomes.count("success") / len(outcomes),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20, help="test cases per scene")
    parser.add_argument(
        "-o", "--option", type=_option, action="append", default=[], metavar="KEY=JSON",
        help="VO-MPC option, repeatable",
    )  # fmt: skip
    parser.add_argument("--out", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    options = dict(args.option)
    load = os.getloadavg()[0]
    print(f"VO-MPC options {options or 'defaults'}; load average {load:.1f}")
    head = "scene            planner  calls  median    p95    max  cpu med  cpu p95  p95/dt"
    print(head)
    print("-" * len(head))
    rows = []
    for scene in SCENES:
        for name, opts in (("vo", {}), ("vo-mpc", options)):
            r = timed_cases(name, opts, scene, args.cases)
            rows.append({"scene": scene, "planner": name, **r})
            print(
                f"{scene:<16} {name:<7} {r['calls']:>6} {r['median']:>7.2f} {r['p95']:>6.2f} "
                f"{r['max']:>6.1f} {r['cpu_median']:>8.2f} {r['cpu_p95']:>8.2f} "
                f"{100 * r['p95_share']:>6.1f}%"
            )

    if args.out:
        from vo_gym.evaluation.provenance import git_commit

        record = {
            "command": "python tests/speed/bench_vo_mpc_crowd.py " + " ".join(sys.argv[1:]),
            "commit": git_commit(),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "load_average": [load, os.getloadavg()[0]],
            "options": options,
            "cases_per_scene": args.cases,
            "rows": rows,
        }
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
