"""The ``"mpc"`` baseline's IPOPT solves over CrowdNav's test cases: convergence share,
return statuses, iterations and act() time, per scene.

Usage::

    python tests/speed/bench_mpc_crowd.py [--cases 10]

Every ``nlpsol`` call is wrapped to read its ``stats()`` afterwards, so the script also
measures an older ``MPCPlanner`` (one without ``solver_stats``): run it with
``PYTHONPATH`` at that tree to compare. Times are wall-clock on a shared machine; the
iteration counts and statuses are what to compare across machines.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from typing import Any

import numpy as np

import planners
from vo_gym.experiments.crowdnav import SCENES, crowdnav_env, run_case


class _Recorded:
    """An nlpsol that records each call's return status, iterations and wall time [s]."""

    def __init__(self, solver: Any) -> None:
        self.solver = solver
        self.calls: list[tuple[str, bool, int, float]] = []

    def __call__(self, **args: Any) -> Any:
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        status = str(stats.get("return_status", ""))
        self.calls.append(
            (status, bool(stats.get("success")), int(stats.get("iter_count", 0)), elapsed)
        )
        return sol

    def stats(self) -> dict[str, Any]:
        return self.solver.stats()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10, help="test cases per scene")
    args = parser.parse_args()
    for scene in SCENES:
        env = crowdnav_env(scene)
        policy = planners.make("mpc", env)
        recorded = _Recorded(policy._solver)
        policy._solver = recorded
        act_times: list[float] = []
        act = policy.act

        def timed(obs: Any, act: Any = act, act_times: list[float] = act_times) -> Any:
            t0 = time.perf_counter()
            out = act(obs)
            act_times.append(time.perf_counter() - t0)
            return out

        policy.act = timed
        outcomes: Counter[str] = Counter()
        t0 = time.perf_counter()
        for case in range(args.cases):
            outcomes[run_case(env, policy, case).outcome] += 1
        wall = (time.perf_counter() - t0) / args.cases
        statuses = Counter(c[0] for c in recorded.calls)
        iters = np.array([c[2] for c in recorded.calls])
        acts = 1e3 * np.array(act_times)
        print(
            f"{scene}: {args.cases} cases, {len(recorded.calls)} solves, converged "
            f"{np.mean([c[1] for c in recorded.calls]):.3f}, iterations mean {iters.mean():.1f} "
            f"median {np.median(iters):.0f}, act() mean {acts.mean():.1f} ms p95 "
            f"{np.percentile(acts, 95):.1f} ms, {wall:.2f} s a case, {dict(outcomes)}"
        )
        print(f"  statuses {dict(statuses)}")
        env.close()


if __name__ == "__main__":
    main()
