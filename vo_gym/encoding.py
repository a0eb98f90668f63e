"""The observation encoding that RL networks see: robot-centred, flat, float32, O(1).

:class:`ObservationEncoder` turns one raw vo_gym observation (the ``Dict`` of
:mod:`vo_gym.interface`) into a flat float32 vector. It needs only the robot's
:class:`~vo_gym.interface.ControlSpec` (whose ``obstacle_slots`` is the number of
obstacle slots K), so a trained policy can apply it to observations without any
access to the env. It is part of the contract: ``planners.rl`` encodes with it at
inference, and the Gymnasium wrapper :class:`envs.rl_wrappers.RobotCentricObservation`
applies it in training.

Frame. Positions are taken relative to the robot's centre, on **world-aligned axes**
(not rotated into the body frame): the action is a world-frame velocity, so the
network's inputs and outputs share one frame. The heading enters as sin/cos.

Layout (version :data:`ENCODER_VERSION`; N = 16 + 7K entries, K = 10 gives 86)::

    index        content                                          scale (divided by)
    0, 1         robot velocity vx, vy [m/s, world]               max_speed
    2, 3         sin, cos of the heading                          -
    4            yaw rate [rad/s]                                 max_yaw_rate
    5, 6         sin, cos of the front steering angle [body]      -
    7, 8         sin, cos of the rear steering angle [body]       -
    9, 10        front, rear wheel speed [m/s, signed]            max_wheel_speed
    11, 12       goal - robot position, x, y [m]                  position_scale
    13           goal distance [m]                                position_scale
    14, 15       unit vector toward the goal (0, 0 at the goal)   -
    16 + 7j ...  obstacle row j (j = 0 .. K-1):
      +0, +1     obstacle - robot position, x, y [m]              position_scale
      +2, +3     obstacle - robot velocity, x, y [m/s]            max_speed
      +4         obstacle radius [m]                              radius_scale
      +5         surface distance: centre distance - r_obs - r_robot [m]   position_scale
      +6         1 for a filled row, 0 for an empty one

Order of the obstacle rows: ``order="distance"`` (default) sorts the filled slots by
centre distance, nearest first (ties keep slot order), and puts the empty rows last;
``order="slot"`` keeps the env's slot order. Empty rows are all zeros. Obstacle ids are
dropped. Every entry is clipped to ``[-clip, clip]`` so a far goal or a fast obstacle
cannot blow up the input; with the default scales the entries are O(1) in every
scenario. The encoding is a pure, deterministic function of the observation.
"""

from __future__ import annotations

import math
import threading
from dataclasses import asdict, dataclass
from itertools import chain
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vo_gym.gbm_batch import count_nonzero
from vo_gym.interface import OBSTACLE_FIELDS, ROBOT_FIELDS, ControlSpec
from vo_gym.validation import check_choice, check_int, check_real

__all__ = [
    "ENCODER_VERSION",
    "OBSTACLE_FEATURES",
    "ORDERS",
    "ROBOT_FEATURES",
    "EncoderConfig",
    "ObservationEncoder",
    "encoded_size",
]

ENCODER_VERSION = 1
"""Bumped whenever the layout or the scaling changes; stored with every trained model."""

ORDERS: tuple[str, ...] = ("distance", "slot")
"""Accepted orders of the obstacle rows."""

ROBOT_FEATURES = 16
"""Entries before the obstacle rows."""

OBSTACLE_FEATURES = 7
"""Entries per obstacle row."""

_N_OBS_FIELDS = len(OBSTACLE_FIELDS)
_ANGLES = np.array([ROBOT_FIELDS.index(f) for f in ("heading", "steer_front", "steer_rear")])
_TRIG = np.array((2, 5, 7, 3, 6, 8))  # the encoding's columns of their sines, then cosines
# encode_batch: the robot columns of the encoding's columns 0-10 (vx, vy, yaw rate, wheel
# speeds; x in those of the trig columns), then three columns that the goal fills
_HEAD_COLUMNS = np.array((2, 3, 0, 0, 5, 0, 0, 0, 0, 8, 9, 0, 0, 0))


class _BatchWork(NamedTuple):
    """encode_batch's work arrays for one batch size B, with the views it writes through
    (made once: numpy's slicing costs about as much as a small copy). Unpacked in field
    order by :meth:`ObservationEncoder.encode_batch`."""

    b: int
    raw: np.ndarray  # (B, 14): the columns 0-13 before their scaling
    offset: np.ndarray  # raw[:, 11:13]: the goal offset (gx, gy) [m]
    distance: np.ndarray  # raw[:, 13]: its length [m]
    head: np.ndarray  # (B, ROBOT_FEATURES): the robot and goal features before the clip
    scaled: np.ndarray  # head[:, 0:14]
    unit: np.ndarray  # head[:, 14:16]: the goal direction
    planes: np.ndarray  # (fields, B, K): the obstacle table as float64 planes
    motion: np.ndarray  # planes[0:4]: x, y, vx, vy
    radius: np.ndarray  # planes[4] [m]
    feats: np.ndarray  # (OBSTACLE_FEATURES, B, K)
    rel_scaled: np.ndarray  # feats[0:4]
    radius_scaled: np.ndarray  # feats[4]
    surface: np.ndarray  # feats[5]
    filled: np.ndarray  # feats[6]
    feats_flat: np.ndarray  # feats as (OBSTACLE_FEATURES, B * K)
    rel: np.ndarray  # (4, B, K): position and velocity relative to the robot's
    rel_x: np.ndarray  # rel[0]
    rel_y: np.ndarray  # rel[1]
    centre: np.ndarray  # (B, K): centre distances [m]
    out: np.ndarray  # (B, N) float32: the encoding (returned as a copy)
    out_head: np.ndarray  # out[:, :ROBOT_FEATURES]
    out_block: np.ndarray  # out's obstacle block as (OBSTACLE_FEATURES, B, K)
    first_slots: np.ndarray  # (B, 1): each row's first slot number in the B * K slots
    last_table: list[Any]  # [the last C-contiguous obstacle table, its planes view]


def encoded_size(max_obstacles: int) -> int:
    """Length of the encoded vector for K = ``max_obstacles`` slots."""
    return ROBOT_FEATURES + OBSTACLE_FEATURES * int(max_obstacles)


@dataclass(frozen=True)
class EncoderConfig:
    """The encoder's settings (saved with a model so it can be rebuilt exactly).

    Attributes:
        max_obstacles: K, the number of obstacle slots of the env's observation.
        order: "distance" (nearest first, empty rows last) or "slot" (env order).
        position_scale: positions and distances are divided by this [m].
        radius_scale: radii are divided by this [m].
        clip: every entry is clipped to [-clip, clip] (dimensionless).
        version: the layout version, :data:`ENCODER_VERSION`.
    """

    max_obstacles: int = 10
    order: str = "distance"
    position_scale: float = 10.0
    radius_scale: float = 1.0
    clip: float = 10.0
    version: int = ENCODER_VERSION

    def __post_init__(self) -> None:
        check_int("max_obstacles", self.max_obstacles, 1, 1000)
        check_choice("order", self.order, ORDERS)
        check_real("position_scale", self.position_scale, 0.0, math.inf, low_open=True)
        check_real("radius_scale", self.radius_scale, 0.0, math.inf, low_open=True)
        check_real("clip", self.clip, 0.0, math.inf, low_open=True)
        if self.version != ENCODER_VERSION:
            raise ValueError(
                f"version must be {ENCODER_VERSION} (this code's encoder layout), got "
                f"{self.version!r}; the model was trained with another observation encoding"
            )

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EncoderConfig:
        """Rebuild from :meth:`to_dict`'s output (unknown keys raise ValueError)."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown encoder setting(s) {unknown}; accepted: {sorted(known)}")
        return cls(**data)


class ObservationEncoder:
    """Encodes raw vo_gym observations for a network (see the module docstring).

    Args:
        spec: the robot's control spec (gives max_speed, max_yaw_rate, wheel limits,
            radius).
        config: the encoder settings; ``config.max_obstacles`` must equal the env's K.
            None takes the defaults of :class:`EncoderConfig` with K =
            ``spec.obstacle_slots`` (10 when the spec does not know K).

    Raises:
        ValueError: ``spec`` is not a ControlSpec, or its ``obstacle_slots`` differs
            from ``config.max_obstacles``.
    """

    def __init__(self, spec: ControlSpec, config: EncoderConfig | None = None) -> None:
        if not isinstance(spec, ControlSpec):
            raise ValueError(f"spec must be a ControlSpec, got {type(spec).__name__}")
        if config is None:
            k_known = spec.obstacle_slots
            config = EncoderConfig() if k_known is None else EncoderConfig(max_obstacles=k_known)
        if spec.obstacle_slots is not None and spec.obstacle_slots != config.max_obstacles:
            raise ValueError(
                f"the encoder is set for K={config.max_obstacles} obstacle slots, but the "
                f"control spec has obstacle_slots={spec.obstacle_slots}"
            )
        self.spec = spec
        self.config = config
        cfg = self.config
        k = cfg.max_obstacles
        self.size = encoded_size(k)
        self.observation_space = spaces.Box(-cfg.clip, cfg.clip, (self.size,), np.float32)
        self._inv_pos = 1.0 / cfg.position_scale
        self._inv_speed = 1.0 / spec.max_speed
        self._inv_yaw = 1.0 / spec.max_yaw_rate
        self._inv_wheel = 1.0 / spec.robot.max_wheel_speed
        self._inv_radius = 1.0 / cfg.radius_scale
        self._rel_scale = np.array((self._inv_pos, self._inv_pos, self._inv_speed, self._inv_speed))
        self._rel_planes = self._rel_scale[:, None, None]  # (4, 1, 1), for encode_batch's planes
        # the factors of encode_batch's columns 0-13 (1.0 in the trig columns, overwritten)
        self._head_scales = np.array(
            (self._inv_speed, self._inv_speed, 1.0, 1.0, self._inv_yaw)
            + (1.0,) * 4
            + (self._inv_wheel, self._inv_wheel, self._inv_pos, self._inv_pos, self._inv_pos)
        )
        self._robot_radius = spec.radius
        # encode_batch's scalars as 0-d arrays, numpy's faster operands (the same floats):
        # 1/position_scale, 1/max_speed, 1/max_yaw_rate, 1/max_wheel_speed,
        # 1/radius_scale, the robot radius [m], -clip, clip and the goal's 1e-9 [m]
        self._operands = tuple(
            np.array(x)
            for x in (
                self._inv_pos,
                self._inv_speed,
                self._inv_yaw,
                self._inv_wheel,
                self._inv_radius,
                self._robot_radius,
                -cfg.clip,
                cfg.clip,
                1e-9,
            )
        )
        self._order_by_distance = cfg.order == "distance"
        # encode_batch's work arrays and their views by thread (threading.get_ident: a
        # thread's calls never overlap) and batch size
        self._work: dict[tuple[int, int], _BatchWork] = {}

    def __getstate__(self) -> dict[str, Any]:
        """The encoder's state for pickle and copy, without encode_batch's work arrays
        (views of them would come back as arrays of their own: they are made again)."""
        state = self.__dict__.copy()
        state["_work"] = {}
        return state

    def _work_arrays(self, b: int) -> _BatchWork:
        """encode_batch's work arrays for a batch of ``b`` and the views it writes
        through, this thread's (kept between calls: numpy's slicing costs about as much
        as a small copy), each row's first slot number in the (b * K) flattened slots,
        and the last obstacle table of this size with its planes view."""
        key = (threading.get_ident(), b)
        work = self._work.get(key)
        if work is None:
            if len(self._work) >= 8:  # (threads and sizes come and go)
                self._work.clear()
            k = self.config.max_obstacles
            raw = np.empty((b, 14))  # the columns 0-13 before their scaling
            head = np.empty((b, ROBOT_FEATURES))
            planes = np.empty((_N_OBS_FIELDS, b, k))
            feats = np.empty((OBSTACLE_FEATURES, b, k))
            rel = np.empty((4, b, k))
            centre = np.empty((b, k))
            out = np.empty((b, self.size), np.float32)
            block = out[:, ROBOT_FEATURES:].reshape(b, k, OBSTACLE_FEATURES)
            work = self._work[key] = _BatchWork(
                b=b,
                raw=raw,
                offset=raw[:, 11:13],
                distance=raw[:, 13],
                head=head,
                scaled=head[:, 0:14],
                unit=head[:, 14:16],
                planes=planes,
                motion=planes[0:4],
                radius=planes[4],
                feats=feats,
                rel_scaled=feats[0:4],
                radius_scaled=feats[4],
                surface=feats[5],
                filled=feats[6],
                feats_flat=feats.reshape(OBSTACLE_FEATURES, b * k),
                rel=rel,
                rel_x=rel[0],
                rel_y=rel[1],
                centre=centre,
                out=out,
                out_head=out[:, :ROBOT_FEATURES],
                out_block=block.transpose(2, 0, 1),
                first_slots=np.arange(0, b * k, k, dtype=np.intp)[:, None],
                last_table=[None, None],
            )
        return work

    def __call__(self, obs: dict[str, Any]) -> np.ndarray:
        """Encode one observation; returns a (N,) float32 array."""
        return self.encode(obs)

    def encode(self, obs: dict[str, Any]) -> np.ndarray:
        """Encode one raw observation into the (N,) float32 vector of the module docstring.

        Raises:
            ValueError: a key's shape does not match this encoder's K.
        """
        k = self.config.max_obstacles
        robot = np.asarray(obs["robot"], dtype=np.float64)
        goal = np.asarray(obs["goal"], dtype=np.float64)
        table = np.asarray(obs["obstacles"], dtype=np.float64)
        mask = np.asarray(obs["obstacle_mask"])
        if robot.shape != (len(ROBOT_FIELDS),) or goal.shape != (2,):
            raise ValueError(
                f"obs['robot'] must have shape ({len(ROBOT_FIELDS)},) and obs['goal'] (2,), "
                f"got {robot.shape} and {goal.shape}"
            )
        if table.shape != (_N_OBS_FIELDS * k,) or mask.shape != (k,):
            raise ValueError(
                f"this encoder expects K={k} obstacle slots: obs['obstacles'] of shape "
                f"({_N_OBS_FIELDS * k},) and obs['obstacle_mask'] of shape ({k},), got "
                f"{table.shape} and {mask.shape}"
            )
        x, y, vx, vy, heading, yaw_rate, steer_f, steer_r, speed_f, speed_r = robot.tolist()
        gx, gy = goal[0] - x, goal[1] - y
        dist = math.hypot(gx, gy)
        ux, uy = (gx / dist, gy / dist) if dist > 1e-9 else (0.0, 0.0)
        inv_pos, inv_speed, inv_wheel = self._inv_pos, self._inv_speed, self._inv_wheel
        out = np.zeros(self.size, dtype=np.float64)
        # --- robot and goal
        out[:ROBOT_FEATURES] = (
            vx * inv_speed,
            vy * inv_speed,
            math.sin(heading),
            math.cos(heading),
            yaw_rate * self._inv_yaw,
            math.sin(steer_f),
            math.cos(steer_f),
            math.sin(steer_r),
            math.cos(steer_r),
            speed_f * inv_wheel,
            speed_r * inv_wheel,
            gx * inv_pos,
            gy * inv_pos,
            dist * inv_pos,
            ux,
            uy,
        )
        # --- obstacles: every filled row's features at once, then placed (the array
        # methods rather than the np.* functions, and clip as maximum then minimum, which
        # is what np.clip computes, without its wrappers)
        filled = mask.nonzero()[0]
        n = filled.size
        if n:
            rows = table.reshape(k, _N_OBS_FIELDS).take(filled, 0)
            feats = np.empty((n, OBSTACLE_FEATURES))
            rel = feats[:, 0:4]
            np.subtract(rows[:, 0:4], robot[0:4], out=rel)  # position, velocity - the robot's
            centre = np.hypot(rel[:, 0], rel[:, 1])
            rel *= self._rel_scale  # (1/position_scale, 1/position_scale, 1/max_speed, ...)
            radius = rows[:, 4]
            np.multiply(radius, self._inv_radius, out=feats[:, 4])
            surface = feats[:, 5]
            np.subtract(centre, radius, out=surface)
            surface -= self._robot_radius
            surface *= inv_pos
            feats[:, 6] = 1.0
            block = out[ROBOT_FEATURES:].reshape(k, OBSTACLE_FEATURES)
            if self._order_by_distance:
                feats.take(centre.argsort(kind="stable"), 0, out=block[:n], mode="clip")
            else:
                block[filled] = feats
        clip = self.config.clip
        np.minimum(np.maximum(out, -clip, out=out), clip, out=out)
        return out.astype(np.float32)

    def encode_batch(self, obs: dict[str, Any]) -> np.ndarray:
        """Encode a batch (every key with a leading axis B); returns (B, N) float32.

        Row b is :meth:`encode` of observation b, the same bits: the batch repeats its
        IEEE operations in its order, with the transcendental functions from ``math``.

        Raises:
            ValueError: a key's shape does not match this encoder's K.
        """
        k = self.config.max_obstacles
        robot = np.asarray(obs["robot"], dtype=np.float64)
        goal = np.asarray(obs["goal"], dtype=np.float64)
        table = np.asarray(obs["obstacles"])  # (cast to float64 into its planes below)
        mask = np.asarray(obs["obstacle_mask"])
        if robot.ndim != 2 or robot.shape[1:] != (len(ROBOT_FIELDS),):
            raise ValueError(
                f"obs['robot'] must have shape (B, {len(ROBOT_FIELDS)}), got {robot.shape}"
            )
        b = robot.shape[0]
        if goal.shape != (b, 2):
            raise ValueError(f"obs['goal'] must have shape ({b}, 2), got {goal.shape}")
        if table.shape != (b, _N_OBS_FIELDS * k) or mask.shape != (b, k):
            raise ValueError(
                f"this encoder expects K={k} obstacle slots: obs['obstacles'] of shape "
                f"({b}, {_N_OBS_FIELDS * k}) and obs['obstacle_mask'] of shape ({b}, {k}), got "
                f"{table.shape} and {mask.shape}"
            )
        # --- robot and goal: every column written, pairs of columns by one operation
        inv_pos, _, _, _, inv_radius, robot_radius, low, high, near = self._operands
        (
            _,
            raw,
            offset,
            distance,
            head,
            scaled,
            unit,
            planes,
            motion,
            radius,
            feats,
            rel_scaled,
            radius_scaled,
            surface,
            filled,
            feats_flat,
            rel,
            rel_x,
            rel_y,
            centre,
            out,
            out_head,
            out_block,
            first_slots,
            last_table,
        ) = self._work_arrays(b)
        # the scaled columns 0-13 by one product of their raw values: vx, vy, yaw rate and
        # the wheel speeds taken from the robot's columns (the trig columns get x, scaled by
        # 1.0 and then replaced), then the goal offset (gx, gy) and its distance
        robot.take(_HEAD_COLUMNS, axis=1, out=raw, mode="clip")  # (valid column numbers)
        np.subtract(goal, robot[:, 0:2], out=offset)
        dist = np.fromiter(map(math.hypot, *offset.T.tolist()), np.float64, b)
        distance[...] = dist
        np.multiply(raw, self._head_scales, out=scaled)
        # the rows' headings, then their front, then their rear steering angles; their
        # sines, then their cosines, in one array placed by one assignment
        angles = robot[:, _ANGLES].T.reshape(-1).tolist()
        trig = np.fromiter(chain(map(math.sin, angles), map(math.cos, angles)), np.float64, 6 * b)
        head[:, _TRIG] = trig.reshape(6, b).T
        far = dist > near  # unit: (gx, gy) / dist, (0, 0) at the goal
        if count_nonzero(far) == b:
            np.divide(offset, dist[:, None], out=unit)
        else:
            safe = np.where(far, dist, 1.0)
            unit[:, 0] = np.where(far, offset[:, 0] / safe, 0.0)
            unit[:, 1] = np.where(far, offset[:, 1] / safe, 0.0)
        # the clip (encode's maximum, then minimum) written into the float32 output, which
        # rounds as astype does
        np.maximum(head, low, out=head)
        np.minimum(head, high, out=out_head)
        # --- obstacles: every slot's features (encode's operations), empty ones zeroed,
        # field by field: the (field, B, K) planes of the table and of the features (long
        # rows, numpy's faster operands than (B, K, field) blocks)
        if last_table[0] is table:  # (the vector env hands in the same table each step)
            slots = last_table[1]
        else:
            slots = table.reshape(b, k, _N_OBS_FIELDS).transpose(2, 0, 1)
            if table.flags.c_contiguous:  # (a view of it, not a copy: kept)
                last_table[:] = table, slots
        planes[...] = slots  # (float64)
        empty = mask == 0
        np.subtract(motion, robot.T[0:4, :, None], out=rel)  # position, velocity - robot's
        np.hypot(rel_x, rel_y, out=centre)
        np.multiply(rel, self._rel_planes, out=rel_scaled)
        np.multiply(radius, inv_radius, out=radius_scaled)
        np.subtract(centre, radius, out=surface)
        surface -= robot_radius
        surface *= inv_pos
        filled[...] = 1.0
        np.copyto(feats, 0.0, where=empty)
        if self._order_by_distance:
            # nearest first (ties in slot order), the empty slots last: each row's slots
            # taken in that order, by their numbers in the (B * K) flattened planes
            np.copyto(centre, np.inf, where=empty)
            order = centre.argsort(axis=1, kind="stable")
            order += first_slots
            feats = feats_flat.take(order, axis=1)
        np.maximum(feats, low, out=feats)
        np.minimum(feats, high, out=out_block)
        return out.copy()  # (the work array stays)

    @classmethod
    def for_spec(cls, spec: ControlSpec, **settings: Any) -> ObservationEncoder:
        """The encoder for a control spec that knows K (``spec.obstacle_slots``).

        ``settings`` go to :class:`EncoderConfig` (order, scales, clip).

        Raises:
            ValueError: the spec's ``obstacle_slots`` is None.
        """
        if not isinstance(spec, ControlSpec):
            raise ValueError(f"spec must be a ControlSpec, got {type(spec).__name__}")
        if spec.obstacle_slots is None:
            raise ValueError(
                "the control spec does not say how many obstacle slots K the observation has "
                "(obstacle_slots=None); pass EncoderConfig(max_obstacles=K) instead"
            )
        return cls(spec, EncoderConfig(max_obstacles=spec.obstacle_slots, **settings))

    @classmethod
    def for_env(cls, env: gym.Env, **settings: Any) -> ObservationEncoder:
        """The encoder for a vo_gym env (wrapped or not); ``settings`` go to EncoderConfig."""
        spec = getattr(env.unwrapped, "control_spec", None)
        if not isinstance(spec, ControlSpec):
            raise ValueError(
                "the env has no ControlSpec (env.unwrapped.control_spec): is it a vo_gym env? "
                f"got {type(env.unwrapped).__name__}"
            )
        return cls.for_spec(spec, **settings)
