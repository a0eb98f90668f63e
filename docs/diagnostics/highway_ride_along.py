"""Where VO-MPC loses its time on HighwayRamp-v1: is it carried along with a lane?

HighwayRamp's goal lies across lanes of traffic that move along +x. A planner that
cannot find a gap can fall in with a lane: it drives along +x with the cars, past the
goal's x, and comes back later. This script runs two planners on the same seeds and
records, per episode, the outcome, the time and how far past the goal's x the robot was
carried (the largest ``x_robot - x_goal`` of the episode [m]). An episode *rides along*
when that distance exceeds ``--ride`` metres. The summary splits the paired time on the
common successes into the episodes where the first planner rode along and the rest.

Run: python docs/diagnostics/highway_ride_along.py [--first 5000] [-n 200]
     [--planners vo-mpc,vo-tau2] [--ride 2.0] [--out DIR]

``vo-tau2`` is classic VO with ``tau`` = 2 s (the robustness suite's third planner);
any other name is a ``planners.make`` name with its defaults. ``--out DIR`` writes
``DIR/ride_along.json`` and appends the command to ``DIR/provenance.json``.
Units: metres, seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import planners
import vo_gym  # noqa: F401  (registers the ids)

ENV_ID = "vo_gym/HighwayRamp-v1"
PLANNERS: dict[str, tuple[str, dict[str, Any]]] = {"vo-tau2": ("vo", {"tau": 2.0})}


def episode(seed: int, label: str) -> dict[str, Any]:
    """One episode of planner ``label`` on HighwayRamp seed ``seed``: its outcome, its
    time [s] and how far past the goal's x it was carried [m]."""
    name, options = PLANNERS.get(label, (label, {}))
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    policy = planners.make(name, env, **options)
    policy.reset(seed=seed)
    goal_x = float(obs["goal"][0])
    past = -np.inf
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        past = max(past, float(obs["robot"][0]) - goal_x)
        if terminated or truncated:
            break
    dt = float(env.unwrapped.config.dt)
    env.close()
    return {"success": bool(info["is_success"]), "time": steps * dt, "past_goal_x": past}


def summary(rows: list[dict[str, Any]], first: str, second: str, ride: float) -> dict:
    """Paired summary of ``rows`` (per seed: ``{label: episode(...)}``): successes, how
    many episodes of each planner rode along (carried more than ``ride`` m past the
    goal's x), and the time of ``first`` minus ``second`` on their common successes [s],
    split by whether ``first`` rode along."""
    both = [r for r in rows if r[first]["success"] and r[second]["success"]]
    t1 = np.array([r[first]["time"] for r in both])
    t2 = np.array([r[second]["time"] for r in both])
    rode = np.array([r[first]["past_goal_x"] > ride for r in both], dtype=bool)

    def part(mask: np.ndarray) -> dict[str, Any]:
        n = int(mask.sum())
        return {
            "n": n,
            "mean_difference": float((t1[mask] - t2[mask]).mean()) if n else None,
            "time_ratio": float(t1[mask].sum() / t2[mask].sum()) if n else None,
        }

    pair = (first, second)
    return {
        "seeds": len(rows),
        "ride": ride,
        "success": {p: float(np.mean([r[p]["success"] for r in rows])) for p in pair},
        "rode_along": {p: int(sum(r[p]["past_goal_x"] > ride for r in rows)) for p in pair},
        "common_successes": part(np.ones(len(both), dtype=bool)),
        "first_rode_along": part(rode),
        "first_did_not": part(~rode),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--first", type=int, default=5000)
    parser.add_argument("-n", type=int, default=200)
    parser.add_argument("--planners", default="vo-mpc,vo-tau2", help="FIRST,SECOND")
    parser.add_argument("--ride", type=float, default=2.0, help="[m] past the goal's x")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    labels = args.planners.split(",")
    if len(labels) != 2:
        parser.error(f"--planners takes two labels, got {args.planners!r}")
    seeds = range(args.first, args.first + args.n)
    rows = [{"seed": s, **{p: episode(s, p) for p in labels}} for s in tqdm(seeds, desc="seeds")]
    result = {"env_id": ENV_ID, **summary(rows, *labels, args.ride), "episodes": rows}
    text = json.dumps(result, indent=1) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return 0
    from vo_gym.evaluation.provenance import write_provenance

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ride_along.json").write_text(text)
    write_provenance(
        args.out, "python docs/diagnostics/highway_ride_along.py " + " ".join(argv or sys.argv[1:])
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
