"""The seed experiment: VO-MPC against classic VO on the S-curve scenario.

It writes its numbers, figures and a JSON report into an output directory and returns
an object whose :meth:`report` is the text the command line prints (``vo-gym experiment
seed``); nothing here prints. The 1998 highway experiment is
:mod:`vo_gym.experiments.highway`; the helpers they share are in
:mod:`vo_gym.experiments.common`.

Seed experiment (``vo_gym/SCurve-v1``): classic VO and VO-MPC on the same randomized seeds
``seed, ..., seed + episodes − 1`` and on the canonical instance (``reset(options=
{"canonical": True})``, seed 0). It checks two claims:

1. VO-MPC reaches the goal without collision: the Wilson 95% lower bound of its success
   rate on the randomized seeds is at least 98% (:func:`claim1_holds`; with the default
   200 seeds that takes 200 successes: 199/200 gives a lower bound of 97.2%), and the
   canonical instance is solved.
2. VO-MPC is faster: over the seeds where both planners succeed, the paired difference
   of travel times t_VO-MPC − t_VO has a 95% t-interval entirely below zero.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vo_gym.evaluation.provenance import write_provenance
from vo_gym.evaluation.records import EpisodeTrace, EvaluationResult
from vo_gym.evaluation.runner import PlannerFactory, evaluate
from vo_gym.evaluation.stats import Interval, Rate, paired_difference
from vo_gym.evaluation.store import csv_text, write_atomic, write_json
from vo_gym.experiments.common import Claim, format_table, run_canonical
from vo_gym.validation import check_int

__all__ = ["SEED_EPISODES", "SeedExperiment", "claim1_holds", "run_seed_experiment"]

logger = logging.getLogger(__name__)

SCURVE_ID = "vo_gym/SCurve-v1"
SEED_EPISODES = 200
"""Default number of randomized seeds of the seed experiment (fits in 3 min on 2 cores)."""
SUCCESS_TARGET = 0.98
"""Claim 1's threshold on VO-MPC's success rate."""

# --------------------------------------------------------------------------- helpers


def claim1_holds(success: Rate, canonical_solved: bool) -> bool:
    """Claim 1's verdict: the Wilson 95% lower bound of the success rate reaches
    :data:`SUCCESS_TARGET` (a point estimate of 50/50 does not: its bound is 92.9%), and
    the canonical instance was solved."""
    return success.low >= SUCCESS_TARGET and canonical_solved


def _fmt_time(record: Any) -> str:
    return f"{record.time_to_goal:.2f}" if record.outcome == "success" else record.outcome


def _summary_row(label: str, result: EvaluationResult) -> dict[str, str]:
    s = result.summary
    return {
        "method": label,
        "success": s.success.format(),
        "collisions": f"{s.collision.k}/{s.episodes}",
        "timeouts": f"{s.timeout.k}/{s.episodes}",
        "time to goal [s]": s.time_to_goal.format(),
        "path [m]": s.path_length.format(),
        "path ratio": s.path_ratio.format(3),
        "Σ|Δv| [m/s]": s.velocity_change.format(),
        "jerk [m/s³]": s.jerk_rms.format(1),
        "act [ms]": f"{s.latency_mean_ms.format(1)} (p95 {s.latency_p95_ms:.1f})",
        "fallbacks": f"{100 * s.fallback_rate:.1f}%",
    }


# --------------------------------------------------------------------------- seed


@dataclass
class SeedExperiment:
    """Results of :func:`run_seed_experiment`.

    Attributes:
        out_dir: where everything was written.
        results: planner -> evaluation on the randomized seeds.
        canonical: planner -> recorded canonical episode.
        paired_time: t_VO-MPC − t_VO over seeds both finish [s] (mean, 95% interval, n).
        claims: the two claims.
        rows: the printed table's rows.
        files: name -> written path (table, report, figure, animation).
    """

    out_dir: Path
    results: dict[str, EvaluationResult]
    canonical: dict[str, EpisodeTrace]
    paired_time: Interval
    claims: list[Claim]
    rows: list[dict[str, str]]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def claims_hold(self) -> bool:
        """True when every claim holds."""
        return all(c.holds for c in self.claims)

    def report(self) -> str:
        """The table, the paired difference, the claims and the written files, as text."""
        n_seeds = next(iter(self.results.values())).summary.episodes
        lines = [
            f"Seed experiment on {SCURVE_ID}: {n_seeds} randomized seeds + canonical instance",
            "",
            format_table(self.rows),
            "",
            f"paired travel time VO-MPC − VO over {self.paired_time.n} seeds both finish: "
            f"{self.paired_time.format()} s (95% t-interval "
            f"[{self.paired_time.low:.2f}, {self.paired_time.high:.2f}])",
            "",
        ]
        for c in self.claims:
            lines.append(f"claim {c.name}: {'HOLDS' if c.holds else 'FAILS'} — {c.statement}")
            lines.append(f"    {c.evidence}")
        lines.append("")
        lines.extend(f"wrote {name}: {path}" for name, path in self.files.items())
        return "\n".join(lines)


def run_seed_experiment(
    out_dir: str | os.PathLike[str],
    episodes: int = SEED_EPISODES,
    seed: int = 0,
    n_jobs: int = 2,
    progress: bool = True,
    resume: bool = False,
    animate: bool = True,
) -> SeedExperiment:
    """VO against VO-MPC on SCurve: the same seeds, a table, a figure, an animation, claims.

    Args:
        out_dir: output directory: ``vo/`` and ``vo-mpc/`` (per-episode results),
            ``table.csv``, ``report.json``, ``canonical.png`` (both trajectories on the
            canonical instance) and ``canonical_vo-mpc.gif``.
        episodes: randomized seeds per planner (``seed`` … ``seed + episodes − 1``).
        seed: first randomized seed.
        n_jobs: worker processes for the randomized episodes.
        progress: tqdm progress bars.
        resume: keep finished episodes found in ``out_dir`` (see :func:`evaluate`).
        animate: write the GIF.
    """
    episodes = check_int("episodes", episodes, 1)
    seed = check_int("seed", seed, 0)
    n_jobs = check_int("n_jobs", n_jobs, 1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = {"vo": "VO", "vo-mpc": "VO-MPC"}
    results: dict[str, EvaluationResult] = {}
    canonical: dict[str, EpisodeTrace] = {}
    canonical_records: dict[str, Any] = {}
    for planner in names:
        results[planner] = evaluate(
            PlannerFactory(planner),
            SCURVE_ID,
            episodes=episodes,
            seed=seed,
            n_jobs=n_jobs,
            out_dir=out / planner,
            resume=resume,
            progress=progress,
        )
        canonical_records[planner], canonical[planner], _ = run_canonical(planner, {}, SCURVE_ID)

    # Claim 1: VO-MPC reaches the goal without collision.
    mpc = results["vo-mpc"].summary
    canon_ok = canonical_records["vo-mpc"].outcome == "success"
    claim1 = Claim(
        "1",
        "VO-MPC reaches the goal without collision (Wilson 95% lower bound of success "
        f"≥ {100 * SUCCESS_TARGET:.0f}% and the canonical instance solved)",
        holds=claim1_holds(mpc.success, canon_ok),
        evidence=f"success {mpc.success.format()}, {mpc.collision.k} collisions, "
        f"{mpc.timeout.k} timeouts in {mpc.episodes} seeds; canonical: "
        f"{_fmt_time(canonical_records['vo-mpc'])}",
    )
    # Claim 2: paired travel time.
    t_mpc = results["vo-mpc"].column("time_to_goal")
    t_vo = results["vo"].column("time_to_goal")
    paired = paired_difference(t_mpc, t_vo)
    shorter = paired.n >= 2 and math.isfinite(paired.high) and paired.high < 0.0
    claim2 = Claim(
        "2",
        "VO-MPC's travel time is shorter than VO's on the seeds both finish (paired, "
        "95% interval below 0)",
        holds=shorter,
        evidence=f"t_VO-MPC − t_VO = {paired.format()} s over {paired.n} pairs "
        f"([{paired.low:.2f}, {paired.high:.2f}]); mean VO-MPC "
        f"{results['vo-mpc'].summary.time_to_goal.format()} s, VO "
        f"{results['vo'].summary.time_to_goal.format()} s",
    )

    rows = []
    for planner, label in names.items():
        row = _summary_row(label, results[planner])
        row["canonical [s]"] = _fmt_time(canonical_records[planner])
        rows.append(row)
    files: dict[str, Path] = {}
    files["table"] = out / "table.csv"
    write_atomic(files["table"], csv_text(rows))

    from vo_gym.evaluation import viz

    ax = viz.compare_trajectories(
        {names[p]: canonical[p] for p in names}, title="SCurve, canonical instance"
    )
    files["figure"] = viz.save_figure(ax, out / "canonical.png")
    if animate:
        files["animation"] = viz.animate_episode(
            canonical["vo-mpc"], out / "canonical_vo-mpc.gif", title="VO-MPC, canonical SCurve"
        )
    experiment = SeedExperiment(out, results, canonical, paired, [claim1, claim2], rows, files)
    report = {
        "env": SCURVE_ID,
        "seeds": [seed, seed + episodes - 1],
        "rows": rows,
        "paired_time_difference": {
            "mean": paired.mean,
            "low": paired.low,
            "high": paired.high,
            "n": paired.n,
        },
        "claims": [c.__dict__ for c in experiment.claims],
        "claims_hold": experiment.claims_hold,
        "summaries": {p: r.summary.to_dict() for p, r in results.items()},
    }
    files["report"] = out / "report.json"
    write_json(files["report"], report)
    write_provenance(out, episodes=episodes, seed=seed)
    return experiment
