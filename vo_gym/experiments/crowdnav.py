"""CrowdNav's benchmark (Chen et al., ICRA 2019) on ``vo_gym/Crowd-v1``, scored as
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
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vo_gym.progress import progress_bar
from vo_gym.validation import check_int

__all__ = [
    "PUBLISHED",
    "CaseResult",
    "CrowdNavRow",
    "case_rows",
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
class PlannerVariant:
    """A planner under a label: ``planners.make(planner, env, **options)``, reported as
    ``label`` (e.g. a VO-MPC option set in a pre-registered comparison)."""

    label: str
    planner: str
    options: tuple[tuple[str, Any], ...] = ()

    def make(self, env: Any) -> Any:
        """The policy for ``env``."""
        import planners as planner_registry

        return planner_registry.make(self.planner, env, **_thaw(dict(self.options)))


def _freeze(value: Any) -> Any:
    """Mappings as sorted item tuples, lists as tuples (hashable, picklable options)."""
    if isinstance(value, dict):
        return ("__dict__", tuple(sorted((k, _freeze(v)) for k, v in value.items())))
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, tuple) and len(value) == 2 and value[0] == "__dict__":
        return {k: _thaw(v) for k, v in value[1]}
    return value


def load_variants(path: str) -> list[PlannerVariant]:
    """The ``[[variants]]`` of a TOML file: ``label``, ``planner`` and an optional
    ``options`` table each.

    Raises:
        ValueError: a variant without a label or planner, or a label given twice.
    """
    import tomllib

    with open(path, "rb") as f:
        data = tomllib.load(f)
    out: list[PlannerVariant] = []
    for i, item in enumerate(data.get("variants", [])):
        if not isinstance(item.get("label"), str) or not isinstance(item.get("planner"), str):
            raise ValueError(f"{path}: variants[{i}] needs a string label and planner")
        options = item.get("options", {})
        if not isinstance(options, dict):
            raise ValueError(f"{path}: variants[{i}].options must be a table")
        frozen = tuple(sorted((k, _freeze(v)) for k, v in options.items()))
        out.append(PlannerVariant(item["label"], item["planner"], frozen))
    labels = [v.label for v in out]
    if len(set(labels)) != len(labels) or not out:
        raise ValueError(f"{path}: variants need distinct labels (got {labels})")
    return out


def _variant(entry: str | PlannerVariant) -> PlannerVariant:
    return entry if isinstance(entry, PlannerVariant) else PlannerVariant(entry, entry)


@dataclass(frozen=True)
class CaseResult:
    """One test case: ``outcome`` ("success", "collision", "timeout"), ``time`` at the
    end [s], ``steps``, ``danger_steps`` and the policy's episode ``counters`` (its
    ``counters`` property at the end, e.g. VO-MPC's fallbacks and shielded steps; empty
    for a policy without one)."""

    case: int
    outcome: str
    time: float
    steps: int
    danger_steps: int
    counters: tuple[tuple[str, int], ...] = ()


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
    robot_model: str = "holonomic",
    **overrides: Any,
) -> Any:
    """``vo_gym/Crowd-v1`` set up as CrowdNav's test: CrowdNav's rules, the holonomic
    robot by default (``robot_model="gbm"``: the GBM among the same people)."""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the ids)

    return gym.make(
        "vo_gym/Crowd-v1",
        scene=scene,
        n_people=n_people,
        people=people,
        robot_visible=robot_visible,
        rules="crowdnav",
        robot_model=robot_model,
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
    counters = tuple(sorted(dict(getattr(policy, "counters", {}) or {}).items()))
    return CaseResult(case, str(info["outcome"]), float(info["time"]), steps, danger, counters)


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


_CHUNK = 50
"""Test cases per worker task."""


_WORKER_CACHE: dict[tuple[Any, ...], tuple[Any, Any]] = {}


def _run_chunk(
    scene: str,
    variant: PlannerVariant,
    cases: tuple[int, ...],
    n_people: int,
    people: str,
    robot_visible: bool,
    robot_model: str = "holonomic",
) -> list[CaseResult]:
    """One worker task: ``cases`` of ``scene`` with the planner ``variant`` (env and
    planner built once per worker and kept for its next tasks)."""
    key = (scene, variant, n_people, people, robot_visible, robot_model)
    if key not in _WORKER_CACHE:
        env = crowdnav_env(scene, n_people, people, robot_visible, robot_model)
        _WORKER_CACHE[key] = (env, variant.make(env))
    env, policy = _WORKER_CACHE[key]
    return [run_case(env, policy, i) for i in cases]


def run_crowdnav(
    planners: Iterable[str | PlannerVariant] = PLANNERS,
    scenes: Iterable[str] = SCENES,
    cases: int = CASES,
    n_people: int = 5,
    people: str = "orca",
    robot_visible: bool = False,
    make_policy: Callable[[str, Any], Any] | None = None,
    progress: bool | Callable[[CrowdNavRow], None] = True,
    n_jobs: int = 1,
    on_row: Callable[[CrowdNavRow], None] | None = None,
    on_cases: Callable[[str, str, Sequence[CaseResult]], None] | None = None,
    first_case: int = 0,
    robot_model: str = "holonomic",
) -> list[CrowdNavRow]:
    """Run every planner on cases ``first_case`` … ``first_case + cases`` − 1 of every
    scene (default 0 … ``cases`` − 1).

    Every case resets the env with its own case number and the policy with
    ``seed=case``, so the rows do not depend on ``n_jobs`` or on the order of the work.

    Args:
        planners: planner names, or :class:`PlannerVariant` (a planner with options under
            a label; the row's ``planner`` is the label).
        make_policy: ``(name, env) -> policy`` (default :func:`planners.make`); only with
            ``n_jobs=1`` (the workers build their planners with :func:`planners.make`).
        progress: a progress bar on stderr over the scenes × planners × cases test cases
            (counts, ETA; drawn only when stderr is a terminal). A callable is taken as
            ``on_row`` (its meaning before 0.2; deprecated).
        n_jobs: worker processes; the cases are cut into chunks of 50 per task.
        on_row: called with each row as it is done, in the order of the returned rows.
        on_cases: called with (scene, planner, the row's case results in case order)
            as each row is done (e.g. to write them per case).
        first_case: the first test case.
        robot_model: "holonomic" (CrowdNav's robot) or "gbm".
    """
    if callable(progress):
        warnings.warn(
            "run_crowdnav(progress=<callable>) is deprecated: pass the row callback as "
            "on_row=...; progress is now the progress bar's flag",
            DeprecationWarning,
            stacklevel=2,
        )
        on_row, progress = progress, True
    variants = [_variant(p) for p in planners]
    scenes = list(scenes)
    cases = check_int("cases", cases, 1)
    n_jobs = check_int("n_jobs", n_jobs, 1)
    first_case = check_int("first_case", first_case, 0)
    case_ids = range(first_case, first_case + cases)
    if n_jobs > 1 and make_policy is not None:
        raise ValueError("make_policy needs n_jobs=1: workers build planners by name")
    bar = progress_bar(len(scenes) * len(variants) * cases, "crowdnav", bool(progress), "case")
    with bar:
        if n_jobs > 1:
            return _run_parallel(
                variants, scenes, case_ids, n_people, people, robot_visible, n_jobs, bar,
                on_row, on_cases, robot_model,
            )  # fmt: skip
        rows = []
        for scene in scenes:
            env = crowdnav_env(scene, n_people, people, robot_visible, robot_model)
            cfg = env.unwrapped.config
            for variant in variants:
                bar.set_description(f"crowdnav {scene} {variant.label}")
                if make_policy is None:
                    policy = variant.make(env)
                else:
                    policy = make_policy(variant.planner, env)
                results = []
                for i in case_ids:
                    results.append(run_case(env, policy, i))
                    bar.update(1)
                rows.append(_row(results, cfg, scene, variant.label, on_row, on_cases))
            env.close()
        return rows


def _row(
    results: Sequence[CaseResult],
    cfg: Any,
    scene: str,
    name: str,
    on_row: Callable[[CrowdNavRow], None] | None,
    on_cases: Callable[[str, str, Sequence[CaseResult]], None] | None = None,
) -> CrowdNavRow:
    row = crowdnav_metrics(results, cfg.time_limit, cfg.dt, scene, name)
    logger.info("%s %s: %s", scene, name, row)
    if on_cases is not None:
        on_cases(scene, name, results)
    if on_row is not None:
        on_row(row)
    return row


def _run_parallel(
    planners: Sequence[PlannerVariant],
    scenes: Sequence[str],
    cases: range,
    n_people: int,
    people: str,
    robot_visible: bool,
    n_jobs: int,
    bar: Any,
    on_row: Callable[[CrowdNavRow], None] | None,
    on_cases: Callable[[str, str, Sequence[CaseResult]], None] | None = None,
    robot_model: str = "holonomic",
) -> list[CrowdNavRow]:
    """The chunks of every (scene, planner) job on ``n_jobs`` processes; ``bar`` advances
    as each chunk finishes, and each job's row is made (and handed to ``on_row`` and
    ``on_cases``) as soon as it and every job before it are done."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from vo_gym.evaluation.backends import mp_context

    chunks = [tuple(cases[a : a + _CHUNK]) for a in range(0, len(cases), _CHUNK)]
    jobs = [(scene, variant) for scene in scenes for variant in planners]
    results: dict[tuple[str, PlannerVariant], list[list[CaseResult] | None]] = {
        job: [None] * len(chunks) for job in jobs
    }
    setting = (n_people, people, robot_visible, robot_model)
    with ProcessPoolExecutor(n_jobs, mp_context=mp_context()) as pool:
        futures = {
            pool.submit(_run_chunk, *job, chunk, *setting): (job, k)
            for job in jobs
            for k, chunk in enumerate(chunks)
        }
        configs = {
            s: crowdnav_env(s, n_people, people, robot_visible).unwrapped.config for s in scenes
        }
        rows: list[CrowdNavRow] = []
        try:
            for future in as_completed(futures):
                job, k = futures[future]
                results[job][k] = future.result()
                bar.update(len(chunks[k]))
                while len(rows) < len(jobs) and all(
                    part is not None for part in results[jobs[len(rows)]]
                ):
                    scene, variant = jobs[len(rows)]
                    done = [r for part in results[(scene, variant)] for r in part or ()]
                    rows.append(_row(done, configs[scene], scene, variant.label, on_row, on_cases))
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return rows


def case_rows(scene: str, planner: str, results: Sequence[CaseResult]) -> list[dict[str, Any]]:
    """One flat dict per case (scene, planner, case, outcome, time [s], steps,
    danger_steps, then each counter as ``counter:<name>``), for a per-case CSV."""
    names = sorted({k for r in results for k, _ in r.counters})
    out = []
    for r in results:
        counts = dict(r.counters)
        row: dict[str, Any] = {
            "scene": scene,
            "planner": planner,
            "case": r.case,
            "outcome": r.outcome,
            "time": r.time,
            "steps": r.steps,
            "danger_steps": r.danger_steps,
        }
        row.update({f"counter:{k}": counts.get(k, 0) for k in names})
        out.append(row)
    return out


def read_case_rows(path: str) -> list[dict[str, Any]]:
    """The rows of a ``crowdnav_cases.csv`` (:func:`case_rows`), numbers parsed (an empty
    counter cell, a planner without that counter, reads as 0)."""
    import csv

    out = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {"scene": raw["scene"], "planner": raw["planner"]}
            row["case"], row["outcome"] = int(raw["case"]), raw["outcome"]
            row["time"], row["steps"] = float(raw["time"]), int(raw["steps"])
            row["danger_steps"] = int(raw["danger_steps"])
            for key, value in raw.items():
                if key.startswith("counter:"):
                    row[key] = int(value) if value else 0
            out.append(row)
    return out


def markdown_tables(
    cases: Sequence[Mapping[str, Any]],
    reference: str = "vo",
    time_limit: float = 25.0,
    dt: float = 0.25,
) -> str:
    """Markdown tables of per-case results (:func:`read_case_rows`): CrowdNav's metrics
    per scene and planner (:func:`crowdnav_metrics`), then each other planner against
    ``reference`` on the cases both reach (mean nav-time difference [s] with its 95%
    t-interval, the cases where each is faster) and its share of shielded and fallback
    steps; the second table only if ``reference`` is in ``cases``."""
    from vo_gym.evaluation.stats import paired_difference

    scenes = list(dict.fromkeys(r["scene"] for r in cases))
    names = list(dict.fromkeys(r["planner"] for r in cases))
    by = {(s, p): sorted((r for r in cases if r["scene"] == s and r["planner"] == p),
                         key=lambda r: r["case"]) for s in scenes for p in names}  # fmt: skip
    lines = [
        "| scene | planner | cases | success | collision | timeout | nav time [s] | discomfort |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in scenes:
        for p in names:
            rs = by[(s, p)]
            if not rs:
                continue
            results = [
                CaseResult(r["case"], r["outcome"], r["time"], r["steps"], r["danger_steps"])
                for r in rs
            ]
            m = crowdnav_metrics(results, time_limit, dt, s, p)
            lines.append(
                f"| {s.removesuffix('_crossing')} | {p} | {m.cases} | {m.success:.3f} | "
                f"{m.collision:.3f} | {m.timeout:.3f} | {m.nav_time:.2f} | {m.discomfort:.3f} |"
            )
    if not any(by.get((s, reference)) for s in scenes):
        return "\n".join(lines)  # no reference in the file: no paired table
    lines += [
        "",
        f"| scene | planner | common successes | nav time − {reference}'s [s] | "
        "faster / slower cases | shielded steps | fallback steps |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in scenes:
        ref = {r["case"]: r for r in by[(s, reference)] if r["outcome"] == "success"}
        for p in names:
            if p == reference or not by[(s, p)]:
                continue
            rs = by[(s, p)]
            pairs = [(r["time"], ref[r["case"]]["time"]) for r in rs
                     if r["outcome"] == "success" and r["case"] in ref]  # fmt: skip
            diff = paired_difference([a for a, _ in pairs], [b for _, b in pairs])
            faster = sum(a < b for a, b in pairs)
            slower = sum(a > b for a, b in pairs)
            steps = sum(r["steps"] for r in rs)
            shielded = sum(r.get("counter:shielded_steps", 0) for r in rs) / max(steps, 1)
            fallbacks = sum(r.get("counter:fallbacks", 0) for r in rs) / max(steps, 1)
            lines.append(
                f"| {s.removesuffix('_crossing')} | {p} | {len(pairs)} | "
                f"{diff.format(2)} | {faster} / {slower} | {shielded:.4f} | {fallbacks:.4f} |"
            )
    return "\n".join(lines)


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def format_crowdnav_table(
    rows: Sequence[CrowdNavRow],
    published: bool = True,
    variants: Sequence[PlannerVariant] | None = None,
) -> str:
    """CrowdNav's table (success, collision, timeout, nav time, discomfort) per scene,
    each measured row followed by CrowdNav's published one where there is one.

    Args:
        published: show CrowdNav's own rows; they were measured in its default test
            (5 invisible ORCA people), so pass False for any other setting.
        variants: the variants the rows were run under (rows are then labelled by
            variant). A row gets CrowdNav's published row only when its variant is that
            planner with no options: a variant labelled "orca" that is VO-MPC with an
            ORCA forecaster is not CrowdNav's ORCA.
    """
    same = None if variants is None else {v.label: v.planner for v in variants if not v.options}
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
        planner = r.planner if same is None else same.get(r.planner)
        measured = published and planner and planner != "sarl"  # sarl: the paper's, below
        pub = PUBLISHED.get((r.scene, planner)) if measured else None
        if pub is not None:
            s, c, t, nav = pub
            lines.append(
                f"{'':<16} {r.planner + ' (CrowdNav)':<18} {'':>5} {_fmt(s, '8.3f')} "
                f"{_fmt(c, '9.3f'):>9} {_fmt(t, '8.3f'):>8} {_fmt(nav, '8.2f'):>8} {'—':>10}"
            )
    scenes = {r.scene for r in rows}
    for (scene, planner), (s, _, _, nav) in PUBLISHED.items() if published else ():
        if planner == "sarl" and scene in scenes:
            lines.append(
                f"{scene:<16} {'sarl (paper)':<18} {'':>5} {s:>8.3f} {'—':>9} {'—':>8} "
                f"{_fmt(nav, '8.2f')} {'—':>10}"
            )
    return "\n".join(lines)
