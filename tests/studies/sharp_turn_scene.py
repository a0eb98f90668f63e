"""The sidestep of SharpTurn-v0 timed: VO and VO-MPC, robot_model point and gbm.

Run: python tests/studies/sharp_turn_scene.py [N] [--out FILE]   (seeds 5000 … 5000+N−1,
N = 200)

The same episodes as the `robot-model` suite's `sharp-turn` cell (reset and planner seeded
alike, seeds from 5000; ``--out`` writes them as JSON lines to compare). Per episode,
from the ground truth: the reveal, the first step at which a wall disc's centre is within
``sensor_range`` of the robot's; the sidestep, the time from the
reveal until the robot's centre is clear of the wall's free end sideways (past
overhang + r + robot radius on the free side); and the lowest speed in between. Printed
per pair (gbm against point): success, and on the seeds where both models clear the end,
the mean sidestep time of each and the paired difference gbm − point with its t 95%
interval [s], beside the open-field 90° turn at 1.5 m/s (GBM 0.6 s, point-mass model
1.41 s; `tests/studies/sharp_turn.py` for the planners' own).
"""

from __future__ import annotations

import json
import math
import sys

import gymnasium as gym
import numpy as np

import planners
import vo_gym  # noqa: F401
from vo_gym.evaluation.stats import paired_difference

ENV_ID = "vo_gym/SharpTurn-v0"
FIRST_SEED = 5000


def episode(env: gym.Env, policy: planners.Planner, seed: int) -> tuple[str, float, float, float]:
    """(outcome, time to goal [s] or NaN, sidestep [s] or NaN, lowest speed on it [m/s])."""
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    w = base.world_state()
    ys, r = w["obstacle_positions"][:, 1], float(w["obstacle_radii"][0])
    (_, y0), (_, y1) = w["bounds"]
    assert np.isclose(ys.min(), y0) != np.isclose(ys.max(), y1)
    side = 1.0 if np.isclose(ys.min(), y0) else -1.0  # the free end's side
    clear = float((side * ys).max()) + r + w["robot_radius"]
    seen_at = done_at = None
    lowest = float("inf")
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        w = base.world_state()
        gap = np.linalg.norm(w["obstacle_positions"] - w["robot_position"], axis=1).min()
        if seen_at is None and gap <= base.config.sensor_range:
            seen_at = w["time"]
        if seen_at is not None and done_at is None:
            lowest = min(lowest, float(np.hypot(*w["robot_velocity"])))
            if side * w["robot_position"][1] >= clear:
                done_at = w["time"]
    outcome = info["outcome"]
    goal_time = w["time"] if outcome == "success" else math.nan
    if done_at is None:
        return outcome, goal_time, math.nan, math.nan
    return outcome, goal_time, done_at - seen_at, lowest


def measure(name: str, model: str, seeds: range) -> dict[int, tuple[str, float, float, float]]:
    """seed -> (outcome, time to goal [s], sidestep [s], lowest speed [m/s])."""
    env = gym.make(ENV_ID)
    policy = planners.make(name, env, robot_model=model)
    out = {seed: episode(env, policy, seed) for seed in seeds}
    env.close()
    return out


def main() -> None:
    args = sys.argv[1:]
    out = None
    if "--out" in args:
        k = args.index("--out")
        out, args = args[k + 1], args[:k] + args[k + 2 :]
    n = int(args[0]) if args else 200
    seeds = range(FIRST_SEED, FIRST_SEED + n)
    rows = []
    for name in ("vo-mpc", "vo"):
        got = {model: measure(name, model, seeds) for model in ("point", "gbm")}
        rows += [{"planner": name, "robot_model": m, "seed": s, "outcome": r[0],
                  "time_to_goal": r[1], "sidestep": r[2], "lowest_speed": r[3]}
                 for m, per in got.items() for s, r in per.items()]  # fmt: skip
        for model, per in got.items():
            ok = sum(r[0] == "success" for r in per.values())
            cleared = [r[2] for r in per.values() if np.isfinite(r[2])]
            mean = f"{np.mean(cleared):.2f} s" if cleared else "–"
            print(f"{name:7s} {model:5s}: success {ok}/{n}, end cleared on {len(cleared)}, "
                  f"sidestep {mean}")  # fmt: skip
        both = [s for s in seeds if np.isfinite(got["point"][s][2] + got["gbm"][s][2])]
        if len(both) >= 2:
            a = np.array([got["gbm"][s][2] for s in both])
            b = np.array([got["point"][s][2] for s in both])
            d = paired_difference(a, b)
            low_g = np.mean([got["gbm"][s][3] for s in both])
            low_p = np.mean([got["point"][s][3] for s in both])
            print(f"{name:7s} sidestep on the {len(both)} seeds both clear: gbm {a.mean():.2f} s,"
                  f" point {b.mean():.2f} s, gbm − point {d.mean:+.3f} [{d.low:+.3f}, "
                  f"{d.high:+.3f}] s; lowest speed gbm {low_g:.2f}, "
                  f"point {low_p:.2f} m/s")  # fmt: skip
        else:
            print(f"{name:7s} sidestep: {len(both)} seeds where both models clear the end")
    if out:
        with open(out, "w", encoding="utf-8") as fh:
            fh.writelines(json.dumps(row) + "\n" for row in rows)


if __name__ == "__main__":
    main()
