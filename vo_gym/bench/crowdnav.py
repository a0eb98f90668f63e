"""CrowdNav's benchmark (Chen et al., ICRA 2019) on ``vo_gym/Crowd-v0``, scored as
CrowdNav's explorer scores it, beside the published rows.

Per planner and scene, the 500 test cases (``reset(options={"case": i})``) are run
with the holonomic robot, CrowdNav's episode rules and (by default) invisible ORCA
people. The metrics are CrowdNav's explorer's:

* success, collision and timeout rates over the cases;
* navigation time: the mean episode time over the successes [s] (the time limit when
  there are none);
* discomfort frequency: the danger steps (``info["danger"]``) over all steps, where
  an episode counts its time over ``dt`` steps and a timeout counts
  time_limit / dt steps.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "PUBLISHED",
    "CaseResult",
    "CrowdNavRow",
    "crowdnav_env",
    "crowdnav_metrics",
    "format_crowdnav_table",
    "run_case",
    "run_crowdnav",
]

logger = logging.getLogger(__name__)

CASES = 500  # CrowdNav's test_size
PLANNERS = ("vo", "vo-mpc", "orca", "apf", "dwa", "mpc", "straight")
SCENES = ("circle_crossing", "square_crossing")

PUBLISHED: dict[tuple[str, str], tuple[float, float | None, float | None, float | None]] = {
    # (scene, planner): success, collision, timeout, nav time [s], measured with CrowdNav
    # (holonomic robot, invisible ORCA people, 5 people, its 500 test cases)
    ("circle_crossing", "orca"): (0.426, 0.568, 0.006, 10.86),
    ("square_crossing", "orca"): (0.738, 0.258, 0.004, 9.12),
    ("circle_crossing", "straight"): (0.026, None, None, 7.75),
    ("square_crossing", "straight"): (0.206, None, None, None),
    ("circle_crossing", "sarl"): (0.99, None, None, 10.55),  # the paper's table
}
"""CrowdNav's own figures, None where not reported."""


@dataclass(frozen=True)
class CaseResult:
    """One test case: ``outcome`` ("success", "collision", "timeout"), ``time`` at the
    end [s], ``steps`` and ``danger_steps``."""

    case: int
    outcome: str
    time: float
    steps: int
    danger_steps: int


@dataclass(frozen=True)
class CrowdNavRow:
    """CrowdNav's metrics of one planner on one scene.

    Attributes:
        scene, planner: what was run. cases: number of test cases.
        success, collision, timeout: rates in [0, 1].
        nav_time: mean time of the successes [s] (time_limit without any).
        discomfort: danger steps over all steps (timeouts at time_limit / dt steps).
    """

    scene: str
    planner: str
    cases: int
    success: float
    collision: float
    timeout: float
    nav_time: float
    discomfort: float


def crowdnav_env(
    scene: str,
    n_people: int = 5,
    people: str = "orca",
    robot_visible: bool = False,
    **overrides: Any,
) -> Any:
    """``vo_gym/Crowd-v0`` set up as CrowdNav's test: holonomic robot, CrowdNav's rules."""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the ids)

    return gym.make(
        "vo_gym/Crowd-v0",
        scene=scene,
        n_people=n_people,
        people=people,
        robot_visible=robot_visible,
        rules="crowdnav",
        robot_model="holonomic",
        max_obstacles=max(n_people, 1),
        **overrides,
    )


def run_case(env: Any, policy: Any, case: int) -> CaseResult:
    """Run CrowdNav's test case ``case`` of ``env`` with ``policy`` to its end."""
    obs, info = env.reset(options={"case": case})
    policy.reset(seed=case)
    danger = steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        danger += bool(info.get("danger", False))
    return CaseResult(case, str(info["outcome"]), float(info["time"]), steps, danger)


def crowdnav_metrics(
    results: Sequence[CaseResult], time_limit: float, dt: float, scene: str = "", planner: str = ""
) -> CrowdNavRow:
    """CrowdNav's explorer's metrics of ``results`` (time limit and dt in [s])."""
    n = len(results)
    if n == 0:
        raise ValueError("crowdnav_metrics needs at least one case")
    count = {k: sum(r.outcome == k for r in results) for k in ("success", "collision", "timeout")}
    times = [r.time for r in results if r.outcome == "success"]
    nav_time = sum(times) / len(times) if times else time_limit
    total = sum(time_limit if r.outcome == "timeout" else r.time for r in results) / dt
    danger = sum(r.danger_steps for r in results)
    return CrowdNavRow(
        scene=scene,
        planner=planner,
        cases=n,
        success=count["success"] / n,
        collision=count["collision"] / n,
        timeout=count["timeout"] / n,
        nav_time=nav_time,
        discomfort=danger / total if total > 0 else math.nan,
    )


def run_crowdnav(
    planners: Iterable[str] = PLANNERS,
    scenes: Iterable[str] = SCENES,
    cases: int = CASES,
    n_people: int = 5,
    people: str = "orca",
    robot_visible: bool = False,
    make_policy: Callable[[str, Any], Any] | None = None,
    progress: Callable[[CrowdNavRow], None] | None = None,
) -> list[CrowdNavRow]:
    """Run every planner on cases 0 … ``cases`` − 1 of every scene.

    Args:
        make_policy: ``(name, env) -> policy`` (default :func:`planners.make`).
        progress: called with each row as it is done.
    """
    if make_policy is None:
        import planners as planner_registry

        make_policy = planner_registry.make
    rows = []
    for scene in scenes:
        env = crowdnav_env(scene, n_people, people, robot_visible)
        cfg = env.unwrapped.config
        for name in planners:
            policy = make_policy(name, env)
            results = [run_case(env, policy, i) for i in range(cases)]
            row = crowdnav_metrics(results, cfg.time_limit, cfg.dt, scene, name)
            logger.info("%s %s: %s", scene, name, row)
            rows.append(row)
            if progress is not None:
                progress(row)
        env.close()
    return rows


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def format_crowdnav_table(rows: Sequence[CrowdNavRow]) -> str:
    """CrowdNav's table (success, collision, timeout, nav time, discomfort) per scene,
    each measured row followed by CrowdNav's published one where there is one."""
    head = (
        f"{'scene':<16} {'planner':<18} {'cases':>5} {'success':>8} {'collision':>9} "
        f"{'timeout':>8} {'nav time':>8} {'discomfort':>10}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.scene:<16} {r.planner:<18} {r.cases:>5} {r.success:>8.3f} {r.collision:>9.3f} "
            f"{r.timeout:>8.3f} {r.nav_time:>8.2f} {r.discomfort:>10.3f}"
        )
        pub = PUBLISHED.get((r.scene, r.planner))
        if pub is not None:
            s, c, t, nav = pub
            lines.append(
                f"{'':<16} {r.planner + ' (CrowdNav)':<18} {'':>5} {_fmt(s, '8.3f')} "
                f"{_fmt(c, '9.3f'):>9} {_fmt(t, '8.3f'):>8} {_fmt(nav, '8.2f'):>8} {'—':>10}"
            )
    scenes = {r.scene for r in rows}
    for (scene, planner), (s, _, _, nav) in PUBLISHED.items():
        if planner == "sarl" and scene in scenes:
            lines.append(
                f"{scene:<16} {'sarl (paper)':<18} {'':>5} {s:>8.3f} {'—':>9} {'—':>8} "
                f"{_fmt(nav, '8.2f')} {'—':>10}"
            )
    return "\n".join(lines)
