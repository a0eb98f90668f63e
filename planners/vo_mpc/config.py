"""VO-MPC's options (:class:`VOMPCConfig`) and the names its choice fields accept."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from vo_gym.prediction import TrackerConfig
from vo_gym.reachable import PLANNING_MODELS
from vo_gym.validation import (
    check_choice,
    check_finite_array,
    check_int,
    check_names,
    check_real,
    replace_fields,
)

__all__ = [
    "EXTRA_STARTS",
    "FEASIBILITY_TOL",
    "HESSIANS",
    "QP_SOLVERS",
    "SHIELD_TARGETS",
    "SOLVERS",
    "VOMPCConfig",
]

SOLVERS: tuple[str, ...] = ("sqp", "ipopt")
"""Names accepted by :attr:`VOMPCConfig.solver`."""

QP_SOLVERS: tuple[str, ...] = ("daqp", "qpoases", "osqp", "qrqp")
"""QP solvers of the casadi wheel accepted by :attr:`VOMPCConfig.qp_solver` (for ``"sqp"``)."""

HESSIANS: tuple[str, ...] = ("convex", "exact", "limited-memory")
"""Names accepted by :attr:`VOMPCConfig.hessian`."""

SHIELD_TARGETS: tuple[str, ...] = ("nearest", "vo")
"""Names accepted by :attr:`VOMPCConfig.shield_target`."""

EXTRA_STARTS: tuple[str, ...] = ("goal", "left", "right", "stop")
"""Names accepted in :attr:`VOMPCConfig.extra_starts`."""

FEASIBILITY_TOL = 1e-4
"""[m] on VO values, [m²/s²] on the squared speed and velocity-change constraints, [m/s] on
the rows of ``robot_model="gbm"``: a plan violating a constraint by more than this is
rejected."""

VO_MPC_TRACKER = TrackerConfig(inflation_k=1.0, adaptive=True)
"""VO-MPC's default tracker settings: :class:`~vo_gym.prediction.TrackerConfig`'s
defaults except ``inflation_k`` = 1.0 (the tracker's own default is 2.0) and
``adaptive=True`` (the inflation follows how well each track's forecasts have matched the
measurements: on HighwayRamp-v1 seeds 1, 7 and 9, where the fixed schedule's inflated
discs made the robot ride along with a lane of traffic into the end wall or time out,
the adaptive tracker reaches the exit); ``dt`` is left unset and becomes the planner's
control period."""

HOLONOMIC_DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        "shield_empty_rav": True,
        "w_smooth": 0.1,
        "tracker": MappingProxyType({"inflation_k": 0.0, "forecast": "social-force"}),
    }
)
"""What VO-MPC's defaults change for a holonomic robot (``ControlSpec.kinematics ==
"holonomic"``, e.g. Crowd's robot as CrowdNav drives it): the shield also acts when
classic VO's RAV is empty, and the forecasts are not inflated. Such a robot reaches the
whole speed disc every step, so the current uninflated VO is an exact one-step test and
classic VO's least-bad velocity is always in reach; the GBM reaches a small set and keeps
the inflation's margins and the plan. Chosen by issue 26's pre-registered comparison,
round 3 (``docs/preregistered/issue26-round3.toml``: CrowdNav's cases 500-699 of both
scenes and the crowd-gbm cell's seeds 5200-5399; the results are in
``docs/results/crowdnav-round3/`` and ``docs/results/crowd-vo-mpc-r3/``); round 4
(``issue26-round4.toml``, cases 700-899, ``docs/results/crowdnav-round4/``) added the
lighter smoothing weight ``w_smooth`` 0.1 (a tie on success, 0.008 s lower mean nav time);
round 8 (``issue26-round8.toml``, cases 1500-1699 with ORCA, social-force, visible and 10
people, ``docs/results/crowdnav-round8/``) made the social-force rollout of the tracked
people (``TrackerConfig.forecast="social-force"``) the forecast's means: 35 cases won, 10
lost over the 1600 paired cases (McNemar p < 0.001), most of the wins among social-force
people, the mean nav time on the common successes +0.05 s [-0.01, +0.10]. The GBM keeps
the constant-acceleration Kalman filter: rounds 6 and 7 found every rollout significantly
worse for it. Only Crowd's robot is holonomic, so the rollout models people wherever these
defaults apply. :func:`default_config` applies it; a :class:`VOMPCConfig` given
explicitly is used as it is."""


GBM_DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        "robot_model": "gbm",
        "escape_check": True,
        "shield_tau": 2.0,
        "extra_starts": ("goal", "left", "right", "stop"),
    }
)
"""What VO-MPC's defaults change for the GBM robot (``ControlSpec.kinematics == "gbm"``):

- it plans on the GBM's own one-step reachable set, the wheel state propagated through
  the horizon (``robot_model="gbm"``), instead of the point model's acceleration disc;
  its shield and fallbacks use the same set. Issue 26's pre-registered round 10
  (``docs/preregistered/issue26-round10.toml``, suite ``vo-mpc-r10``, seeds 7000-7199 of
  the robustness suite's GBM cells, SharpTurn and two more crowds;
  ``docs/results/vo-mpc-r10/``): 63 seeds won and 32 lost pooled (McNemar p = 0.002), no
  cell significantly worse, the lead in time over classic VO kept wherever the point
  model had it; it costs act() time (e.g. 1.46 -> 2.28 ms mean on SCurve). Planning
  steps coarser than the control period (``step_dt``) need ``robot_model="point"``;
- it executes no first velocity that leaves the robot no escape when a reachable one
  leaves it one (``escape_check``, margin 0.1 m, horizon 2 s). Round 11
  (``issue26-round11.toml``, suite ``vo-mpc-r11``, seeds 7200-7399;
  ``docs/results/vo-mpc-r11/``): 29 won and 6 lost pooled (p < 0.001), no cell
  significantly worse, the time on the common successes within 0.1 s of round 10's;
- its shield, fallbacks and second start test against the VOs of the next 2 s instead of
  3 s (``shield_tau`` 2.0; the plan's own VO rows keep ``tau`` 3 s). Round 12
  (``issue26-round12.toml``, suite ``vo-mpc-r12``, seeds 7400-7599;
  ``docs/results/vo-mpc-r12/``), a rule for saving time: no cell significantly worse,
  16 seeds won and 14 lost pooled, 0.30 s [0.26, 0.34] faster on the 2454 common
  successes (0.971 of the time), HighwayRamp 1.74 s and the S-curves 0.14-0.27 s;
- it solves from four more starts, each packed with the wheel frames of its own
  velocities, and keeps the plan of lowest objective (``extra_starts``: the ideal
  velocity, it turned 60 degrees either way, standing still). Round 16
  (``issue26-round16.toml``, suite ``vo-mpc-r16``, seeds 8400-8599;
  ``docs/results/vo-mpc-r16/``), a rule for saving time: no cell
  significantly worse, 41 seeds won and 10 lost pooled (McNemar p < 0.001; the crowd
  among social-force people 9 / 1 and SharpTurn 13 / 2), 0.27 s [0.22, 0.32] faster on
  the 2467 common successes (0.972 of the time), the crowd cell 0.55 s. It costs act()
  time: up to four more solves a step (e.g. 3.5 -> 11.7 ms mean on SCurve, 5.6 -> 18.0 ms
  in the crowd cell)."""


def default_config(kinematics: str = "gbm") -> VOMPCConfig:
    """VO-MPC's defaults for a robot of ``kinematics`` (:attr:`ControlSpec.kinematics
    <vo_gym.interface.ControlSpec.kinematics>`): :class:`VOMPCConfig()` with
    :data:`GBM_DEFAULTS` for the GBM, with :data:`HOLONOMIC_DEFAULTS` for a holonomic
    robot."""
    if kinematics == "holonomic":
        options = dict(HOLONOMIC_DEFAULTS)
        options["tracker"] = dict(options["tracker"])
        return VOMPCConfig.from_options(None, **options)
    return VOMPCConfig.from_options(None, **GBM_DEFAULTS)


_REAL_RANGES: dict[str, tuple[bool, bool]] = {
    "w_goal": (True, True),
    "w_smooth": (False, True),
    "tau": (True, True),
    "safety_margin": (False, True),
    "goal_smoothing": (True, True),
    "velocity_smoothing": (True, True),
    "vo_eps": (True, True),
    "tol": (True, True),
    "waypoint_tolerance": (True, True),
    "slack_weight": (True, True),
    "trust_inflation": (False, True),
    "escape_horizon": (True, True),
    "escape_margin": (False, True),
}
"""Real-valued fields of :class:`VOMPCConfig`, all >= 0: (0 excluded, inf excluded)."""


@dataclass(frozen=True)
class VOMPCConfig:
    """Options of the VO-MPC planner, validated at construction.

    Attributes:
        horizon: N, the number of planned steps [-].
        step_dt: Δt, the length of a planned step [s]; None: the control period.
        w_goal: weight of the waypoint-distance cost Σ‖p_k − p_w‖ [1/m].
        w_smooth: weight of the velocity-change cost Σ‖v_k − v_{k−1}‖ [s/m].
        tau: truncation horizon of the velocity obstacles [s] (of step 1's; see shrink_tau).
        shrink_tau: truncate step k's VO at tau − (k−1)·step_dt (at least step_dt), so all
            steps look ahead to the same instant; False: tau at every step
            (:func:`planners.vo_mpc.step_taus`).
        safety_margin: added to robot radius + inflated obstacle radius [m].
        constraint_slots: K, the number of obstacle constraint slots of the problem [-];
            the nearest relevant obstacles fill them. (Not the env's observation slots,
            ``EnvConfig.max_obstacles``: an observation may hold more or fewer obstacles.)
        goal_smoothing: ε of the smoothed position norm [m].
        velocity_smoothing: ε of the smoothed velocity-change norm [m/s].
        vo_eps: smoothing of the distance norm inside :func:`vo_gym.geometry.vo_value` [m].
        tracker: the obstacle tracker's settings (noises, inflation_k, max_inflation; see
            :class:`~vo_gym.prediction.TrackerConfig`). The default,
            :data:`VO_MPC_TRACKER`, is the tracker's defaults with ``inflation_k`` = 1.0
            (the radius grows by one forecast position std, not two) and ``adaptive``
            inflation (scaled by each track's measured forecast accuracy). Its ``dt`` may be
            left None: the planner runs the tracker at the control period (a ``dt`` that
            is set must equal it). :meth:`from_options` also takes ``tracker`` as a
            mapping of field overrides, e.g. ``tracker={"inflation_k": 2.0}``.
        solver: one of :data:`SOLVERS`.
        qp_solver: QP solver of ``"sqp"``, one of :data:`QP_SOLVERS`.
        hessian: one of :data:`HESSIANS` (see :mod:`planners.vo_mpc`).
        retry_exact: when the solver returns no feasible plan, solve again from the same
            warm start with the exact Hessian before falling back.
        jit: generate, compile (gcc) and cache C code for the NLP functions.
        cache_dir: where compiled problems are cached; None: ``$XDG_CACHE_HOME/vo-gym/casadi``
            (default ``~/.cache/vo-gym/casadi``), or the temp dir if that is not writable.
        max_iter: iteration limit of the NLP solver [-].
        tol: optimality (dual infeasibility) tolerance of the NLP solver [-].
        warm_start_duals: warm-start the multipliers too (shifted, re-mapped by obstacle id).
        waypoints: optional global path (W, 2) [m], followed in order before the goal
            (None or empty: none).
        waypoint_tolerance: a waypoint counts as reached within this distance [m].
        soft_constraints: the VO constraints carry slack, one s_j >= 0 [m] per obstacle slot
            (every step's row of slot j reads value − s_j <= 0), and the wall rows one more
            for them all, with the exact L1 penalty
            ``slack_weight``·Σ s_j in the cost: an infeasible scene yields the plan of least
            violation instead of a fallback. False: the hard constraints (the problem is then
            exactly the one without slack).
        slack_weight: cost per metre of slack [1/m, the cost's units per m]. The penalty is
            exact (the soft problem's solution is the hard one's wherever that is feasible)
            when it exceeds the sum over steps of a slot's VO multipliers at the hard optimum.
            Measured in hard closed-loop solves (default options, 400 steps each of
            Crossing-v1 with 10 obstacles, SCurve-v1 with 4–6 and HighwayRamp-v1, seeds
            from 5000): of 11970 slot-solves, 1477 had a binding VO multiplier sum, median
            1.8, p90 7.2, p99 15.5, the largest 59.6; 100 is above them all. (The slacks
            enter the NLP scaled by this weight, so a larger one costs no conditioning.)
            The same weight prices the walls' slack.
        adaptive_horizon: switch a slot's VO rows off at the steps beyond where its forecast
            is trusted (its inflation, inflated radius − radius, exceeds ``trust_inflation``),
            keeping at least ``min_trusted_steps`` steps (:func:`planners.vo_mpc.trusted_steps`).
        trust_inflation: the largest forecast inflation that is still trusted [m].
        min_trusted_steps: the fewest steps whose VO rows stay on per slot [-].
        robot_model: the model of the robot's velocity limits, one of
            :data:`vo_gym.reachable.PLANNING_MODELS`: ``"point"``, ‖v_k − v_{k−1}‖ ≤
            a_max·Δt; ``"gbm"``, the GBM's one-step reachable set per step, with the wheel
            state propagated through the horizon (:mod:`planners.vo_mpc.wheels`; needs
            ``step_dt`` None or the control period). Refused for a holonomic spec.
        hard_steps: with ``soft_constraints``, the VO rows of the first ``hard_steps``
            steps carry no slack (hard near the robot, soft beyond) [-]; a plan that
            violates them is rejected like a hard problem's, and the fallbacks take over.
            Default 1, and :attr:`shield` on: issue 26's pre-registered comparison
            (``docs/preregistered/issue26-crowd-vo-mpc.toml`` and its rounds 2 and 3).
        slack_per_step: with ``soft_constraints``, one slack per VO row (slot and step)
            instead of one per slot: a slot's slack at a far step, where the inflated
            forecast makes the hard problem infeasible, then no longer lets the near steps
            enter that slot's VO for free (each row's violation is paid for).
        shield: never execute a first velocity inside the current uninflated VO when
            classic VO finds one outside: the first planned velocity is checked against
            the VO^tau of the obstacles as measured now (no forecast, no inflation; radius
            + ``safety_margin``, horizon ``shield_tau``, by default ``tau``; walls and
            static circles as classic VO has them), and if it is inside while classic
            VO's RAV (same robot model) is not empty, it is replaced
            (:attr:`shield_target`). Each such step is counted
            (``counters["shielded_steps"]``, ``debug.shielded``).
        shield_target: what replaces a shielded first velocity, one of
            :data:`SHIELD_TARGETS`: ``"nearest"``, the RAV velocity nearest to it;
            ``"vo"``, classic VO's own choice.
        shield_empty_rav: with ``shield``, also when classic VO's RAV is empty (every
            reachable velocity is inside some VO^tau, e.g. the robot already within the
            safety margin of a person who slows down ahead of it): the first velocity is
            replaced by classic VO's empty-RAV choice (the least penetrating velocity, or
            braking) whenever it penetrates the VOs deeper than that choice by more than
            :data:`planners.vo.PENETRATION_TOL` (worst :func:`planners.vo.vo_penetration`
            over obstacles and walls). Counted as a shielded step. False: the plan is kept
            when RAV is empty.
        relax_hard_steps: with ``soft_constraints`` and ``hard_steps`` > 0, when no solver
            returns a plan that keeps the hard rows (e.g. the robot already within the
            inflated margin of a wall or a person, so no first velocity is outside), solve
            once more with every VO row soft (``hard_steps=0``, the same problem otherwise)
            before the fallbacks, and accept that plan if it passes its own check; the
            shield then checks its first velocity against the uninflated VO. Only with the
            planner's own CasADi solvers (injected or reassigned ``solvers`` are the
            whole solve, then the fallbacks). Counted in
            ``counters["relaxed_steps"]``. False: the fallback chain takes over at once.
            Default True: issue 26's round 4 (``docs/preregistered/issue26-round4.toml``;
            ``docs/results/vo-mpc-r4/``: SharpTurn 0.040 -> 0.580 success, no cell worse).
        vo_warm_start: also solve from classic VO's velocity held over the horizon
            (same robot model, measured obstacles, RAV not empty) whenever it differs
            from the solved plan's first velocity by more than
            :data:`planners.vo_mpc.planner.SECOND_START_GAP` · max speed, and keep the
            plan of lower objective (cost plus the slacks' penalty). The shifted
            previous plan holds the robot to the side of a person it chose earlier; VO's
            velocity is the other homotopy it would take. Counted in
            ``counters["second_starts"]`` (solves) and ``counters["second_wins"]``.
            Default True: issue 26's round 5 (``docs/preregistered/issue26-round5.toml``;
            ``docs/results/crowdnav-round5/``, ``docs/results/vo-mpc-r5/``). With a small
            reach per step (the point model at 0.1 s) the gap never exceeds the threshold
            and the option is idle.
        extra_starts: more starts to solve from after the warm start (and classic VO's
            velocity), each a velocity held over the horizon: ``"goal"`` the ideal
            velocity toward the goal, ``"left"`` / ``"right"`` it turned by
            :data:`planners.vo_mpc.planner.SIDE_START_ANGLE` counter-clockwise /
            clockwise, ``"stop"`` standing still. The plan of lowest objective (cost plus
            the slacks' penalty) over all starts is kept. With ``robot_model="gbm"`` each
            start is the velocities the wheel controller reaches along it and gets its
            own wheel frames (:func:`planners.vo_mpc.wheels.horizon_frames`), so a start
            may turn away from the previous plan's headings; the warm start and classic
            VO's start keep the previous plan's frames. Solved only when the warm start's
            solve returned a plan. Counted in ``counters["extra_starts"]`` (solves) and
            ``counters["extra_wins"]``. Empty here.
        escape_check: never execute a first velocity that leaves the robot no escape
            when a reachable one leaves it one (:func:`planners.vo_mpc.escape.has_escape`:
            from where the first velocity takes the robot, some evasive manoeuvre keeps
            it clear of every measured obstacle, moving on at its measured velocity, of
            the static circles and inside the walls, for ``escape_horizon``). Checked
            after the shield; the replacement is the nearest to the plan's first
            velocity among classic VO's reachable samples, braking and holding. Counted
            in ``counters["escape_steps"]`` (``debug.escaped``). False here; True in
            VO-MPC's defaults for the GBM robot (:data:`GBM_DEFAULTS`, round 11).
        escape_horizon: how long an escape must stay clear [s], > 0.
        escape_margin: the clearance an escape must keep from every obstacle [m], >= 0.
        shield_tau: the truncation horizon of classic VO's velocity obstacles inside
            VO-MPC [s], > 0: the shield's test, its replacement, the fallbacks and the
            second start (:attr:`vo_warm_start`) use VO^shield_tau of the obstacles as
            measured now; None: :attr:`tau`. Lets the plan's own VO rows look less far
            ahead than the safety test of the executed velocity. None here; 2.0 in
            VO-MPC's defaults for the GBM robot (:data:`GBM_DEFAULTS`, round 12).
    """

    horizon: int = 10
    step_dt: float | None = None
    w_goal: float = 1.0
    w_smooth: float = 0.5
    tau: float = 3.0
    shrink_tau: bool = True
    safety_margin: float = 0.1
    constraint_slots: int = 10
    goal_smoothing: float = 0.05
    velocity_smoothing: float = 0.1
    vo_eps: float = 0.01
    tracker: TrackerConfig = VO_MPC_TRACKER
    solver: str = "sqp"
    qp_solver: str = "daqp"
    hessian: str = "convex"
    retry_exact: bool = True
    jit: bool = False
    cache_dir: str | None = None
    max_iter: int = 30
    tol: float = 1e-4
    warm_start_duals: bool = True
    waypoints: tuple[tuple[float, float], ...] = ()
    waypoint_tolerance: float = 0.5
    soft_constraints: bool = True
    slack_weight: float = 100.0
    adaptive_horizon: bool = False
    trust_inflation: float = 0.5
    min_trusted_steps: int = 3
    robot_model: str = "point"
    hard_steps: int = 1
    slack_per_step: bool = False
    shield: bool = True
    shield_target: str = "nearest"
    shield_empty_rav: bool = False
    relax_hard_steps: bool = True
    vo_warm_start: bool = True
    extra_starts: tuple[str, ...] = ()
    escape_check: bool = False
    escape_horizon: float = 2.0
    escape_margin: float = 0.1
    shield_tau: float | None = None

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name, (low_open, high_open) in _REAL_RANGES.items():
            value = check_real(
                f"VOMPCConfig.{name}",
                getattr(self, name),
                0.0,
                math.inf,
                low_open=low_open,
                high_open=high_open,
            )
            put(name, value)
        if self.step_dt is not None:
            put(
                "step_dt",
                check_real("VOMPCConfig.step_dt", self.step_dt, 0.0, math.inf, low_open=True),
            )
        if self.shield_tau is not None:
            put(
                "shield_tau",
                check_real("VOMPCConfig.shield_tau", self.shield_tau, 0.0, math.inf,
                           low_open=True, high_open=True),
            )  # fmt: skip
        put("horizon", check_int("VOMPCConfig.horizon", self.horizon, 1, 200))
        put(
            "constraint_slots",
            check_int("VOMPCConfig.constraint_slots", self.constraint_slots, 0, 200),
        )
        put("max_iter", check_int("VOMPCConfig.max_iter", self.max_iter, 1, 10_000))
        put("hard_steps", check_int("VOMPCConfig.hard_steps", self.hard_steps, 0, 200))
        put(
            "min_trusted_steps",
            check_int("VOMPCConfig.min_trusted_steps", self.min_trusted_steps, 1, 200),
        )
        if not isinstance(self.tracker, TrackerConfig):
            raise ValueError(
                f"VOMPCConfig.tracker must be a TrackerConfig, got {type(self.tracker).__name__}"
            )
        check_choice("VOMPCConfig.solver", self.solver, SOLVERS)
        check_choice("VOMPCConfig.qp_solver", self.qp_solver, QP_SOLVERS)
        check_choice("VOMPCConfig.hessian", self.hessian, HESSIANS)
        check_choice("VOMPCConfig.robot_model", self.robot_model, PLANNING_MODELS)
        check_choice("VOMPCConfig.shield_target", self.shield_target, SHIELD_TARGETS)
        for name in (
            "retry_exact",
            "jit",
            "warm_start_duals",
            "shrink_tau",
            "soft_constraints",
            "adaptive_horizon",
            "shield",
            "shield_empty_rav",
            "relax_hard_steps",
            "vo_warm_start",
            "slack_per_step",
            "escape_check",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"VOMPCConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        if self.cache_dir is not None and not isinstance(self.cache_dir, (str, os.PathLike)):
            raise ValueError(
                f"VOMPCConfig.cache_dir must be a path or None, got {self.cache_dir!r}"
            )
        starts = self.extra_starts
        if isinstance(starts, str) or not isinstance(starts, (tuple, list)):
            raise ValueError(
                f"VOMPCConfig.extra_starts must be a tuple of names from {EXTRA_STARTS}, "
                f"got {starts!r}"
            )
        for name in starts:
            check_choice("VOMPCConfig.extra_starts", name, EXTRA_STARTS)
        if len(set(starts)) != len(starts):
            raise ValueError(f"VOMPCConfig.extra_starts names a start twice: {tuple(starts)!r}")
        put("extra_starts", tuple(starts))
        points = np.asarray(() if self.waypoints is None else self.waypoints, dtype=np.float64)
        points = check_finite_array(
            "VOMPCConfig.waypoints", points.reshape(0, 2) if points.size == 0 else points, (None, 2)
        )
        put("waypoints", tuple((float(x), float(y)) for x, y in points))

    @classmethod
    def from_options(cls, base: VOMPCConfig | None = None, **options: Any) -> VOMPCConfig:
        """``base`` (default :class:`VOMPCConfig()`) with ``options`` replaced, names checked.

        ``tracker`` may be a :class:`~vo_gym.prediction.TrackerConfig` or a mapping of its
        fields, which then replace those of the base's tracker (e.g. on the command line,
        ``-o "tracker={'inflation_k': 2.0}"``).
        """
        check_names(cls, options, "VO-MPC")
        base = base if base is not None else cls()
        tracker = options.get("tracker")
        if isinstance(tracker, Mapping):
            options["tracker"] = replace_fields(
                base.tracker, tracker, "VOMPCConfig.tracker", "field"
            )
        return dataclasses.replace(base, **options) if options else base

    def tracker_config(self, dt: float) -> TrackerConfig:
        """:attr:`tracker` for control period ``dt`` [s]: its ``dt`` filled in if unset.

        Raises:
            ValueError: if :attr:`tracker` has a ``dt`` other than ``dt``.
        """
        if self.tracker.dt is None:
            return dataclasses.replace(self.tracker, dt=dt)
        if self.tracker.dt != dt:
            raise ValueError(
                f"VOMPCConfig.tracker.dt = {self.tracker.dt!r} s must be None or the control "
                f"period {dt!r} s (the tracker is updated once per control step)"
            )
        return self.tracker
