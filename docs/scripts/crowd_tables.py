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
BLOCKS = ("crowdnav",)
"""The result directories under ``docs/results/`` that the crowds guide shows, one block each."""


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def render(name: str = "crowdnav") -> str:
    """The block ``name`` (markers included) from ``docs/results/<name>/``."""
    begin, end = _markers(name)
    run = json.loads((RESULTS / name / "run.json").read_text())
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
