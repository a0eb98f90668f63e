"""A suite run's report: a Markdown table per cell with a verdict column, and a forest plot.

:func:`load_suite_run` reads ``out_dir/suite.json`` and every ``<cell>/<planner>/`` store,
:func:`suite_statistics` computes each cell's :class:`~vo_gym.evaluation.compare.CellStats`,
:func:`write_report` writes ``report.md``, ``report.json`` and (with matplotlib, the
``[viz]`` extra, imported only here) ``forest.png``: the paired time differences against
the reference with their intervals.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vo_gym.evaluation.compare import CellStats, PlannerStats, compare_cell
from vo_gym.evaluation.records import EpisodeRecord
from vo_gym.evaluation.results import load_results
from vo_gym.evaluation.stats import Spread
from vo_gym.evaluation.store import json_safe, write_atomic, write_json
from vo_gym.evaluation.suite_runs import SUITE_FILE

__all__ = [
    "SuiteRun",
    "forest_plot",
    "group_rows",
    "group_spreads",
    "load_suite_run",
    "markdown_report",
    "suite_statistics",
    "write_report",
]

logger = logging.getLogger(__name__)


@dataclass
class SuiteRun:
    """A suite run read back: its manifest (``suite.json``) and records.

    Attributes:
        manifest: the suite as written by the run (name, sha256, cells, planners, limits).
        records: cell name -> planner label -> the records of the suite's seeds found.
    """

    manifest: dict[str, Any]
    records: dict[str, dict[str, list[EpisodeRecord]]]

    @property
    def reference(self) -> str:
        """The reference planner's label."""
        return str(self.manifest["reference"])


def load_suite_run(out_dir: str | os.PathLike[str]) -> SuiteRun:
    """Read a suite run's manifest and its finished episodes (the suite's seeds only).

    Raises:
        ValueError: ``out_dir`` holds no ``suite.json``.
    """
    out = Path(out_dir)
    manifest_file = out / SUITE_FILE
    if not manifest_file.exists():
        raise ValueError(f"{str(out)!r} holds no suite run ({SUITE_FILE} is missing)")
    manifest = json.loads(manifest_file.read_text())
    records: dict[str, dict[str, list[EpisodeRecord]]] = {}
    for cell in manifest["cells"]:
        start, count = cell["seeds"]["start"], cell["seeds"]["count"]
        wanted = set(range(start, start + count))
        found: dict[str, list[EpisodeRecord]] = {}
        for planner in manifest["planners"]:
            path = out / cell["name"] / planner["label"]
            if not (path / "episodes.jsonl").exists():
                continue
            try:
                recs = [r for r in load_results(path).records if r.seed in wanted]
            except ValueError:
                continue
            if recs:
                found[planner["label"]] = recs
        records[cell["name"]] = found
    return SuiteRun(manifest, records)


def suite_statistics(run: SuiteRun) -> dict[str, CellStats]:
    """cell name -> its statistics, for the cells whose reference has records."""
    out: dict[str, CellStats] = {}
    limits = run.manifest.get("limits", {})
    for cell, by_planner in run.records.items():
        if run.reference not in by_planner:
            logger.warning("cell %s: no records of the reference %s", cell, run.reference)
            continue
        lim = limits.get(cell, {})

        def num(key: str, lim: Mapping[str, Any] = lim) -> float:
            value = lim.get(key)
            return math.nan if value is None else float(value)

        out[cell] = compare_cell(
            cell,
            by_planner,
            run.reference,
            time_limit=num("time_limit"),
            max_speed=num("max_speed"),
            max_accel=num("max_accel"),
            alpha=float(run.manifest.get("alpha", 0.05)),
            goal_tolerance=num("goal_tolerance"),
        )
    return out


def _pct(rate: Any) -> str:
    return f"{100 * rate.rate:.1f}%"


def _p(value: float) -> str:
    return f"{value:.3f}" if value >= 1e-3 else f"{value:.1e}"


def _columns(s: PlannerStats, statistics: set[str]) -> dict[str, str]:
    c = s.comparison
    row: dict[str, str] = {"planner": s.planner, "n": str(s.episodes)}
    if "success" in statistics:
        row["success (Wilson 95%)"] = s.success.format()
    if "collision" in statistics:
        row["collision"] = _pct(s.collision)
    if "timeout" in statistics:
        row["timeout"] = _pct(s.timeout)
    if "time" in statistics:
        row["time, successes [s]"] = s.time_to_goal.format()
    if "censored_time" in statistics:
        row["time, censored [s]"] = s.censored_time.format()
    if "paired_time" in statistics:
        if c is None:
            row["Δtime vs ref, common successes [s]"] = "reference"
        else:
            d = c.time_difference
            row["Δtime vs ref, common successes [s]"] = (
                f"{d.mean:+.2f} [{d.low:+.2f}, {d.high:+.2f}] (n={d.n}; "
                f"{c.common_time.mean:.2f} vs {c.reference_common_time.mean:.2f})"
                if d.n >= 2
                else f"– (n={d.n})"
            )
    if "mcnemar" in statistics:
        row["McNemar: wins/losses, p (p ref better)"] = (
            "–"
            if c is None
            else f"{c.wins}/{c.losses}, {_p(c.p_two_sided)} ({_p(c.p_reference_better)})"
        )
    if "path_ratio" in statistics:
        row["path ratio"] = s.path_ratio.format(3)
    if "time_ratio" in statistics:
        row["time / t*"] = s.time_ratio.format(3)
    if "clearance" in statistics:
        row["min clearance [m]"] = s.min_clearance.format(3)
    if "jerk" in statistics:
        row["jerk RMS [m/s³]"] = s.jerk_rms.format()
    if "latency" in statistics:
        row["act() [ms] (p95)"] = f"{s.latency_mean_ms.format(1)} ({s.latency_p95_ms:.1f})"
    if "fallbacks" in statistics:
        kinds = ", ".join(f"{k} {n}" for k, n in s.fallback_kinds.items())
        row["fallbacks"] = f"{s.fallbacks} ({100 * s.fallback_rate:.2f}%)" + (
            f" {kinds}" if kinds else ""
        )
        if s.standstill_brakes or any("brake" in k for k in s.fallback_kinds):
            row["fallbacks"] += f" ({s.standstill_brakes} at standstill, obstacle closing)"
    if "soft_steps" in statistics:
        row["soft steps"] = f"{s.soft_steps} ({100 * s.soft_rate:.2f}%)"
    row["verdict"] = "reference" if c is None else c.verdict
    return row


def _markdown_table(rows: list[dict[str, str]]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(r[c].replace("|", "/") for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def group_spreads(planners: list[Mapping[str, Any]], cell: CellStats) -> dict[str, dict[str, Any]]:
    """Per planner group of ``cell`` (an RL agent's training seeds, say): its members and
    the :class:`~vo_gym.evaluation.stats.Spread` over them of the success rate, the collision
    rate and the mean time to goal of the successes [s]. ``planners``: the manifest's
    planner entries. Groups none of whose members ran here are left out."""
    members: dict[str, list[PlannerStats]] = {}
    for entry in planners:
        group, label = entry.get("group"), entry["label"]
        if group is not None and label in cell.planners:
            members.setdefault(str(group), []).append(cell.planners[label])
    return {
        group: {
            "members": [m.planner for m in ms],
            "success": Spread.of([m.success.rate for m in ms]),
            "collision": Spread.of([m.collision.rate for m in ms]),
            "time_to_goal": Spread.of([m.time_to_goal.mean for m in ms]),
        }
        for group, ms in members.items()
    }


def group_rows(
    planners: list[Mapping[str, Any]], cell: CellStats, statistics: set[str]
) -> list[dict[str, str]]:
    """:func:`group_spreads` as report rows (mean ± sample std, range, n)."""
    rows = []
    for group, g in group_spreads(planners, cell).items():
        row = {
            "group": group,
            "members": ", ".join(g["members"]),
            "success": g["success"].format(3),
        }
        if "collision" in statistics:
            row["collision"] = g["collision"].format(3)
        if "time" in statistics:
            row["time, successes [s]"] = g["time_to_goal"].format()
        rows.append(row)
    return rows


def markdown_report(run: SuiteRun, stats: Mapping[str, CellStats]) -> str:
    """The report's Markdown text: the suite's identity, the verdict rule, a table per cell."""
    m = run.manifest
    statistics = set(m.get("statistics", []))
    alpha = float(m.get("alpha", 0.05))
    lines = [
        f"# Benchmark suite `{m['name']}`",
        "",
        str(m.get("description", "")),
        "",
        f"- suite file: `{m.get('source', '')}`, sha256 `{m['sha256']}`",
        f"- reference planner: `{run.reference}`; α = {alpha}",
        "- verdict: *worse* / *better* if McNemar's exact test on the paired successes "
        f"gives p < {alpha} (the side that wins more discordant seeds); otherwise by the "
        f"paired {100 * (1 - alpha):.0f}% t-interval of the time to goal on the common "
        "successes (below 0: *better*, above: *worse*); otherwise *same*.",
        "- censored time: failures count as the cell's time limit; t*: the straight "
        "line (less the goal tolerance) at top speed with the acceleration limit, from "
        "rest to arrival.",
        "",
    ]
    planners = {p["label"]: p for p in m["planners"]}
    for cell in m["cells"]:
        name = cell["name"]
        seeds = cell["seeds"]
        over = ", ".join(f"{k}={v}" for k, v in cell.get("overrides", {}).items())
        lines.append(f"## {name}: `{cell['env']}`" + (f" ({over})" if over else ""))
        lines.append("")
        lines.append(
            f"Seeds {seeds['start']}–{seeds['start'] + seeds['count'] - 1}, paired across planners."
        )
        lines.append("")
        if name not in stats:
            lines += ["(no results of the reference planner yet)", ""]
            continue
        cs = stats[name]
        rows = [_columns(s, statistics) for s in cs.planners.values()]
        lines.append(_markdown_table(rows))
        groups = group_rows(m["planners"], cs, statistics)
        if groups:
            lines += ["", "Over each group's members (mean ± sample std):", ""]
            lines.append(_markdown_table(groups))
        missing = [
            p
            for p, entry in planners.items()
            if p not in cs.planners and (entry.get("cells") is None or name in entry["cells"])
        ]
        if missing:
            lines += ["", f"Not run yet: {', '.join(missing)}."]
        lines.append("")
    return "\n".join(lines)


def forest_plot(stats: Mapping[str, CellStats], path: str | os.PathLike[str]) -> Path | None:
    """Forest plot of the paired time differences (planner − reference) [s] per cell.

    One row per (cell, planner) with at least two common successes: the mean and its
    interval, coloured by verdict. Returns the path, or None when nothing can be drawn.
    Needs matplotlib (imported here).
    """
    rows = [
        (f"{cell} · {label}", s.comparison)
        for cell, cs in stats.items()
        for label, s in cs.planners.items()
        if s.comparison is not None and s.comparison.time_difference.n >= 2
    ]
    if not rows:
        return None
    from vo_gym.evaluation import viz

    plt = viz.pyplot()
    colors = {"better": "tab:green", "same": "tab:gray", "worse": "tab:red"}
    fig, ax = plt.subplots(figsize=(7.0, 0.9 + 0.35 * len(rows)), layout="constrained")
    for i, (_, c) in enumerate(rows):
        d = c.time_difference
        ax.errorbar(
            d.mean,
            i,
            xerr=[[d.mean - d.low], [d.high - d.mean]],
            fmt="o",
            color=colors[c.verdict],
            capsize=3,
        )
    ax.axvline(0.0, color="k", lw=0.8, ls="--")
    ax.set_yticks(range(len(rows)), [label for label, _ in rows])
    ax.invert_yaxis()
    reference = next(iter(stats.values())).reference
    ax.set_xlabel(f"time to goal − {reference}'s, common successes [s]")
    ax.set_title("paired differences (green better, grey same, red worse)")
    return viz.save_figure(fig, path)


def write_report(out_dir: str | os.PathLike[str], figure: bool = True) -> Path:
    """Write ``report.md`` and ``report.json`` (and ``forest.png``) into ``out_dir``.

    Without matplotlib the figure is left out (logged). Returns the Markdown file's path.
    """
    out = Path(out_dir)
    run = load_suite_run(out)
    stats = suite_statistics(run)
    text = markdown_report(run, stats)
    if figure:
        try:
            drawn = forest_plot(stats, out / "forest.png")
        except ImportError:
            logger.warning("matplotlib is not installed: report without the forest plot")
            drawn = None
        if drawn is not None:
            text += "\n![paired time differences](forest.png)\n"
    write_json(
        out / "report.json",
        {
            "suite": run.manifest["name"],
            "sha256": run.manifest["sha256"],
            "cells": {k: json_safe(v.to_dict()) for k, v in stats.items()},
            "groups": {k: group_spreads(run.manifest["planners"], v) for k, v in stats.items()},
        },
    )
    return write_atomic(out / "report.md", text)
