"""How much of VO-MPC's crowd failures a perfect forecast would remove: an upper bound.

People who do not see the robot (Crowd-v1's default) move the same whatever the robot
does, so their whole trajectories can be recorded at reset, from a copy of the env's own
crowd model. This script then runs VO-MPC (its defaults) on the same seeds three ways:

- ``own``: its own forecast (the tracker's, as shipped);
- ``true-means``: the forecast's means replaced by the people's true future positions and
  velocities, the tracker's covariance and radius inflation kept;
- ``true``: the true means with no uncertainty (zero covariance, no inflation).

The true futures are what no planner may know (the people's intentions); they are used
here only to measure the headroom of forecasting, never by a planner. Each future is read
at the planner's own forecast instants, linearly between the env's steps (exact: a
person moves at one velocity over a step).

Run: python docs/diagnostics/forecast_headroom.py [--first 6400] [-n 200]
     [--robot-model gbm] [--modes own,true-means,true] [--out DIR]

``--out DIR`` writes ``DIR/headroom.json`` (per-seed outcomes and times, the successes,
McNemar's exact test of each mode against ``own`` and the paired time difference on
the common successes) and appends the command to ``DIR/provenance.json``.
Units: metres, seconds.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy import stats
from tqdm import tqdm

import planners
import vo_gym  # noqa: F401  (registers the ids)
from vo_gym.forecasters import Forecast

ENV_ID = "vo_gym/Crowd-v1"
MODES = ("own", "true-means", "true")
HORIZON = 60.0  # [s] recorded beyond the start: past any episode's time limit plus a plan


@dataclasses.dataclass(frozen=True)
class Futures:
    """The people's recorded trajectories: positions and velocities (T+1, n, 2) at the
    instants k*dt after reset [m, m/s]; ``velocities[k]`` is the velocity over the step
    that ends at instant k."""

    dt: float
    positions: np.ndarray
    velocities: np.ndarray

    def at(self, times: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (len(ids), len(times), 2) of people ``ids`` at
        ``times`` [s] after reset; a velocity is the one the person moves at from that
        instant to the env's next step."""
        x = np.asarray(times, float) / self.dt
        i = np.clip(np.floor(x).astype(int), 0, len(self.positions) - 2)
        w = (x - i)[:, None]
        ids = np.asarray(ids, int)
        p0, p1 = self.positions[i][:, ids], self.positions[i + 1][:, ids]
        pos = (p0 * (1.0 - w[:, None]) + p1 * w[:, None]).transpose(1, 0, 2)
        return pos, self.velocities[i + 1][:, ids].transpose(1, 0, 2)


def record_futures(env: Any, seconds: float = HORIZON) -> Futures:
    """Step a copy of ``env``'s crowd model (just reset) for ``seconds``; only valid when
    the people do not see the robot (their motion then ignores it)."""
    base = env.unwrapped
    if getattr(base.config, "robot_visible", False):
        raise ValueError("robot_visible=True: the people react to the robot, no fixed future")
    motion = copy.deepcopy(base._episode.motion)
    dt = base.config.dt
    pos, vel = [np.array(motion.positions)], [np.array(motion.velocities)]
    for _ in range(int(np.ceil(seconds / dt)) + 1):
        motion.step(dt)
        pos.append(np.array(motion.positions))
        vel.append(np.array(motion.velocities))
    return Futures(dt, np.array(pos), np.array(vel))


def true_forecast(forecast: Forecast, now: float, futures: Futures, certain: bool) -> Forecast:
    """``forecast`` with its means replaced by the true futures from time ``now`` [s];
    ``certain``: also no covariance and no radius inflation."""
    if len(forecast.ids) == 0:
        return forecast
    times = now + np.arange(forecast.positions.shape[1]) * forecast.dt
    pos, vel = futures.at(times, forecast.ids)
    if not certain:
        return dataclasses.replace(forecast, positions=pos, velocities=vel)
    n = forecast.sigma.shape[1]
    return dataclasses.replace(
        forecast,
        positions=pos,
        velocities=vel,
        position_cov=np.zeros_like(forecast.position_cov),
        sigma=np.zeros_like(forecast.sigma),
        inflated_radii=np.repeat(forecast.radii[:, None], n, axis=1),
        calibration=np.ones_like(forecast.sigma),
    )


def run(seed: int, mode: str, env_kwargs: dict[str, Any]) -> tuple[str, float]:
    """One episode of VO-MPC (defaults) under ``mode``: (outcome, time [s])."""
    env = gym.make(ENV_ID, **env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy = planners.make("vo-mpc", env)
    policy.reset(seed=seed)
    if mode != "own":
        futures = record_futures(env)
        own = policy.tracker.forecast

        def forecast(n_steps: int, dt: float | None = None) -> Forecast:
            f = own(n_steps, dt=dt)
            return true_forecast(f, env.unwrapped._episode.time, futures, mode == "true")

        policy.tracker.forecast = forecast
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            env.close()
            return str(info["outcome"]), float(env.unwrapped._episode.time)


def compare(outcomes: dict[str, list[tuple[str, float]]]) -> dict[str, Any]:
    """Each mode's success against ``own``: McNemar's exact test on the paired seeds and
    the paired time difference [s] (mean, 95% t half-width) on the common successes."""
    base = outcomes["own"]
    out: dict[str, Any] = {}
    for mode, rows in outcomes.items():
        ok = np.array([o == "success" for o, _ in rows])
        entry: dict[str, Any] = {"success": float(ok.mean()), "episodes": len(rows)}
        if mode != "own":
            ref = np.array([o == "success" for o, _ in base])
            wins, losses = int((ok & ~ref).sum()), int((~ok & ref).sum())
            p = stats.binomtest(wins, wins + losses).pvalue if wins + losses else 1.0
            d = np.array(
                [t - b[1] for (o, t), b in zip(rows, base, strict=True) if o == b[0] == "success"]
            )
            half = float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))
            entry |= {"wins": wins, "losses": losses, "mcnemar_p": float(p)}
            entry |= {"time_diff": float(d.mean()), "time_diff_half": half, "pairs": len(d)}
        out[mode] = entry
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--first", type=int, default=6400)
    parser.add_argument("-n", type=int, default=200)
    parser.add_argument("--robot-model", default="gbm", choices=("gbm", "holonomic"))
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    modes = ["own", *(m for m in args.modes.split(",") if m != "own")]
    if not set(modes) <= set(MODES):
        parser.error(f"--modes: each of {', '.join(MODES)}")
    kwargs = {"robot_model": args.robot_model}
    seeds = range(args.first, args.first + args.n)
    outcomes = {m: [run(s, m, kwargs) for s in tqdm(seeds, desc=m)] for m in modes}
    result = {
        "env_id": ENV_ID,
        "env_kwargs": kwargs,
        "seeds": [seeds.start, seeds.stop - 1],
        "summary": compare(outcomes),
        "outcomes": {m: [list(r) for r in rows] for m, rows in outcomes.items()},
    }
    sys.stdout.write(json.dumps(result["summary"], indent=2) + "\n")
    if args.out is not None:
        from vo_gym.evaluation.provenance import write_provenance

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "headroom.json").write_text(json.dumps(result, indent=1) + "\n")
        write_provenance(
            args.out,
            "python docs/diagnostics/forecast_headroom.py " + " ".join(argv or sys.argv[1:]),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
