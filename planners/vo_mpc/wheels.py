"""VO-MPC's ``robot_model="gbm"``: the GBM's one-step reachable set as convex rows per
step, and the wheel state propagated through the horizon.

One control step moves the GBM's velocity within the annular sector of
:mod:`vo_gym.reachable`: its direction turns by at most Δ = max_steer_rate·Δt about the
wheel axis, its signed speed along the axis changes by at most dv = max_accel·Δt (the wheel
acceleration, :attr:`vo_gym.gbm.GBMSpec.max_accel`).
Step k of the plan gets a *frame* e_k, the unit travel direction of the wheels at the
start of the step (world frame), and four rows, each ≤ 0 [m/s]:

    (A) ‖v_k‖ − e_k·v_{k−1} − dv        speed at most the previous one + dv
    (B) ‖v_{k−1}‖ − e_k·v_k − dv        speed along e_k at least the previous one − dv
    (C±) ±n_k·v_k − tan(Δ)·e_k·v_k      direction within Δ of e_k (n_k ⟂ e_k)

with v_0 the measured velocity and ‖·‖ smoothed as sqrt(‖x‖² + ε²) − ε,
ε = :data:`SPEED_SMOOTHING` (so (A) may exceed the true limit by at most ε). (A) and (B)
are convex (a norm minus a linear term), (C±) linear. When v_{k−1} travels along e_k they
describe an inner approximation of the step's sector: ‖v_k‖ ≤ ‖v_{k−1}‖ + dv because
e_k·v_{k−1} ≤ ‖v_{k−1}‖, and ‖v_k‖ ≥ e_k·v_k ≥ ‖v_{k−1}‖ − dv; of a slow wheel's two
lobes (forward and reversed) only the one along e_k is kept.

**Propagation.** Step 1's frame is exact: the observed wheel axis, signed by the observed
wheel speed. The frames of steps 2..N come from running the env's WheelController
(:func:`vo_gym.reachable.realise`) along the warm start (the previous plan, shifted): an
approximate propagation, exact when the solution stays on the warm start, since the
frame of step k does not move with the solution's own v_{k−1}. Each accepted (or fallback)
plan is then replaced by the velocities the controller really reaches along it
(:func:`realised_plan`), so the executed first velocity is a point of the true reachable
set and the next warm start is a trajectory the robot can fly.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vo_gym.gbm import GBMSpec
from vo_gym.interface import Observation
from vo_gym.reachable import ANGLE_MARGIN, realise

__all__ = [
    "FRAME_HINT_SPEED",
    "SPEED_SMOOTHING",
    "gbm_rows",
    "gbm_warm_start",
    "horizon_frames",
    "realised_plan",
]

SPEED_SMOOTHING = 1e-3
"""[m/s] ε of the smoothed speed sqrt(‖v‖² + ε²) − ε in rows (A) and (B)."""

FRAME_HINT_SPEED = 1e-6
"""[m/s] A warm-start velocity slower than this gives no direction for a slow wheel's lobe;
the ideal velocity does."""


def _half_angle(spec: GBMSpec, step_dt: float) -> float:
    """Δ [rad] of one step, below 90° by :data:`~vo_gym.reachable.ANGLE_MARGIN`."""
    return min(spec.max_steer_rate * step_dt, 0.5 * math.pi - ANGLE_MARGIN)


def gbm_rows(v: ca.SX, v0: ca.SX, frames: ca.SX, spec: GBMSpec, step_dt: float) -> ca.SX:
    """Rows (A), (B), (C+), (C−), each a block of N (4N, 1) [m/s], ≤ 0 when feasible.

    Args:
        v: the planned velocities, 2 x N [m/s].
        v0: the measured velocity (2,) [m/s].
        frames: e_1..e_N, 2 x N unit vectors [-].
        spec: robot limits.
        step_dt: Δt of a planned step [s].
    """
    n = v.shape[1]
    previous = ca.horzcat(v0, v[:, : n - 1])
    normal = ca.vertcat(-frames[1, :], frames[0, :])
    along = ca.sum1(frames * v)
    along_prev = ca.sum1(frames * previous)
    lateral = ca.sum1(normal * v)
    eps = SPEED_SMOOTHING
    speed = ca.sqrt(ca.sum1(v**2) + eps**2) - eps
    speed_prev = ca.sqrt(ca.sum1(previous**2) + eps**2) - eps
    dv = spec.max_accel * step_dt
    slope = math.tan(_half_angle(spec, step_dt))
    rows = [
        speed - along_prev - dv,
        speed_prev - along - dv,
        lateral - slope * along,
        -lateral - slope * along,
    ]
    return ca.vertcat(*[r.T for r in rows])


def horizon_frames(
    spec: GBMSpec, obs: Observation, step_dt: float, warm: np.ndarray, ideal: np.ndarray
) -> np.ndarray:
    """e_1..e_N (N, 2): the travel direction of the wheels at the start of each step.

    The wheel state at step k's start is the observed one (k = 1) or the controller's
    after the warm start's first k−1 velocities. A wheel faster than one step's speed
    change travels along its axis signed by its speed; a slower one may go either way,
    and the lobe toward the warm start's v_k (or, when that is about zero, toward
    ``ideal``) is taken.
    """
    plan = np.asarray(warm, dtype=np.float64).reshape(-1, 2)
    n = len(plan)
    steer = (float(obs.steer[0]), float(obs.steer[1]))
    speed = (float(obs.wheel_speed[0]), float(obs.wheel_speed[1]))
    _, wheels = realise(spec, obs.heading, steer, speed, step_dt, plan[: n - 1])
    angles = np.concatenate([[steer[0]], wheels[:, 0]]) + obs.heading
    speeds = np.concatenate([[speed[0]], wheels[:, 1]])
    axes = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    hints = plan.copy()
    slow_hint = np.hypot(hints[:, 0], hints[:, 1]) <= FRAME_HINT_SPEED
    hints[slow_hint] = np.asarray(ideal, dtype=np.float64).reshape(2)
    dv = spec.max_accel * step_dt
    sign = np.where(np.sum(axes * hints, axis=1) >= 0.0, 1.0, -1.0)
    sign = np.where(speeds > dv, 1.0, np.where(speeds < -dv, -1.0, sign))
    return axes * sign[:, None]


def realised_plan(spec: GBMSpec, obs: Observation, step_dt: float, plan: np.ndarray) -> np.ndarray:
    """The velocities (N, 2) [m/s] the WheelController reaches when ``plan`` (N, 2) is
    commanded step by step from the observed wheel state."""
    steer = (float(obs.steer[0]), float(obs.steer[1]))
    speed = (float(obs.wheel_speed[0]), float(obs.wheel_speed[1]))
    velocities, _ = realise(spec, obs.heading, steer, speed, step_dt, plan)
    return velocities


def gbm_warm_start(
    spec: GBMSpec,
    obs: Observation,
    step_dt: float,
    previous: np.ndarray | None,
    ideal: np.ndarray,
    n: int,
) -> np.ndarray:
    """The warm start (2N,) [m/s]: the ``previous`` plan (N, 2) shifted by one step, else
    the velocities the controller reaches when commanded ``ideal`` N times."""
    if previous is not None:
        return np.vstack([previous[1:], previous[-1:]]).ravel()
    return realised_plan(spec, obs, step_dt, np.tile(ideal, (n, 1))).ravel()
