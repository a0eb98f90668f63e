"""The Generalized Bicycle Model (GBM) robot: spec, kinematics and wheel controller.

Two wheels on the body's longitudinal axis, front at (+a, 0) and rear at (-b, 0)
in the body frame (wheelbase L = a + b). Each wheel steers about a vertical axis
and is driven independently, so the body can translate in any direction without
turning, within its steering-rate, wheel-speed and wheel-acceleration limits.

Units: metres, seconds, radians. Body frame: x forward, y left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from vo_gym._validation import check_real

__all__ = ["GBMSpec"]


@dataclass(frozen=True)
class GBMSpec:
    """Geometry and limits of a GBM robot, in SI units.

    Attributes:
        front_offset: a, distance from the body centre to the front wheel [m].
        rear_offset: b, distance from the body centre to the rear wheel [m].
        radius: radius of the body disc used for collisions [m].
        max_wheel_speed: limit on each wheel's drive speed |s_i| [m/s].
        max_wheel_accel: limit on each wheel's drive acceleration |ds_i/dt| [m/s^2].
        max_steer_rate: limit on each wheel's steering rate |dδ_i/dt| [rad/s].
    """

    front_offset: float = 0.3
    rear_offset: float = 0.3
    radius: float = 0.4
    max_wheel_speed: float = 1.5
    max_wheel_accel: float = 1.5
    max_steer_rate: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check_real(
                f"GBMSpec.{f.name}",
                getattr(self, f.name),
                0.0,
                math.inf,
                low_open=True,
                high_open=True,
            )

    @property
    def wheelbase(self) -> float:
        """L = a + b [m]."""
        return self.front_offset + self.rear_offset

    @property
    def max_speed(self) -> float:
        """Top body speed in pure translation [m/s] (both wheels at full speed)."""
        return self.max_wheel_speed

    @property
    def max_accel(self) -> float:
        """Top body acceleration in pure translation [m/s^2]."""
        return self.max_wheel_accel
