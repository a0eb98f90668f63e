"""Rewrite the README's generated blocks: the ids, the planners and the headline results.

Each block sits between ``<!-- begin NAME -->`` and ``<!-- end NAME -->`` markers in
README.md and is made from the code (the ids of :data:`vo_gym.ENV_IDS` and the first
sentence of each scenario's module docstring; the names of :func:`planners.available`
and each class's docstring) or from the committed result files under ``docs/results/``
(:mod:`results`). Nothing in the blocks is typed by hand.

::

    python docs/scripts/readme_results.py          # rewrite README.md
    python docs/scripts/readme_results.py --check  # exit 1 if README.md differs

``tests/test_readme.py`` runs the check, so a README that drifts from its files fails.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import pkgutil
import re
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
README = ROOT / "README.md"

log = logging.getLogger("readme_results")


def load_sibling(name: str) -> ModuleType:
    """``<name>.py`` beside this script (``docs/scripts`` is not a package)."""
    key = f"vo_gym_docs_{name}"
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    spec.loader.exec_module(module)
    return module


results = load_sibling("results")


def first_sentence(doc: str | None) -> str:
    """The docstring's first paragraph, on one line, without a leading ````id````: part."""
    paragraph = " ".join((doc or "").strip().split("\n\n")[0].split())
    paragraph = re.sub(r"^``[^`]+``:\s*", "", paragraph)
    return paragraph.replace("``", "`")


def ids_block() -> str:
    import vo_gym

    rows = ["| id | scene |", "|---|---|"]
    for env_id, (entry, *_) in vo_gym.ENV_IDS.items():
        module = importlib.import_module(entry.partition(":")[0])
        rows.append(f"| `{env_id}` | {first_sentence(module.__doc__)} |")
    return "\n".join(rows)


def planners_block() -> str:
    import planners

    for info in pkgutil.walk_packages(planners.__path__, "planners."):
        importlib.import_module(info.name)
    classes: dict[str, type] = {}
    todo = [planners.Planner]
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        name = cls.__dict__.get("name")
        if isinstance(name, str):
            classes[name] = cls
    from planners.sarl.policy import SARLPolicy  # a learned policy of its own, not a Planner

    classes[SARLPolicy.name] = SARLPolicy
    rows = ["| name | what it is |", "|---|---|"]
    learned = [n for n in planners.available() if n not in classes]
    for name in planners.available():
        if name in classes:
            rows.append(f"| `{name}` | {first_sentence(classes[name].__doc__).split('. ')[0]} |")
    if learned:
        names = ", ".join(f"`{n}`" for n in learned)
        rows.append(
            f"| {names} | a trained stable-baselines3 model (`-attention`: the set-attention"
            " extractor); `planners.make(name, env)` loads the shipped one for the env |"
        )
    return "\n".join(rows)


def _pct(d: dict) -> str:
    return f"{100 * d['rate']:.1f}%"


def _success(row: Any) -> str:
    """A crowd row's success, ± the spread over its training seeds where it has seeds."""
    if row is None:
        return ""
    spread = "" if row.success_std is None else f" ± {row.success_std:.3f}"
    return f"{row.success:.3f}{spread}"


def results_block() -> str:
    """The headline table: one row per result, VO / VO-MPC / the attention PPO / SARL."""
    rows = [
        "| result | VO | VO-MPC | PPO, attention | SARL | from |",
        "|---|---|---|---|---|---|",
    ]
    seed = results.seed_headline()
    report = results.read_json("seed", "report.json")
    n = report["seeds"][1] - report["seeds"][0] + 1
    rows.append(
        f"| SCurve-v1, {n} seeds: success | {seed['VO']['success']} |"
        f" {seed['VO-MPC']['success']} | | | [seed experiment](docs/results/seed/) |"
    )
    rows.append(
        f"| SCurve-v1, {n} seeds: time to goal [s] | {seed['VO']['time to goal [s]']} |"
        f" {seed['VO-MPC']['time to goal [s]']} | | | [seed experiment](docs/results/seed/) |"
    )
    if (results.RESULTS / "robustness" / "report.json").is_file():
        pool = results.robustness_headline()
        cells = len(results.read_json("robustness", "report.json")["cells"])
        rows.append(
            f"| robustness, {cells} cells, {pool.episodes:,} episodes a planner: collisions |"
            f" {pool.reference_collisions} | {pool.collisions} | | |"
            " [robustness](docs/results/robustness/) |"
        )
        rows.append(
            f"| robustness: mean time on the {pool.pairs:,} common successes [s] |"
            f" {pool.reference_time:.2f} | {pool.time:.2f} | | |"
            " [robustness](docs/results/robustness/) |"
        )
    crowd = results.crowd_headline()
    for scene, by in crowd.items():
        vo, mpc = by.get("vo"), by.get("vo-mpc")
        if vo is None or mpc is None:
            continue
        agent, sarl = _success(by.get("ppo-attention")), _success(by.get("sarl"))
        rows.append(
            f"| CrowdNav {scene.replace('_', ' ')}, {vo.cases} cases: success |"
            f" {vo.success:.3f} | {mpc.success:.3f} | {agent} | {sarl} |"
            " [crowds](docs/results/crowdnav/), [learned](docs/results/crowdnav-learned/) |"
        )
    rl = results.rl_headline().get("crossing")
    if rl is not None:
        agent = rl.get("ppo-attention")
        cell = "" if agent is None else f"{agent['mean']:.3f} ± {agent['std']:.3f}"
        rows.append(
            f"| Crossing-v1, {rl['vo']['n']} held-out seeds: success | {rl['vo']['rate']:.3f} |"
            f" {rl['vo-mpc']['rate']:.3f} | {cell} | | [RL baselines](docs/results/rl-baselines/) |"
        )
    return "\n".join(rows)


BLOCKS: dict[str, Callable[[], str]] = {
    "ids": ids_block,
    "planners": planners_block,
    "results": results_block,
}
"""name -> what fills the README's block of that name."""


def rewrite(text: str) -> str:
    """``text`` (a README) with every block of :data:`BLOCKS` regenerated.

    Raises:
        ValueError: a block's markers are missing or doubled.
    """
    for name, build in BLOCKS.items():
        begin = f"<!-- begin {name}: generated by docs/scripts/readme_results.py -->"
        end = f"<!-- end {name} -->"
        if text.count(begin) != 1 or text.count(end) != 1:
            raise ValueError(f"README.md needs one {begin!r} and one {end!r}")
        head, rest = text.split(begin)
        _, tail = rest.split(end)
        text = f"{head}{begin}\n{build()}\n{end}{tail}"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if README.md would change")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    old = README.read_text(encoding="utf-8")
    new = rewrite(old)
    if args.check:
        if new != old:
            log.error("README.md's generated blocks differ from the files: run %s", __file__)
            return 1
        log.info("README.md's generated blocks match the files")
        return 0
    if new != old:
        README.write_text(new, encoding="utf-8")
        log.info("rewrote README.md's generated blocks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
