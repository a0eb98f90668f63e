"""The native vector env of ``vo_gym/Crowd-v1``: :class:`CrowdBatchEnv`.

The copies' robots are one numpy batch, as in :class:`envs.vector.VoGymVectorEnv`:
action decoding, the wheel controller or the holonomic robot's commanded velocity, the
twist, observation packing, rewards, termination, CrowdNav's checks (the segment gaps,
the timeout and success tests), the time limit, ``min_gap`` and ``danger``. The people
are per copy, with the single env's own code: each copy's
:class:`envs.motion.crowd.CrowdMotion` (for ORCA people, the copy's own RVO2 simulator,
``pyrvo``) sees its robot and steps, as :meth:`envs.scenarios.crowd.CrowdEnv._move`
steps it. One simulator per copy: a shared one would need the copies apart (which
changes the floats RVO2 computes) or would let the copies' people see each other.

Every step piece of :class:`envs.vector.stepping.BatchStep` that
:class:`envs.scenarios.crowd.CrowdEnv` overrides in its single env is overridden here
the same way, per copy where a reset option may change it (``rules``, ``robot_model``,
``time_limit``, ``discomfort_dist``): the same floats as ``gymnasium.make`` for every
copy (see :mod:`envs.vector`). Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from envs.base import STEP_PIECES, VoGymEnv
from envs.motion.crowd import CrowdMotion
from envs.scenarios.crowd import CrowdEnv, reaches_goal, segment_gaps
from envs.vector.env import VoGymVectorEnv
from envs.vector.stepping import Contacts, Moves, Twist

__all__ = ["CrowdBatchEnv"]

_CROWD_PIECES = (
    *STEP_PIECES,
    "reset",
    "_robot_twist",
    "_crowdnav_checks",
    "_people_gap",
    "_time_limit",
)
"""The step pieces of :class:`CrowdEnv` that :class:`CrowdBatchEnv` repeats."""

_NEAR = 1e-9
"""[m] A CrowdNav success test this close to the threshold is redone by the single
env's own :func:`envs.scenarios.crowd.reaches_goal` (``np.linalg.norm`` may round the
distance otherwise than the batch's ``np.hypot`` does)."""


class CrowdBatchEnv(VoGymVectorEnv):
    """``num_envs`` copies of :class:`envs.scenarios.crowd.CrowdEnv`, stepped as one batch.

    Args:
        env_class: :class:`CrowdEnv` (or a subclass keeping its step pieces).
        num_envs, max_episode_steps, autoreset_mode, render_mode: as
            :class:`envs.vector.VoGymVectorEnv`.
        **overrides: fields of :class:`envs.scenarios.crowd.CrowdConfig`, as
            ``gymnasium.make("vo_gym/Crowd-v1", ...)`` takes them (``robot_model``,
            ``n_people``, ``people``, ``robot_visible``, ``rules``, ...): every field is
            supported, each validated by the single env.

    Raises:
        ValueError: a bad argument, named in the message.
    """

    def __init__(
        self,
        env_class: type[VoGymEnv] = CrowdEnv,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__(
            env_class, num_envs, max_episode_steps, autoreset_mode, render_mode, **overrides
        )
        self._crowd_state(self.num_envs)

    def _crowd_state(self, n: int) -> None:
        """The per-copy arrays of the crowd's rules (loaded by each copy's reset)."""
        self._holonomic = np.zeros(n, dtype=bool)  # robot_model "holonomic"
        self._kinematic = np.zeros(n, dtype=bool)  # rules "crowdnav": no physics
        self._visible = np.zeros(n, dtype=bool)  # the people see the robot
        self._world_heading = np.zeros(n)  # the world's robot angle at reset [rad]
        self._world_cos = np.ones(n)
        self._world_sin = np.zeros(n)
        self._time = np.zeros(n)  # EpisodeState.time: dt added once per step [s]
        self._crowdnav_limit = np.zeros(n)  # time_limit - 1 [s] (CrowdNav's timeout)
        self._own_limit = np.zeros(n)  # CrowdEnv._time_limit() [s] (rules "vo_gym")
        self._discomfort = np.zeros(n)  # discomfort_dist [m]
        self._goal = np.zeros((2, n))  # the layout's goal [m]
        self._command = (np.zeros(n), np.zeros(n))  # this step's velocity command [m/s]
        self._timeout_event = np.zeros(n, dtype=bool)  # CrowdNav's events this step
        self._collision_event = np.zeros(n, dtype=bool)
        self._success_event = np.zeros(n, dtype=bool)
        self._segment_gap = np.full(n, math.inf)  # CrowdNav's smallest gap this step [m]
        self._checked: Contacts = []  # CrowdNav's collision contacts

    @classmethod
    def _refusal(cls, env_class: type[VoGymEnv]) -> str:
        """Why the batch cannot repeat ``env_class``'s step ("" if it can): it repeats
        :class:`CrowdEnv`'s step pieces only."""
        if not issubclass(env_class, CrowdEnv):
            return (
                f"env_class must be CrowdEnv (or a subclass) for the crowd's vector env, "
                f"got {env_class.__name__}; use envs.vector.VoGymVectorEnv for the others"
            )
        changed = [p for p in _CROWD_PIECES if getattr(env_class, p) is not getattr(CrowdEnv, p)]
        if changed:
            return (
                f"{env_class.__name__} changes CrowdEnv's step ({', '.join(changed)}); the "
                "crowd's native vector env repeats CrowdEnv's step only (use "
                "gymnasium.vector.SyncVectorEnv)"
            )
        return ""

    # ------------------------------------------------------------------ reset of one copy

    def _reset_copy(
        self, i: int, seed: int | None, options: dict[str, Any] | None
    ) -> dict[str, Any]:
        """Reset copy ``i`` (its single env's reset) and load its crowd's rules."""
        info = super()._reset_copy(i, seed, options)
        env = self.envs[i]
        assert isinstance(env, CrowdEnv)
        cfg = env.config
        ep = env._episode
        self._holonomic[i] = cfg.robot_model == "holonomic"
        self._kinematic[i] = cfg.rules == "crowdnav"
        self._visible[i] = isinstance(ep.motion, CrowdMotion) and ep.motion.robot_visible
        angle = ep.world.robot_angle
        self._world_heading[i] = angle
        self._world_cos[i], self._world_sin[i] = math.cos(angle), math.sin(angle)
        self._time[i] = ep.time
        self._crowdnav_limit[i] = cfg.time_limit - 1
        self._own_limit[i] = env._time_limit()
        self._discomfort[i] = cfg.discomfort_dist
        self._goal[:, i] = ep.layout.goal
        return info

    # ------------------------------------------------------------------ step pieces

    def _drive(
        self, a: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """CrowdEnv._apply_action: the GBM's wheel controller, or for the holonomic
        robots only the velocity command (their wheels stay as they are). In ``wheels``
        mode the command is the wheels' velocity at the robot's heading, which under
        CrowdNav's rules is not the world's robot angle that moves the robot."""
        holonomic = self._holonomic
        if not holonomic.any():
            command = super()._drive(a, cos_h, sin_h, dt)
            if command is None and self._kinematic.any():
                wx, wy, _ = super()._twist(cos_h, sin_h)  # VoGymEnv._apply_action's
                command = (wx, wy)
            return command
        if holonomic.all():
            vx, vy = self._velocity_command(a)
            command = (vx, vy)
        else:
            wheels = self._wheels[:, holonomic]
            command = super()._drive(a, cos_h, sin_h, dt)
            self._wheels[:, holonomic] = wheels
        assert command is not None  # a holonomic robot takes velocity actions
        self._command = command
        return command

    def _twist(
        self, cos_h: np.ndarray, sin_h: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CrowdEnv._robot_twist: the GBM's twist at the world's robot angle (the start
        heading under CrowdNav's rules, whose world never moves), or the holonomic
        robot's command with no yaw."""
        kinematic = self._kinematic
        if kinematic.any():
            cos_h = np.where(kinematic, self._world_cos, cos_h)
            sin_h = np.where(kinematic, self._world_sin, sin_h)
        wx, wy, w = super()._twist(cos_h, sin_h)
        holonomic = self._holonomic
        if holonomic.any():
            vx, vy = self._command
            wx = np.where(holonomic, vx, wx)
            wy = np.where(holonomic, vy, wy)
            w = np.where(holonomic, 0.0, w)
        return wx, wy, w

    def _before_move(
        self, idx: np.ndarray, velocity: tuple[np.ndarray, np.ndarray], dt: float
    ) -> None:
        """The first half of CrowdEnv._move: the people who see the robot are told its
        position and last velocity; CrowdNav's checks on the state before the move."""
        radius = self._robot.radius
        active = np.zeros(self.num_envs, dtype=bool)
        active[idx] = True
        for i in np.flatnonzero(self._visible & active).tolist():
            motion = self.envs[i]._episode.motion
            assert isinstance(motion, CrowdMotion)
            position = (float(self._x[i]), float(self._y[i]))
            motion.see_robot(position, tuple(self._velocity[:, i].tolist()), radius)
        self._timeout_event[...] = False
        self._collision_event[...] = False
        self._success_event[...] = False
        self._checked = []
        rows = np.flatnonzero(self._kinematic & active)
        if rows.size:
            self._crowdnav_checks(rows, velocity, dt)

    def _crowdnav_checks(
        self, rows: np.ndarray, velocity: tuple[np.ndarray, np.ndarray], dt: float
    ) -> None:
        """CrowdEnv._crowdnav_checks of the copies ``rows`` (CrowdNav's rules), given the
        robots' world velocity (vx, vy) [m/s] this step: their events, smallest segment
        gap [m] and collision contacts."""
        vx, vy = velocity[0][rows], velocity[1][rows]
        x, y = self._x[rows], self._y[rows]
        m, cap = rows.size, self._cap
        rel = self._pos[rows] - np.stack((x, y), axis=-1)[:, None, :]
        rel_v = self._vel[rows] - np.stack((vx, vy), axis=-1)[:, None, :]
        radii = self._radii[rows].reshape(-1)
        gaps = segment_gaps(
            rel.reshape(-1, 2), rel_v.reshape(-1, 2), dt, radii, self._robot.radius
        ).reshape(m, cap)
        gaps = np.where(self._padding[rows] == 0.0, gaps, math.inf)  # a copy's own people
        self._segment_gap[rows] = gaps.min(axis=1)
        hit = gaps < 0.0
        # the success test: np.hypot here, the single env's own test near the threshold
        ex, ey = x + vx * dt, y + vy * dt
        gx, gy = self._goal[0, rows], self._goal[1, rows]
        distance = np.hypot(ex - gx, ey - gy)
        radius = self._robot.radius
        reaching = distance < radius
        for r in np.flatnonzero(np.abs(distance - radius) <= _NEAR).tolist():
            end = (float(ex[r]), float(ey[r]))
            reaching[r] = reaches_goal(end, self._goal[:, rows[r]], radius)
        timeout = self._time[rows] >= self._crowdnav_limit[rows]
        collision = ~timeout & hit.any(axis=1)
        self._timeout_event[rows] = timeout
        self._collision_event[rows] = collision
        self._success_event[rows] = ~timeout & ~collision & reaching
        for r in np.flatnonzero(collision).tolist():
            first = int(np.flatnonzero(hit[r])[0])
            self._checked.append((int(rows[r]), [f"obstacle:{first}"]))

    def _physics(self, idx: np.ndarray, dt: float, twist: Twist, moves: Moves) -> Contacts:
        """The second half of CrowdEnv._move: pymunk's contacts (rules "vo_gym"), or
        CrowdNav's kinematic move with no physics (its checks' contacts); the clock."""
        self._time += dt
        kinematic = self._kinematic
        if not kinematic.any():
            return super()._physics(idx, dt, twist, moves)
        rows = np.flatnonzero(kinematic)
        x, y = self._x[rows], self._y[rows]
        contacts = super()._physics(idx[~kinematic[idx]], dt, twist, moves)
        vx, vy, w = twist
        self._x[rows] = x + vx[rows] * dt
        self._y[rows] = y + vy[rows] * dt
        self._heading[rows] = self._world_heading[rows] + w[rows] * dt
        if self._checked:
            contacts = sorted(contacts + self._checked, key=lambda c: c[0])
        return contacts

    def _reached(self, reached: np.ndarray) -> np.ndarray:
        """CrowdEnv._update_route: CrowdNav's success event under its rules."""
        if not self._kinematic.any():
            return reached
        return np.where(self._kinematic, self._success_event, reached)

    def _timeouts(self, active: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        """CrowdEnv.step's own time limit: CrowdNav's timeout event, or under the
        rules "vo_gym" the clock at ``time_limit``."""
        own = ~self._kinematic & (self._time >= self._own_limit)
        return active & ~terminated & (self._timeout_event | own)

    def _more_info(
        self, infos: dict[str, Any], active: np.ndarray, reached: np.ndarray, collided: np.ndarray
    ) -> None:
        """CrowdEnv._info's ``min_gap`` [m] and ``danger``."""
        if self._kinematic.all():
            gap = self._segment_gap.copy()
        else:
            gap = self._people_gaps()
            if self._kinematic.any():
                gap = np.where(self._kinematic, self._segment_gap, gap)
        quiet = ~(self._timeout_event | self._collision_event | self._success_event)
        danger = active & quiet & ~reached & ~collided & (gap < self._discomfort)
        infos["min_gap"], infos["_min_gap"] = gap, active.copy()
        infos["danger"], infos["_danger"] = danger, active.copy()

    def _people_gaps(self) -> np.ndarray:
        """CrowdEnv._people_gap of every copy: the smallest robot–person surface gap
        now [m] (inf without people)."""
        if not self._cap:
            return np.full(self.num_envs, math.inf)
        pos = self._pos
        dx = pos[:, :, 0] - self._x[:, None]
        dy = pos[:, :, 1] - self._y[:, None]
        gaps = np.hypot(dx, dy) - self._radii - self._robot.radius
        gaps = np.where(self._padding == 0.0, gaps, math.inf)
        return gaps.min(axis=1)
