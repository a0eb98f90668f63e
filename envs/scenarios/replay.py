"""``vo_gym/Replay-v1``: obstacles replayed from recorded trajectories.

Feed your own data, at ``make`` or per episode::

    env = gymnasium.make("vo_gym/Replay-v1", replay={"time": t, "positions": P, "radii": r},
                         start=(0, 0), goal=(12, 0))
    env.reset(options={"replay": "walkers.npz", "start": (0, 0), "goal": (10, 2)})

``time`` (T,) [s] strictly increasing, ``positions`` (T, H, 2) [m], ``radii`` (H,) [m],
optional ``velocities`` (T, H, 2) [m/s] (derived from the positions when absent).
A ``.npz`` path with those keys may stand in for the dict. Positions are linearly
interpolated; before the first sample an obstacle waits at its first position, after
the last it stays at its last, at rest.

Without data, a built-in synthetic recording (:func:`default_recording`: four walkers
sampled at 2.5 Hz, like the common pedestrian data sets) is used.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import Replay
from envs.scenarios._common import check_robot_room, put
from vo_gym.validation import check_finite_array

__all__ = ["ReplayConfig", "ReplayEnv", "default_recording", "load_recording"]

# points within ±_POINT_LIMIT keep the arena (their span plus a margin) within the
# observation bound of ±1e4 m [m]
_POINT_LIMIT = 9.0e3
# distance from the outermost point (start, goal or recorded position) to the wall [m]
WALL_MARGIN = 3.0


def default_recording() -> dict[str, np.ndarray]:
    """Four synthetic walkers crossing a corridor, 40 s at 0.4 s, radius 0.3 m."""
    t = np.arange(0.0, 40.0 + 1e-9, 0.4)
    starts = np.array([[4.0, -6.0], [8.0, 6.0], [14.0, 1.0], [-2.0, -2.0]])
    vel = np.array([[0.1, 1.0], [-0.1, -0.9], [-1.1, 0.0], [0.9, 0.2]])
    sway = 0.08 * np.sin(2 * np.pi * 0.9 * t)[:, None, None]  # gait sway [m]
    normal = np.column_stack((-vel[:, 1], vel[:, 0])) / np.linalg.norm(vel, axis=1)[:, None]
    positions = starts[None] + t[:, None, None] * vel[None] + sway * normal[None]
    return {"time": t, "positions": positions, "radii": np.full(4, 0.3)}


def load_recording(data: Any) -> dict[str, np.ndarray]:
    """Normalise replay data (a mapping or a ``.npz`` path) to checked arrays.

    Raises:
        FileNotFoundError: a path that does not exist.
        ValueError: missing keys or mismatched shapes, naming the key and the shapes.
    """
    if isinstance(data, str | os.PathLike):
        path = Path(data)
        if not path.is_file():
            raise FileNotFoundError(f"replay file not found: {os.fspath(data)!r}")
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    if not isinstance(data, Mapping):
        raise ValueError(
            "replay must be a dict with 'time', 'positions', 'radii' (and optionally "
            f"'velocities') or a path to a .npz file, got {type(data).__name__}"
        )
    missing = [k for k in ("time", "positions", "radii") if k not in data]
    if missing:
        raise ValueError(f"replay is missing keys {missing}; got {sorted(data)}")
    time = check_finite_array("replay['time']", data["time"], (None,))
    positions = np.asarray(data["positions"], float)
    if positions.ndim != 3 or positions.shape[0] != time.shape[0] or positions.shape[2] != 2:
        raise ValueError(
            f"replay['positions'] must have shape (T, H, 2) with T = len(time) = "
            f"{time.shape[0]}, got {positions.shape}"
        )
    h = positions.shape[1]
    radii = check_finite_array("replay['radii']", data["radii"], (None,))
    if radii.shape != (h,):
        raise ValueError(
            f"replay['radii'] must have shape (H,) = ({h},), one per obstacle, got {radii.shape}"
        )
    if not np.all(radii > 0):
        raise ValueError(f"replay['radii'] must be in (0, inf), got {radii.tolist()}")
    out = {"time": time, "positions": positions, "radii": radii}
    if data.get("velocities") is not None:
        vel = np.asarray(data["velocities"], float)
        if vel.shape != positions.shape:
            raise ValueError(
                f"replay['velocities'] must have shape (T, H, 2) = {positions.shape}, "
                f"got {vel.shape}"
            )
        out["velocities"] = vel
    if h:
        Replay(out["time"], out["positions"], out.get("velocities"))  # full validation
    else:  # an empty recording: an episode without obstacles
        check_finite_array("replay['positions']", positions)
    return out


@dataclass(frozen=True)
class ReplayConfig(EnvConfig):
    """Replay settings on top of :class:`EnvConfig`.

    Attributes:
        replay: recording (dict of arrays or ``.npz`` path); None for the built-in one.
        start: robot start (2,) [m]. goal: (2,) [m].
    """

    replay: Any = None
    start: tuple[float, float] = (0.0, 0.0)
    goal: tuple[float, float] = (12.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("start", "goal"):
            point = check_finite_array(name, getattr(self, name), (2,))
            if np.any(np.abs(point) > _POINT_LIMIT):
                raise ValueError(
                    f"{name} must lie within ±{_POINT_LIMIT:g} m, got {point.tolist()}"
                )
            put(self, name, tuple(point.tolist()))
        check_robot_room(self, WALL_MARGIN, "Replay")
        if self.replay is not None:
            recording = load_recording(self.replay)
            if np.any(np.abs(recording["positions"]) > _POINT_LIMIT):
                raise ValueError(f"replay['positions'] must lie within ±{_POINT_LIMIT:g} m")


class ReplayEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = ReplayConfig
    config: ReplayConfig

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        data = load_recording(cfg.replay if cfg.replay is not None else default_recording())
        h = data["positions"].shape[1]
        if h > cfg.max_obstacles and np.isinf(cfg.sensor_range):
            raise ValueError(
                f"the replay holds {h} obstacles but max_obstacles = {cfg.max_obstacles}; pass "
                "max_obstacles >= H or a finite sensor_range at make"
            )
        start = np.asarray(cfg.start, float)
        goal = np.asarray(cfg.goal, float)
        pts = np.concatenate([data["positions"].reshape(-1, 2), start[None], goal[None]])
        lo, hi = pts.min(axis=0) - WALL_MARGIN, pts.max(axis=0) + WALL_MARGIN
        bounds = (tuple(lo.tolist()), tuple(hi.tolist()))
        if not h:
            return Layout(start=start, goal=goal, bounds=bounds)
        motion = Replay(data["time"], data["positions"], data.get("velocities"))
        return Layout(start=start, goal=goal, bounds=bounds, motions=[motion], radii=data["radii"])

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        cfg: ReplayConfig = config  # type: ignore[assignment]
        data = load_recording(cfg.replay if cfg.replay is not None else default_recording())
        if not data["positions"].shape[1]:
            return 0.0, math.inf, ""
        motion = Replay(data["time"], data["positions"], data.get("velocities"))
        return motion.max_speed, float(data["radii"].min()), "replay['positions']"

    def _placement_hint(self, touching: list[str]) -> str:
        return (
            "choose a start clear of the recording's obstacles at t = 0 and of the walls "
            "(start=... and replay=... at make or in reset options), or lower robot_radius"
        )
