"""Forecast accuracy: how well each forecaster of the tracker predicts CrowdNav's people.

On Crowd's recorded test cases (:func:`~vo_gym.experiments.crowdnav.crowdnav_env`:
CrowdNav's circle and square cases, its episode rules, the holonomic robot, here driven
by the VO planner), every forecaster of :data:`FORECASTERS` is fed the observations of
the same episodes (an :class:`~vo_gym.prediction.ObstacleTracker` each, with the
tracker's default noises and ``dt`` = the env's 0.25 s, updated at every step) and, every
:data:`ISSUE_EVERY` steps (0.5 s) from which the episode still runs :data:`HORIZONS`'
longest (3 s) ahead, forecasts every person. Against the people's true positions:

- ADE at T: the displacement error averaged over the forecast instants 0.25 s .. T;
- FDE at T: the displacement error at T;

each averaged over every (issue step, person) pair of the variant [m]; the pairs are the
same for every forecaster and horizon. Where the people see the robot, the crowd
forecasters put it in their rollouts, on its current velocity held (VO plans no
horizon): the scene's declared visibility is what the forecaster assumes.

Two rows are references for analysis only, never a policy's input (DESIGN.md, "An oracle
for analysis only"): ``orca/true-goals`` and ``social-force/true-goals`` roll the
measured people out toward their true goals. With ORCA people they say how much is left
to gain from estimating what each person wants.

The variants cover both scenes, ORCA and social-force people, the robot visible and
invisible, and 5 and 10 people (:func:`variants`). Each row carries the number of
(issue, person) pairs it averages.
"""

from __future__ import annotations

import datetime
import logging
import math
import shlex
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.evaluation.provenance import git_commit
from vo_gym.forecasters import RobotPlan, orca_rollout, social_force_rollout
from vo_gym.interface import parse_observation
from vo_gym.prediction import ObstacleTracker, TrackerConfig
from vo_gym.validation import check_int

__all__ = [
    "FORECASTERS",
    "HORIZONS",
    "ORACLES",
    "ForecastRow",
    "Variant",
    "forecast_figure",
    "format_forecast_table",
    "quick_variants",
    "result_document",
    "run_forecast_benchmark",
    "variants",
    "write_results",
]

logger = logging.getLogger(__name__)

CASES = 500  # CrowdNav's test cases per scene
QUICK_CASES = 2  # cases per variant of quick mode (:func:`quick_variants`)
HORIZONS = (1.0, 2.0, 3.0)  # [s] ahead
ISSUE_EVERY = 2  # steps between two scored forecasts (0.5 s at Crowd's dt)
SCENES = ("circle_crossing", "square_crossing")
PEOPLE = ("orca", "social_force")
CROWDS = (5, 10)

FORECASTERS: dict[str, dict[str, Any]] = {
    "cv": {"forecast": "cv"},
    "ca": {"forecast": "ca"},
    "orca/current": {"forecast": "orca", "preference": "current"},
    "orca/smoothed": {"forecast": "orca", "preference": "smoothed"},
    "orca/heading": {"forecast": "orca", "preference": "heading"},
    "social-force/current": {"forecast": "social-force", "preference": "current"},
    "social-force/smoothed": {"forecast": "social-force", "preference": "smoothed"},
    "social-force/heading": {"forecast": "social-force", "preference": "heading"},
}
"""Forecaster name -> the TrackerConfig fields that make it."""

ORACLES = ("orca/true-goals", "social-force/true-goals")
"""Reference rows that know the people's true goals (analysis only)."""


@dataclass(frozen=True)
class Variant:
    """One crowd: ``scene``, ``people`` ("orca" or "social_force"), whether they see the
    robot (``visible``) and how many there are (``n_people``)."""

    scene: str
    people: str
    visible: bool
    n_people: int

    @property
    def label(self) -> str:
        """e.g. ``circle, orca, invisible, 5``."""
        seen = "visible" if self.visible else "invisible"
        return f"{self.scene.split('_')[0]}, {self.people}, {seen}, {self.n_people}"


def variants(
    scenes: Iterable[str] = SCENES,
    people: Iterable[str] = PEOPLE,
    visible: Iterable[bool] = (False, True),
    crowds: Iterable[int] = CROWDS,
) -> list[Variant]:
    """Every combination, scene outermost."""
    return [Variant(s, p, v, n) for s in scenes for p in people for v in visible for n in crowds]


def quick_variants() -> list[Variant]:
    """Quick mode's variants: the circle, 5 people, ORCA and social-force people, seen
    and unseen (with :data:`QUICK_CASES` cases each: a check that it all runs)."""
    return variants(scenes=("circle_crossing",), crowds=(5,))


@dataclass(frozen=True)
class ForecastRow:
    """One forecaster on one variant: ADE and FDE at 1, 2 and 3 s [m] over ``samples``
    (issue step, person) pairs of ``cases`` test cases."""

    scene: str
    people: str
    visible: bool
    n_people: int
    forecaster: str
    cases: int
    samples: int
    ade_1: float
    fde_1: float
    ade_2: float
    fde_2: float
    ade_3: float
    fde_3: float


# ---------------------------------------------------------------------------------------
# Recording and scoring one case
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Episode:
    """One recorded case: the parsed observations (T+1), the people's true positions
    (T+1, n, 2) [m] and goals (n, 2) [m], the robot's radius [m] and the step [s]."""

    observations: list[Any]
    truth: np.ndarray
    goals: np.ndarray
    v_pref: np.ndarray
    robot_radius: float
    dt: float


def _record(env: Any, policy: Any, case: int) -> _Episode:
    """Run case ``case`` to its end with ``policy``, keeping what the forecasters see and
    where the people really were."""
    obs, _ = env.reset(options={"case": case})
    policy.reset(seed=case)
    people = env.unwrapped._episode.motion
    observations, truth = [parse_observation(obs)], [np.array(people.positions)]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        done = terminated or truncated
        observations.append(parse_observation(obs))
        truth.append(np.array(people.positions))
    cfg = env.unwrapped.config
    return _Episode(
        observations,
        np.stack(truth),
        np.array(people.goals),
        np.array(people.v_pref),
        float(cfg.robot.radius),
        float(cfg.dt),
    )


def _steps_ahead(dt: float) -> list[int]:
    """The forecast index of each horizon at step ``dt`` [s]."""
    steps = [round(t / dt) for t in HORIZONS]
    if any(abs(k * dt - t) > 1e-9 for k, t in zip(steps, HORIZONS, strict=True)):
        raise ValueError(f"the horizons {HORIZONS} s are not whole steps of dt = {dt} s")
    return steps


def _oracle(name: str, obs: Any, episode: _Episode, robot: RobotPlan | None, n: int) -> Any:
    """The true-goal rollout from the measured people (positions (H, n+1, 2) [m])."""
    ids = obs.obstacle_ids
    run = orca_rollout if name.startswith("orca") else social_force_rollout
    zeros = np.zeros((len(ids), 2))
    return run(
        obs.obstacle_positions, obs.obstacle_velocities, obs.obstacle_radii, zeros,
        episode.v_pref[ids], n, episode.dt, robot, goals=episode.goals[ids],
    )[0]  # fmt: skip


def _score(episode: _Episode, visible: bool, names: Sequence[str]) -> np.ndarray:
    """Per forecaster of ``names``: the sums of ADE and FDE at each horizon and the count
    of (issue, person) pairs, (F, 2 * len(HORIZONS) + 1)."""
    dt = episode.dt
    ahead = _steps_ahead(dt)
    n = max(ahead)
    trackers = {
        name: ObstacleTracker(
            TrackerConfig(dt=dt, adaptive=False, people_see_robot=visible, **FORECASTERS[name])
        )
        for name in names
        if name in FORECASTERS
    }
    sums = np.zeros((len(names), 2 * len(HORIZONS) + 1))
    last = len(episode.observations) - 1
    for t, obs in enumerate(episode.observations):
        for tracker in trackers.values():
            tracker.observe(obs)
        if t % ISSUE_EVERY or t + n > last or len(obs.obstacle_ids) == 0:
            continue
        ids = obs.obstacle_ids
        truth = episode.truth[t + 1 : t + n + 1][:, ids].transpose(1, 0, 2)  # (H, n, 2)
        robot = None
        if visible:
            robot = RobotPlan(obs.position, obs.velocity[None], episode.robot_radius, dt)
        for f, name in enumerate(names):
            if name in trackers:
                fc = trackers[name].forecast(n, robot=robot)
                if not np.array_equal(fc.ids, ids):
                    raise RuntimeError(f"tracker ids {fc.ids} differ from observed {ids}")
                positions = fc.positions
            else:
                positions = _oracle(name, obs, episode, robot, n)
            error = np.linalg.norm(positions[:, 1:] - truth, axis=-1)  # (H, n)
            cumulative = np.cumsum(error, axis=1)
            for i, k in enumerate(ahead):
                sums[f, 2 * i] += (cumulative[:, k - 1] / k).sum()
                sums[f, 2 * i + 1] += error[:, k - 1].sum()
            sums[f, -1] += len(ids)
    return sums


_WORKERS: dict[tuple[Any, ...], tuple[Any, Any]] = {}


def _run_chunk(variant: Variant, cases: tuple[int, ...], names: tuple[str, ...]) -> np.ndarray:
    """The summed errors (F, 7) of ``cases`` of ``variant`` (env and VO built once)."""
    key = (variant.scene, variant.people, variant.visible, variant.n_people)
    if key not in _WORKERS:
        import planners
        from vo_gym.experiments.crowdnav import crowdnav_env

        env = crowdnav_env(variant.scene, variant.n_people, variant.people, variant.visible)
        _WORKERS[key] = (env, planners.make("vo", env))
    env, policy = _WORKERS[key]
    total = np.zeros((len(names), 2 * len(HORIZONS) + 1))
    for case in cases:
        total += _score(_record(env, policy, case), variant.visible, names)
    return total


_CHUNK = 25  # cases per task


def run_forecast_benchmark(
    cases: int = CASES,
    crowd: Sequence[Variant] | None = None,
    names: Sequence[str] | None = None,
    n_jobs: int = 1,
    progress: bool = False,
) -> list[ForecastRow]:
    """ADE and FDE of every forecaster (and reference) on cases 0 .. ``cases`` - 1 of
    every variant. The rows do not depend on ``n_jobs`` (each case is its own
    episode; the sums are added in case order)."""
    cases = check_int("cases", cases, 1, 10_000)
    n_jobs = check_int("n_jobs", n_jobs, 1)
    crowd = variants() if crowd is None else list(crowd)
    names = tuple(list(FORECASTERS) + list(ORACLES) if names is None else names)
    unknown = [n for n in names if n not in FORECASTERS and n not in ORACLES]
    if unknown:
        raise ValueError(
            f"unknown forecasters {unknown}; choose from {list(FORECASTERS) + list(ORACLES)}"
        )
    tasks = [
        (v, tuple(range(start, min(start + _CHUNK, cases))))
        for v in crowd
        for start in range(0, cases, _CHUNK)
    ]
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), desc="forecast", unit="task", disable=not progress,
               file=sys.stderr)  # fmt: skip
    if n_jobs == 1:
        results = []
        for v, chunk in tasks:
            results.append(_run_chunk(v, chunk, names))
            bar.update()
    else:
        from concurrent.futures import ProcessPoolExecutor

        from vo_gym.evaluation.backends import mp_context

        with ProcessPoolExecutor(n_jobs, mp_context=mp_context()) as pool:
            futures = [pool.submit(_run_chunk, v, chunk, names) for v, chunk in tasks]
            results = []
            for future in futures:
                results.append(future.result())
                bar.update()
    bar.close()
    rows = []
    for v in crowd:
        total = np.zeros((len(names), 2 * len(HORIZONS) + 1))
        for (task_v, _), sums in zip(tasks, results, strict=True):
            if task_v == v:
                total += sums
        for f, name in enumerate(names):
            count = total[f, -1]
            means = total[f, :-1] / count if count else np.full(2 * len(HORIZONS), math.nan)
            rows.append(
                ForecastRow(
                    v.scene,
                    v.people,
                    v.visible,
                    v.n_people,
                    name,
                    cases,
                    int(count),
                    *(float(x) for x in means),
                )
            )
        logger.info("%s done", v.label)
    return rows


# ---------------------------------------------------------------------------------------
# Results: table, file, figure
# ---------------------------------------------------------------------------------------


def result_document(rows: Sequence[ForecastRow], command: Sequence[str]) -> dict[str, Any]:
    """The result file's content: the rows with the command, the UTC date and the git
    commit that made them, and what was measured."""
    return {
        "command": shlex.join(command),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "git_commit": git_commit(),
        "horizons_s": list(HORIZONS),
        "issue_every_steps": ISSUE_EVERY,
        "driver": "vo",
        "forecasters": {
            name: FORECASTERS.get(name, "true goals (analysis only)")
            for name in dict.fromkeys(r.forecaster for r in rows)
        },
        "rows": [asdict(r) for r in rows],
    }


def write_results(
    out: Path, rows: Sequence[ForecastRow], command: Sequence[str], figure: bool = True
) -> list[Path]:
    """Write ``forecast.json`` (:func:`result_document`), ``forecast.csv`` (the rows),
    ``forecast.txt`` (:func:`format_forecast_table`) and, with ``figure`` (the ``viz``
    extra), ``forecast.png`` (:func:`forecast_figure`) into ``out``; their paths."""
    from vo_gym.evaluation.store import csv_text, write_atomic, write_json

    doc = result_document(rows, command)
    head = f"# {doc['command']}\n# {doc['date']}, commit {doc['git_commit']}\n"
    paths = [
        write_json(out / "forecast.json", doc),
        write_atomic(out / "forecast.csv", head + csv_text(doc["rows"])),
        write_atomic(out / "forecast.txt", head + format_forecast_table(rows) + "\n"),
    ]
    if figure:
        import io

        fig = forecast_figure(doc["rows"])
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=110)
        paths.append(write_atomic(out / "forecast.png", buffer.getvalue()))
    return paths


def format_forecast_table(rows: Sequence[ForecastRow] | Sequence[Mapping[str, Any]]) -> str:
    """One block per variant: each forecaster's ADE and FDE at 1, 2 and 3 s [m]."""
    dicts = [r if isinstance(r, Mapping) else asdict(r) for r in rows]
    head = f"{'forecaster':<24} " + " ".join(
        f"{f'{m} {t:g}s':>8}" for t in HORIZONS for m in ("ADE", "FDE")
    )
    lines: list[str] = []
    for key in dict.fromkeys((d["scene"], d["people"], d["visible"], d["n_people"]) for d in dicts):
        block = [d for d in dicts if (d["scene"], d["people"], d["visible"], d["n_people"]) == key]
        v = Variant(*key)
        lines += [
            f"{v.label} ({block[0]['cases']} cases, {block[0]['samples']} forecasts)",
            head,
            "-" * len(head),
        ]
        for d in block:
            cells = " ".join(
                f"{d[f'{m}_{int(t)}']:>8.3f}" for t in HORIZONS for m in ("ade", "fde")
            )
            lines.append(f"{d['forecaster']:<24} {cells}")
        lines.append("")
    return "\n".join(lines).rstrip()


def _key(row: Mapping[str, Any]) -> tuple[Any, ...]:
    """(scene, people, visible, n_people, forecaster) of a result row."""
    return (row["scene"], row["people"], row["visible"], row["n_people"], row["forecaster"])


def forecast_figure(rows: Sequence[Mapping[str, Any]], horizon: int = 3) -> Any:
    """A matplotlib figure (the ``viz`` extra): FDE at ``horizon`` s [m] of every
    forecaster, one panel per scene and kind of people, bars grouped by crowd (visible or
    not, 5 or 10 people)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(dict.fromkeys((r["scene"], r["people"]) for r in rows))
    names = list(dict.fromkeys(r["forecaster"] for r in rows))
    crowds = list(dict.fromkeys((r["visible"], r["n_people"]) for r in rows))
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4.2 * len(panels), 3.8), sharey=True, squeeze=False
    )
    width = 0.8 / len(names)
    cmap = plt.get_cmap("tab10")
    for ax, (scene, people) in zip(axes[0], panels, strict=True):
        for i, name in enumerate(names):
            values = []
            for visible, n in crowds:
                key = (scene, people, visible, n, name)
                match = [r for r in rows if _key(r) == key]
                values.append(match[0][f"fde_{horizon}"] if match else math.nan)
            x = np.arange(len(crowds)) + (i - (len(names) - 1) / 2) * width
            ax.bar(x, values, width, label=name, color=cmap(i % 10),
                   hatch="//" if name in ORACLES else None)  # fmt: skip
        ax.set_xticks(np.arange(len(crowds)))
        ax.set_xticklabels([f"{'vis.' if v else 'invis.'}\n{n} people" for v, n in crowds])
        ax.set_title(f"{scene.split('_')[0]}, {people.replace('_', '-')} people")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(f"FDE at {horizon} s [m]")
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig
