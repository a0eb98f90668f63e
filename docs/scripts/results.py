"""The committed result files under ``docs/results/`` and the pages made from them.

Each folder of ``docs/results/`` is (a copy of the small files of) one output directory
of an experiment or suite, with the ``provenance.json`` that the run wrote
(:mod:`vo_gym.evaluation.provenance`): the command, UTC date and commit that made it.
Re-running the command and committing its files over the folder's regenerates the pages.

============================  =====================================================
folder                        made by
============================  =====================================================
``seed/``                     ``vo-gym experiment seed`` (``make demo``)
``robustness/``               ``vo-gym benchmark run robustness``
``highway/``                  ``vo-gym experiment highway``
``crowdnav/``                 ``vo-gym experiment crowdnav --out DIR``
``rl-baselines/``             ``vo-gym benchmark run rl-baselines``
``latency/``                  ``python tests/speed/bench_planners.py --out FILE``
``vector/``                   ``python tests/speed/bench_vector.py --out DIR``
============================  =====================================================

Nothing here types a number: every figure a page or the README's headline table shows
is read from these files when the site is built (``docs/scripts/gen_pages.py``) or the
README's block is rewritten (``docs/scripts/readme_results.py``).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
"""The committed result folders."""

CROWD_AGENT = ROOT / "planners" / "models" / "runs" / "ppo_attention_Crowd-v0-holonomic"
"""The crowd agent's training seeds; its ``crowdnav500.json`` holds each seed's rows on
CrowdNav's 500 test cases (written by the RL wing's seed runs)."""

log = logging.getLogger("mkdocs.plugins.results")


# ---------------------------------------------------------------- reading


def folder(name: str) -> Path:
    path = RESULTS / name
    if not path.is_dir():
        raise FileNotFoundError(f"no result folder {path}")
    return path


def read_json(name: str, file: str) -> Any:
    return json.loads((folder(name) / file).read_text(encoding="utf-8"))


def read_csv(name: str, file: str) -> list[dict[str, str]]:
    with (folder(name) / file).open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def provenance(name: str) -> list[dict[str, Any]]:
    """The steps recorded in ``docs/results/<name>/provenance.json`` (oldest first); the
    latency file carries its record inside it."""
    from vo_gym.evaluation.provenance import read_provenance

    path = folder(name)
    steps = read_provenance(path)
    if not steps and (path / "latency.json").is_file():
        steps = read_json(name, "latency.json").get("provenance", {}).get("steps", [])
    if not steps:
        raise FileNotFoundError(f"{path} has no provenance record")
    return steps


def provenance_lines(name: str) -> list[str]:
    """Markdown: how the folder's files were made, step by step."""
    lines = ['!!! info "Where these numbers come from"', ""]
    for step in provenance(name):
        commit = step.get("commit") or "unknown"
        note = f" {step['note']}" if step.get("note") else ""
        lines.append(
            f"    - `{step['command']}` on {step['date']} (commit `{commit}`, vo-gym"
            f" {step.get('vo_gym_version', '?')}).{note}"
        )
    files = sorted(p.name for p in folder(name).iterdir() if p.is_file())
    links = ", ".join(  # the Markdown reports are not copied into the site (their content is)
        f"`{f}`" if f.endswith(".md") else f"[`{f}`]({name}/{f})" for f in files
    )
    lines += [
        "",
        f"    Files (committed in `docs/results/{name}/`): {links}. Re-run the command and"
        " commit its output files here to regenerate this page.",
        "",
    ]
    return lines


# ---------------------------------------------------------------- formatting


def pct(rate: float, digits: int = 1) -> str:
    return f"{100.0 * rate:.{digits}f}%"


def interval(d: Mapping[str, Any], digits: int = 2, scale: float = 1.0) -> str:
    """``mean [low, high]`` of a stored interval (``mean`` or ``rate``)."""
    mean = d.get("mean", d.get("rate"))
    if mean is None:
        return "–"
    low, high = d.get("low"), d.get("high")
    text = f"{scale * mean:.{digits}f}"
    if low is not None and high is not None:
        text += f" [{scale * low:.{digits}f}, {scale * high:.{digits}f}]"
    return text


def spread(d: Mapping[str, Any], digits: int = 3) -> str:
    """``mean ± std (low–high, n)`` of a group's spread over its members."""
    if not d or d.get("n", 0) == 0 or d.get("mean") is None:
        return "–"
    std = d.get("std")
    text = f"{d['mean']:.{digits}f}"
    if std is not None:
        text += f" ± {std:.{digits}f}"
    return f"{text} ({d['low']:.{digits}f}–{d['high']:.{digits}f}, n={d['n']})"


def table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    if not rows:
        return "*(no rows)*"
    columns = list(columns or rows[0])

    def cell(value: Any) -> str:
        return str(value).replace("|", "\\|")  # a "|" inside a cell (Σ|Δv|) ends it

    out = ["| " + " | ".join(map(cell, columns)) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        out.append("| " + " | ".join(cell(row.get(c, "")) for c in columns) + " |")
    return "\n".join(out)


# ---------------------------------------------------------------- seed experiment


def seed_page() -> str:
    report = read_json("seed", "report.json")
    paired = report["paired_time_difference"]
    first, last = report["seeds"]
    claims = [f"- **Claim {c['name']}** ({'holds' if c['holds'] else 'fails'}): {c['statement']}."
              f" {c['evidence']}." for c in report["claims"]]  # fmt: skip
    return "\n".join(
        [
            "# The seed experiment",
            "",
            f"VO and VO-MPC on the same {last - first + 1} randomized seeds ({first}–{last})"
            f" of `{report['env']}` plus its canonical instance: `make demo` runs it"
            " (`vo-gym experiment seed`).",
            "",
            *provenance_lines("seed"),
            table(report["rows"]),
            "",
            f"Paired over the {paired['n']} seeds both finish, VO-MPC − VO ="
            f" {paired['mean']:+.2f} s (95% t-interval [{paired['low']:+.2f},"
            f" {paired['high']:+.2f}]).",
            "",
            *claims,
            "",
            "The canonical instance, both planners (blue VO, red VO-MPC):",
            "",
            "![both trajectories on the canonical instance](seed/canonical.png)",
            "",
            "VO-MPC on it, animated:",
            "",
            "![VO-MPC on the canonical instance](seed/canonical_vo-mpc.gif)",
            "",
        ]
    )


def seed_headline() -> dict[str, dict[str, str]]:
    """success and time to goal per planner label (``VO``, ``VO-MPC``)."""
    report = read_json("seed", "report.json")
    return {r["method"]: r for r in report["rows"]}


# ---------------------------------------------------------------- suites


def _cell_envs(suite_name: str) -> dict[str, str]:
    """cell name -> env id of a shipped suite, as its file defines them now."""
    from vo_gym.evaluation.suite import load_suite

    return {c.name: c.env for c in load_suite(suite_name).cells}


@dataclass(frozen=True)
class Pooled:
    """Pooled over a suite report's cells: common successes and collisions per planner."""

    pairs: int
    time: float  # [s] mean over the pairs both finish, the planner
    reference_time: float  # [s] the reference's on the same pairs
    collisions: int
    reference_collisions: int
    episodes: int


def pooled(report: Mapping[str, Any], planner: str) -> Pooled:
    pairs, t, t_ref, hits, ref_hits, episodes = 0, 0.0, 0.0, 0, 0, 0
    for cell in report["cells"].values():
        p = cell["planners"].get(planner)
        ref = cell["planners"][cell["reference"]]
        if p is None or p.get("comparison") is None:
            continue
        comp = p["comparison"]
        n = comp["common_time"]["n"]
        if n:
            pairs += n
            t += n * comp["common_time"]["mean"]
            t_ref += n * comp["reference_common_time"]["mean"]
        hits += p["collision"]["k"]
        ref_hits += ref["collision"]["k"]
        episodes += p["episodes"]
    return Pooled(pairs, t / pairs, t_ref / pairs, hits, ref_hits, episodes)


def suite_rows(report: Mapping[str, Any], envs: Mapping[str, str]) -> list[dict[str, str]]:
    """One row per (cell, non-reference planner): both success rates, collisions, the
    paired time difference, McNemar and the verdict."""
    rows = []
    for name, cell in report["cells"].items():
        ref_label = cell["reference"]
        ref = cell["planners"][ref_label]
        for label, p in cell["planners"].items():
            comp = p.get("comparison")
            if comp is None:
                continue
            diff = comp["time_difference"]
            rows.append(
                {
                    "cell": f"`{name}`",
                    "env": f"`{envs.get(name, '?')}`",
                    f"{ref_label} success": f"{ref['success']['k']}/{ref['episodes']}",
                    f"{label} success": f"{p['success']['k']}/{p['episodes']}",
                    f"collisions {ref_label} / {label}": (
                        f"{ref['collision']['k']} / {p['collision']['k']}"
                    ),
                    f"{label} − {ref_label} time, common successes [s]": (
                        f"{interval(diff, 2)} (n={diff['n']})" if diff["n"] else "–"
                    ),
                    "McNemar wins/losses, p": (
                        f"{comp['wins']}/{comp['losses']}, {comp['p_two_sided']:.2g}"
                    ),
                    "fallbacks": pct(p["fallback_rate"], 2),
                    "verdict": comp["verdict"],
                }
            )
    return rows


def robustness_page() -> str:
    report = read_json("robustness", "report.json")
    envs = _cell_envs("robustness")
    planner = next(
        label
        for cell in report["cells"].values()
        for label, p in cell["planners"].items()
        if p.get("comparison") is not None
    )
    pool = pooled(report, planner)
    ref = next(iter(report["cells"].values()))["reference"]
    faster = 100.0 * (1.0 - pool.time / pool.reference_time)
    md = (folder("robustness") / "report.md").read_text(encoding="utf-8")
    md = md.split("\n", 1)[1] if md.startswith("# ") else md  # its own title
    md = md.replace("\n## ", "\n### ")
    md = re.sub(r"\]\((?!https?:|/)([^)]+)\)", r"](robustness/\1)", md)  # its files, from here
    return "\n".join(
        [
            "# Robustness: VO-MPC against VO where the world is hard",
            "",
            f"The `robustness` suite (`vo_gym/evaluation/suites/robustness.toml`): {ref} and"
            f" {planner} on the same paired seeds of the {len(report['cells'])} cells of this"
            " report (the suite's cells are listed in its file).",
            "",
            *provenance_lines("robustness"),
            table(suite_rows(report, envs)),
            "",
            f"Pooled over the cells: on the {pool.pairs:,} pairs both planners finish,"
            f" {planner} takes {pool.time:.2f} s against {ref}'s {pool.reference_time:.2f} s"
            f" ({faster:.1f}% faster); it collides {pool.collisions} times in"
            f" {pool.episodes:,} episodes against {ref}'s {pool.reference_collisions}.",
            "",
            f"The paired time differences ({planner} − {ref} on common successes, 95%"
            " intervals), as `vo-gym benchmark report` draws them:",
            "",
            "![forest plot](robustness/forest.png)",
            "",
            "## The full report",
            "",
            "As `vo-gym benchmark report` wrote it (`report.md`):",
            "",
            md.strip(),
            "",
        ]
    )


def robustness_headline() -> Pooled:
    return pooled(read_json("robustness", "report.json"), "vo-mpc")


def rl_rows(report: Mapping[str, Any]) -> list[dict[str, str]]:
    envs = _cell_envs("rl-baselines")
    rows = []
    for name, cell in report["cells"].items():
        for label in ("vo-mpc", "vo"):
            p = cell["planners"].get(label)
            if p is None:
                continue
            rows.append(
                {
                    "cell": f"`{name}` (`{envs.get(name, '?')}`)",
                    "policy": label.upper(),
                    "held-out success": interval(p["success"], 3),
                    "collision": f"{p['collision']['rate']:.3f}",
                    "time to goal [s]": interval(p["time_to_goal"], 2),
                }
            )
        for group, g in report["groups"].get(name, {}).items():
            rows.append(
                {
                    "cell": f"`{name}` (`{envs.get(name, '?')}`)",
                    "policy": f"{group} ({len(g['members'])} seeds)",
                    "held-out success": spread(g["success"], 3),
                    "collision": f"{g['collision']['mean']:.3f}",
                    "time to goal [s]": spread(g["time_to_goal"], 2),
                }
            )
    return rows


def rl_page() -> str:
    report = read_json("rl-baselines", "report.json")
    return "\n".join(
        [
            "# RL baselines",
            "",
            "The `rl-baselines` suite (`vo_gym/evaluation/suites/rl-baselines.toml`): every"
            " training seed's model of PPO with the flat MLP and with the set-attention"
            " extractor, beside VO and VO-MPC on the same held-out seeds. The planners'"
            " intervals are Wilson 95% (success) and t 95% (time); an agent's figures are the"
            " mean ± sample standard deviation over its training seeds (range and count in"
            " brackets).",
            "",
            *provenance_lines("rl-baselines"),
            table(rl_rows(report)),
            "",
            "How the agents were trained (recipes, budgets, the probes that did not help) is"
            " in [the RL guide](../guide/rl.md); the models and their metadata in"
            " `planners/models/`.",
            "",
            "![forest plot](rl-baselines/forest.png)",
            "",
        ]
    )


def rl_headline() -> dict[str, dict[str, Any]]:
    """cell -> {"vo": rate, "vo-mpc": rate, group: spread} of held-out success."""
    report = read_json("rl-baselines", "report.json")
    out: dict[str, dict[str, Any]] = {}
    for name, cell in report["cells"].items():
        out[name] = {k: cell["planners"][k]["success"] for k in ("vo", "vo-mpc")}
        out[name].update({g: v["success"] for g, v in report["groups"].get(name, {}).items()})
    return out


# ---------------------------------------------------------------- highway


def highway_page() -> str:
    report = read_json("highway", "report.json")
    claims = [
        f"- **{c['name']}** ({'holds' if c['holds'] else 'fails'}): {c['statement']}."
        f" {c['evidence']}."
        for c in report["claims"]
    ]
    n = report["variants"]
    ratio = report.get("mpc_ratio") or {}
    robust = report.get("robustness") or {}
    plan = report.get("plan_times_s") or []
    parts = [
        "# Highway example",
        "",
        f"Fiorini & Shiller's highway exit example on `{report['env']}`"
        " (`vo_gym/experiments/highway.py`; every number of the scene and its source in"
        " `envs/scenarios/highway_paper.py`): the paper's scene, then"
        f" {n} randomized variants.",
        "",
        *provenance_lines("highway"),
        table(report["rows"]),
        "",
        "(variant times: mean ± 95% half-width over the successes.)",
        "",
        *claims,
        "",
    ]
    if robust:
        parts += [
            f"On the {n} variants, how often each part of the paper's ordering holds:",
            "",
            table([{"part": k, "variants": f"{v}/{n}"} for k, v in robust.items()]),
            "",
        ]
    if ratio.get("n"):
        parts += [
            f"VO-MPC against the global search on the {ratio['n']:.0f} variants both finish:"
            f" t_VO-MPC / t_global mean {ratio['mean']:.3f} (95% [{ratio['low']:.3f},"
            f" {ratio['high']:.3f}]), median {ratio['median']:.3f}, within 10% on"
            f" {ratio['within']:.0f}.",
            "",
        ]
    if plan:
        import numpy as np

        ms = 1000.0 * np.asarray(plan, dtype=float)
        parts += [
            f"The global search's planning time per decision over its {ms.size} searches:"
            f" mean {ms.mean():.0f} ms, median {np.median(ms):.0f} ms, p95"
            f" {np.percentile(ms, 95):.0f} ms, max {ms.max():.0f} ms.",
            "",
        ]
    if report.get("ramp_rows"):
        parts += [
            "`HighwayRamp-v1`'s canonical instance, once per method:",
            "",
            table(report["ramp_rows"]),
            "",
        ]
    parts += ["![the paper's scene](highway/highway.png)", ""]
    return "\n".join(parts)


# ---------------------------------------------------------------- crowds


@dataclass(frozen=True)
class CrowdRow:
    scene: str
    planner: str
    cases: int
    success: float
    collision: float
    timeout: float
    nav_time: float
    discomfort: float
    success_std: float | None = None


SEED_LABEL = re.compile(r"^(?P<name>.+)-seed(?P<seed>\d+)$")
"""A row of one training seed of a learned planner, e.g. ``sarl-seed0``."""


def _seed_means(rows: Sequence[CrowdRow]) -> list[CrowdRow]:
    """Rows labelled ``<name>-seed<k>`` replaced, per scene, by one row ``<name> (n
    seeds)``: the seeds' mean of each metric, ± the sample standard deviation of the
    success; other rows as they are."""
    import numpy as np

    out: list[CrowdRow] = []
    groups: dict[tuple[str, str], list[CrowdRow]] = {}
    for r in rows:
        m = SEED_LABEL.match(r.planner)
        if m is None:
            out.append(r)
        else:
            groups.setdefault((r.scene, m["name"]), []).append(r)
    metrics = ("success", "collision", "timeout", "nav_time", "discomfort")
    for (scene, name), per in groups.items():
        mean = {k: float(np.mean([getattr(r, k) for r in per])) for k in metrics}
        std = float(np.std([r.success for r in per], ddof=1)) if len(per) > 1 else None
        cases = min(r.cases for r in per)
        out.append(CrowdRow(scene, f"{name} ({len(per)} seeds)", cases, **mean, success_std=std))
    return out


def crowd_rows() -> list[CrowdRow]:
    """The planners' rows of ``docs/results/crowdnav/crowdnav.csv`` and the learned
    planners' of ``docs/results/crowdnav-learned/crowdnav.csv`` (a learned planner's seeds,
    ``<name>-seed<k>``, as their mean), then the crowd agent's mean over its training
    seeds (from its ``crowdnav500.json``) where those files have no rows of it."""
    import numpy as np

    rows = _seed_means(
        [
            CrowdRow(
                r["scene"],
                r["planner"],
                int(r["cases"]),
                *(
                    float(r[k])
                    for k in ("success", "collision", "timeout", "nav_time", "discomfort")
                ),
            )
            for folder in ("crowdnav", "crowdnav-learned")
            if (RESULTS / folder / "crowdnav.csv").is_file()
            for r in read_csv(folder, "crowdnav.csv")
        ]
    )
    agent = CROWD_AGENT / "crowdnav500.json"
    if agent.is_file() and not any(r.planner.startswith("ppo-attention") for r in rows):
        seeds = json.loads(agent.read_text(encoding="utf-8"))
        scenes = sorted({r["scene"] for rs in seeds.values() for r in rs})
        for scene in scenes:
            per = [r for rs in seeds.values() for r in rs if r["scene"] == scene]
            metrics = ("success", "collision", "timeout", "nav_time", "discomfort")
            mean = {k: float(np.mean([r[k] for r in per])) for k in metrics}
            rows.append(
                CrowdRow(
                    scene,
                    f"ppo-attention ({len(per)} seeds)",
                    min(int(r["cases"]) for r in per),
                    **mean,
                    success_std=float(np.std([r["success"] for r in per], ddof=1))
                    if len(per) > 1
                    else None,
                )
            )
    return rows


def crowd_figure(rows: Sequence[CrowdRow]) -> bytes:
    """Stacked bars of success, collision and timeout per planner, one panel per scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r.scene for r in rows))
    fig, axes = plt.subplots(
        1, len(scenes), figsize=(5.2 * len(scenes), 3.8), sharey=True, layout="constrained",
        squeeze=False,
    )  # fmt: skip
    colours = {"success": "#2a9d3a", "collision": "#d62728", "timeout": "#b0b0b0"}
    for ax, scene in zip(axes[0], scenes, strict=True):
        mine = [r for r in rows if r.scene == scene]
        labels = [r.planner.replace(" (", "\n(") for r in mine]
        bottom = [0.0] * len(mine)
        for outcome, colour in colours.items():
            values = [getattr(r, outcome) for r in mine]
            ax.bar(labels, values, bottom=bottom, color=colour, label=outcome, width=0.7)
            bottom = [b + v for b, v in zip(bottom, values, strict=True)]
        for i, r in enumerate(mine):
            ax.text(i, r.success / 2, f"{r.success:.2f}", ha="center", va="center",
                    fontsize=8, color="white")  # fmt: skip
        ax.set_title(f"{scene.replace('_', ' ')} ({mine[0].cases} cases)")
        ax.set_ylim(0, 1)
        ax.tick_params(axis="x", labelsize=8)
    axes[0][0].set_ylabel("share of test cases")
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


def crowds_page() -> str:
    rows = crowd_rows()
    lines = []
    for r in rows:
        success = f"{r.success:.3f}"
        if r.success_std is not None:
            success += f" ± {r.success_std:.3f}"
        lines.append(
            {
                "scene": r.scene.replace("_crossing", ""),
                "planner": r.planner,
                "cases": r.cases,
                "success": success,
                "collision": f"{r.collision:.3f}",
                "timeout": f"{r.timeout:.3f}",
                "nav time [s]": f"{r.nav_time:.2f}",
                "discomfort": f"{r.discomfort:.3f}",
            }
        )
    from vo_gym.experiments.crowdnav import PUBLISHED

    published = [
        {"scene": scene.replace("_crossing", ""), "method": method, **values}
        for (scene, method), values in _published(PUBLISHED)
    ]
    agent = CROWD_AGENT / "crowdnav500.json"
    parts = [
        "# Crowds: CrowdNav's test",
        "",
        "Every planner of `docs/results/crowdnav/crowdnav.csv` on CrowdNav's test cases"
        " (Chen et al., ICRA 2019) in CrowdNav's setting: holonomic robot, CrowdNav's episode"
        " rules, 5 ORCA people who do not see the robot (`vo_gym/Crowd-v1`; the scene and its"
        " options are in [the crowd guide](../guide/crowds.md)).",
        "",
        *provenance_lines("crowdnav"),
        "![success, collision and timeout per planner](crowds.png)",
        "",
        table(lines),
        "",
    ]
    if (RESULTS / "crowdnav-learned" / "crowdnav.csv").is_file():
        parts += [
            "The learned planners (each row `<name> (n seeds)`: the mean over its training"
            " seeds, ± the sample standard deviation of the success) were scored in one run"
            " of their own on the same cases, `docs/results/crowdnav-learned/` (its"
            " `variants.toml` names each seed's model):",
            "",
            *provenance_lines("crowdnav-learned"),
        ]
    elif agent.is_file():
        parts += [
            "The `ppo-attention` rows are the mean over the crowd agent's training seeds of"
            f" `{agent.relative_to(ROOT)}` (± the sample standard deviation of the success),"
            " written when those seeds were scored on the 500 cases.",
            "",
        ]
    if published:
        parts += ["Published figures (`vo_gym.experiments.crowdnav.PUBLISHED`):", "",
                  table(published), ""]  # fmt: skip
    return "\n".join(parts)


def _published(published: Any) -> Iterable[tuple[tuple[str, str], dict[str, str]]]:
    """``PUBLISHED``'s (scene, method) -> (success, collision, timeout, nav time) as table
    cells ("–" where CrowdNav reports none)."""
    names = ("success", "collision", "timeout", "nav time [s]")
    for (scene, method), values in published.items():
        yield (
            (scene, method),
            {
                n: "–" if v is None else f"{v:.2f}" if n.startswith("nav") else f"{v:.3f}"
                for n, v in zip(names, values, strict=False)
            },
        )


def crowd_headline() -> dict[str, dict[str, CrowdRow]]:
    """scene -> planner -> row."""
    out: dict[str, dict[str, CrowdRow]] = {}
    for r in crowd_rows():
        out.setdefault(r.scene, {})[r.planner.split(" (")[0]] = r
    return out


# ---------------------------------------------------------------- performance


def latency() -> dict[str, Any]:
    return read_json("latency", "latency.json")


def latency_rows(bench: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The rows of a ``bench_planners.py --out`` file, as the tables show them."""
    return [
        {
            "planner": f"`{r['planner']}`",
            "row": r["label"],
            "scene": r["table"],
            "obstacles": r["obstacles"],
            "median [ms]": f"{r['median_ms']:.2f}",
            "p95 [ms]": f"{r['p95_ms']:.2f}",
            "CPU median [ms]": f"{r['cpu_median_ms']:.2f}",
            "fallbacks [%]": f"{r['fallback_pct']:.1f}",
        }
        for r in bench["rows"]
    ]


def performance_page() -> str:
    bench = latency()
    rows = latency_rows(bench)
    return "\n".join(
        [
            "# Performance: planner latency",
            "",
            f"act() over closed-loop episodes, {bench['calls']} calls a row, wall clock and"
            f" CPU; load average {bench['load_average']:.1f} at the start ({bench['machine']})."
            " What each benchmark measures and the commands for the rest (the env's steps"
            " per second, training, memory) are in [the performance record](../performance.md);"
            " the speed work's history is in the"
            " [research log](../research-log.md#speed-work-issues-15-and-28).",
            "",
            *provenance_lines("latency"),
            table(rows),
            "",
        ]
    )


def vector_page() -> str:
    """The native vector env's throughput curve, its floor and PPO on it."""
    bench = read_json("vector", "vector.json")
    return "\n".join(["# Native vector env", "", *vector_lines(bench, provenance_lines("vector"))])


def vector_lines(
    bench: Mapping[str, Any], source: Sequence[str] = (), ppo_heading: str = "## PPO on it"
) -> list[str]:
    """Markdown lines of a ``bench_vector.py --out`` file: the run, ``source`` (where it
    comes from), the throughput table, the floor, random actions and PPO on it (under
    ``ppo_heading``)."""
    run = bench["throughput"]
    rows = [
        {
            "N": r["n"],
            "native [steps/s]": f"{r['native']:,.0f}",
            "SyncVectorEnv [steps/s]": f"{r['sync']:,.0f}",
            "native / single env": f"{r['native_per_single']:.2f}",
            "native / SyncVectorEnv": f"{r['native_per_sync']:.2f}",
            **(
                {
                    "single env, same episodes [steps/s]": f"{r['single_same_episodes']:,.0f}",
                    "native / it": f"{r['native_per_single_same_episodes']:.2f}",
                }
                if "single_same_episodes" in r
                else {}
            ),
        }
        for r in run["rows"]
    ]
    floor = run["floor_64"]
    load = bench["load_average"]
    lines = [
        f"`{run['env_id']}` with 10 constant-velocity obstacles, the robots standing still"
        f" (no episode ends): env steps per second of CPU time, medians of {run['rounds']}"
        " rounds that run every loop in turn; load average"
        f" {load['before']:.1f} before and {load['after']:.1f} after ({bench['machine']},"
        " shared). The single `gymnasium.make` env (all wrappers; seed 0, after 200"
        f" steps) stepped {run['single']:,.0f} steps/s in the same run."
        + (
            " *Single env, same episodes*: N such envs, seeded and warmed up as the"
            " native copies are, each stepped alone through the same episode steps as"
            " the copies in the same round (the single env's rate on the same states)."
            if "single_same_episodes" in run["rows"][0]
            else ""
        ),
        "",
        *source,
        table(rows),
        "",
        f"The floor at N = 64: the copies' Chipmunk calls alone (each copy's batched body"
        f" set and its physics steps) run at {floor['chipmunk']:,.0f} env steps/s, which is"
        f" {floor['per_single']:.1f} times the single env; they are"
        f" {100 * floor['share']:.0f}% of the native step. The rest is numpy's cost per"
        " call, paid once per step whatever N, and the per-copy `math` functions that keep"
        " the single env's bits (see the guide's section on the native vector env).",
        "",
    ]
    drive = run.get("driving_64")
    if drive:
        lines += [
            "Under seeded random actions in [-1, 1] at N = 64 (episodes end and reset, the"
            " wheels turn), in the same rounds: native"
            f" {drive['native']:,.0f} env steps/s, SyncVectorEnv {drive['sync']:,.0f}, the"
            f" single env {drive['single']:,.0f}: native / single"
            f" {drive['native_per_single']:.2f}, native / SyncVectorEnv"
            f" {drive['native_per_sync']:.2f}.",
            "",
        ]
    training = bench.get("training")
    if training:
        med, ratio = training["median"], training["ratio_to_free"]
        ppo = [
            ("free (SB3's loop, a step costing nothing)", med["free"], 1.0),
            ("Crossing-v1, DummyVecEnv", med["dummy"], ratio["dummy"]),
            ("Crossing-v1, native (NativeVecEnv)", med["native"], ratio["native"]),
        ]
        lines += [
            ppo_heading,
            "",
            f"stable-baselines3's PPO (`MlpPolicy`, {training['n_envs']} envs,"
            f" {training['ppo_steps']} steps, `n_steps` {training['n_steps']}, updates"
            f" included), medians of {training['repeat']} rounds of the three runs in turn:",
            "",
            table(
                [
                    {"env": env, "steps/s": f"{rate:,.0f}", "ratio to free": f"{r:.2f}"}
                    for env, rate, r in ppo
                ]
            ),
            "",
        ]
    return lines


@dataclass(frozen=True)
class Page:
    title: str
    folder: str  # under docs/results/
    command: str  # what fills the folder
    build: Callable[[], str]


PAGES: dict[str, Page] = {
    "seed": Page("The seed experiment", "seed", "make demo", seed_page),
    "robustness": Page(
        "Robustness",
        "robustness",
        "vo-gym benchmark run robustness --out DIR --jobs 2",
        robustness_page,
    ),
    "highway": Page(
        "Highway example", "highway", "vo-gym experiment highway --out DIR --jobs 2", highway_page
    ),
    "crowds": Page("Crowds", "crowdnav", "vo-gym experiment crowdnav --out DIR", crowds_page),
    "rl-baselines": Page(
        "RL baselines",
        "rl-baselines",
        "vo-gym benchmark run rl-baselines --out DIR --jobs 2",
        rl_page,
    ),
    "performance": Page(
        "Performance",
        "latency",
        "python tests/speed/bench_planners.py --out docs/results/latency/latency.json",
        performance_page,
    ),
    "vector": Page(
        "Native vector env",
        "vector",
        "python tests/speed/bench_vector.py --rounds 7 --out docs/results/vector",
        vector_page,
    ),
}
"""page stem -> its title, result folder, the command that fills it, and its builder."""


def page(stem: str) -> tuple[str, bool]:
    """(Markdown, whether the folder holds results) of the results page ``stem``; without
    its folder, a page that says which command fills it."""
    entry = PAGES[stem]
    if not (RESULTS / entry.folder).is_dir():
        return (
            f"# {entry.title}\n\nNo result is committed yet in `docs/results/{entry.folder}/`:"
            f" run `{entry.command}` and commit its small files (with its `provenance.json`)"
            " there.\n",
            False,
        )
    return entry.build(), True
