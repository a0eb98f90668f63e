"""Why VO-MPC's GBM robot collides among people in Crowd-v1: every collision, dissected.

Runs VO-MPC (its defaults, and each ``--variant``'s options) on the crowd-gbm cell
(``vo_gym/Crowd-v1``: 5 ORCA people who do not see the robot, dt 0.25 s, GBM robot of
radius 0.3 m, wheel speed 1.0 m/s, wheel acceleration 1.5 m/s², steering 3 rad/s), one
episode per seed, exactly as ``vo-gym eval --planner vo-mpc --env vo_gym/Crowd-v1`` does
(``env.reset(seed=s)``, ``policy.reset(seed=s)``). For every collision it looks at the
last ``--window`` seconds before the contact, one control step at a time, and records:

- kinematics: the robot's and the hit person's speeds, the gap between their surfaces,
  and the closing speed along the line of centres split into the robot's share
  (v_robot·n) and the person's (−v_person·n), n the unit vector robot → person; summed
  over the window, which of them closed the gap;
- avoidability: the discrete braking distance at the wheels' acceleration limit, and
  whether any *escape* exists: a constant world-velocity command (stop, or 4 speeds ×
  32 directions) that the env's own WheelController (:func:`vo_gym.reachable.realise`)
  flies for ``--escape-horizon`` seconds without touching any person (their true futures)
  or the arena; and the fraction of the GBM's one-step reachable set
  (:func:`vo_gym.reachable.observed_reach`) outside the hit person's true VO^tau
  (tau 3 s, radii summed, no margin), against the point model's disc that VO-MPC plans
  on by default;
- the planner: the solver status, fallback, soft (slack > 0), relaxed and shielded steps
  and the second start's win at that step, whether the hit person held a constraint
  slot, the commanded and the *realised* first velocity (what the wheels reached) and
  whether each was inside the hit person's current uninflated VO (radius + VO-MPC's
  safety margin, as its shield tests), and whether classic VO (point model, as the
  shield and fallback use it, and the GBM's reachable set) had a free velocity;
- the plan's clearance: the smallest gap over the horizon between the planned positions
  and the hit person, against the forecast's inflated disc (what the planner believed)
  and against the person's true future (what would have happened on the plan), both for
  the plan as planned (point model) and as the wheels fly it;
- the forecast: the tracker's error on the hit person at 1 s, at the planner's horizon
  (N·dt = 2.5 s) and at the contact instant, and whether the truth lay inside the
  forecast's inflation (inflated radius − radius); the same for every person not hit,
  over the same windows and over all steps of all episodes (people within 2 m of the
  robot);
- the person's manoeuvre: the change of their true velocity (angle, speed) over the
  window and their largest acceleration, against the other people's.

Each collision is then put in one class (``classify``). People who do not see the robot
move the same whatever it does, so their true futures are recorded at reset from a copy
of the env's crowd model (``forecast_headroom.record_futures``); they are used here only
to measure, never by a planner.

Run: python docs/diagnostics/gbm_crowd_collisions.py [--first 5000] [-n 200]
     [--variant 'k2={"tracker": {"inflation_k": 2.0}}'] [--window 2.0]
     [--escape-horizon 3.0] [--out docs/results/gbm-crowd-collisions]

``--out DIR`` writes ``DIR/collisions.json`` (per configuration: outcomes per seed, the
collisions with their per-step records and class, the class counts and the forecast
baselines; then which default-config collisions each variant removes and keeps, by
class) and appends the command to ``DIR/provenance.json``.
Units: metres, seconds, m/s, radians.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import planners
import vo_gym  # noqa: F401  (registers the ids)
from envs.scenarios.crowd import segment_gaps
from planners.base import ideal_velocity
from planners.vo import VOConfig, in_any_vo, select_velocity
from vo_gym.interface import parse_observation
from vo_gym.reachable import observed_reach, realise

sys.path.insert(0, str(Path(__file__).resolve().parent))
from forecast_headroom import Futures, record_futures

ENV_ID = "vo_gym/Crowd-v1"
ESCAPE_SPEEDS = (0.25, 0.5, 0.75, 1.0)  # [m/s] of the constant escape commands (and 0)
ESCAPE_DIRECTIONS = 32
REACH_GRID = (9, 31)  # signed wheel speeds x wheel angles sampling the GBM's reachable set
NEAR = 2.0  # [m] surface gap within which a person counts for the forecast baseline


# ----------------------------------------------------------------------------- running


def run_episode(env: Any, policy: Any, seed: int) -> dict[str, Any]:
    """One episode with a per-step log: the state before each action, what the planner
    did, and the velocity the robot moved at over the step [SI units]."""
    obs, _ = env.reset(seed=seed)
    futures = record_futures(env)
    policy.reset(seed=seed)
    base = env.unwrapped
    steps: list[dict[str, Any]] = []
    prev = dict(policy.counters)
    while True:
        world = base.world_state()
        parsed = parse_observation(obs)
        action = policy.act(obs)
        debug = policy.debug
        counters = dict(policy.counters)
        delta = {k: counters.get(k, 0) - prev.get(k, 0) for k in counters}
        prev = counters
        f = debug.forecast
        steps.append(
            {
                "time": float(world["time"]),
                "obs": parsed,
                "robot_position": np.array(world["robot_position"]),
                "people_positions": np.array(world["obstacle_positions"]),
                "people_velocities": np.array(world["obstacle_velocities"]),
                "command": np.array(debug.chosen_velocity),
                "plan": None if debug.planned_velocities is None
                else np.array(debug.planned_velocities),
                "planned_positions": None if debug.planned_positions is None
                else np.array(debug.planned_positions),
                "fallback": debug.fallback,
                "slack": float(debug.slack),
                "shielded": bool(debug.shielded),
                "relaxed": bool(debug.relaxed),
                "status": str(policy.last_status),
                "delta": delta,
                "slots": np.array(policy._slot_ids),
                "forecast": None if f is None else {
                    "ids": np.array(f.ids), "positions": np.array(f.positions),
                    "radii": np.array(f.radii), "inflated": np.array(f.inflated_radii),
                    "dt": float(f.dt),
                },
            }
        )  # fmt: skip
        obs, _, terminated, truncated, info = env.step(action)
        steps[-1]["realised"] = np.array(base.world_state()["robot_velocity"])
        if terminated or truncated:
            end = base.world_state()
            return {
                "seed": seed,
                "outcome": str(info["outcome"]),
                "collision_with": str(info.get("collision_with", "")),
                "time": float(end["time"]),
                "steps": steps,
                "futures": futures,
                "counters": counters,
                "end_robot": np.array(end["robot_position"]),
                "end_people": np.array(end["obstacle_positions"]),
                "radii": np.array(end["obstacle_radii"]),
            }


# ----------------------------------------------------------------------------- geometry


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(*v))
    return v / n if n > 1e-12 else np.zeros(2)


def contact_fraction(rel0: np.ndarray, w: np.ndarray, dt: float, reach: float) -> float:
    """The fraction s in [0, 1] of the step at which |rel0 + w·s·dt| first falls to
    ``reach`` [m] (the instant of closest approach if it never does)."""
    a = float(w @ w) * dt * dt
    b = 2.0 * float(rel0 @ w) * dt
    c = float(rel0 @ rel0) - reach * reach
    if c <= 0.0:
        return 0.0
    if a < 1e-15:
        return 1.0
    disc = b * b - 4.0 * a * c
    if disc >= 0.0:
        s = (-b - math.sqrt(disc)) / (2.0 * a)
        if 0.0 <= s <= 1.0:
            return s
    return min(max(-b / (2.0 * a), 0.0), 1.0)


def braking_distance(speed: float, accel: float, dt: float) -> float:
    """Distance [m] the GBM covers braking from wheel speed ``speed`` [m/s]: each step's
    velocity is the wheels' after that step's change of at most accel·dt."""
    d, s = 0.0, abs(speed)
    while s > 1e-9:
        s = max(s - accel * dt, 0.0)
        d += s * dt
    return d


def escape_commands() -> np.ndarray:
    theta = np.arange(ESCAPE_DIRECTIONS) * (2.0 * math.pi / ESCAPE_DIRECTIONS)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return np.concatenate([np.zeros((1, 2)), *(s * ring for s in ESCAPE_SPEEDS)])


def escapes(
    spec: Any,
    obs: Any,
    futures: Futures,
    radii: np.ndarray,
    k: int,
    horizon: int,
    bounds: np.ndarray,
) -> np.ndarray:
    """Which constant commands (rows of :func:`escape_commands`) the WheelController
    flies from step ``k``'s state for ``horizon`` steps without touching a person's true
    future or leaving the arena: bool (C,)."""
    dt = spec.dt
    cmds = escape_commands()
    robot = spec.robot
    steer = (float(obs.steer[0]), float(obs.steer[1]))
    speed = (float(obs.wheel_speed[0]), float(obs.wheel_speed[1]))
    ok = np.ones(len(cmds), dtype=bool)
    last = len(futures.positions) - 2
    for c, cmd in enumerate(cmds):
        vel, _ = realise(robot, obs.heading, steer, speed, dt, np.tile(cmd, (horizon, 1)))
        p = obs.position.copy()
        for m in range(horizon):
            i = min(k + m, last)
            rel = futures.positions[i] - p
            gaps = segment_gaps(rel, futures.velocities[i + 1] - vel[m], dt, radii, robot.radius)
            p = p + vel[m] * dt
            inside = (bounds[0] + robot.radius <= p[0] <= bounds[2] - robot.radius) and (
                bounds[1] + robot.radius <= p[1] <= bounds[3] - robot.radius
            )
            if gaps.min() < 0.0 or not inside:
                ok[c] = False
                break
    return ok


def reach_samples(obs: Any, spec: Any) -> np.ndarray:
    """The GBM's one-step reachable set from ``obs``, sampled (M, 2) [m/s]."""
    return observed_reach(obs, spec).grid(*REACH_GRID)


def point_samples(obs: Any, spec: Any) -> np.ndarray:
    """The point model's reachable disc (VO-MPC's default ``robot_model``), sampled."""
    r = spec.max_velocity_change * np.sqrt(np.linspace(0.0, 1.0, REACH_GRID[0]))
    theta = np.linspace(0.0, 2.0 * math.pi, REACH_GRID[1], endpoint=False)
    disc = (r[:, None, None] * np.stack([np.cos(theta), np.sin(theta)], -1)[None]).reshape(-1, 2)
    v = obs.velocity + disc
    speed = np.hypot(v[:, 0], v[:, 1])
    return v[speed <= spec.max_speed + 1e-9]


def forecast_at(f: dict[str, Any], row: int, ahead: float) -> tuple[np.ndarray, float, float]:
    """Forecast position (2,), inflated radius and radius of track ``row`` ``ahead`` [s]
    from its issue, linearly between the forecast's steps (clamped to its horizon)."""
    x = min(max(ahead / f["dt"], 0.0), f["positions"].shape[1] - 1.0)
    i = min(math.floor(x), f["positions"].shape[1] - 2)
    w = x - i
    pos = (1.0 - w) * f["positions"][row, i] + w * f["positions"][row, i + 1]
    infl = (1.0 - w) * f["inflated"][row, i] + w * f["inflated"][row, i + 1]
    return pos, float(infl), float(f["radii"][row])


def plan_clearance(
    positions: np.ndarray,
    times: np.ndarray,
    f: dict[str, Any],
    row: int,
    futures: Futures,
    ident: int,
    robot_radius: float,
) -> tuple[float, float]:
    """Smallest gap [m] between planned robot positions at ``times`` after now and (i)
    the forecast's inflated disc of track ``row``, (ii) the person's true disc."""  # fmt: skip
    to_forecast, to_truth = math.inf, math.inf
    now = times[0]
    for p, t in zip(positions, times, strict=True):
        fp, infl, radius = forecast_at(f, row, t - now)
        to_forecast = min(to_forecast, math.dist(p, fp) - infl - robot_radius)
        tp, _ = futures.at(np.array([t]), np.array([ident]))
        to_truth = min(to_truth, math.dist(p, tp[0, 0]) - radius - robot_radius)
    return to_forecast, to_truth


# ----------------------------------------------------------------------------- analysis


def analyse_collision(ep: dict[str, Any], spec: Any, args: argparse.Namespace) -> dict[str, Any]:
    """The per-step record of the last ``args.window`` seconds before the contact."""
    steps, futures = ep["steps"], ep["futures"]
    dt = spec.dt
    R = spec.radius
    hit = int(ep["collision_with"].split(":")[1])
    last = steps[-1]
    r_hit = float(ep["radii"][hit])
    rel0 = last["people_positions"][hit] - last["robot_position"]
    w = (ep["end_people"][hit] - last["people_positions"][hit]) / dt - last["realised"]
    s = contact_fraction(rel0, w, dt, R + r_hit)
    t_contact = last["time"] + s * dt
    n_window = round(args.window / dt)
    first = max(0, len(steps) - n_window)
    vo_margin = VOConfig(tau=3.0, safety_margin=0.1)  # as VO-MPC's shield and fallback
    vo_true = VOConfig(tau=3.0, safety_margin=0.0)
    vo_gbm = VOConfig(tau=3.0, safety_margin=0.1, robot_model="gbm")
    horizon = round(args.escape_horizon / dt)
    bounds = np.asarray(steps[0]["obs"].bounds, float)
    rows: list[dict[str, Any]] = []
    robot_share = person_share = 0.0
    for k in range(first, len(steps)):
        st = steps[k]
        obs = st["obs"]
        p, q = st["robot_position"], st["people_positions"][hit]
        v_r = st["realised"]
        v_p = futures.velocities[k + 1][hit]  # the person's velocity over this step
        n = unit(q - p)
        gap = math.dist(p, q) - R - r_hit
        robot_share += float(v_r @ n) * dt
        person_share += float(-v_p @ n) * dt
        one = obs.obstacle_ids == hit
        rel_one = obs.obstacle_positions[one] - obs.position
        vel_one, rad_one = obs.obstacle_velocities[one], obs.obstacle_radii[one]
        gbm_set, point_set = reach_samples(obs, spec), point_samples(obs, spec)
        args_all = (obs.obstacle_positions - obs.position, obs.obstacle_velocities,
                    obs.obstacle_radii)  # fmt: skip
        where = {"position": obs.position, "bounds": obs.bounds}
        ideal = ideal_velocity(obs, spec)
        sel_point = select_velocity(spec, obs.velocity, ideal, *args_all, vo_margin, **where)
        sel_gbm = select_velocity(spec, obs.velocity, ideal, *args_all, vo_gbm, **where,
                                  reach=observed_reach(obs, spec))  # fmt: skip
        esc = escapes(spec, obs, futures, ep["radii"], k, horizon, bounds)
        cmd, real = st["command"], st["realised"]
        both = np.stack([cmd, real])
        inside_hit = in_any_vo(spec, both, rel_one, vel_one, rad_one, vo_margin)
        inside_all = in_any_vo(spec, both, *args_all, vo_margin, **where)
        row: dict[str, Any] = {
            "time": st["time"],
            "to_contact": t_contact - st["time"],
            "gap": gap,
            "robot_speed": float(np.hypot(*v_r)),
            "person_speed": float(np.hypot(*v_p)),
            "robot_closing": float(v_r @ n),
            "person_closing": float(-v_p @ n),
            "braking_distance": braking_distance(float(obs.wheel_speed[0]), spec.max_accel, dt),
            "escape_any": bool(esc.any()),
            "escape_fraction": float(esc.mean()),
            "brake_escapes": bool(esc[0]),
            "gbm_reach_outside_true_vo": float(
                (~in_any_vo(spec, gbm_set, rel_one, vel_one, rad_one, vo_true)).mean()
            ),
            "point_reach_outside_true_vo": float(
                (~in_any_vo(spec, point_set, rel_one, vel_one, rad_one, vo_true)).mean()
            ),
            "vo_point_rav_empty": bool(sel_point.rav_empty),
            "vo_gbm_rav_empty": bool(sel_gbm.rav_empty),
            "command": cmd.tolist(),
            "realised": real.tolist(),
            "command_realised_gap": float(math.dist(cmd, real)),
            "command_in_hit_vo": bool(inside_hit[0]),
            "realised_in_hit_vo": bool(inside_hit[1]),
            "command_in_any_vo": bool(inside_all[0]),
            "realised_in_any_vo": bool(inside_all[1]),
            "fallback": st["fallback"],
            "slack": st["slack"],
            "soft": st["slack"] > 1e-4,
            "relaxed": st["relaxed"],
            "shielded": st["shielded"],
            "second_win": bool(st["delta"].get("second_wins", 0)),
            "status": st["status"],
            "hit_in_slots": bool(hit in set(st["slots"].tolist())),
        }
        f = st["forecast"]
        if f is not None and hit in f["ids"].tolist():
            rowi = f["ids"].tolist().index(hit)
            row |= forecast_errors(f, rowi, hit, st["time"], t_contact, futures)
            times = st["time"] + dt * np.arange(st["plan"].shape[0] + 1)
            row["plan_gap_forecast"], row["plan_gap_truth"] = plan_clearance(
                st["planned_positions"], times, f, rowi, futures, hit, R
            )
            flown, _ = realise(spec.robot, obs.heading, (float(obs.steer[0]), float(obs.steer[1])),
                               (float(obs.wheel_speed[0]), float(obs.wheel_speed[1])), dt,
                               st["plan"])  # fmt: skip
            flown_pos = np.vstack([obs.position, obs.position + dt * np.cumsum(flown, axis=0)])
            row["flown_gap_forecast"], row["flown_gap_truth"] = plan_clearance(
                flown_pos, times, f, rowi, futures, hit, R
            )
        rows.append(row)
    v_start = futures.velocities[first + 1][hit]
    v_end = futures.velocities[len(steps)][hit]
    acc = np.diff(futures.velocities[first + 1 : len(steps) + 1, hit], axis=0) / dt
    others = [j for j in range(futures.positions.shape[1]) if j != hit]
    acc_o = np.diff(futures.velocities[first + 1 : len(steps) + 1][:, others], axis=0) / dt
    return {
        "seed": ep["seed"],
        "person": hit,
        "contact_time": t_contact,
        "robot_speed_at_contact": float(np.hypot(*last["realised"])),
        "person_speed_at_contact": float(np.hypot(*futures.velocities[len(steps)][hit])),
        "closed_by_robot": robot_share,
        "closed_by_person": person_share,
        "person_turn": float(abs(math.remainder(
            math.atan2(v_end[1], v_end[0]) - math.atan2(v_start[1], v_start[0]), math.tau))),
        "person_speed_change": float(np.hypot(*v_end) - np.hypot(*v_start)),
        "person_max_accel": float(np.hypot(acc[:, 0], acc[:, 1]).max()) if len(acc) else 0.0,
        "others_max_accel": float(np.hypot(acc_o[..., 0], acc_o[..., 1]).max(axis=0).mean())
        if len(acc_o) else 0.0,
        "counters": ep["counters"],
        "steps": rows,
        "other_people_errors": window_baseline(ep, first, hit, t_contact),
    }  # fmt: skip


def forecast_errors(
    f: dict[str, Any], row: int, ident: int, now: float, t_contact: float, futures: Futures
) -> dict[str, Any]:
    """Forecast error [m] and coverage of track ``row`` at 1 s, at the horizon and at
    the contact instant (clamped to the horizon)."""
    out: dict[str, Any] = {}
    horizon = f["dt"] * (f["positions"].shape[1] - 1)
    for name, ahead in (("1s", 1.0), ("horizon", horizon), ("contact", t_contact - now)):
        ahead = min(max(ahead, 0.0), horizon)
        fp, infl, radius = forecast_at(f, row, ahead)
        tp, _ = futures.at(np.array([now + ahead]), np.array([ident]))
        err = math.dist(fp, tp[0, 0])
        out[f"err_{name}"] = err
        out[f"inflation_{name}"] = infl - radius
        out[f"covered_{name}"] = bool(err <= infl - radius)
    return out


def window_baseline(ep: dict[str, Any], first: int, hit: int, t_contact: float) -> list[dict]:
    """The same forecast errors for the people not hit, over the collision's window."""
    out = []
    for st in ep["steps"][first:]:
        f = st["forecast"]
        if f is None:
            continue
        for row, ident in enumerate(f["ids"].tolist()):
            if ident != hit:
                e = forecast_errors(f, row, ident, st["time"], t_contact, ep["futures"])
                out.append({k: v for k, v in e.items() if "contact" not in k})
    return out


def population_baseline(ep: dict[str, Any], robot_radius: float) -> list[tuple[float, ...]]:
    """(err 1 s, inflation 1 s, err horizon, inflation horizon) of every tracked person
    within :data:`NEAR` of the robot, over every step of the episode."""
    out = []
    for st in ep["steps"]:
        f = st["forecast"]
        if f is None:
            continue
        for row, ident in enumerate(f["ids"].tolist()):
            gap = math.dist(st["robot_position"], st["people_positions"][ident])
            if gap - robot_radius - f["radii"][row] > NEAR:
                continue
            e = forecast_errors(f, row, ident, st["time"], st["time"], ep["futures"])
            out.append((e["err_1s"], e["inflation_1s"], e["err_horizon"], e["inflation_horizon"]))
    return out


# ----------------------------------------------------------------------------- classes

CLASSES = {
    "trapped": "no escape (no constant command the wheels fly clear of every person's "
    "true future for the escape horizon) at any step of the window: sealed earlier",
    "forecast-miss": "at the first step of the window whose plan, flown on the people's "
    "true motion, hits the person (while an escape still existed), the plan kept clear "
    "of the person's inflated forecast: the planner believed it was clear",
    "tracking": "as forecast-miss, except that the plan was clear of the inflated "
    "forecast only as planned (point model): as the wheels fly it, it was not",
    "accepted-conflict": "at that step the plan itself entered the person's inflated "
    "forecast: the planner knew and found (or accepted) no plan clear of it",
    "safe-plans": "while an escape existed, no plan hit the person on their true motion; "
    "the contact came after the last escape",
}


def doom_step(c: dict[str, Any]) -> dict[str, Any] | None:
    """The first step of the window at which an escape existed and the plan, on the
    people's true futures, comes within contact of the hit person."""
    for s in c["steps"]:
        if s["escape_any"] and s.get("plan_gap_truth", math.inf) < 0.0:
            return s
    return None


def classify(c: dict[str, Any]) -> str:
    """One class per collision (:data:`CLASSES`), read at :func:`doom_step`."""
    if not any(s["escape_any"] for s in c["steps"]):
        return "trapped"
    s = doom_step(c)
    if s is None:
        return "safe-plans"
    if s["plan_gap_forecast"] < 0.0:
        return "accepted-conflict"
    if s["flown_gap_forecast"] < 0.0:
        return "tracking"
    return "forecast-miss"


# ----------------------------------------------------------------------------- summary


def run_config(
    label: str, options: dict[str, Any], seeds: range, args: argparse.Namespace
) -> dict[str, Any]:
    env = gym.make(ENV_ID)
    spec = env.unwrapped.control_spec
    policy = planners.make("vo-mpc", env, **options)
    outcomes: list[list[Any]] = []
    collisions: list[dict[str, Any]] = []
    population: list[tuple[float, ...]] = []
    totals: Counter[str] = Counter()
    future_error = 0.0
    for seed in tqdm(seeds, desc=label):
        ep = run_episode(env, policy, seed)
        outcomes.append([seed, ep["outcome"], ep["time"], ep["collision_with"]])
        totals.update({k: v for k, v in ep["counters"].items() if isinstance(v, int)})
        # the recorded futures must be the people's real motion (they ignore the robot)
        k = len(ep["steps"])
        future_error = max(future_error, float(np.abs(ep["futures"].positions[k]
                                                      - ep["end_people"]).max()))  # fmt: skip
        population += population_baseline(ep, spec.radius)
        if ep["outcome"] == "collision" and ep["collision_with"].startswith("obstacle:"):
            c = analyse_collision(ep, spec, args)
            c["class"] = classify(c)
            collisions.append(c)
        elif ep["outcome"] == "collision":
            hit = ep["collision_with"]
            collisions.append({"seed": seed, "class": "wall", "collision_with": hit})
    env.close()
    pop = np.array(population)
    ok = [o for o in outcomes if o[1] == "success"]
    return {
        "label": label,
        "options": options,
        "success": len(ok) / len(outcomes),
        "collisions": len(collisions),
        "timeouts": sum(o[1] == "timeout" for o in outcomes),
        "mean_time_successes": float(np.mean([o[2] for o in ok])) if ok else None,
        "class_counts": dict(Counter(c["class"] for c in collisions)),
        "counters": dict(totals),
        "futures_check_max_error": future_error,
        "population_forecast": {
            "samples": len(pop),
            "err_1s_median": float(np.median(pop[:, 0])),
            "err_1s_p90": float(np.quantile(pop[:, 0], 0.9)),
            "err_1s_p99": float(np.quantile(pop[:, 0], 0.99)),
            "inflation_1s_median": float(np.median(pop[:, 1])),
            "share_err_1s_above_0.3": float((pop[:, 0] > 0.3).mean()),
            "err_horizon_median": float(np.median(pop[:, 2])),
            "err_horizon_p90": float(np.quantile(pop[:, 2], 0.9)),
            "covered_1s": float((pop[:, 0] <= pop[:, 1]).mean()),
            "covered_horizon": float((pop[:, 2] <= pop[:, 3]).mean()),
        },
        "window_others_forecast": window_summary(collisions),
        "by_class": by_class(collisions),
        "outcomes": outcomes,
        "collision_records": collisions,
    }


def window_summary(collisions: list[dict[str, Any]]) -> dict[str, Any]:
    """Forecast errors of the people not hit, over the collisions' windows, against the
    hit people's over the same steps [m]."""
    others = [e for c in collisions for e in c.get("other_people_errors", [])]
    hit = [s for c in collisions for s in c.get("steps", []) if "err_1s" in s]
    if not others or not hit:
        return {}

    def stats(rows: list[dict[str, Any]]) -> dict[str, float]:
        e1 = np.array([r["err_1s"] for r in rows])
        eh = np.array([r["err_horizon"] for r in rows])
        return {
            "samples": len(rows),
            "err_1s_median": float(np.median(e1)),
            "err_horizon_median": float(np.median(eh)),
            "covered_1s": float(np.mean([r["covered_1s"] for r in rows])),
            "covered_horizon": float(np.mean([r["covered_horizon"] for r in rows])),
        }

    return {"not_hit": stats(others), "hit": stats(hit)}


def by_class(collisions: list[dict[str, Any]]) -> dict[str, Any]:
    """Per class: medians of the collision's numbers, and at its doom step."""
    out: dict[str, Any] = {}
    for name in sorted({c["class"] for c in collisions}):
        rows = [c for c in collisions if c["class"] == name and "steps" in c]
        if not rows:
            out[name] = {"count": sum(c["class"] == name for c in collisions)}
            continue
        dooms = [d for d in (doom_step(c) for c in rows) if d is not None]

        def med(xs: list[float]) -> float | None:
            return float(np.median(xs)) if xs else None

        out[name] = {
            "count": len(rows),
            "robot_speed_at_contact": med([c["robot_speed_at_contact"] for c in rows]),
            "robot_at_full_speed": sum(c["robot_speed_at_contact"] > 0.95 for c in rows),
            "closed_by_robot": med([c["closed_by_robot"] for c in rows]),
            "closed_by_person": med([c["closed_by_person"] for c in rows]),
            "person_max_accel": med([c["person_max_accel"] for c in rows]),
            "others_max_accel": med([c["others_max_accel"] for c in rows]),
            "doom_before_contact": med([d["to_contact"] for d in dooms]),
            "doom_err_1s": med([d["err_1s"] for d in dooms]),
            "doom_inflation_1s": med([d["inflation_1s"] for d in dooms]),
            "doom_err_contact": med([d["err_contact"] for d in dooms]),
            "doom_inflation_contact": med([d["inflation_contact"] for d in dooms]),
            "doom_soft": sum(d["soft"] for d in dooms),
            "doom_vo_gbm_rav_empty": sum(d["vo_gbm_rav_empty"] for d in dooms),
            "doom_brake_escapes": sum(d["brake_escapes"] for d in dooms),
            "doom_escape_fraction": med([d["escape_fraction"] for d in dooms]),
            "steps_rav_empty_and_not_shielded": sum(
                s["vo_gbm_rav_empty"] and not s["shielded"] for c in rows for s in c["steps"]
            ),
            "steps_soft_while_brake_escapes": sum(
                s["soft"] and s["brake_escapes"] for c in rows for s in c["steps"]
            ),
        }
    return out


def summary_line(c: dict[str, Any]) -> dict[str, Any]:
    """The numbers of one collision that the table reads."""
    if "steps" not in c:
        return {"seed": c["seed"], "class": c["class"]}
    s = c["steps"]
    live = [x for x in s if x["escape_any"]]
    last_escape = min((x["to_contact"] for x in live), default=None)
    hit_err = [x.get("err_contact") for x in s if "err_contact" in x]
    doom = doom_step(c)
    return {
        "seed": c["seed"],
        "class": c["class"],
        "person": c["person"],
        "robot_speed_at_contact": round(c["robot_speed_at_contact"], 3),
        "person_speed_at_contact": round(c["person_speed_at_contact"], 3),
        "closed_by_robot": round(c["closed_by_robot"], 3),
        "closed_by_person": round(c["closed_by_person"], 3),
        "last_escape_before_contact": None if last_escape is None else round(last_escape, 2),
        "escape_steps": f"{len(live)}/{len(s)}",
        "soft_steps": sum(x["soft"] for x in s),
        "relaxed_steps": sum(x["relaxed"] for x in s),
        "shielded_steps": sum(x["shielded"] for x in s),
        "fallbacks": sum(bool(x["fallback"]) for x in s),
        "realised_in_hit_vo_steps": sum(x["realised_in_hit_vo"] for x in s),
        "command_in_hit_vo_steps": sum(x["command_in_hit_vo"] for x in s),
        "vo_gbm_rav_empty_steps": sum(x["vo_gbm_rav_empty"] for x in s),
        "vo_point_rav_empty_steps": sum(x["vo_point_rav_empty"] for x in s),
        "min_plan_gap_forecast": round(min(x.get("plan_gap_forecast", math.inf) for x in s), 3),
        "min_plan_gap_truth": round(min(x.get("plan_gap_truth", math.inf) for x in s), 3),
        "min_flown_gap_forecast": round(min(x.get("flown_gap_forecast", math.inf) for x in s), 3),
        "hit_err_contact_max": round(max(hit_err), 3) if hit_err else None,
        "hit_covered_contact_steps": sum(bool(x.get("covered_contact")) for x in s),
        "doom_before_contact": None if doom is None else round(doom["to_contact"], 2),
        "doom_err_contact": None if doom is None else round(doom["err_contact"], 3),
        "doom_inflation_contact": None if doom is None else round(doom["inflation_contact"], 3),
        "doom_err_1s": None if doom is None else round(doom["err_1s"], 3),
        "doom_inflation_1s": None if doom is None else round(doom["inflation_1s"], 3),
        "doom_soft": None if doom is None else doom["soft"],
        "doom_brake_escapes": None if doom is None else doom["brake_escapes"],
        "doom_escape_fraction": None if doom is None else round(doom["escape_fraction"], 2),
        "doom_vo_gbm_rav_empty": None if doom is None else doom["vo_gbm_rav_empty"],
        "person_turn": round(c["person_turn"], 3),
        "person_max_accel": round(c["person_max_accel"], 3),
        "others_max_accel": round(c["others_max_accel"], 3),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--first", type=int, default=5000)
    parser.add_argument("-n", type=int, default=200)
    parser.add_argument("--variant", action="append", default=[],
                        help="LABEL=JSON of VO-MPC options, e.g. "
                        "'k2={\"tracker\": {\"inflation_k\": 2.0}}'")  # fmt: skip
    parser.add_argument("--window", type=float, default=2.0, help="[s] before the contact")
    parser.add_argument("--escape-horizon", type=float, default=3.0, help="[s]")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    configs: list[tuple[str, dict[str, Any]]] = [("defaults", {})]
    for v in args.variant:
        label, _, text = v.partition("=")
        configs.append((label, json.loads(text)))
    seeds = range(args.first, args.first + args.n)
    runs = {label: run_config(label, opts, seeds, args) for label, opts in configs}
    base = {c["seed"]: c["class"] for c in runs["defaults"]["collision_records"]}
    versus: dict[str, Any] = {}
    for label, run in runs.items():
        if label == "defaults":
            continue
        theirs = {c["seed"]: c["class"] for c in run["collision_records"]}
        removed = Counter(base[s] for s in base if s not in theirs)
        kept = Counter(base[s] for s in base if s in theirs)
        new = Counter(theirs[s] for s in theirs if s not in base)
        versus[label] = {
            "removed_by_class": dict(removed), "kept_by_class": dict(kept),
            "new_by_class": dict(new),
            "removed_seeds": sorted(s for s in base if s not in theirs),
            "kept_seeds": sorted(s for s in base if s in theirs),
            "new_seeds": sorted(s for s in theirs if s not in base),
        }  # fmt: skip
    result = {
        "env_id": ENV_ID,
        "seeds": [seeds.start, seeds.stop - 1],
        "window": args.window,
        "escape_horizon": args.escape_horizon,
        "classes": CLASSES,
        "summary": {
            label: {k: v for k, v in run.items() if k not in ("outcomes", "collision_records")}
            | {"table": [summary_line(c) for c in run["collision_records"]]}
            for label, run in runs.items()
        },
        "versus_defaults": versus,
        "runs": runs,
    }
    summary = {"summary": result["summary"], "versus_defaults": versus}
    sys.stdout.write(json.dumps(summary, indent=1, default=_jsonable) + "\n")
    if args.out is not None:
        from vo_gym.evaluation.provenance import write_provenance

        args.out.mkdir(parents=True, exist_ok=True)
        text = json.dumps(result, indent=1, default=_jsonable)
        (args.out / "collisions.json").write_text(text + "\n")
        write_provenance(
            args.out,
            "python docs/diagnostics/gbm_crowd_collisions.py " + " ".join(argv or sys.argv[1:]),
        )
    return 0


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer, np.floating, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


if __name__ == "__main__":
    raise SystemExit(main())
