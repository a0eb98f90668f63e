"""Replay of recorded trajectories, linearly interpolated in time. Units: metres, seconds."""

from __future__ import annotations

import bisect
import logging
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from envs.motion.base import (
    AnalyticMotion,
    _readonly,
)
from vo_gym.validation import check_finite_array

logger = logging.getLogger(__name__)


# ---------------------------------------------------------------------------
# replay of a recorded trajectory
# ---------------------------------------------------------------------------


class Replay(AnalyticMotion):
    """Replay of recorded trajectories, linearly interpolated in time.

    ``time`` is on the model's clock (t = 0 at reset). Between samples the position
    and the velocity are each interpolated linearly. When ``velocities`` is None it
    is derived from the positions with ``np.gradient(positions, time, axis=0,
    edge_order=2)`` (second order, non-uniform times; first order when T = 2), so on a
    smooth recording it follows the recorded motion's derivative (exactly, for a
    quadratic one) rather than the slope of the linear interpolant.

    Outside the recording the obstacle stands still: for t < time[0] it holds the
    first position and for t >= time[-1] the last, with zero velocity in both. The
    velocity is right-continuous: at t = time[0] it is velocities[0].

    :attr:`max_speed` bounds both the reported speed (the largest sample speed, since
    interpolation stays within it) and the speed of the interpolated position (the
    largest segment speed |Δp|/Δt).

    Args:
        time: sample times (T,) [s], finite, strictly increasing, T >= 2.
        positions: (T, n, 2) [m].
        velocities: (T, n, 2) [m/s] or None (derived from positions).
    """

    def __init__(
        self,
        time: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike | None = None,
    ) -> None:
        tm = check_finite_array("time", time, (None,)).copy()
        n_t = tm.shape[0]
        if n_t < 2:
            raise ValueError(f"time must hold at least 2 samples, got shape {tm.shape}")
        steps = np.diff(tm)
        if not (steps > 0.0).all():
            k = int(np.flatnonzero(~(steps > 0.0))[0]) + 1
            raise ValueError(
                f"time must be strictly increasing; time[{k}] = {float(tm[k])!r} is not greater "
                f"than time[{k - 1}] = {float(tm[k - 1])!r}"
            )
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 3 or pos.shape[0] != n_t or pos.shape[2] != 2 or pos.shape[1] < 1:
            raise ValueError(
                f"positions must have shape (T, n, 2) = ({n_t}, n, 2) with T = len(time) and "
                f"n >= 1, got {pos.shape}"
            )
        pos = check_finite_array("positions", pos).copy()
        n = pos.shape[1]
        self._given_velocities = velocities is not None
        if velocities is None:
            vel = np.gradient(pos, tm, axis=0, edge_order=2 if n_t >= 3 else 1)
        else:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != pos.shape:
                raise ValueError(
                    f"velocities must have shape (T, n, 2) = ({n_t}, {n}, 2), got {vel.shape}"
                )
            vel = check_finite_array("velocities", vel).copy()
        self._time = _readonly(tm)
        self._time_list = tm.tolist()
        self._samples_pos = _readonly(pos)
        self._samples_vel = _readonly(vel)
        self._dpos = _readonly(np.diff(pos, axis=0))  # (T-1, n, 2)
        self._dvel = _readonly(np.diff(vel, axis=0))
        self._dt = steps.tolist()
        self._zero = _readonly(np.zeros((n, 2)))
        sample_speed = float(np.hypot(vel[..., 0], vel[..., 1]).max())
        seg_speed = float((np.hypot(self._dpos[..., 0], self._dpos[..., 1]) / steps[:, None]).max())
        self._max_speed = max(sample_speed, seg_speed)
        self._init_state()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Replay:
        """Build from a mapping with keys ``time``, ``positions`` and optionally ``velocities``.

        Other keys (e.g. radii or a seed saved alongside) are ignored.
        """
        missing = [k for k in ("time", "positions") if k not in data]
        if missing:
            raise ValueError(
                f"replay data is missing keys {missing}; expected 'time', 'positions' and "
                f"optionally 'velocities', got keys {sorted(data)}"
            )
        return cls(data["time"], data["positions"], data.get("velocities"))

    @classmethod
    def from_npz(cls, path: str | PathLike[str]) -> Replay:
        """Load a recording saved with :meth:`to_npz` (or any ``.npz`` with the same keys)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"replay file not found: {str(path)!r}")
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError(f"replay file {str(path)!r} is not an .npz archive")
            arrays = {key: data[key] for key in data.files}
        logger.debug("loaded replay %s with keys %s", path, sorted(arrays))
        return cls.from_dict(arrays)

    def to_dict(self) -> dict[str, np.ndarray]:
        """The recording as arrays (``velocities`` only if they were given, not derived)."""
        out = {"time": self._time.copy(), "positions": self._samples_pos.copy()}
        if self._given_velocities:
            out["velocities"] = self._samples_vel.copy()
        return out

    def to_npz(self, path: str | PathLike[str]) -> None:
        """Save the recording to ``path`` exactly as named (no ``.npz`` suffix is added)."""
        with open(path, "wb") as fh:
            np.savez(fh, **self.to_dict())

    @property
    def time(self) -> np.ndarray:
        """Sample times (T,) [s]."""
        return self._time

    @property
    def duration(self) -> float:
        """Time of the last sample [s]; from then on the obstacles stand still."""
        return self._time_list[-1]

    @property
    def max_speed(self) -> float:
        """Bound on reported and interpolated speed over the recording [m/s]."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        times = self._time_list
        if t < times[0]:
            return self._samples_pos[0], self._zero
        if t >= times[-1]:
            return self._samples_pos[-1], self._zero
        i = bisect.bisect_right(times, t) - 1  # times[i] <= t < times[i + 1]
        w = (t - times[i]) / self._dt[i]
        pos = self._samples_pos[i] + w * self._dpos[i]
        vel = self._samples_vel[i] + w * self._dvel[i]
        return pos, vel
