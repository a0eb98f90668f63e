"""``vo_gym/Crowd-v1``: CrowdNav's crowd scenes (Chen et al., "Crowd-Robot Interaction",
ICRA 2019), rule for rule.

The robot drives from (0, −4) to (0, 4) among ``n_people`` people who cross the
scene: on a circle (``circle_crossing``: each starts near the circle of radius
``circle_radius`` and heads for the opposite point) or across a square
(``square_crossing``: each starts on one side of the y axis and heads for a random
point on the other). People are ORCA agents (the reference RVO2) or social-force
agents, and see the robot or not.

Test case i is CrowdNav's test case i: ``reset(options={"case": i})`` draws the people
with numpy's legacy Mersenne Twister seeded 1000 + i, one draw after another exactly
as CrowdNav does (from a private ``numpy.random.RandomState``, the same stream as
``np.random.seed(1000 + i)``; numpy's global state is never touched). Plain
``reset(seed=...)`` draws from the same rule with the env's own generator.

Two sets of episode rules:

* ``rules="vo_gym"`` (default): the env's own, pymunk contacts end the episode, the
  goal is reached within ``goal_tolerance``, timeout at ``time_limit``.
* ``rules="crowdnav"``: CrowdNav's. At each step, in this order: timeout if
  t ≥ time_limit − 1 s; collision if, for any person i, the segment from
  rel = p_i − p to rel + (v_i − a)·dt comes within r_i + R of the origin (v_i the
  person's last velocity, a the robot's velocity this step); success if
  |p + a·dt − goal| < R; then everyone moves (on the last step too), p ← p + v·dt,
  with no physics. A step that ends none of these ways is "danger" if the smallest
  of those segment gaps is under ``discomfort_dist``.

``robot_model="holonomic"`` applies the commanded velocity at once (no wheels, no
limits but top speed), as CrowdNav's holonomic robot; the GBM stays the default.

Besides the common step ``info``, every step reports ``danger`` (bool) and ``min_gap``
(the smallest robot–person surface gap this step [m], by the rules' measure), which
:mod:`vo_gym.experiments.crowdnav` turns into CrowdNav's discomfort frequency.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from envs import checks
from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion.crowd import CrowdMotion, OrcaCrowd, SocialForceCrowd
from vo_gym.gbm import GBMSpec
from vo_gym.interface import action_to_velocity
from vo_gym.validation import check_choice, check_int, check_real

__all__ = [
    "PEOPLE",
    "RULES",
    "SCENES",
    "CrowdConfig",
    "CrowdEnv",
    "crowdnav_case",
    "draw_people",
    "norms",
    "reaches_goal",
    "segment_gaps",
]

SCENES = ("circle_crossing", "square_crossing")
RULES = ("vo_gym", "crowdnav")
PEOPLE = ("orca", "social_force")
ROBOT_MODELS = ("gbm", "holonomic")
TEST_CASE_OFFSET = 1000  # CrowdNav seeds test case i with 1000 + i (its val cases come first)
_MAX_REDRAWS = 100_000  # redraws of one person before its draw starts again
_MAX_RESTARTS = 10  # draws before a scene too crowded to place its people raises


@dataclass(frozen=True)
class CrowdConfig(EnvConfig):
    """Crowd settings on top of :class:`EnvConfig` (CrowdNav's ``env.config`` values).

    Attributes:
        scene: "circle_crossing" or "square_crossing".
        n_people: number of people.
        person_radius: [m]. person_v_pref: preferred speed [m/s].
        circle_radius: radius of the circle the people start near [m]; the robot goes
            from (0, −circle_radius) to (0, circle_radius).
        square_width: side of the square of square_crossing [m].
        discomfort_dist: a gap under this is "danger" [m]; also the extra clearance
            between the people's starts (and goals) at generation [m].
        people: "orca" or "social_force".
        robot_visible: the people see (and avoid) the robot.
        rules: "vo_gym" (the env's own) or "crowdnav" (see the module docstring).
        robot_model: "gbm" or "holonomic".
        time_limit: [s].
        one_sim_per_person: ORCA people each run their own RVO2 simulation (CrowdNav's
            literal scheme; the same velocities as the shared one, slower).
    """

    robot: GBMSpec = field(default_factory=lambda: GBMSpec(radius=0.3, max_wheel_speed=1.0))
    dt: float = 0.25
    max_obstacles: int = 20
    goal_tolerance: float = 0.3
    scene: str = "circle_crossing"
    n_people: int = 5
    person_radius: float = 0.3
    person_v_pref: float = 1.0
    circle_radius: float = 4.0
    square_width: float = 10.0
    discomfort_dist: float = 0.2
    people: str = "orca"
    robot_visible: bool = False
    rules: str = "vo_gym"
    robot_model: str = "gbm"
    time_limit: float = 25.0
    one_sim_per_person: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("scene", self.scene, SCENES)
        n_people = check_int("n_people", self.n_people, 1, 1000)
        if n_people > self.max_obstacles:
            raise ValueError(
                f"n_people ({n_people}) must not exceed max_obstacles ({self.max_obstacles}), "
                "the observation's obstacle slots"
            )
        check_real("person_radius", self.person_radius, 0.0, 10.0, low_open=True)
        check_real("person_v_pref", self.person_v_pref, 0.0, 10.0, low_open=True)
        check_real("circle_radius", self.circle_radius, 0.0, 1000.0, low_open=True)
        check_real("square_width", self.square_width, 0.0, 1000.0, low_open=True)
        check_real("discomfort_dist", self.discomfort_dist, 0.0, 10.0)
        check_choice("people", self.people, PEOPLE)
        check_choice("rules", self.rules, RULES)
        check_choice("robot_model", self.robot_model, ROBOT_MODELS)
        check_real("time_limit", self.time_limit, 0.0, 1.0e6, low_open=True)
        for name in ("robot_visible", "one_sim_per_person"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.robot_model == "holonomic" and self.action_mode != "velocity":
            raise ValueError(
                f"robot_model='holonomic' takes velocity actions: action_mode must be "
                f"'velocity', got {self.action_mode!r}"
            )


# --------------------------------------------------------------------------- generation


def norms(d: np.ndarray) -> np.ndarray:
    """Row norms of ``d`` (m, 2) [m], bit for bit those of ``np.linalg.norm`` of each row
    (CrowdNav's measure: the square root of the row's dot product with itself)."""
    return np.sqrt(np.matmul(d[:, None, :], d[:, :, None]).reshape(-1))


def _too_close(x: float, y: float, points: np.ndarray, margin: float) -> bool:
    """Whether (x, y) [m] is within r + margin of any row (px, py, r) of ``points``."""
    return bool(np.any(norms(np.array((x, y)) - points[:, :2]) < points[:, 2] + margin))


def draw_people(cfg: CrowdConfig, random: Callable[[], float]) -> tuple[np.ndarray, np.ndarray]:
    """Draw the people's starts and goals (n, 2) [m] one after another, CrowdNav's way.

    ``random()`` returns a uniform float in [0, 1): numpy's legacy ``random_sample``
    for CrowdNav's test cases, a ``Generator``'s ``random`` otherwise. Each person is
    redrawn while it comes within r + r_other + discomfort_dist of an earlier agent
    (the robot counts as one): its start of their starts or goals (circle), its start
    of their starts and its goal of their goals (square).

    The earlier people can leave no room for a later one (e.g. 20 people on the default
    circle, on about 4 seeds in 1000): after ``_MAX_REDRAWS`` redraws of one person the
    whole draw starts again from the first person, on the same stream, up to
    ``_MAX_RESTARTS`` times. A draw that needs no restart is exactly CrowdNav's (the
    random numbers are consumed in the same order), so every scene drawn before the
    restarts existed is unchanged.

    Raises:
        ValueError: if no draw places every person (the message names the fields).
    """
    for _ in range(_MAX_RESTARTS):
        drawn = _draw_once(cfg, random)
        if isinstance(drawn, tuple):
            return drawn
    raise ValueError(
        f"cannot place n_people={cfg.n_people} {drawn} of person_radius "
        f"{cfg.person_radius} m clear of each other and of discomfort_dist "
        f"{cfg.discomfort_dist} m in the {cfg.scene} scene ({_MAX_RESTARTS} draws); lower "
        "n_people or person_radius, or raise circle_radius (circle) or square_width (square)"
    )


def _draw_once(
    cfg: CrowdConfig, random: Callable[[], float]
) -> tuple[np.ndarray, np.ndarray] | str:
    """One pass of :func:`draw_people`: the starts and goals (n, 2) [m], or what could
    not be placed ("starts" or "goals") when a person found no room in ``_MAX_REDRAWS``
    redraws."""
    r, v_pref, margin = cfg.person_radius, cfg.person_v_pref, cfg.discomfort_dist
    robot_r = cfg.robot.radius
    starts = np.array([(0.0, -cfg.circle_radius, robot_r)])
    goals = np.array([(0.0, cfg.circle_radius, robot_r)])
    width = cfg.square_width
    for _ in range(cfg.n_people):
        if cfg.scene == "circle_crossing":
            for _ in range(_MAX_REDRAWS):
                angle = random() * np.pi * 2
                noise_x = (random() - 0.5) * v_pref
                noise_y = (random() - 0.5) * v_pref
                px = cfg.circle_radius * np.cos(angle) + noise_x
                py = cfg.circle_radius * np.sin(angle) + noise_y
                m = r + margin
                if not (_too_close(px, py, starts, m) or _too_close(px, py, goals, m)):
                    break
            else:
                return "starts"
            gx, gy = -px, -py
        else:
            sign = -1 if random() > 0.5 else 1
            for _ in range(_MAX_REDRAWS):
                px = random() * width * 0.5 * sign
                py = (random() - 0.5) * width
                if not _too_close(px, py, starts, r + margin):
                    break
            else:
                return "starts"
            for _ in range(_MAX_REDRAWS):
                gx = random() * width * 0.5 * -sign
                gy = (random() - 0.5) * width
                if not _too_close(gx, gy, goals, r + margin):
                    break
            else:
                return "goals"
        starts = np.vstack((starts, (px, py, r)))
        goals = np.vstack((goals, (gx, gy, r)))
    return starts[1:, :2].copy(), goals[1:, :2].copy()


def crowdnav_case(cfg: CrowdConfig, case: int) -> tuple[np.ndarray, np.ndarray]:
    """CrowdNav's test case ``case``: :func:`draw_people` from the legacy generator seeded
    1000 + ``case`` (a private ``RandomState``, the stream of ``np.random.seed``)."""
    case = check_int("case", case, 0)
    legacy = np.random.RandomState(TEST_CASE_OFFSET + case)
    return draw_people(cfg, legacy.random_sample)


# --------------------------------------------------------------------------- rules


def segment_gaps(
    rel: np.ndarray, rel_velocity: np.ndarray, dt: float, radii: np.ndarray, robot_radius: float
) -> np.ndarray:
    """CrowdNav's collision measure: the distance from the origin to each segment from
    ``rel`` to ``rel + rel_velocity·dt`` (n, 2), less r_i + R [m] (negative: collision)."""
    x1, y1 = rel[:, 0], rel[:, 1]
    px = rel_velocity[:, 0] * dt
    py = rel_velocity[:, 1] * dt
    length_sq = px * px + py * py
    moving = length_sq > 0.0
    u = np.zeros_like(x1)
    u[moving] = ((-x1[moving]) * px[moving] + (-y1[moving]) * py[moving]) / length_sq[moving]
    u = np.clip(u, 0.0, 1.0)
    cx = x1 + u * px
    cy = y1 + u * py
    return np.sqrt(cx * cx + cy * cy) - radii - robot_radius


def reaches_goal(end: tuple[float, float], goal: Any, robot_radius: float) -> bool:
    """CrowdNav's success test: the robot's position after the step ``end`` (x, y) [m]
    lies within ``robot_radius`` [m] of ``goal`` (x, y) [m], by ``np.linalg.norm``."""
    return bool(np.linalg.norm(np.array(end) - np.asarray(goal)) < robot_radius)


class CrowdEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = CrowdConfig
    config: CrowdConfig
    scenario_options: ClassVar[tuple[str, ...]] = ("case",)

    def __init__(
        self, render_mode: str | None = None, config: EnvConfig | None = None, **overrides: Any
    ) -> None:
        super().__init__(render_mode, config, **overrides)
        self._event = ""  # "", "timeout", "collision" or "success": this step's outcome
        self._min_gap = math.inf
        self._command = (0.0, 0.0)

    # ------------------------------------------------------------------ scenario

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        if options.get("case") is not None:
            starts, goals = crowdnav_case(cfg, options["case"])
        else:
            starts, goals = draw_people(cfg, rng.random)
        people_cls = OrcaCrowd if cfg.people == "orca" else SocialForceCrowd
        extra = {"one_sim_per_person": cfg.one_sim_per_person} if cfg.people == "orca" else {}
        people = people_cls(
            starts,
            goals,
            cfg.person_radius,
            cfg.person_v_pref,
            robot_visible=cfg.robot_visible,
            **extra,
        )
        half = max(cfg.circle_radius + cfg.person_v_pref, 0.5 * cfg.square_width) + 4.0
        return Layout(
            start=np.array((0.0, -cfg.circle_radius)),
            goal=np.array((0.0, cfg.circle_radius)),
            bounds=((-half, -half), (half, half)),
            motions=[people],
            radii=np.full(cfg.n_people, cfg.person_radius),
            start_heading=0.5 * math.pi,
        )

    # ------------------------------------------------------------------ API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``options={"case": i}`` is CrowdNav's test case i."""
        self._event = ""
        self._min_gap = math.inf
        self._command = (0.0, 0.0)
        obs, info = super().reset(seed=seed, options=options)
        info["danger"] = False
        info["min_gap"] = self._people_gap()
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for ``dt``; a timeout is a truncation named in ``info``."""
        obs, reward, terminated, truncated, info = super().step(action)
        if not terminated and (
            self._event == "timeout"
            or (self.config.rules == "vo_gym" and self._episode.time >= self._time_limit())
        ):
            truncated = True
            info["outcome"] = "timeout"
            info["collision_with"] = ""
        return obs, reward, terminated, truncated, info

    def _time_limit(self) -> float:
        # the last step's clock may read k·dt a hair below time_limit
        return self.config.time_limit - 1e-9 * self.config.dt

    def _kinematics(self) -> str:
        """``"holonomic"`` with ``robot_model="holonomic"``, else the GBM's ``"gbm"``."""
        return "holonomic" if self.config.robot_model == "holonomic" else "gbm"

    # ------------------------------------------------------------------ step pieces

    def _apply_action(self, action: np.ndarray) -> tuple[float, float]:
        if self.config.robot_model == "gbm":
            self._command = super()._apply_action(action)
            return self._command
        a = np.asarray(checks.action_floats(action, self.action_space.shape), dtype=np.float64)
        vx, vy = action_to_velocity(a, self._episode.spec).tolist()
        self._command = (vx, vy)
        return self._command

    def _robot_twist(self) -> tuple[float, float, float]:
        """The robot's world velocity [m/s] and yaw rate [rad/s] during this step."""
        ep = self._episode
        if self.config.robot_model == "holonomic":
            return self._command[0], self._command[1], 0.0
        ep.robot.heading = ep.world.robot.angle
        return ep.robot.world_twist(self.config.robot)

    def _move(self) -> list[str]:
        cfg = self.config
        ep = self._episode
        people = ep.motion
        if isinstance(people, CrowdMotion):  # they see the robot as it was: last velocity
            people.see_robot((ep.robot.x, ep.robot.y), ep.robot_velocity, cfg.robot.radius)
        vx, vy, w = self._robot_twist()
        self._event = ""
        contacts: list[str] = []
        if cfg.rules == "crowdnav":
            contacts = self._crowdnav_checks(vx, vy)
        before = ep.obstacle_positions
        people.step(cfg.dt)
        after = people.positions
        if cfg.rules == "crowdnav":  # kinematic, overlaps allowed: the pymunk world idles
            ep.robot.x += vx * cfg.dt
            ep.robot.y += vy * cfg.dt
            ep.robot.heading += w * cfg.dt
        else:
            contacts = ep.world.step(cfg.dt, ep.substeps, (vx, vy), w, before, after)
            ep.robot.x, ep.robot.y, ep.robot.heading = ep.world.robot_pose
        ep.obstacle_positions = after
        ep.time += cfg.dt
        ep.steps += 1
        ep.robot_velocity = (vx, vy)
        ep.yaw_rate = w
        if self.render_mode is not None:  # the trail is drawn, and only drawn
            ep.trail.append((ep.robot.x, ep.robot.y))
        if cfg.rules == "vo_gym":
            self._min_gap = self._people_gap()
        return contacts

    def _crowdnav_checks(self, vx: float, vy: float) -> list[str]:
        """CrowdNav's timeout, collision and success tests on the state before the move;
        set ``_event`` and ``_min_gap``; return the collision contact, if any."""
        cfg = self.config
        ep = self._episode
        people = ep.motion
        rel = ep.obstacle_positions - np.array((ep.robot.x, ep.robot.y))
        rel_v = people.velocities - np.array((vx, vy))
        gaps = segment_gaps(rel, rel_v, cfg.dt, ep.radii, cfg.robot.radius)
        hit = np.flatnonzero(gaps < 0.0)
        self._min_gap = float(gaps.min()) if gaps.size else math.inf
        end = (ep.robot.x + vx * cfg.dt, ep.robot.y + vy * cfg.dt)
        reaching = reaches_goal(end, ep.layout.goal, cfg.robot.radius)
        if ep.time >= cfg.time_limit - 1:
            self._event = "timeout"
        elif hit.size:
            self._event = "collision"
            return [f"obstacle:{int(hit[0])}"]
        elif reaching:
            self._event = "success"
        return []

    def _update_route(self) -> bool:
        if self.config.rules == "crowdnav":
            return self._event == "success"
        return super()._update_route()

    def _is_terminated(self, reached: bool, contacts: list[str]) -> bool:
        if self.config.rules == "crowdnav":
            return self._event in ("collision", "success")
        return super()._is_terminated(reached, contacts)

    def _info(
        self, terms: dict[str, float], reached: bool, contacts: list[str], terminated: bool
    ) -> dict[str, Any]:
        info = super()._info(terms, reached, contacts, terminated)
        info["min_gap"] = self._min_gap
        info["danger"] = bool(
            self._event == ""
            and not reached
            and not contacts
            and self._min_gap < self.config.discomfort_dist
        )
        return info

    def _people_gap(self) -> float:
        """The smallest robot–person surface gap now [m] (inf without people)."""
        ep = self._episode
        if not ep.radii.size:
            return math.inf
        d = ep.obstacle_positions - np.array((ep.robot.x, ep.robot.y))
        gaps = np.hypot(d[:, 0], d[:, 1]) - ep.radii - self.config.robot.radius
        return float(gaps.min())
