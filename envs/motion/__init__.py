"""Obstacle motion models: how the moving obstacles of the vo-gym worlds move.

Every model moves a batch of ``n`` obstacles (obstacles on axis 0) and exposes the
same small interface, :class:`MotionModel`::

    model.reset(rng)          # back to t = 0 (rng: numpy Generator, used by random models)
    model.step(dt)            # advance by dt [s]
    model.positions           # (n, 2) [m], read-only
    model.velocities          # (n, 2) [m/s], the true time derivative of the motion
    model.max_speed           # bound on |velocity| over the whole episode [m/s]

The env reads ``positions``/``velocities`` after each step and uses ``max_speed`` to
choose physics substeps, so a fast obstacle cannot tunnel through the robot. The
arrays are read-only and never modified once returned (a step replaces them), so the
env may keep the previous step's arrays (e.g. to interpolate between them in its
substeps) without copying.

Analytic models (:class:`ConstantVelocity`, :class:`ConstantAcceleration`,
:class:`SCurve`, :class:`WaypointPatrol`, :class:`Replay`) evaluate a closed form at
the current time, so stepping never drifts: after ``k`` steps of a constant ``dt``
the clock reads exactly ``k * dt`` and the state equals :meth:`AnalyticMotion.state_at`
at that time. :class:`Irregular` integrates a random process; all of its randomness
comes from the ``numpy.random.Generator`` given to :meth:`Irregular.reset` (never
numpy's global state). :class:`ObstacleGroup` (or :func:`compose`) stacks several
models into one.

Radii, collision shapes and spawning are the env's business, not this module's.

Units: metres, seconds, radians.
"""

from envs.motion.base import AnalyticMotion, MotionModel, ObstacleGroup, compose
from envs.motion.irregular import Irregular
from envs.motion.kinematic import ConstantAcceleration, ConstantVelocity
from envs.motion.patrol import WaypointPatrol
from envs.motion.replay import Replay
from envs.motion.scurve import SCurve

__all__ = [
    "AnalyticMotion",
    "ConstantAcceleration",
    "ConstantVelocity",
    "Irregular",
    "MotionModel",
    "ObstacleGroup",
    "Replay",
    "SCurve",
    "WaypointPatrol",
    "compose",
]
