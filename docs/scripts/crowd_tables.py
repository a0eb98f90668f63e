"""The crowds guide's CrowdNav blocks, rendered from the shipped result files.

Each directory ``docs/results/<name>/`` holds what a ``vo-gym experiment crowdnav ...
--out DIR`` run wrote (``crowdnav_cases.csv``, ``crowdnav.csv``, ``crowdnav.txt``) and
``run.json`` (the command, date and commit that made it). This script renders the block
between ``<!-- <name>:begin -->`` and ``<!-- <name>:end -->`` in docs/guide/crowds.md from each
(:func:`vo_gym.experiments.crowdnav.markdown_tables`), for the names in :data:`BLOCKS`::

    python docs/scripts/crowd_tables.py           # print the block
    python docs/scripts/crowd_tables.py --write   # put it into docs/guide/crowds.md

``tests/test_crowd.py`` checks that the page holds exactly the rendered blocks.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vo_gym.experiments.crowdnav import markdown_tables, read_case_rows

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
PAGE = ROOT / "docs" / "guide" / "crowds.md"
BLOCKS = (
    "crowdnav",
    "crowdnav-variants",
    "crowdnav-round2",
    "crowdnav-round3",
    "crowdnav-round4",
    "crowdnav-round5",
    "latency-crowd",
    "crowdnav-visible",
    "crowdnav-people10",
    "crowdnav-social-force",
    "crowdnav-gbm",
)
"""The result directories under ``docs/results/`` that the crowds guide shows, one block each."""


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def _run(folder: Path) -> dict[str, str]:
    """The command, commit and date of the run in ``folder``: its ``run.json``, else the
    last step of the ``provenance.json`` that ``--out`` writes."""
    if (folder / "run.json").exists():
        return json.loads((folder / "run.json").read_text())
    step = json.loads((folder / "provenance.json").read_text())["steps"][-1]
    command = step["command"].replace(step["command"].split("--out ")[-1].split()[0], "DIR")
    return {"command": command, "commit": step["commit"], "date": step["date"][:10]}


def render_latency(name: str = "latency-crowd") -> str:
    """The block of VO-MPC's act() latency on CrowdNav's cases, from
    ``docs/results/<name>/latency.json`` (``tests/speed/bench_vo_mpc_crowd.py --out``)."""
    begin, end = _markers(name)
    run = json.loads((RESULTS / name / "latency.json").read_text())
    lines = [
        "| scene | planner | calls | median [ms] | p95 [ms] | max [ms] | CPU median [ms] "
        "| CPU p95 [ms] | p95 / control period |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in run["rows"]:
        lines.append(
            f"| {r['scene'].removesuffix('_crossing')} | {r['planner']} | {r['calls']} | "
            f"{r['median']:.2f} | {r['p95']:.2f} | {r['max']:.1f} | {r['cpu_median']:.2f} | "
            f"{r['cpu_p95']:.2f} | {100 * r['p95_share']:.1f}% |"
        )
    low, high = run["load_average"]
    source = (
        f"`{run['command']}` at commit {run['commit']} on {run['date'][:10]}, "
        f"{run['cases_per_scene']} cases per scene, load average {low:.1f} before and "
        f"{high:.1f} after (`docs/results/{name}/latency.json`)"
    )
    table = "\n".join(lines)
    return f"{begin}\n{table}\n\nMeasured with {source}.\n{end}"


def render(name: str = "crowdnav") -> str:
    """The block ``name`` (markers included) from ``docs/results/<name>/``."""
    if (RESULTS / name / "latency.json").exists():
        return render_latency(name)
    begin, end = _markers(name)
    run = _run(RESULTS / name)
    tables = markdown_tables(read_case_rows(str(RESULTS / name / "crowdnav_cases.csv")))
    source = (
        f"`{run['command']}` at commit {run['commit']} on {run['date']} "
        f"(`docs/results/{name}/`; rendered by `python docs/scripts/crowd_tables.py --write`)"
    )
    return f"{begin}\n{tables}\n\nMeasured with {source}.\n{end}"


def readme_block(text: str, name: str = "crowdnav") -> str:
    """The block ``name`` as the page holds it (markers included)."""
    begin, end = _markers(name)
    start, stop = text.index(begin), text.index(end) + len(end)
    return text[start:stop]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--write", action="store_true", help="write the block into docs/guide/crowds.md"
    )
    args = parser.parse_args()
    text = PAGE.read_text()
    for name in BLOCKS:
        block = render(name)
        if not args.write:
            sys.stdout.write(f"{block}\n\n")
        text = text.replace(readme_block(text, name), block)
    if args.write:
        PAGE.write_text(text)


if __name__ == "__main__":
    main()
