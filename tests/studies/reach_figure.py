"""Figure: the GBM's one-step reachable set beside the point-mass disc, at rest and at speed.

Run: python tests/studies/reach_figure.py [--out docs/figures/reachable_set.png]

Two panels, world-frame velocity plane [m/s], robot heading 0, default GBMSpec
(1.5 m/s, 1.5 m/s², 3 rad/s), Δt = 0.1 s:

- at rest, wheels at 0 rad;
- at 1.5 m/s, wheels at 30°.

Each shows the GBM's set (:class:`vo_gym.reachable.TranslationReach`, filled), the end
velocities of 3000 random commands run through the env's WheelController (dots: they all
fall inside), VO-MPC's step-1 rows for ``robot_model="gbm"`` (hatched: the convex inner
approximation it plans with) and the point-mass model's disc ‖v − v₀‖ ≤ a·Δt within the
speed limit (dashed). Also printed: the areas [m²/s²] and the largest distance of the
brute-force end velocities to the set.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from planners.vo_mpc import VOMPCConfig
from planners.vo_mpc.problem import build_problem
from planners.vo_mpc.wheels import horizon_frames
from vo_gym.gbm import GBMSpec, GBMState, WheelController
from vo_gym.interface import ControlSpec, parse_observation
from vo_gym.reachable import translation_reach

DT = 0.1
CASES = (("at rest, wheels at 0°", 0.0, 0.0), ("at 1.5 m/s, wheels at 30°", math.radians(30), 1.5))


def _obs(steer: float, speed: float):
    robot = np.zeros(10)
    robot[6:8], robot[8:10] = steer, speed
    robot[2:4] = speed * np.array((math.cos(steer), math.sin(steer)))
    return parse_observation(
        {
            "robot": robot,
            "goal": 10.0 * np.array((math.cos(steer + 0.6), math.sin(steer + 0.6))),
            "obstacles": np.zeros(5),
            "obstacle_mask": np.zeros(1, dtype=np.int8),
            "obstacle_id": -np.ones(1, dtype=np.int32),
        }
    )


def _brute_force(spec: GBMSpec, steer: float, speed: float, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ang = rng.uniform(-math.pi, math.pi, n)
    mag = spec.max_wheel_speed * np.sqrt(rng.uniform(0.0, 1.0, n))
    ends = np.empty((n, 2))
    controller = WheelController(spec)
    for i in range(n):
        state = GBMState(steer_front=steer, steer_rear=steer, speed_front=speed, speed_rear=speed)
        controller.step_world(
            state, (mag[i] * math.cos(ang[i]), mag[i] * math.sin(ang[i])), 0.0, DT
        )
        ends[i] = state.world_velocity(spec)
    return ends


def _mpc_rows_ok(spec: ControlSpec, obs, grid: np.ndarray) -> np.ndarray:
    """Whether each velocity of ``grid`` (M, 2) passes VO-MPC's step-1 gbm rows."""
    problem = build_problem(VOMPCConfig(horizon=1, constraint_slots=0, robot_model="gbm"), spec, DT)
    ideal = obs.goal / np.linalg.norm(obs.goal) * spec.max_speed
    frames = horizon_frames(spec.robot, obs, DT, obs.velocity[None], ideal)
    empty = (np.zeros((0, 1, 2)), np.zeros((0, 1, 2)), np.zeros((0, 1)))
    params = problem.pack(obs.position, obs.velocity, obs.goal, *empty, frames=frames)
    mapped = problem.constraints.map(len(grid))
    g = np.asarray(mapped(ca.DM(grid.T), ca.repmat(ca.DM(params), 1, len(grid))))
    return np.all(g <= problem.ubg[:, None] + 1e-12, axis=0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/figures/reachable_set.png")
    args = parser.parse_args(argv)
    spec = ControlSpec(GBMSpec(), DT)
    robot = spec.robot
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    for ax, (title, steer, speed) in zip(axes, CASES, strict=True):
        reach = translation_reach(robot, 0.0, steer, speed, DT)
        v0 = reach.current()
        half = 0.3 if speed else 0.05
        lo, hi = v0 - half - 0.15, v0 + half + 0.15
        xs, ys = np.linspace(lo[0], hi[0], 241), np.linspace(lo[1], hi[1], 241)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        inside = reach.contains(grid, 1e-12).reshape(len(ys), len(xs))
        ax.contourf(
            xs, ys, inside.astype(float), levels=[0.5, 1.5], colors=["tab:blue"], alpha=0.35
        )
        ok = _mpc_rows_ok(spec, _obs(steer, speed), grid).reshape(len(ys), len(xs))
        ax.contourf(xs, ys, ok.astype(float), levels=[0.5, 1.5], colors="none", hatches=["///"])
        ax.contour(xs, ys, ok.astype(float), levels=[0.5], colors=["tab:green"], linewidths=1)
        ends = _brute_force(robot, steer, speed, 3000, 0)
        gap = float(reach.distance(ends).max())
        ax.plot(ends[:, 0], ends[:, 1], ".", ms=1.5, color="k", alpha=0.5)
        t = np.linspace(0, 2 * math.pi, 400)
        r = spec.max_accel * DT
        disc = v0 + r * np.stack([np.cos(t), np.sin(t)], axis=-1)
        disc = disc[np.hypot(disc[:, 0], disc[:, 1]) <= spec.max_speed + 1e-9]
        ax.plot(disc[:, 0], disc[:, 1], "--", color="tab:red", lw=1.5)
        speed_circle = spec.max_speed * np.stack([np.cos(t), np.sin(t)], axis=-1)
        ax.plot(speed_circle[:, 0], speed_circle[:, 1], ":", color="gray", lw=1)
        ax.plot(*v0, "o", color="k", ms=4)
        cell = (xs[1] - xs[0]) * (ys[1] - ys[0])
        print(
            f"{title}: GBM set {inside.sum() * cell:.4f} m²/s², VO-MPC rows {ok.sum() * cell:.4f},"
            f" point disc {math.pi * r * r:.4f} (before the speed limit); brute force "
            f"{len(ends)} commands, largest distance to the set {gap:.2e} m/s"
        )
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel("v_x [m/s]")
        ax.set_ylabel("v_y [m/s]")
    handles = [
        plt.Rectangle((0, 0), 1, 1, color="tab:blue", alpha=0.35),
        plt.Rectangle((0, 0), 1, 1, facecolor="none", edgecolor="tab:green", hatch="///"),
        plt.Line2D([], [], ls="--", color="tab:red"),
        plt.Line2D([], [], ls="", marker=".", color="k"),
        plt.Line2D([], [], ls=":", color="gray"),
    ]
    labels = [
        "GBM: reachable in one step (0.1 s)",
        "VO-MPC gbm rows (convex inner)",
        "point mass: |v - v0| <= a dt",
        "WheelController, random commands",
        "top speed",
    ]
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 0.97))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
