"""The issue-19 sharp turn in closed loop: VO and VO-MPC, robot_model point and gbm.

Run: python tests/studies/sharp_turn.py

A GBM robot (default GBMSpec, Δt = 0.1 s) moves at 1.5 m/s along +x, wheels straight;
the goal is 1000 m away along +y, no obstacles, so the right move is a 90° change of
direction at speed. Each planner drives the env's WheelController (and pose integration)
from its own observations. Printed per planner and model: the time until the velocity is
within 0.01 m/s of (0, 1.5) [s] and the lowest speed on the way [m/s]. For reference, the
controller commanded the new velocity outright takes 0.6 s (speed dipping to 1.175 m/s),
the point-mass model's |Δv| = 1.5·√2 m/s at 1.5 m/s² takes 1.41 s.
"""

from __future__ import annotations

import numpy as np

from planners.vo import VOPlanner
from planners.vo_mpc import VOMPCPlanner
from vo_gym.gbm import GBMSpec, GBMState, WheelController, integrate_pose
from vo_gym.interface import ControlSpec, pack_observation

TARGET = np.array((0.0, 1.5))  # [m/s]
ARRIVED = 0.01  # [m/s]
STEPS = 60


def turn(planner: VOPlanner | VOMPCPlanner, spec: ControlSpec) -> tuple[float | None, float]:
    """(time to reach TARGET within ARRIVED [s] or None, lowest speed [m/s])."""
    planner.reset(seed=0)
    state = GBMState(speed_front=1.5, speed_rear=1.5)
    controller = WheelController(spec.robot)
    arrived, lowest = None, float("inf")
    for k in range(STEPS):
        vx, vy = state.world_velocity(spec.robot)
        robot = (state.x, state.y, vx, vy, state.heading, 0.0, state.steer_front,
                 state.steer_rear, state.speed_front, state.speed_rear)  # fmt: skip
        obs = pack_observation(robot, (0.0, 1000.0), np.zeros((0, 5)), [], obstacle_slots=1)
        command = np.asarray(planner.act(obs), dtype=np.float64) * spec.max_speed
        controller.step_world(state, tuple(command), 0.0, spec.dt)
        integrate_pose(state, spec.robot, spec.dt)
        v = np.array(state.world_velocity(spec.robot))
        lowest = min(lowest, float(np.hypot(*v)))
        if arrived is None and np.hypot(*(v - TARGET)) <= ARRIVED:
            arrived = round((k + 1) * spec.dt, 10)
    return arrived, lowest


def main() -> None:
    spec = ControlSpec(GBMSpec(), 0.1, obstacle_slots=1)
    for name, cls in (("vo", VOPlanner), ("vo-mpc", VOMPCPlanner)):
        for model in ("point", "gbm"):
            arrived, lowest = turn(cls(spec, robot_model=model), spec)
            print(f"{name:7s} {model:5s}: within {ARRIVED} m/s of (0, 1.5) after {arrived} s, "
                  f"lowest speed {lowest:.3f} m/s")  # fmt: skip


if __name__ == "__main__":
    main()
