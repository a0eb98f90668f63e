"""The native vector env's batched step: :meth:`envs.base.VoGymEnv.step`'s pieces on
every copy's row at once, in numpy.

:class:`BatchStep` is the part of :class:`envs.vector.VoGymVectorEnv` that steps: the
action check and decoding, the wheel controller, the robot's twist, the closed-form
obstacle motions, the route, the observation, rewards, termination, truncation and the
info, each repeating the single env's IEEE operations in its order (see
:mod:`envs.vector`). It reads and writes the per-copy state arrays that
:class:`envs.vector.VoGymVectorEnv` sets up and each copy's reset loads.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from envs.base import _OBS_BOUND
from envs.episode import step_time
from vo_gym.gbm import SPEED_RTOL
from vo_gym.gbm_batch import count_nonzero, math_each

__all__ = ["BatchStep"]

_TERMS = ("progress", "goal", "collision", "time", "smoothness")
"""The reward terms, in the order the single env sums them (the keys of ``info["rewards"]``)."""
_TERM_KEYS = tuple((name, f"_{name}") for name in _TERMS)  # and their masks' keys
_F32_HIGH = np.float32(_OBS_BOUND)
_HIGH = float(_F32_HIGH)  # the bound as a float64, a float32 number
Twist = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Every copy's robot world velocity vx, vy [m/s] and yaw rate [rad/s], each (N,)."""
Moves = tuple[np.ndarray, np.ndarray]
"""Every copy's obstacle positions before and after the step, each (N, cap, 2) [m]."""
Contacts = list[tuple[int, list[str]]]
"""(copy, what its robot touched, in order) for the copies with contacts."""
_F32_LOW = np.float32(-_OBS_BOUND)
_LOW = float(_F32_LOW)
_SPEED_SQ_SLACK = (1.0 + SPEED_RTOL) ** 2  # vo_gym.gbm's slack on the squared top speed


def _operand(x: float, dtype: type = np.float64) -> np.ndarray:
    """``x`` as a read-only 0-d array of ``dtype``: numpy takes it as an operand faster
    than a Python scalar, and computes the same numbers with it (arrays of that dtype)."""
    out = np.array(x, dtype=dtype)
    out.flags.writeable = False
    return out


_ONE, _MINUS_ONE = _operand(1.0), _operand(-1.0)
_ONE_STEP = _operand(1, np.int64)  # a step count's increment
_WALL_ROWS = np.array((0, 0, 1, 1))  # BatchStep._clearance: the pose rows x, x, y, y
_WALL_SIGNS = np.array(((1.0,), (-1.0,), (1.0,), (-1.0,)))  # and the gaps' signs
_WALL_SIGNS.flags.writeable = False
_HIGH_0, _LOW_0 = _operand(_HIGH), _operand(_LOW)  # the bounds, float64 (float32 numbers)
_F32_HIGH_0, _F32_LOW_0 = _operand(_F32_HIGH, np.float32), _operand(_F32_LOW, np.float32)


class BatchStep:
    """The batched step of :class:`envs.vector.VoGymVectorEnv` (a base class of it,
    never used alone): it works on the env's per-copy state arrays."""

    def _actions(self, actions: Any, active: np.ndarray) -> np.ndarray:
        """The actions as a (N, A) float64 array, finite in the active rows.

        Raises:
            ValueError: another shape, non-numeric entries, or NaN/inf in an active row.
        """
        n = self.num_envs
        if type(actions) is np.ndarray and actions.dtype.kind == "f":
            raw = actions
        else:
            try:
                raw = np.asarray(actions)
            except ValueError:  # a ragged nesting
                raw = np.asarray(None)
            if raw.dtype.kind not in "iuf":
                raise ValueError(
                    "actions must be an array of real numbers (not strings, bools, or numbers "
                    f"beyond the float range), got {raw.dtype}"
                )
        if raw.shape != (n, self._n_act):
            raise ValueError(f"actions must have shape ({n}, {self._n_act}), got {raw.shape}")
        a = raw.astype(np.float64)  # exact: every float32 is a float64
        finite = np.isfinite(a)
        if count_nonzero(finite) != finite.size:  # (count_nonzero: the cheapest test)
            bad = ~finite[active].all(axis=1)
            if bad.any():
                i = int(active[np.flatnonzero(bad)[0]])
                raise ValueError(
                    f"actions[{i}] must be finite (no NaN or inf), got {a[i].tolist()}"
                )
        return a

    def _step_active(
        self,
        idx: np.ndarray,
        a: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: dict[str, Any],
    ) -> None:
        """One step of the copies ``idx`` (VoGymEnv.step's pieces, batched).

        The arithmetic runs on every copy's row (fewer numpy calls than picking rows);
        the rows of the other copies (about to be reset) are overwritten by their reset,
        and only the copies ``idx`` touch their physics, motion models and sensors.
        """
        n = self.num_envs
        dt = self._dt
        every = idx.size == n
        if every:
            active = self._all_active  # read-only, all True
        else:
            active = np.zeros(n, dtype=bool)
            active[idx] = True
            a = a.copy()
            a[~active] = 0.0  # the rows of the copies being reset (their actions are ignored)
        a = a.T
        a = np.minimum(np.maximum(a, _MINUS_ONE), _ONE)  # unit_to_velocity's clip (finite actions)
        heading = self._heading
        cos_h, sin_h, _ = self._heading_math(heading)  # math's, where it changed
        # --- apply action (VoGymEnv._apply_action)
        command = self._drive(a, cos_h, sin_h, dt)
        # --- move (VoGymEnv._move)
        wx, wy, w = self._twist(cos_h, sin_h)
        before = self._before  # the obstacles' positions before the step (a kept copy)
        if before.shape != self._pos.shape:
            before = self._before = np.empty_like(self._pos)
        before[...] = self._pos
        self._before_move(idx, (wx, wy), dt)
        after, velocities = self._move_obstacles(idx, dt)
        contacts = self._physics(idx, dt, (wx, wy, w), (before, after))
        velocity_x, velocity_y = self._velocity_rows  # (rows of the observation's columns)
        velocity_x[...] = wx
        velocity_y[...] = wy
        self._yaw_rate[...] = w
        self._steps += _ONE_STEP
        # --- route (VoGymEnv._update_route)
        final = self._final
        switched = None
        if count_nonzero(final) != n:
            final = final.copy()  # before the waypoints advance
            switched = np.zeros(n, dtype=bool)
            for i in (~final & active).nonzero()[0].tolist():
                switched[i] = self._advance_waypoint(i)
        np.subtract(self._observation_views[1], self._waypoint, out=self._offset)  # x - wx, ...
        distance = self._goal_distance(*self._offset_rows)[0].copy()
        reached = self._reached(final & (distance <= self._tolerance))
        # --- observe (VoGymEnv._observe)
        self._write_observation(idx, active, velocities)
        # --- reward terms (VoGymEnv._reward_terms), the rows of one (5, N) table
        terms = self._terms
        progress, goal, collision, _, smoothness = self._term_rows  # row 3: dt, set once
        np.subtract(self._prev_distance, distance, out=progress)
        if switched is not None:
            progress[switched] = 0.0
        self._prev_distance = distance
        last = self._last_cmd
        rows = type(command) is np.ndarray
        if rows:  # the command's (2, N) rows vx, vy: both at once
            change = command - last
            moved = count_nonzero(change)
        else:  # a (vx, vy) pair, or in wheels mode (None) the wheels' velocity
            vx, vy = (wx, wy) if command is None else command
            change = (vx - last[0], vy - last[1])
            moved = count_nonzero(change[0]) or count_nonzero(change[1])
        if moved:
            dx, dy = change.tolist() if rows else (change[0].tolist(), change[1].tolist())
            smoothness[...] = np.fromiter(map(math.hypot, dx, dy), np.float64, n)
        else:  # math.hypot(±0.0, ±0.0) is 0.0
            smoothness[...] = 0.0
        if rows:
            last[...] = command
        else:
            last[0] = vx
            last[1] = vy
        if not every:
            reached &= active
        if contacts:
            collided = np.zeros(n, dtype=bool)
            for i, _ in contacts:
                collided[i] = True
            success = reached & ~collided
            done = collided | reached
        else:  # (the common step: no copy touched anything)
            collided = self._no_contacts  # read-only, all False
            success = reached.copy()  # (handed out in the info)
            done = reached
        goal[...] = success
        collision[...] = collided
        # the single env's sum: ((((0.0 + w0 t0) + w1 t1) + w2 t2) + w3 t3) + w4 t4, which
        # numpy's reduction of five rows adds in that order (its pairwise summation takes
        # blocks of 8 or more; the partial sums are never -0.0, so its own 0.0 start, if
        # any, changes nothing)
        weighted = self._weights * terms
        if every:
            np.add.reduce(weighted, axis=0, initial=0.0, out=rewards)
            terminated[...] = done
        else:
            reward = np.add.reduce(weighted, axis=0, initial=0.0)
            rewards[idx] = reward[idx]
            terminated[idx] = done[idx]
        limit = self.max_episode_steps
        if limit is not None:
            if self._limit_0 != limit:  # (the limit as a 0-d operand, made again if it changes)
                self._limit_0 = np.array(limit)
            np.greater_equal(self._steps, self._limit_0, out=truncated)
            if not every:
                truncated &= active
        timeouts = self._timeouts(active, terminated)
        if timeouts is not None:
            truncated |= timeouts
        # --- info (VoGymEnv._info; a truncation names no outcome, as with gymnasium.make)
        # every key's "_" mask: `active`, a row each of one table
        masks = np.empty((len(_TERMS) + 4, n), dtype=bool)
        masks[...] = active
        values = terms.copy()
        rewards_info: dict[str, Any] = {}
        # (the first five rows of masks: zip stops with _TERM_KEYS)
        for (name, mask_name), value, mask in zip(_TERM_KEYS, values, masks, strict=False):
            rewards_info[name] = value
            rewards_info[mask_name] = mask
        k = len(_TERMS)
        infos["rewards"], infos["_rewards"] = rewards_info, masks[k]
        infos["is_success"], infos["_is_success"] = success, masks[k + 1]
        infos["clearance"], infos["_clearance"] = self._clearance(), masks[k + 2]
        infos["time"], infos["_time"] = self._reported_time(), masks[k + 3]
        self._more_info(infos, active, reached, collided)
        named = terminated if timeouts is None else terminated | timeouts
        if count_nonzero(named):
            ended = named.nonzero()[0]
            outcome = np.full(n, None, dtype=object)
            hit = np.full(n, None, dtype=object)
            first = dict(contacts)
            for i in ended.tolist():
                if not terminated[i]:
                    outcome[i], hit[i] = "timeout", ""  # a scenario's own time limit
                    continue
                outcome[i] = "collision" if collided[i] else "success"
                hit[i] = first[i][0] if collided[i] else ""
            infos["outcome"], infos["_outcome"] = outcome, named.copy()
            infos["collision_with"], infos["_collision_with"] = hit, named.copy()

    # ------------------------------------------------------------------ step pieces
    # (a scenario's vector env overrides these where its single env overrides the
    # matching piece of VoGymEnv's step: envs.vector.crowd)

    def _drive(
        self, a: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | np.ndarray | None:
        """Drive the wheel controller with the clipped actions ``a`` (A, N) for ``dt`` [s]
        (VoGymEnv._apply_action); return the world velocity command (vx, vy) [m/s] (here
        the rows of one (2, N) array), or None in ``wheels`` mode (the command is then
        the wheels' own velocity)."""
        wheels = self._wheels
        if self._mode == "wheels":
            half_pi = 0.5 * math.pi
            vmax = self._robot.max_wheel_speed
            targets = np.stack((a[0] * half_pi, a[1] * half_pi, a[2] * vmax, a[3] * vmax))
            self._controller.step_wheels(wheels, targets, dt)
            return None
        command = self._velocity_command(a)
        yaw = a[2] * self._max_yaw_rate if self._mode == "twist" else None  # None: 0.0
        self._controller.step_world(cos_h, sin_h, wheels, command, yaw, dt)
        return command

    def _velocity_command(self, a: np.ndarray) -> np.ndarray:
        """The world velocity command [m/s] of the clipped actions ``a`` (A, N), a (2, N)
        array of rows vx, vy (the env's own, rewritten at the next step):
        :func:`vo_gym.interface.unit_to_velocity` of rows 0 and 1."""
        ms = self._max_speed_0  # (0-d)
        unit = a if a.shape[0] == 2 else a[0:2]
        command = self._velocity_cmd
        np.multiply(unit, ms, out=command)
        if not count_nonzero(unit):  # every command 0.0 (math.hypot(±0.0, ±0.0) = 0.0 <= ms)
            return command
        speed = np.fromiter(map(math.hypot, *command.tolist()), np.float64, command.shape[1])
        over = speed > ms
        if count_nonzero(over):  # scaled back to ms: (v * ms) / speed, as unit_to_velocity
            np.divide(command * ms, speed, out=command, where=over)
        return command

    def _twist(
        self, cos_h: np.ndarray, sin_h: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robots' world velocity [m/s] and yaw rate [rad/s] during this step, from
        their wheels and the cos and sin of their headings."""
        # vo_gym.gbm_batch.batch_world_twist's operations, front and rear as the rows of one
        # array (1-d rows, and 0-d constants: numpy's cheapest operands)
        steer_rows, speeds = self._wheel_rows  # (views of the wheels' rows)
        sin, cos = self._steer_trig(np.ascontiguousarray(steer_rows))
        # (2, N) work arrays, rows front and rear, and their rows' views (made once)
        across, along, lever, across_f, across_r, along_f, along_r, lever_f, lever_r = (
            self._twist_work
        )
        np.multiply(speeds, sin, out=across)  # speed * sin(steer)
        np.multiply(speeds, cos, out=along)
        half, wheelbase, top_sq = self._twist_constants
        vx = along_f + along_r
        vx *= half  # 0.5 * (sf cos(df) + sr cos(dr))
        np.multiply(across, self._offsets, out=lever)  # b * across front, a * across rear
        vy = lever_f + lever_r
        vy /= wheelbase
        w = across_f - across_r
        w /= wheelbase
        over = (vx * vx + vy * vy > top_sq).nonzero()[0]
        if over.size:
            shrink = self._robot.max_wheel_speed / math_each(math.hypot, vx[over], vy[over])
            vx[over] *= shrink
            vy[over] *= shrink
        return cos_h * vx - sin_h * vy, sin_h * vx + cos_h * vy, w

    def _before_move(
        self, idx: np.ndarray, velocity: tuple[np.ndarray, np.ndarray], dt: float
    ) -> None:
        """Hook before the obstacles of the copies ``idx`` move, given the robots' world
        velocity (vx, vy) [m/s] this step: nothing here."""

    def _physics(self, idx: np.ndarray, dt: float, twist: Twist, moves: Moves) -> Contacts:
        """Step the worlds of the copies ``idx`` by ``dt`` [s] (World.step), the robots
        at ``twist`` and the obstacles from ``moves[0]`` to ``moves[1]``: move the robots
        (their pose arrays, in place) and return their contacts."""
        wx, wy, w = twist
        return self._worlds.step(idx.tolist(), dt, (wx, wy), w, *moves, self._pose)

    def _reached(self, reached: np.ndarray) -> np.ndarray:
        """Which copies reached their goal this step (VoGymEnv._update_route's answer),
        given the goal test within ``goal_tolerance``: that test here."""
        return reached

    def _timeouts(self, active: np.ndarray, terminated: np.ndarray) -> np.ndarray | None:
        """The copies that a time limit of the scenario's own truncates this step (their
        outcome is "timeout"); None: no such limit."""
        return None

    def _more_info(
        self, infos: dict[str, Any], active: np.ndarray, reached: np.ndarray, collided: np.ndarray
    ) -> None:
        """Add a scenario's own step info keys (with their ``_`` masks): none here."""

    def _uniform_copies(self) -> tuple[bool, bool]:
        """(every copy's obstacles move at constant velocity, every copy's sensor packs
        every obstacle noise-free): facts of the episodes, found again after a reset."""
        facts = self._uniform
        if facts is None:
            n = self.num_envs
            facts = self._uniform = (
                count_nonzero(self._kind == 1) == n,
                count_nonzero(self._fast) == n,
            )
        return facts

    def _move_obstacles(self, idx: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the obstacles of every copy by ``dt`` (the closed forms on all rows, the
        other motion models of the copies ``idx`` only); return the new positions and
        velocities (N, cap, 2) [m, m/s], the stored arrays."""
        pos, vel = self._pos, self._vel
        if self._cap == 0:
            self._constant_velocities = False
            return pos, vel
        kind = self._kind
        # the time after the step being taken (MotionModel._advance_clock: 0.0 + k * dt)
        t = (self._steps + _ONE_STEP) * (self._dt_0 if dt == self._dt else dt)  # (0-d: faster)
        if self._uniform_copies()[0]:  # every copy's at constant velocity: no row picking
            np.multiply(self._drift2, t[:, None, None], out=pos)
            pos += self._start2
            # the velocities are every copy's motion._v since its reset: left as they are
            self._constant_velocities = True
            return pos, vel
        self._constant_velocities = False
        cv = kind == 1
        if count_nonzero(cv):
            p = self._drift2 * t[:, None, None]
            p += self._start2
            pos[cv] = p[cv]
            vel[cv] = self._drift2[cv]
        sc = kind == 2
        if count_nonzero(sc):
            tt = t[:, None, None]
            state = self._drift4 * tt
            state += self._start4
            sway = self._omega4 * tt
            sway += self._shift4
            np.sin(sway, out=sway)
            sway *= self._gain4
            state += sway
            pos[sc] = state[sc, :, :2]
            vel[sc] = state[sc, :, 2:]
        others = kind == 0
        if count_nonzero(others):
            for i in np.intersect1d(np.flatnonzero(others), idx).tolist():
                h = int(self._h[i])
                if h:
                    motion = self.envs[i]._episode.motion
                    motion.step(dt)
                    pos[i, :h] = motion.positions
                    vel[i, :h] = motion.velocities
        return pos, vel

    def _advance_waypoint(self, i: int) -> bool:
        """Move copy ``i`` past its waypoints (but the goal) within reach; whether it did
        (EpisodeState.advance_waypoint, with the reach of VoGymEnv._update_route)."""
        cfg = self.envs[i].config
        reach = max(cfg.goal_tolerance, cfg.robot.radius)
        points = self._waypoints[i]
        last = len(points) - 1
        k = int(self._waypoint_index[i])
        x, y = float(self._x[i]), float(self._y[i])
        wx, wy = (float(v) for v in self._waypoint[:, i])
        switched = False
        while k != last and math.hypot(x - wx, y - wy) <= reach:
            k += 1
            wx, wy = points[k].tolist()
            switched = True
        self._waypoint_index[i] = k
        self._waypoint[:, i] = (wx, wy)
        self._final[i] = k == last
        return switched

    def _observation_rows(self, pos: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_write_observation`'s views for the obstacle positions ``pos`` (N, cap,
        2) [m]: their first m = min(cap, K) rows, the observation's position slots (each
        (x, y) pair as one complex64), and a (N, m, 2) scratch table with its pairs as
        complex128."""
        m = min(self._cap, self._k)
        table = self._obs["obstacles"].reshape(self.num_envs, self._k, 5)
        pairs = table[:, :m, 0:4].view(np.complex64)  # (N, m, 2): position, velocity
        scratch = np.empty((self.num_envs, m, 2))
        return pos[:, :m], pairs[:, :, 0], scratch, scratch.view(np.complex128)[:, :, 0]

    def _write_observation(
        self, idx: np.ndarray, active: np.ndarray, velocities: np.ndarray
    ) -> None:
        """Write the copies' observations into the batch (Sensor.observe): every row at
        once where the sensor packs every obstacle in its slot, noise-free; the others
        (of the copies ``idx``) through their own sensors."""
        obs = self._obs
        every_fast = self._uniform_copies()[1]
        # the (10, N) robot columns (the rows of envs.sensing.robot_row), their rows 2-3
        # and 5 the velocity and the yaw rate arrays themselves, and the views they go
        # through (made once)
        xy, pose_xy, remainder, steering, speeds, columns, robot, goal, waypoint = (
            self._observation_views
        )
        steer_rows, speed_rows = self._wheel_rows
        xy[...] = pose_xy
        remainder[...] = self._heading_math(self._heading)[2]  # math.remainder(heading, tau)
        steering[...] = steer_rows  # the steering angles (two row copies: faster than
        speeds[...] = speed_rows  # one transposed copy), then the speeds
        robot[...] = columns  # (the columns' transpose) float32, rounded as astype rounds
        np.minimum(robot, _F32_HIGH_0, out=robot)
        np.maximum(robot, _F32_LOW_0, out=robot)
        goal[...] = waypoint
        cap, k = self._cap, self._k
        if cap:
            m = min(cap, k)
            table = obs["obstacles"].reshape(self.num_envs, k, 5)  # (a view)
            if every_fast:  # every row in place
                # clipped in float64 before the rounding: the same floats, as the bounds
                # are float32 numbers (the rounding is monotonic); each (x, y) pair
                # copied as one complex number, a cast of each part
                positions, slots, clipped, clipped_pairs = self._obs_views(self._pos)
                np.minimum(positions, _HIGH_0, out=clipped)
                np.maximum(clipped, _LOW_0, out=clipped)
                slots[...] = clipped_pairs
                if not self._constant_velocities:  # else as they were: each motion._v
                    pairs = table[:, :m, 0:4].view(np.complex64)
                    clipped = np.minimum(velocities[:, :m], _HIGH_0)
                    np.maximum(clipped, _LOW_0, out=clipped)
                    pairs[:, :, 1] = clipped.view(np.complex128)[:, :, 0]
            else:
                rows = table[:, :m].copy()
                rows[:, :, 0:2] = self._pos[:, :m]
                rows[:, :, 2:4] = velocities[:, :m]
                np.minimum(rows, _F32_HIGH, out=rows)
                np.maximum(rows, _F32_LOW, out=rows)
                fast = self._fast
                table[fast, :m] = rows[fast]
        if every_fast:
            return
        for i in (~self._fast & active).nonzero()[0].tolist():
            ep = self.envs[i]._episode
            h = int(self._h[i])
            single = ep.sensor.observe(
                self._robot_row(i),
                tuple(self._waypoint[:, i].tolist()),
                self._pos[i, :h],
                velocities[i, :h],
            )
            for key in self._obs_keys:
                obs[key][i] = single[key]

    def _robot_row(self, i: int) -> tuple[float, ...]:
        """Copy ``i``'s ``obs["robot"]`` entries as floats (envs.sensing.robot_row)."""
        return (
            float(self._x[i]),
            float(self._y[i]),
            float(self._velocity[0, i]),
            float(self._velocity[1, i]),
            math.remainder(float(self._heading[i]), math.tau),
            float(self._yaw_rate[i]),
            float(self._wheels[0, i]),
            float(self._wheels[2, i]),
            float(self._wheels[1, i]),
            float(self._wheels[3, i]),
        )

    def _reported_time(self) -> np.ndarray:
        """Each copy's ``info["time"]`` [s]: :func:`envs.episode.step_time` of its steps,
        as the single env reports it, read from a table grown as episodes lengthen."""
        try:
            return self._clock[self._steps]
        except IndexError:  # a step count past the table: grow it
            longest = int(self._steps.max(initial=0))
            size = max(2 * self._clock.size, longest + 1)
            self._clock = np.array([step_time(k, self._dt) for k in range(size)])
            return self._clock[self._steps]

    def _clearance_rows(self, pos: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_clearance`'s views for the obstacle positions ``pos`` (N, cap, 2) [m]:
        them as (2, cap, N) rows x, y, the robots' (2, 1, N) positions, and a (2, cap, N)
        scratch table with its two rows."""
        rows = np.empty((2, pos.shape[1], self.num_envs))
        return pos.transpose(2, 1, 0), self._pose[0:2, None, :], rows, rows[0], rows[1]

    def _clearance(self) -> np.ndarray:
        """envs.sensing.clearance of every copy [m] (the same floats)."""
        x, y = self._x, self._y
        radius = self._radius_0  # (0-d)
        # the wall gaps x - x0, -(x - x1), y - y0, -(y - y1): x1 - x but for a zero's
        # sign, which subtracting the radius drops; their least (no NaN: min()'s value)
        gaps = np.subtract(self._pose[_WALL_ROWS], self._walls)
        gaps *= _WALL_SIGNS
        best = np.minimum.reduce(gaps, axis=0) - radius
        if self._cap:
            # the (cap, N) rows of every copy's obstacles, so that the least is a
            # reduction over rows (numpy reduces the inner axis of (N, cap) slowly)
            along, robot_xy, rows, dx, dy = self._clearance_views(self._pos)
            np.subtract(along, robot_xy, out=rows)  # dx, dy
            rows *= rows
            dx += dy
            d = np.sqrt(dx, out=dx)
            offsets = self._clearance_offsets
            if offsets is None:  # (after a reset)
                offsets = self._clearance_offsets = np.ascontiguousarray(
                    (self._padding - self._radii).T
                )
            # d - r + p for the padding p, +0.0 on a copy's obstacle rows, +inf past them: the
            # same as d + (p - r), as d - r is d + -r, never -0.0 (d is at least +0.0)
            d += offsets
            near = np.minimum.reduce(d, axis=0) - radius
            best = np.where(near < best, near, best)
        if self._circles.shape[0]:
            c = self._circles
            d = np.hypot(c[:, 0] - x, c[:, 1] - y) - c[:, 2]
            near = np.minimum.reduce(d, axis=0) - radius
            best = np.where(near < best, near, best)
        return best

    def _observation(self) -> dict[str, np.ndarray]:
        """A copy of the batched observation."""
        return {key: self._obs[key].copy() for key in self._obs_keys}
