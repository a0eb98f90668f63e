"""The pymunk world: a GBM robot body, kinematic obstacles, static shapes and walls.

The robot is a dynamic body whose velocity is set from the GBM model every control
step; obstacles are kinematic bodies that mirror their motion models; walls and
static obstacles are static shapes. Contacts are detected by pymunk (the robot's
shape is a sensor, so contacts are reported but produce no impulses: an episode
ends at the first contact anyway).

Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from itertools import repeat
from typing import Any

import numpy as np
import pymunk
import pymunk.batch

try:  # pymunk's cffi module: its ffi and lib, which the batched paths call directly
    from pymunk import _chipmunk
except ImportError:  # pragma: no cover (another pymunk)
    _chipmunk = None

__all__ = ["MAX_SUBSTEPS", "World", "WorldBatch", "substeps_for", "wall_substeps"]

ROBOT_TYPE = 1
OBSTACLE_TYPE = 2
STATIC_TYPE = 3
WALL_TYPE = 4

MAX_SUBSTEPS = 10_000
"""Most physics substeps per control step; configs (or recordings) that would need more
to keep every contact are refused, naming the field."""

# Largest fraction of the smallest combined radius that anything may travel,
# relative to the robot, in one physics substep: a disc cannot jump over another,
# and the robot (a disc of its own radius) cannot jump over a wall (no thickness).
TUNNEL_FRACTION = 0.5


# The per-step loops and the placing at reset call the Chipmunk functions that pymunk's
# Body property setters (and Space.reindex_shapes_for_body) call (pymunk's cffi library,
# with each body's handle): the same C calls, without pymunk's generic ``__setattr__``
# hook and the setters' Python frames.
_cp_set_velocity = pymunk.body.lib.cpBodySetVelocity
_cp_set_position = pymunk.body.lib.cpBodySetPosition
_cp_set_angular_velocity = pymunk.body.lib.cpBodySetAngularVelocity
_cp_set_angle = pymunk.body.lib.cpBodySetAngle
_cp_get_position = pymunk.body.lib.cpBodyGetPosition
_cp_get_angle = pymunk.body.lib.cpBodyGetAngle
_cp_reindex_shapes_for_body = pymunk.space.lib.cpSpaceReindexShapesForBody

_UNBUILT = object()


class _BodySetter:
    """Sets one field (velocity or position) of every body of a space in one C call.

    The records are the rows of :attr:`rows` (bodies, 2) [m or m/s], in the space's own
    body order (found at construction); :meth:`apply` hands them to the iterator of
    :func:`pymunk.batch.set_space_bodies`, which calls the Chipmunk setter of the field
    for each body, as the per-body setters would, once per body and without a Python
    call per body. The batch record (pymunk's ``pmBatchedData``) is built once here
    rather than at every call; a pymunk without those internals gets the public function.
    """

    def __init__(
        self, space: pymunk.Space, field: pymunk.batch.BodyFields, rows: np.ndarray, n: int
    ):
        self.rows = rows
        self.robot_row = rows[0]  # the robot's row, set entry by entry
        self.obstacle_rows = rows[1 : n + 1]  # the obstacles' rows, after the robot's
        buffer = pymunk.batch.Buffer()
        buffer.set_float_buf(rows.reshape(-1))
        try:
            ffi, lib = _chipmunk.ffi, _chipmunk.lib
            data = ffi.new("pmBatchedData *")
            data.fields = field.value
            data.floatArray = buffer._float_arr
            data.intArray = buffer._int_arr
            self._call = (
                lib.cpSpaceEachBody,
                space._space,
                ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched"),
                data,
            )
            self._array = buffer._float_arr
        except (ImportError, AttributeError):  # pragma: no cover (another pymunk)
            self._call = None
            self._public = (space, field, buffer)
        self._buffer = buffer  # holds the exported rows

    def apply(self) -> None:
        """Set the field of every body to its row."""
        call = self._call
        if call is None:  # pragma: no cover (another pymunk)
            pymunk.batch.set_space_bodies(*self._public)
            return
        self._array.num = 0  # the iterator reads the records from the start
        call[0](call[1], call[2], call[3])


def _direct_step(space: pymunk.Space) -> Callable[[object, float], None] | None:
    """Chipmunk's ``cpSpaceStep``, when ``space`` is an unthreaded pymunk space with the
    internals :meth:`World._advance` reads around it; None otherwise (then the world
    steps through ``Space.step``)."""
    try:
        lib = _chipmunk.lib
        internals = (space._space, space._bodies_to_check, space._locked)
    except (ImportError, AttributeError):  # pragma: no cover (another pymunk)
        return None
    if space.threaded or internals[2]:  # pragma: no cover (the world never threads)
        return None
    return lib.cpSpaceStep


def wall_substeps(dt: float, robot_speed: float, robot_radius: float) -> int:
    """Substeps per control step so that the robot moves at most ``TUNNEL_FRACTION`` of its
    own radius per substep: enough for a zero-thickness wall to be touched [-].

    Args:
        dt: control period [s].
        robot_speed: the robot's top speed [m/s].
        robot_radius: [m].
    """
    return substeps_for(dt, robot_speed, robot_radius)


def substeps_for(dt: float, max_relative_speed: float, min_combined_radius: float) -> int:
    """Physics substeps per control step so that no relative displacement per substep
    exceeds ``TUNNEL_FRACTION`` of ``min_combined_radius``.

    Args:
        dt: control period [s].
        max_relative_speed: bound on the robot's speed plus the fastest obstacle's [m/s].
        min_combined_radius: smallest robot-plus-obstacle radius [m].

    Returns:
        The count, at least 1. It may exceed :data:`MAX_SUBSTEPS` (the caller refuses
        such a config); a non-finite need gives ``MAX_SUBSTEPS + 1``.
    """
    if max_relative_speed <= 0.0:
        return 1
    need = dt * max_relative_speed / (TUNNEL_FRACTION * min_combined_radius)
    if not math.isfinite(need):
        return MAX_SUBSTEPS + 1
    return max(1, math.ceil(need))


class World:
    """A pymunk space holding the robot, ``n_obstacles`` moving discs, statics and walls.

    Args:
        robot_radius: [m].
        obstacle_radii: (H,) [m].
        bounds: ((xmin, ymin), (xmax, ymax)) of the walled arena [m].
        static_circles: (S, 3) rows of x, y, radius [m] for fixed round obstacles.
    """

    def __init__(
        self,
        robot_radius: float,
        obstacle_radii: np.ndarray,
        bounds: tuple[tuple[float, float], tuple[float, float]],
        static_circles: np.ndarray | None = None,
    ) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.robot_radius = float(robot_radius)
        self.obstacle_radii = np.asarray(obstacle_radii, dtype=np.float64).reshape(-1)
        self.bounds = bounds
        self.static_circles = (
            np.zeros((0, 3)) if static_circles is None else np.asarray(static_circles, float)
        )
        self._labels: dict[pymunk.Shape, str] = {}
        self.contacts: list[str] = []

        # Robot: dynamic body driven by velocity (infinite moment: yaw set directly).
        self.robot = pymunk.Body(1.0, math.inf)
        self.robot_shape = pymunk.Circle(self.robot, self.robot_radius)
        self.robot_shape.sensor = True
        self.robot_shape.collision_type = ROBOT_TYPE
        self.space.add(self.robot, self.robot_shape)
        self._robot_handle = self.robot._body

        # Obstacles: kinematic discs.
        self.obstacles: list[pymunk.Body] = []
        for i, r in enumerate(self.obstacle_radii):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Circle(body, float(r))
            shape.collision_type = OBSTACLE_TYPE
            self.space.add(body, shape)
            self.obstacles.append(body)
            self._labels[shape] = f"obstacle:{i}"
        self._handles = [body._body for body in self.obstacles]  # Chipmunk's cpBody pointers

        # Static obstacles and walls.
        static = self.space.static_body
        for i, (x, y, r) in enumerate(self.static_circles):
            shape = pymunk.Circle(static, float(r), (float(x), float(y)))
            shape.collision_type = STATIC_TYPE
            self.space.add(shape)
            self._labels[shape] = f"static:{i}"
        (x0, y0), (x1, y1) = bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            shape = pymunk.Segment(static, a, b, 0.0)
            shape.collision_type = WALL_TYPE
            self.space.add(shape)
            self._labels[shape] = "wall"

        for other in (OBSTACLE_TYPE, STATIC_TYPE, WALL_TYPE):
            self.space.on_collision(ROBOT_TYPE, other, begin=self._on_contact)
        self._batch: Any = _UNBUILT  # _batch_setters(), made at the first step needing it
        self._shape = (len(self.obstacles), 2)
        self._dt, self._inv_dt = math.nan, np.array(math.nan)  # 1 / dt, set at a step
        self._cp_step = _direct_step(self.space)

    def in_body_order(self, ids: list[int]) -> bool:
        """Whether there are obstacles and the body ids ``ids`` (the space's order)
        list the robot, then the obstacles in order."""
        expected = [self.robot.id] + [body.id for body in self.obstacles]
        return bool(self.obstacles) and ids[: len(expected)] == expected

    def _batch_setters(self) -> tuple[_BodySetter, _BodySetter] | None:
        """The velocity and position setters of all bodies at once, or None when the
        space does not list the robot first and the obstacles next, in order (then
        :meth:`step` sets the bodies one by one)."""
        fields = pymunk.batch.BodyFields
        found = pymunk.batch.Buffer()
        flags = fields.BODY_ID | fields.POSITION | fields.VELOCITY
        pymunk.batch.get_space_bodies(self.space, flags, found)
        ids = list(memoryview(found.int_buf()).cast("P"))
        if not self.in_body_order(ids):
            return None
        layout = pymunk.batch.get_body_layout(flags)
        records = np.frombuffer(found.float_buf(), dtype=np.float64)
        records = records.reshape(len(ids), layout.float_stride)
        p0, v0 = layout[fields.POSITION][0], layout[fields.VELOCITY][0]
        # the rows of the other bodies (the static body) keep their current values
        n = len(self.obstacles)
        velocity = _BodySetter(self.space, fields.VELOCITY, records[:, v0 : v0 + 2].copy(), n)
        position = _BodySetter(self.space, fields.POSITION, records[:, p0 : p0 + 2].copy(), n)
        return velocity, position

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        other = b if a is self.robot_shape else a
        self.contacts.append(self._labels.get(other, "unknown"))

    def place_robot(self, position: Sequence[float], heading: float) -> None:
        """Put the robot at ``position`` [m] with ``heading`` [rad], at rest."""
        robot = self._robot_handle  # (pymunk's setters' C calls, in their order)
        _cp_set_position(robot, (float(position[0]), float(position[1])))
        _cp_set_angle(robot, float(heading))
        _cp_set_velocity(robot, (0.0, 0.0))
        _cp_set_angular_velocity(robot, 0.0)
        _cp_reindex_shapes_for_body(self.space._space, robot)

    def place_obstacles(self, positions: np.ndarray) -> None:
        """Put the obstacles at ``positions`` (H, 2) [m], at rest."""
        space = self.space._space  # (pymunk's setters' C calls, in their order)
        for body, (x, y) in zip(self._handles, positions.tolist(), strict=True):
            _cp_set_position(body, (x, y))
            _cp_set_velocity(body, (0.0, 0.0))
            _cp_reindex_shapes_for_body(space, body)

    def step(
        self,
        dt: float,
        substeps: int,
        robot_velocity: tuple[float, float],
        robot_yaw_rate: float,
        obstacles_now: np.ndarray,
        obstacles_next: np.ndarray,
    ) -> list[str]:
        """Advance by ``dt`` [s] in ``substeps`` pymunk steps; return what the robot touched.

        Obstacles move on the straight segment from ``obstacles_now`` to
        ``obstacles_next`` (H, 2) [m] during the step and are snapped onto
        ``obstacles_next`` at its end, so the physics never drifts from the motion
        models. The robot moves at ``robot_velocity`` [m/s] and ``robot_yaw_rate``
        [rad/s].
        """
        self.contacts = []
        robot = self._robot_handle
        _cp_set_angular_velocity(robot, robot_yaw_rate)
        batch = self._batch
        if batch is _UNBUILT:
            batch = self._batch = self._batch_setters()
        shape = self._shape
        n = shape[0]
        if n and (obstacles_now.shape != shape or obstacles_next.shape != shape):
            raise ValueError(f"obstacles must have shape ({n}, 2)")
        if batch is not None:  # every body's velocity in one call, the robot's in row 0
            velocity, position = batch
            row = velocity.robot_row
            row[0], row[1] = robot_velocity
            if dt != self._dt:
                self._dt = dt
                self._inv_dt = np.array(1.0 / dt)  # 0-d: the cheapest operand, same float
            out = velocity.obstacle_rows
            np.subtract(obstacles_next, obstacles_now, out=out)
            np.multiply(out, self._inv_dt, out=out)
            velocity.apply()
        else:
            _cp_set_velocity(robot, robot_velocity)
            if n:
                vel = ((obstacles_next - obstacles_now) * (1.0 / dt)).tolist()
                list(map(_cp_set_velocity, self._handles, vel))  # in order, no Python loop
        self._advance(dt / substeps, substeps)
        if batch is not None:  # the robot's row: where it is (set to itself)
            p = _cp_get_position(robot)
            row = position.robot_row
            row[0], row[1] = p.x, p.y
            position.obstacle_rows[...] = obstacles_next
            position.apply()
        elif n:
            list(map(_cp_set_position, self._handles, obstacles_next.tolist()))
        return self.contacts

    def _advance(self, h: float, substeps: int) -> None:
        """``substeps`` physics steps of ``h`` [s]: pymunk's ``Space.step``, or Chipmunk's
        ``cpSpaceStep`` called directly once pymunk has nothing of its own to do around it.

        ``Space.step`` checks the bodies added since its last call (their masses), locks
        the space against additions and removals for the step, calls ``cpSpaceStep``,
        then carries out the additions, removals and post-step callbacks queued during
        it. The only Python code that runs during this world's steps is the contact
        callback, which records a label and queues nothing; so once no added body is
        left to check, the direct call (with the space locked around it, as pymunk does)
        is the same physics, the same contacts, in the same order.
        """
        space = self.space
        cp_step = self._cp_step
        if cp_step is None or space._bodies_to_check:
            for _ in range(substeps):
                space.step(h)
            return
        handle = space._space
        space._locked = True
        try:
            for _ in range(substeps):
                cp_step(handle, h)
        finally:
            space._locked = False

    def overlapping(self) -> list[str]:
        """Labels of the shapes the robot overlaps right now (a direct query)."""
        hits = self.space.shape_query(self.robot_shape)
        return [self._labels.get(h.shape, "unknown") for h in hits if h.shape in self._labels]

    @property
    def robot_pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad, unwrapped])."""
        p = _cp_get_position(self._robot_handle)
        return p.x, p.y, _cp_get_angle(self._robot_handle)

    @property
    def robot_angle(self) -> float:
        """The robot body's heading [rad, unwrapped]."""
        return _cp_get_angle(self._robot_handle)

    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The arena's wall segments [m]."""
        (x0, y0), (x1, y1) = self.bounds
        c = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        return list(zip(c, c[1:] + c[:1], strict=True))


_ZERO = np.array(0.0)  # a 0-d operand: numpy takes it faster than a Python float
_ZERO.flags.writeable = False


def _float_records(n: int) -> tuple[Any, np.ndarray | None]:
    """``n`` Chipmunk float-array records (pymunk's ``pmFloatArray``) in one C array,
    and a numpy view of their read indices (``num``), or (None, None) for a pymunk
    without those internals (then every copy steps on its own)."""
    try:
        ffi = _chipmunk.ffi
        records = ffi.new("pmFloatArray[]", n)
        size, at = ffi.sizeof("pmFloatArray"), ffi.offsetof("pmFloatArray", "num")
        if ffi.sizeof("int") != 4 or size % 4 or at % 4:  # pragma: no cover (another ABI)
            return None, None
        words = np.frombuffer(ffi.buffer(records), dtype=np.int32).reshape(n, size // 4)
        return records, words[:, at // 4]
    except (ImportError, AttributeError, TypeError):  # pragma: no cover (another pymunk)
        return None, None


def _pairs(xy: np.ndarray) -> np.ndarray:
    """The (..., 2) float64 array ``xy``, its last axis contiguous, as a (...) complex128
    view of its pairs: a copy between two such views copies the pairs' bits (one
    element per pair, where numpy copies a 2-long inner axis slowly)."""
    return xy.view(np.complex128)[..., 0]


class _Contacts(list):
    """A bound world's contact labels (:attr:`World.contacts`), which also log the copy's
    index in the batch's shared list at each contact, so that a batch step finds the
    copies with contacts without looking at every world."""

    __slots__ = ("_copy", "_log")

    def __init__(self, log: list[int], copy: int) -> None:
        super().__init__()
        self._log = log
        self._copy = copy

    def append(self, label: str) -> None:
        """Add ``label`` and log the copy."""
        super().append(label)
        self._log.append(self._copy)


class WorldBatch:
    """The worlds of N copies of an env, stepped as :meth:`World.step` steps each one.

    One pymunk space per copy (shared spaces would need the copies apart, which changes
    their floats, or overlapping and filtered, which costs more: ``bench_vector.py
    --spaces``). What is per body is batched: the position, velocity and angular
    velocity rows of every copy's bodies (robot, obstacles, then the static body, in the
    space's body order) live in one (N, rows, 5) array, written in numpy for all copies
    at once and handed to each space in one Chipmunk call; per copy remain that call and
    the physics steps.

    Two facts make it :meth:`World.step`'s physics, bit for bit:

    - World.step snaps the obstacles onto their next positions after its physics steps;
      here they are set to the same positions before the next step, in the same call
      as the velocities (nothing reads the space in between, and a position set does
      not depend on the velocity).
    - The robot is a sensor disc that no impulse moves, of infinite moment, in a space
      without gravity or damping: each Chipmunk step (``cpBodyUpdatePosition`` before
      ``cpBodyUpdateVelocity``, which adds ``0.0``) moves it to ``p + (v + 0.0) * h``
      and turns it to ``a + (w + 0.0) * h``. Its pose is computed so for all copies in
      numpy, not read back copy by copy (and set back as the robot's own position,
      which World.step does too).

    Args:
        n: the number of copies.
    """

    _FIELDS = (
        pymunk.batch.BodyFields.POSITION
        | pymunk.batch.BodyFields.VELOCITY
        | pymunk.batch.BodyFields.ANGULAR_VELOCITY
    )

    def __init__(self, n: int) -> None:
        self.n = n
        layout = pymunk.batch.get_body_layout(self._FIELDS)
        fields = pymunk.batch.BodyFields
        self._stride = layout.float_stride
        self._p = layout[fields.POSITION][0]  # column of x (y follows) [m]
        self._v = layout[fields.VELOCITY][0]  # column of vx (vy follows) [m/s]
        self._w = layout[fields.ANGULAR_VELOCITY][0]  # column of ω [rad/s]
        self._rows = np.zeros((n, 2, self._stride))
        self._twist = np.zeros((3, n))  # a step's robot velocities and yaw rates
        self._twist_rows = tuple(self._twist)  # its rows' views, made once
        self._packed = (self._p, self._v, self._w) == (0, 2, 4)  # a record's x y vx vy w
        # (rows, pose, then the views step() writes the robots' records through): made
        # again when the rows grow or another pose array comes
        self._robot_views: tuple[np.ndarray, ...] | None = None
        self._substeps = np.ones(n, dtype=np.int64)
        self._uniform: int | None = 1  # every copy's substeps, when they are all alike
        self._held: list[tuple[object, ...] | None] = [None] * n
        # per copy, what step() calls: the body setter's float array, cpSpaceEachBody and
        # its arguments, cpSpaceStep, the space, the world and its substeps (None: a
        # world that World.step steps)
        self._calls: list[tuple[Any, ...] | None] = [None] * n
        self._fresh: set[int] = set()  # copies whose space has bodies to check (pymunk's step)
        # the direct path's calls, when every copy has obstacles and one substep (no body
        # to check, one cpSpaceStep): cpSpaceEachBody, the body setter's iterator and
        # cpSpaceStep, each copy's space handle, batched-data record and space; None
        # until a step finds so, and after a bind
        self._every: tuple[Any, ...] | None = None
        self._touched: list[int] = []  # the copies whose robot touched something this step
        # each copy's float-array record for the direct path (Chipmunk's pmFloatArray: a
        # read index, a size and the copy's rows), all in one C array, so that a step
        # rewinds every copy's read index by one numpy write (_BodySetter.apply rewinds one)
        self._records, self._reads = _float_records(n)
        self._data: list[Any] = [None] * n  # each copy's pmBatchedData over its record
        # (obstacle rows, dt, 1 / dt as a 0-d array, the rows' velocity columns and their
        # position pairs): step()'s views, made again when the rows grow
        self._obstacle_views: tuple[Any, ...] | None = None
        self._now: list[Any] = [None, None]  # the last obstacles_now of step() and its pairs
        self._substep: list[Any] = [None, None]  # _move_robots's (dt, substeps) and h, 0-d

    def bind(self, i: int, world: World, substeps: int) -> None:
        """Make ``world`` copy ``i``'s, stepped in ``substeps`` substeps per step."""
        self._substeps[i] = substeps
        self._uniform = None  # found again at the next step
        self._every = None
        self._fresh.discard(i)
        found = pymunk.batch.Buffer()
        batched = bool(world.obstacles) and world._cp_step is not None
        if batched:  # (BODY_ID fills the int buffer only)
            fields = self._FIELDS | pymunk.batch.BodyFields.BODY_ID
            pymunk.batch.get_space_bodies(world.space, fields, found)
            batched = world.in_body_order(list(memoryview(found.int_buf()).cast("P")))
        if not batched:  # World.step steps it
            self._held[i] = (world, substeps, None)
            self._calls[i] = None
            return
        records = np.frombuffer(found.float_buf(), dtype=np.float64).reshape(-1, self._stride)
        rows = records.shape[0]
        if rows > self._rows.shape[1]:
            grown = np.zeros((self.n, rows, self._stride))
            grown[:, : self._rows.shape[1]] = self._rows
            self._rows = grown
            self._obstacle_views = None
            for j, held in enumerate(self._held):  # their setters export the old array
                if held is not None and held[2] is not None and j != i:
                    self.bind(j, held[0], held[1])
        self._rows[i] = 0.0
        self._rows[i, :rows] = records
        setter = _BodySetter(world.space, self._FIELDS, self._rows[i, :rows], len(world.obstacles))
        if setter._call is None:  # pragma: no cover (another pymunk)
            self._held[i] = (world, substeps, None)
            self._calls[i] = None
            return
        each_body, handle, iterator, data = setter._call
        call = (setter._array, each_body, handle, iterator, data, world._cp_step, world.space)
        if self._records is not None:  # the direct path's record: the same rows
            ffi = _chipmunk.ffi
            record = self._records[i]
            record.arr, record.max, record.num = setter._array.arr, setter._array.max, 0
            own = ffi.new("pmBatchedData *")
            own.fields, own.intArray = data.fields, data.intArray
            own.floatArray = ffi.addressof(self._records, i)
            self._data[i] = own
        self._held[i] = (world, substeps, (*call, world, substeps, setter))
        self._calls[i] = (*call, world, substeps)
        world.contacts = _Contacts(self._touched, i)
        if world.space._bodies_to_check:
            self._fresh.add(i)

    def step(
        self,
        idx: list[int],
        dt: float,
        robot_velocity: tuple[np.ndarray, np.ndarray],
        robot_yaw_rate: np.ndarray,
        obstacles_now: np.ndarray,
        obstacles_next: np.ndarray,
        pose: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> list[tuple[int, list[str]]]:
        """:meth:`World.step` of the copies ``idx``; the others' worlds do not move.

        Args:
            idx: the copies to step.
            dt: the control period [s].
            robot_velocity: (vx, vy), each (N,), every copy's robot velocity [m/s].
            robot_yaw_rate: (N,) [rad/s].
            obstacles_now, obstacles_next: (N, cap, 2) obstacle positions [m] before and
                after the step; a copy's rows past its own obstacles are zeros.
            pose: (x [m], y [m], heading [rad]) arrays (N,), or those rows of one
                (3, N) array, the robots' poses before the step, moved in place to after
                it (every copy's row: the rows of the copies not in ``idx`` are left to
                their caller).

        Returns:
            (copy, what its robot touched, in order) for the copies with contacts.
        """
        cap = obstacles_now.shape[1]
        rows = self._rows
        p, v, w = self._p, self._v, self._w
        xs, ys, hs = pose
        vx, vy = robot_velocity
        if cap:  # the obstacles: World.step's velocities, and its snap of the last step
            views = self._obstacle_views
            if views is None or views[0] != cap or views[1] != dt:
                # World.step's factor 1 / dt, the obstacle rows' velocity columns and
                # their position columns, each (x, y) pair one complex number (the same
                # bits copied in fewer steps)
                views = self._obstacle_views = (
                    cap,
                    dt,
                    np.array(1.0 / dt),
                    rows[:, 1 : cap + 1, v : v + 2],
                    _pairs(rows[:, 1 : cap + 1, p : p + 2]),
                )
            inv_dt, velocities, positions = views[2:5]
            vel = np.subtract(obstacles_next, obstacles_now)
            np.multiply(vel, inv_dt, out=velocities)  # (next - now) * (1 / dt), into the rows
            now = self._now  # (the last contiguous positions array and its pairs' view)
            if now[0] is obstacles_now:
                pairs = now[1]
            else:
                pairs = _pairs(np.ascontiguousarray(obstacles_now))
                if obstacles_now.flags.c_contiguous:  # (a view of it, not a copy: kept)
                    now[:] = obstacles_now, pairs
            positions[...] = pairs
        twist = self._twist  # the robots' (vx, vy, w) rows
        twist_x, twist_y, twist_w = self._twist_rows
        twist_x[...] = vx
        twist_y[...] = vy
        twist_w[...] = robot_yaw_rate
        # the robot: its own position, its velocity and yaw rate
        if self._packed and isinstance(pose, np.ndarray):  # columns x y vx vy w
            views = self._robot_views
            if views is None or views[0] is not rows or views[1] is not pose:
                views = self._robot_views = (
                    rows,
                    pose,
                    rows[:, 0, 0:2],
                    pose[0:2].T,
                    rows[:, 0, 2:5],
                    twist.T,
                )
            robot_xy, pose_xy, robot_twist, twist_rows = views[2:]
            robot_xy[...] = pose_xy
            robot_twist[...] = twist_rows
        else:
            rows[:, 0, p] = xs
            rows[:, 0, p + 1] = ys
            rows[:, 0, v] = vx
            rows[:, 0, v + 1] = vy
            rows[:, 0, w] = robot_yaw_rate
        touched = self._touched  # the worlds' contact lists log their copy here
        touched.clear()
        plain = self._steps(idx, dt)
        contacts: list[tuple[int, list[str]]] = []
        if touched:
            held = self._held
            for i in sorted(set(touched)):
                world = held[i][0]
                contacts.append((i, list(world.contacts)))
                world.contacts = _Contacts(touched, i)
        self._move_robots(dt, pose, twist)
        held = self._held
        for i in plain:  # World.step of a world without obstacles
            world, substeps, _ = held[i]
            velocity = (float(vx[i]), float(vy[i]))
            none = obstacles_now[i, :0]
            hit = world.step(dt, substeps, velocity, float(robot_yaw_rate[i]), none, none)
            if hit:
                contacts.append((i, list(hit)))
            xs[i], ys[i], hs[i] = world.robot_pose
        if plain and contacts:
            contacts.sort(key=lambda c: c[0])
        return contacts

    def _steps(self, idx: list[int], dt: float) -> list[int]:
        """The physics of the copies ``idx`` whose worlds have obstacles (their rows
        handed over in one call each, then their Chipmunk steps, as World.step makes
        them); return the other copies of ``idx``, which World.step steps."""
        calls = self._calls
        fresh = self._fresh
        every = None
        if len(idx) == self.n and not fresh and self._records is not None:
            every = self._every
            if every is None and all(c is not None and c[8] == 1 for c in calls):
                every = self._every = self._direct_calls()
        if every is not None:  # every copy on the direct path (World._advance's)
            each_body, iterator, cp_step, handles, data, spaces = every
            n = self.n
            # each copy's bodies set from its rows (_BodySetter.apply, the read index
            # rewound), then each copy's physics step in its locked space; the copies'
            # spaces are apart, so setting all before stepping any is the same physics
            self._reads[...] = 0
            deque(map(each_body, handles, repeat(iterator, n), data), maxlen=0)
            for space in spaces:
                space._locked = True
            deque(map(cp_step, handles, repeat(dt, n)), maxlen=0)  # dt / 1 is dt
            for space in spaces:
                space._locked = False
            return []
        plain: list[int] = []
        for i in idx:
            call = calls[i]
            if call is None:
                plain.append(i)
                continue
            array, each_body, handle, iterator, data, cp_step, space, world, substeps = call
            array.num = 0
            each_body(handle, iterator, data)
            if i in fresh:  # the first step after a reset: pymunk's own step
                world._advance(dt / substeps, substeps)
                if not space._bodies_to_check:
                    fresh.discard(i)
            elif substeps == 1:
                space._locked = True
                cp_step(handle, dt)
                space._locked = False
            else:
                h = dt / substeps
                space._locked = True
                try:
                    for _ in range(substeps):
                        cp_step(handle, h)
                finally:
                    space._locked = False
        return plain

    def _direct_calls(self) -> tuple[Any, ...]:
        """The direct path's calls (see ``_every`` in ``__init__``), from the copies'
        calls: every copy's cpSpaceEachBody, iterator and cpSpaceStep are the same C
        functions."""
        calls = [c for c in self._calls if c is not None]  # all of them, on this path
        each_body, iterator, cp_step = calls[0][1], calls[0][3], calls[0][5]
        handles = [c[2] for c in calls]
        spaces = [c[6] for c in calls]
        return (each_body, iterator, cp_step, handles, list(self._data), spaces)

    def _move_robots(
        self,
        dt: float,
        pose: tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray,
        twist: np.ndarray,
    ) -> None:
        """Every robot's pose (x [m], y [m], heading [rad], as :meth:`step` takes it)
        after its substeps at ``twist``, the (3, N) rows vx, vy [m/s] and yaw rate
        [rad/s] (added 0.0 to, in place), as Chipmunk integrates it (see the class
        docstring), in place."""
        twist += _ZERO  # cpBodyUpdateVelocity's "+ 0"
        substeps = self._substeps
        if self._uniform is None:
            most = int(substeps.max())
            self._uniform = most if most == int(substeps.min()) else 0
        most = self._uniform  # every copy's substeps, or 0
        if most and isinstance(pose, np.ndarray):  # the three rows at once
            substep = self._substep
            if substep[0] != (dt, most):
                substep[:] = (dt, most), np.array(dt / most)
            h_0 = substep[1]  # (0-d: numpy's faster operand, the same floats)
            for _ in range(most):
                pose += twist * h_0
            return
        xs, ys, hs = pose
        ux, uy, uw = twist
        if most:
            h = dt / most
            for _ in range(most):
                xs += ux * h
                ys += uy * h
                hs += uw * h
            return
        most = int(substeps.max())
        h = dt / substeps
        for k in range(most):
            on = substeps > k
            np.add(xs, ux * h, out=xs, where=on)
            np.add(ys, uy * h, out=ys, where=on)
            np.add(hs, uw * h, out=hs, where=on)
