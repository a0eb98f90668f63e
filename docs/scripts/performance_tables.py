"""The performance record's generated blocks, rendered from the committed result files.

docs/performance.md types no measured figure: each figure it shows sits in a block
between ``<!-- <name>:begin -->`` and ``<!-- <name>:end -->``, rendered by this script
from the result file of :data:`BLOCKS` (written by the benchmark's ``--out``)::

    python docs/scripts/performance_tables.py           # print the blocks
    python docs/scripts/performance_tables.py --write   # put them into docs/performance.md

``tests/test_readme.py`` checks that the page holds exactly the rendered blocks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PAGE = ROOT / "docs" / "performance.md"


sys.path.insert(0, str(HERE))  # docs/scripts is not a package
from readme_results import load_sibling  # noqa: E402

results = load_sibling("results")
crowd_tables = load_sibling("crowd_tables")

BLOCKS: dict[str, str] = {
    "latency": "latency",
    "latency-crowd": "latency-crowd",
    "vector": "vector",
}
"""block name -> its result folder under ``docs/results/``."""


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def _source(folder: str) -> str:
    """Where the folder's figures come from: each recorded step's command, commit and date."""
    steps = []
    for step in results.provenance(folder):
        note = f" ({step['note']})" if step.get("note") else ""
        steps.append(
            f"`{step['command']}` at commit {step.get('commit') or 'unknown'} on"
            f" {step['date'][:10]}{note}"
        )
    return (
        f"Measured with {'; '.join(steps)} (`docs/results/{folder}/`; rendered by"
        " `python docs/scripts/performance_tables.py --write`)."
    )


def render(name: str) -> str:
    """The block ``name`` (markers included) from its result folder."""
    folder = BLOCKS[name]
    if name == "latency-crowd":  # the crowds guide shows the same block
        return crowd_tables.render_latency(folder)
    begin, end = _markers(name)
    if name == "latency":
        bench = results.read_json(folder, "latency.json")
        body = [
            f"act() over closed-loop episodes, {bench['calls']} calls a row, wall clock and"
            f" CPU time of the thread; load average {bench['load_average']:.1f} at the start"
            f" ({bench['machine']}).",
            "",
            results.table(results.latency_rows(bench)),
            "",
        ]
    else:
        bench = results.read_json(folder, "vector.json")
        body = results.vector_lines(bench, ppo_heading="### PPO on the native vector env")
    text = "\n".join(body).rstrip("\n")
    return f"{begin}\n{text}\n\n{_source(folder)}\n{end}"


def block(text: str, name: str) -> str:
    """The block ``name`` as the page holds it (markers included).

    Raises:
        ValueError: the page lacks the block's markers.
    """
    begin, end = _markers(name)
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"docs/performance.md needs one {begin!r} and one {end!r}")
    start, stop = text.index(begin), text.index(end) + len(end)
    return text[start:stop]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write the blocks into the page")
    args = parser.parse_args()
    text = PAGE.read_text(encoding="utf-8")
    for name in BLOCKS:
        rendered = render(name)
        if not args.write:
            sys.stdout.write(f"{rendered}\n\n")
        text = text.replace(block(text, name), rendered)
    if args.write:
        PAGE.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
