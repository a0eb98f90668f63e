"""The highway experiment: Fiorini & Shiller's (1998) exit example, checked, not assumed.

``vo-gym experiment highway`` runs, on ``vo_gym/HighwayPaper-v0`` (the paper's scene,
:mod:`envs.scenarios.highway_paper`), the global search (``vo-tree``), classic VO with
the TG, MV, MV+TG and ST heuristics, and VO-MPC:

1. **The paper's scene** (the canonical instance): each method's motion time (time to
   reach the exit) and manoeuvre letters (:mod:`vo_gym.experiments.manoeuvres`: f/r = passed
   in front of/behind each vehicle, lane 0 first) beside the paper's row
   (:data:`PAPER_HIGHWAY`), and whether the paper's qualitative result holds:

   * *time ordering*: global ≈ MV < MV+TG < TG, where ≈ means within
     :data:`SAME_TIME` (5%) of each other and < is strict; every method involved must
     reach the exit without collision;
   * *manoeuvres*: global and MV pass in front of both vehicles (S_ff), TG behind both
     (S_rr).

2. **Robustness**: the same methods on ``episodes`` randomised variants (seeds
   ``seed … seed + episodes − 1``; speeds and offsets ±20%): how often the ordering and
   each manoeuvre claim hold, each method's success and motion time, and VO-MPC's
   motion time relative to the global search (t_VO-MPC / t_global on the variants both
   finish; the target is within 10%).

3. The global search's **planning time per decision** (wall time of each tree search,
   on this machine, over the canonical instance and the variants).

4. ``vo_gym/HighwayRamp-v1``'s canonical instance (three lanes, the previous highway
   scene), each method once: cheap, kept for comparison.

Everything is written to ``out_dir`` (``table.csv``, ``report.json``, ``highway.png``,
per-method episode records); :meth:`HighwayExperiment.report` is the printed text.
"""

from __future__ import annotations

import logging
import math
import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vo_gym.evaluation.provenance import write_provenance
from vo_gym.evaluation.records import EpisodeRecord, EpisodeTrace
from vo_gym.evaluation.rollout import run_episode
from vo_gym.evaluation.runner import PlannerFactory, evaluate
from vo_gym.evaluation.stats import mean_interval
from vo_gym.evaluation.store import csv_text, write_atomic, write_json
from vo_gym.experiments.common import Claim, format_table, run_canonical
from vo_gym.experiments.manoeuvres import manoeuvre_of_trace
from vo_gym.validation import check_int

__all__ = [
    "HIGHWAY_METHODS",
    "PAPER_HIGHWAY",
    "SAME_TIME",
    "HighwayExperiment",
    "ordering_holds",
    "run_highway_experiment",
]

logger = logging.getLogger(__name__)

PAPER_ID = "vo_gym/HighwayPaper-v0"
RAMP_ID = "vo_gym/HighwayRamp-v1"
VARIANTS = 100
"""Default number of randomised variants."""
SAME_TIME = 0.05
"""Relative difference within which two motion times count as ≈ [-]."""
MPC_TARGET = 0.10
"""VO-MPC's target: motion time within 10% of the global search's [-]."""

PAPER_HIGHWAY: tuple[tuple[str, float, str], ...] = (
    ("global search", 3.5, "S_ff"),
    ("TG", 6.07, "S_rr"),
    ("MV", 3.56, "S_ff"),
    ("MV+TG", 5.31, "S_fr"),
)
"""Fiorini & Shiller (1998), highway example: (method, motion time [s], manoeuvre)."""

HIGHWAY_METHODS: tuple[tuple[str, str, str, dict[str, Any]], ...] = (
    ("global search (vo-tree)", "global search", "vo-tree", {}),
    ("VO TG", "TG", "vo", {"heuristic": "tg"}),
    ("VO MV", "MV", "vo", {"heuristic": "mv"}),
    ("VO MV+TG", "MV+TG", "vo", {"heuristic": "mv+tg"}),
    ("VO ST", "", "vo", {"heuristic": "st"}),
    ("VO-MPC", "", "vo-mpc", {}),
)
"""(label, the paper's row or "", planner, options) of the experiment's methods."""

_KEY = {"global search": "global", "TG": "tg", "MV": "mv", "MV+TG": "mvtg"}


def ordering_holds(times: dict[str, float], same: float = SAME_TIME) -> dict[str, bool]:
    """The paper's time relations on motion times [s] keyed ``global``, ``mv``,
    ``mvtg``, ``tg`` (NaN: the method failed, which breaks every relation it is in).

    Returns ``global≈MV``, ``MV<MV+TG``, ``MV+TG<TG`` and ``ordering`` (all three).
    """
    g, mv, mvtg, tg = (float(times[k]) for k in ("global", "mv", "mvtg", "tg"))
    close = math.isfinite(g) and math.isfinite(mv) and abs(g - mv) <= same * min(g, mv)
    first = math.isfinite(mv) and math.isfinite(mvtg) and mv < mvtg
    second = math.isfinite(mvtg) and math.isfinite(tg) and mvtg < tg
    return {
        "global≈MV": close,
        "MV<MV+TG": first,
        "MV+TG<TG": second,
        "ordering": close and first and second,
    }


def _time(record: EpisodeRecord) -> float:
    return float(record.time_to_goal) if record.outcome == "success" else math.nan


def _fmt(record: EpisodeRecord) -> str:
    return f"{record.time_to_goal:.2f}" if record.outcome == "success" else record.outcome


@dataclass
class HighwayExperiment:
    """Results of :func:`run_highway_experiment`.

    Attributes:
        out_dir: where everything was written.
        rows: the paper scene's table (one row per method).
        claims: the paper's qualitative result on the canonical instance.
        variants: number of randomised variants run.
        robustness: claim name -> variants on which it holds.
        mpc_ratio: statistics of t_VO-MPC / t_global over the variants both finish.
        plan_times: the global search's wall time per decision [s].
        ramp_rows: HighwayRamp-v1's canonical table.
        canonical: method label -> recorded canonical episode.
        files: name -> written path.
    """

    out_dir: Path
    rows: list[dict[str, str]]
    claims: list[Claim]
    variants: int
    robustness: dict[str, int]
    mpc_ratio: dict[str, float]
    plan_times: list[float]
    ramp_rows: list[dict[str, str]]
    canonical: dict[str, EpisodeTrace] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    def report(self) -> str:
        """The tables, the claims, robustness and planning time, as text."""
        lines = [
            f"Highway experiment on {PAPER_ID} (Fiorini & Shiller 1998): the paper's scene"
            + (f" + {self.variants} randomised variants (±20%)" if self.variants else ""),
            "(motion time = time to reach the exit [s]; manoeuvre: f/r = passed in front "
            "of/behind vehicle 1, 2 at the closest approach)",
            "",
            format_table(self.rows),
            "",
        ]
        for c in self.claims:
            lines.append(f"{c.name}: {'HOLDS' if c.holds else 'FAILS'} — {c.statement}")
            lines.append(f"    {c.evidence}")
        if self.variants:
            lines.append("")
            lines.append(f"on the {self.variants} randomised variants:")
            for name, k in self.robustness.items():
                lines.append(f"    {name}: holds on {k}/{self.variants}")
            r = self.mpc_ratio
            if r.get("n", 0):
                lines.append(
                    f"    VO-MPC / global motion time over {int(r['n'])} variants both finish: "
                    f"mean {r['mean']:.3f} (95% [{r['low']:.3f}, {r['high']:.3f}]), median "
                    f"{r['median']:.3f}, within {100 * MPC_TARGET:.0f}% on {int(r['within'])}; "
                    f"target (mean within {100 * MPC_TARGET:.0f}%): "
                    f"{'MET' if r['mean'] <= 1.0 + MPC_TARGET else 'NOT MET'}"
                )
        if self.plan_times:
            t = 1000.0 * np.asarray(self.plan_times)
            lines.append("")
            lines.append(
                f"global search planning time per decision over {t.size} decisions: mean "
                f"{t.mean():.0f} ms, median {np.median(t):.0f} ms, p95 "
                f"{np.percentile(t, 95):.0f} ms, max {t.max():.0f} ms"
            )
        lines += ["", f"{RAMP_ID}, canonical instance:", "", format_table(self.ramp_rows), ""]
        lines.extend(f"wrote {name}: {path}" for name, path in self.files.items())
        return "\n".join(lines)


def _canonical(
    env_id: str, planner: str, options: dict[str, Any]
) -> tuple[EpisodeRecord, EpisodeTrace, list[float]]:
    record, trace, policy = run_canonical(planner, options, env_id)
    return record, trace, list(getattr(policy, "decision_times", []))


def _variants_in_process(
    planner: str, options: dict[str, Any], seeds: Sequence[int]
) -> tuple[list[EpisodeRecord], list[str], list[float]]:
    """Run the variants here (to keep the search's per-decision times)."""
    env = gym.make(PAPER_ID)
    records, letters, times = [], [], []
    try:
        policy = PlannerFactory(planner, options)(env)
        for s in seeds:
            record, trace = run_episode(env, policy, s, record=True)
            assert trace is not None
            records.append(record)
            letters.append(manoeuvre_of_trace(trace))
            times.extend(policy.decision_times)
    finally:
        env.close()
    return records, letters, times


def _claims(times: dict[str, float], letters: dict[str, str]) -> list[Claim]:
    rel = ordering_holds(times)
    shown = ", ".join(
        f"{name} {times[k]:.2f} s" if math.isfinite(times[k]) else f"{name} failed"
        for name, k in (("global", "global"), ("MV", "mv"), ("MV+TG", "mvtg"), ("TG", "tg"))
    )
    return [
        Claim(
            "time ordering",
            f"global ≈ MV < MV+TG < TG (≈: within {100 * SAME_TIME:.0f}%)",
            rel["ordering"],
            shown + "; " + ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in rel.items()),
        ),
        Claim(
            "global S_ff",
            "the global search passes in front of both vehicles",
            letters["global"] == "S_ff",
            f"global {letters['global']}",
        ),
        Claim(
            "MV S_ff",
            "MV passes in front of both vehicles",
            letters["mv"] == "S_ff",
            f"MV {letters['mv']}",
        ),
        Claim(
            "TG S_rr",
            "TG passes behind both vehicles",
            letters["tg"] == "S_rr",
            f"TG {letters['tg']}",
        ),
    ]


def run_highway_experiment(
    out_dir: str | os.PathLike[str],
    episodes: int = VARIANTS,
    seed: int = 0,
    n_jobs: int = 2,
    progress: bool = True,
) -> HighwayExperiment:
    """The highway experiment (see the module docstring).

    Args:
        out_dir: output directory.
        episodes: randomised variants (0: the paper's scene only).
        seed: first variant's seed.
        n_jobs: worker processes for the heuristics' and VO-MPC's variants (the global
            search's run in this process, so its planning times are kept).
        progress: tqdm progress bars.
    """
    episodes = check_int("episodes", episodes, 0)
    seed = check_int("seed", seed, 0)
    n_jobs = check_int("n_jobs", n_jobs, 1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(seed, seed + episodes))
    paper = {m: (t, s) for m, t, s in PAPER_HIGHWAY}
    rows: list[dict[str, str]] = []
    canonical: dict[str, EpisodeTrace] = {}
    times: dict[str, float] = {}
    letters: dict[str, str] = {}
    plan_times: list[float] = []
    variant_records: dict[str, list[EpisodeRecord]] = {}
    variant_letters: dict[str, list[str]] = {}
    for label, paper_row, planner, options in HIGHWAY_METHODS:
        record, trace, decisions = _canonical(PAPER_ID, planner, options)
        plan_times += decisions
        canonical[label] = trace
        letter = manoeuvre_of_trace(trace)
        if paper_row:
            times[_KEY[paper_row]], letters[_KEY[paper_row]] = _time(record), letter
        ref_t, ref_s = paper.get(paper_row, (math.nan, ""))
        row = {
            "method": label,
            "motion time [s]": _fmt(record),
            "manoeuvre": letter,
            "paper [s]": f"{ref_t:.2f}" if paper_row else "",
            "paper manoeuvre": ref_s,
            "min clearance [m]": f"{record.min_clearance:.2f}",
        }
        if seeds:
            slug = label.split(" (")[0].lower().replace(" ", "_").replace("+", "_")
            if planner == "vo-tree":
                recs, lets, decisions = _variants_in_process(planner, options, seeds)
                plan_times += decisions
            else:
                result = evaluate(
                    PlannerFactory(planner, options),
                    PAPER_ID,
                    episodes=episodes,
                    seed=seed,
                    n_jobs=n_jobs,
                    record=True,
                    out_dir=out / slug,
                    progress=progress,
                )
                recs = list(result.records)
                lets = [manoeuvre_of_trace(result.traces[s]) for s in seeds]
            variant_records[label], variant_letters[label] = recs, lets
            ok = [_time(r) for r in recs]
            common = Counter(lets).most_common(2)
            row["variants: success"] = f"{sum(math.isfinite(t) for t in ok)}/{episodes}"
            row["variants: time [s]"] = mean_interval(ok).format()
            row["variants: manoeuvres"] = ", ".join(f"{m} {k}" for m, k in common)
        rows.append(row)
    claims = _claims(times, letters)

    robustness: dict[str, int] = {}
    mpc_ratio: dict[str, float] = {"n": 0}
    if seeds:
        by = {label: variant_records[label] for label, *_ in HIGHWAY_METHODS}
        key_label = {_KEY[p]: label for label, p, *_ in HIGHWAY_METHODS if p}
        counts: Counter[str] = Counter()
        for i in range(episodes):
            t = {k: _time(by[label][i]) for k, label in key_label.items()}
            for name, holds in ordering_holds(t).items():
                counts[name] += holds
            counts["global S_ff"] += variant_letters[key_label["global"]][i] == "S_ff"
            counts["MV S_ff"] += variant_letters[key_label["mv"]][i] == "S_ff"
            counts["TG S_rr"] += variant_letters[key_label["tg"]][i] == "S_rr"
        robustness = {
            "global≈MV": counts["global≈MV"],
            "MV<MV+TG": counts["MV<MV+TG"],
            "MV+TG<TG": counts["MV+TG<TG"],
            "ordering global≈MV<MV+TG<TG": counts["ordering"],
            "global S_ff": counts["global S_ff"],
            "MV S_ff": counts["MV S_ff"],
            "TG S_rr": counts["TG S_rr"],
        }
        t_g = np.array([_time(r) for r in by[key_label["global"]]])
        t_m = np.array([_time(r) for r in by["VO-MPC"]])
        ratio = (t_m / t_g)[np.isfinite(t_m) & np.isfinite(t_g)]
        if ratio.size:
            ci = mean_interval(ratio)
            mpc_ratio = {
                "n": float(ratio.size),
                "mean": ci.mean,
                "low": ci.low,
                "high": ci.high,
                "median": float(np.median(ratio)),
                "within": float(np.sum(ratio <= 1.0 + MPC_TARGET)),
            }

    ramp_rows = []
    for label, _, planner, options in HIGHWAY_METHODS:
        record, trace, _ = _canonical(RAMP_ID, planner, options)
        ramp_rows.append(
            {
                "method": label,
                "motion time [s]": _fmt(record),
                "manoeuvre (vehicles within 1 m)": _near_letters(trace),
                "min clearance [m]": f"{record.min_clearance:.2f}",
            }
        )

    files: dict[str, Path] = {"table": out / "table.csv"}
    write_atomic(files["table"], csv_text(rows))
    from vo_gym.evaluation import viz

    ax = viz.compare_trajectories(
        canonical, time_marks=1.0, title="HighwayPaper, the paper's scene", focus=2.0
    )
    files["figure"] = viz.save_figure(ax, out / "highway.png")
    experiment = HighwayExperiment(
        out, rows, claims, episodes, robustness, mpc_ratio, plan_times, ramp_rows, canonical, files
    )
    report = {
        "env": PAPER_ID,
        "rows": rows,
        "paper": [
            dict(zip(("method", "time", "manoeuvre"), p, strict=True)) for p in PAPER_HIGHWAY
        ],
        "claims": [c.__dict__ for c in claims],
        "variants": episodes,
        "seeds": [seed, seed + episodes - 1] if episodes else [],
        "robustness": robustness,
        "mpc_ratio": mpc_ratio,
        "plan_times_s": plan_times,
        "ramp_rows": ramp_rows,
        "variant_letters": variant_letters,
    }
    files["report"] = out / "report.json"
    write_json(files["report"], report)
    write_provenance(out, variants=episodes, seed=seed)
    return experiment


def _near_letters(trace: EpisodeTrace) -> str:
    """Manoeuvre letters for the vehicles the robot came within 1 m of (surface to
    surface), in the order of those closest approaches (HighwayRamp has many)."""
    from vo_gym.experiments.common import passing_strategy

    return passing_strategy(trace)
