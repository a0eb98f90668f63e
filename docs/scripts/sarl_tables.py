"""The SARL guide's generated blocks, rendered from the shipped result and model files.

* ``sarl-results``: CrowdNav's metrics per robot model, scene and SARL seed, and the
  mean ± standard deviation over seeds, from ``docs/results/crowdnav-learned/
  crowdnav_cases.csv`` (the holonomic seeds, scored in one run) and
  ``docs/results/sarl/<robot>-seed<k>/crowdnav_cases.csv`` (what ``vo-gym experiment
  crowdnav --variants ... --out DIR`` wrote) with each directory's ``provenance.json``
  (command, commit, date).
* ``sarl-training``: each shipped seed's budget and cost, from its metadata
  ``planners/models/runs/sarl_Crowd-v1*/seed_<s>/model.json``, beside CrowdNav's.

::

    python docs/scripts/sarl_tables.py           # print the blocks
    python docs/scripts/sarl_tables.py --write   # put them into docs/guide/sarl.md
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

from vo_gym.experiments.crowdnav import CaseResult, crowdnav_metrics, read_case_rows

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results" / "sarl"
LEARNED = ROOT / "docs" / "results" / "crowdnav-learned"
"""The learned planners' one run on CrowdNav's test (its ``sarl-seed<k>`` rows: the
holonomic SARL seeds); the GBM seeds' rows are ``RESULTS/gbm-seed<k>/``."""
MODELS = ROOT / "planners" / "models" / "runs"
PAGE = ROOT / "docs" / "guide" / "sarl.md"
ROBOTS = ("holonomic", "gbm")


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def _metrics(folder: Path) -> list[Any]:
    """CrowdNav's metrics per scene and label of one result folder."""
    cases = read_case_rows(str(folder / "crowdnav_cases.csv"))
    out = []
    for scene in dict.fromkeys(r["scene"] for r in cases):
        for label in dict.fromkeys(r["planner"] for r in cases):
            rs = [r for r in cases if r["scene"] == scene and r["planner"] == label]
            res = [CaseResult(r["case"], r["outcome"], r["time"], r["steps"], r["danger_steps"])
                   for r in rs]  # fmt: skip
            if res:
                out.append(crowdnav_metrics(res, 25.0, 0.25, scene, label))
    return out


def _line(robot: str, m: Any) -> str:
    return (
        f"| {robot} | {m.scene.removesuffix('_crossing')} | {m.planner} | {m.cases} | "
        f"{m.success:.3f} | {m.collision:.3f} | {m.timeout:.3f} | {m.nav_time:.2f} | "
        f"{m.discomfort:.3f} |"
    )


def _mean_std(values: list[float], spec: str) -> str:
    return f"{statistics.mean(values):{spec}} ± {statistics.stdev(values):{spec}}"


def _source(folder: Path) -> str:
    """The command, commit and date of the run that wrote ``folder`` (the last step of the
    ``provenance.json`` that ``vo-gym experiment crowdnav --out`` writes)."""
    run = json.loads((folder / "provenance.json").read_text())["steps"][-1]
    return f"`{run['command']}` at commit {run['commit']} on {run['date'][:10]}"


def render_results() -> str:
    """The ``sarl-results`` block (markers included): one row per robot, scene and seed
    (each seed's folder ``docs/results/sarl/<robot>-seed<s>/``), then the mean ± standard
    deviation over a robot's seeds."""
    begin, end = _markers("sarl-results")
    lines = [
        "| robot | scene | model | cases | success | collision | timeout | nav time [s] | "
        "discomfort |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    sources = []
    for robot in ROBOTS:
        learned = LEARNED / "crowdnav_cases.csv"
        if robot == "holonomic" and learned.is_file():  # every seed in the one learned run
            per_seed = [[m for m in _metrics(LEARNED) if m.planner.startswith("sarl-seed")]]
            sources.append(_source(LEARNED))
        else:
            folders = sorted(RESULTS.glob(f"{robot}-seed*/crowdnav_cases.csv"))
            per_seed = [_metrics(f.parent) for f in folders]
            sources += [_source(f.parent) for f in folders]
        scenes = list(dict.fromkeys(m.scene for ms in per_seed for m in ms))
        for scene in scenes:
            rows = [m for ms in per_seed for m in ms if m.scene == scene]
            lines += [_line(robot, m) for m in rows]
            if len(rows) > 1:
                lines.append(
                    f"| {robot} | {scene.removesuffix('_crossing')} | **mean of {len(rows)} "
                    f"seeds** | {'/'.join(str(m.cases) for m in rows)} | "
                    f"{_mean_std([m.success for m in rows], '.3f')} | "
                    f"{_mean_std([m.collision for m in rows], '.3f')} | "
                    f"{_mean_std([m.timeout for m in rows], '.3f')} | "
                    f"{_mean_std([m.nav_time for m in rows], '.2f')} | "
                    f"{_mean_std([m.discomfort for m in rows], '.3f')} |"
                )
    src = "; ".join(sources) or "—"
    return (
        f"{begin}\n" + "\n".join(lines) + f"\n\nMeasured with {src} (`docs/results/sarl/`; "
        f"rendered by `python docs/scripts/sarl_tables.py --write`).\n{end}"
    )


def render_training() -> str:
    """The ``sarl-training`` block (markers included)."""
    begin, end = _markers("sarl-training")
    lines = [
        "| model | IL episodes | IL epochs | RL episodes | ε decay [episodes] | env steps "
        "(IL + RL + eval) | train batches (IL + RL) | wall time [s] | s / IL episode | "
        "s / RL episode | s / train batch |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    crowdnav = None
    estimates = []
    commands_of: list[tuple[str, str]] = []
    for meta_path in sorted(MODELS.glob("sarl_Crowd-v1*/seed_*/model.json")):
        meta = json.loads(meta_path.read_text())
        cfg, runs, t = meta["config"], meta["episodes_run"], meta["timing"]
        steps, batches = meta["env_steps"], meta["train_batches"]
        crowdnav = meta["crowdnav_budget"]
        name = f"{meta['robot_model']} seed {meta['seed']}"
        lines.append(
            f"| {name} | {runs['il']} | {cfg['il_epochs']} | {runs['rl']} | "
            f"{cfg['epsilon_decay']} | {steps['il']} + {steps['rl']} + {steps['eval']} | "
            f"{batches['il']} + {batches['rl']} | {meta['wall_time_total_s']:.0f} | "
            f"{t['s_per_il_episode']:.3f} | {t['s_per_rl_episode']:.3f} | "
            f"{t['s_per_train_batch'] * 1000:.2f} ms |"
        )
        estimates.append((name, _full_budget_s(meta)))
        commands_of.append((name, meta["command"]))
    if crowdnav is not None:
        lines.append(
            f"| CrowdNav's `train.config` | {crowdnav['il_episodes']} | "
            f"{crowdnav['il_epochs']} | {crowdnav['rl_episodes']} | "
            f"{crowdnav['epsilon_decay']} | — | — | — | — | — | — |"
        )
    commands = "\n".join(f"- {name}: `{cmd}`" for name, cmd in commands_of)
    extrapolated = ", ".join(f"{name}: {sec / 3600:.1f} h" for name, sec in estimates)
    return (
        f"{begin}\n" + "\n".join(lines) + "\n\nCrowdNav's full budget at each run's measured "
        "costs (3000 imitation episodes, 50 epochs over a full memory, 10000 RL episodes of "
        f"100 batches each; evaluations not counted): {extrapolated}. The wall times count "
        "the episodes kept (a run stopped and resumed from a checkpoint redoes the episodes "
        f"after it). The commands (each `model.json` has its own):\n\n{commands}\n{end}"
    )


def _full_budget_s(meta: dict) -> float:
    """CrowdNav's budget [s] at a run's measured costs per episode and batch."""
    c, t = meta["crowdnav_budget"], meta["timing"]
    il_batches = c["il_epochs"] * -(-c["capacity"] // c["batch_size"])
    rl_episode = t["s_per_rl_episode_without_batches"] + c["train_batches"] * t["s_per_train_batch"]
    return (
        c["il_episodes"] * t["s_per_il_episode"]
        + il_batches * t["s_per_il_batch"]
        + c["rl_episodes"] * rl_episode
    )


def render_curves() -> str:
    """The ``sarl-curves`` block (markers included): each seed's evaluations (success on
    its evaluation cases after imitation, RL episode 0, and along RL) and the outcomes of
    its training episodes, from the shipped ``evaluations.npz`` and ``episodes.csv``."""
    import csv

    import numpy as np

    begin, end = _markers("sarl-curves")
    lines = [
        "| model | evaluation success by RL episode (cases) | ORCA demonstrations: success / "
        "collision / timeout | RL episodes (ε-greedy), success by block of 100 |",
        "|---|---|---|---|",
    ]
    for folder in sorted(MODELS.glob("sarl_Crowd-v1*/seed_*")):
        meta = json.loads((folder / "model.json").read_text())
        with np.load(folder / "evaluations.npz") as d:
            evals = ", ".join(
                f"{int(e)}: {float(np.mean(s)):.2f}"
                for e, s in zip(d["episodes"], d["successes"], strict=True)
            )
            n_cases = d["successes"].shape[1]
        with open(folder / "episodes.csv", newline="") as f:
            eps = list(csv.DictReader(f))
        il = [e["outcome"] for e in eps if e["phase"] == "il"]
        rl = [e["outcome"] for e in eps if e["phase"] == "rl"]
        share = " / ".join(f"{il.count(k) / max(len(il), 1):.2f}"
                           for k in ("success", "collision", "timeout"))  # fmt: skip
        blocks = ", ".join(
            f"{sum(o == 'success' for o in rl[a : a + 100]) / len(rl[a : a + 100]):.2f}"
            for a in range(0, len(rl), 100)
        )
        lines.append(
            f"| {meta['robot_model']} seed {meta['seed']} | {evals} ({n_cases}) | {share} "
            f"({len(il)}) | {blocks} |"
        )
    return f"{begin}\n" + "\n".join(lines) + f"\n{end}"


def _replace(text: str, block: str, name: str) -> str:
    begin, end = _markers(name)
    start, stop = text.index(begin), text.index(end) + len(end)
    return text[:start] + block + text[stop:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write into docs/guide/sarl.md")
    args = parser.parse_args()
    blocks = {
        "sarl-results": render_results(),
        "sarl-training": render_training(),
        "sarl-curves": render_curves(),
    }
    if not args.write:
        print("\n\n".join(blocks.values()))  # noqa: T201 - a script's output
        return
    text = PAGE.read_text()
    for name, block in blocks.items():
        text = _replace(text, block, name)
    PAGE.write_text(text)


if __name__ == "__main__":
    main()
