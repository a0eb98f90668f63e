"""Pre-registered benchmark suites: a TOML file of cells, planners, seeds and statistics.

A suite file (the shipped ones are ``vo_gym/evaluation/suites/<name>.toml``) reads::

    [suite]
    name = "smoke"
    description = "two cells, two planners, three seeds"
    reference = "vo"                 # the planner every other one is compared with
    alpha = 0.05                     # level of the paired tests (default 0.05)
    statistics = ["success", "time", "paired_time"]   # report columns (default: all)

    [suite.seeds]                    # paired: every planner of a cell runs these seeds
    start = 5000
    count = 200

    [[planners]]
    label = "vo-mpc-hard"            # unique; names the results directory
    planner = "vo-mpc"               # a planners.make name (default: the label)
    options = { soft_constraints = false }

    [[planners]]                     # one training seed of an RL agent
    label = "ppo-s1"
    planner = "ppo"
    options = { path = "shipped:runs/ppo_mlp_SCurve-v1/seed_1/best_model.zip" }
    cells = ["scurve-dense"]         # optional: the cells it runs on (default: all)
    group = "ppo"                    # optional: the report gives a group's mean ± std

    [[cells]]
    name = "scurve-dense"            # unique; names the results directory
    env = "vo_gym/SCurve-v1"
    overrides = { n_obstacles_range = [4, 6] }   # gymnasium.make keywords
    reset_options = {}                            # options of every env.reset
    seeds = { count = 50 }                        # optional, replaces suite.seeds fields
    max_steps = 300                               # optional step limit (timeout)

TOML arrays become tuples (``n_obstacles_range = [4, 6]`` is ``(4, 6)``), tables dicts.
:func:`load_suite` checks the file's structure and names; planner options are checked
when a run starts (:meth:`Suite.check_planners`), by building each planner, so a suite
may name options a planner does not have yet and fails then with the planner's message.
The file's sha256 (:attr:`Suite.sha256`) goes into every result written from it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import os
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vo_gym.evaluation.runner import EnvFactory, PlannerFactory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "STATISTICS",
    "Cell",
    "PlannerEntry",
    "SeedRange",
    "Suite",
    "SuiteError",
    "available_suites",
    "load_suite",
    "suite_path",
]

STATISTICS: tuple[str, ...] = (
    "success",
    "collision",
    "timeout",
    "time",
    "censored_time",
    "paired_time",
    "mcnemar",
    "path_ratio",
    "time_ratio",
    "clearance",
    "jerk",
    "latency",
    "fallbacks",
    "soft_steps",
)
"""Statistic names a suite may list (the report's columns, in this order)."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_SUITE_KEYS = {"name", "description", "reference", "alpha", "statistics", "seeds"}
_PLANNER_KEYS = {"label", "planner", "options", "cells", "group"}
_CELL_KEYS = {"name", "env", "overrides", "reset_options", "seeds", "max_steps"}


class SuiteError(ValueError):
    """A suite file is malformed, or a planner rejects its options (the message says which)."""


def _tuples(value: Any) -> Any:
    """TOML values with arrays as tuples, recursively (tables stay dicts)."""
    if isinstance(value, Mapping):
        return {str(k): _tuples(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    return value


@dataclass(frozen=True)
class SeedRange:
    """Seeds ``start, start + 1, ..., start + count − 1`` (env and policy seeds alike)."""

    start: int
    count: int

    def seeds(self) -> list[int]:
        """The seeds, in order."""
        return list(range(self.start, self.start + self.count))


@dataclass(frozen=True)
class PlannerEntry:
    """A planner of a suite: ``planners.make(planner, env, **options)``, named ``label``.

    Attributes:
        cells: names of the cells it runs on; None: every cell.
        group: the label shared by planners that are one agent trained with different
            seeds (the report gives the group's mean ± std over them); None: no group.
    """

    label: str
    planner: str
    options: dict[str, Any] = field(default_factory=dict)
    cells: tuple[str, ...] | None = None
    group: str | None = None

    def runs_on(self, cell: str) -> bool:
        """Whether it runs on the cell named ``cell``."""
        return self.cells is None or cell in self.cells

    def factory(self) -> PlannerFactory:
        """The picklable recipe that builds it."""
        return PlannerFactory(self.planner, dict(self.options))


@dataclass(frozen=True)
class Cell:
    """A scenario of a suite: env id, ``gymnasium.make`` overrides, reset options, seeds.

    Attributes:
        max_steps: step limit of an episode (a timeout), None: the env's own.
    """

    name: str
    env: str
    overrides: dict[str, Any]
    reset_options: dict[str, Any]
    seeds: SeedRange
    max_steps: int | None = None

    def env_factory(self) -> EnvFactory:
        """The picklable recipe that builds its env."""
        return EnvFactory(self.env, dict(self.overrides))


@dataclass(frozen=True)
class Suite:
    """A loaded suite file.

    Attributes:
        name, description: from ``[suite]``.
        source: the file it was read from (a path, or ``<package>/evaluation/suites/x.toml``).
        sha256: hex sha256 of the file's bytes: what the results were pre-registered as.
        text: the file's text (kept with the results).
        reference: label of the planner every other one is compared with.
        alpha: level of the paired tests.
        statistics: the report's columns, a subset of :data:`STATISTICS`.
        planners, cells: in file order.
    """

    name: str
    description: str
    source: str
    sha256: str
    text: str
    reference: str
    alpha: float
    statistics: tuple[str, ...]
    planners: tuple[PlannerEntry, ...]
    cells: tuple[Cell, ...]

    def planner(self, label: str) -> PlannerEntry:
        """The planner labelled ``label`` (KeyError if none)."""
        for p in self.planners:
            if p.label == label:
                return p
        raise KeyError(label)

    def cell(self, name: str) -> Cell:
        """The cell named ``name`` (KeyError if none)."""
        for c in self.cells:
            if c.name == name:
                return c
        raise KeyError(name)

    def select(
        self,
        cells: Iterable[str] | None = None,
        planners: Iterable[str] | None = None,
        episodes: int | None = None,
    ) -> Suite:
        """A copy with only the named cells and planners, and ``episodes`` seeds per cell.

        The reference planner is always kept (every comparison needs it); a planner left
        without any of the chosen cells to run on is dropped. ``episodes``
        keeps each cell's first seed and replaces its count (for quick runs); the sha256
        stays the file's.

        Raises:
            SuiteError: an unknown cell or planner name, or ``episodes`` < 1.
        """
        chosen_cells = self.cells
        if cells is not None:
            names = list(cells)
            unknown = [n for n in names if n not in {c.name for c in self.cells}]
            if unknown:
                raise SuiteError(
                    f"suite {self.name!r} has no cell(s) {unknown}; its cells: "
                    f"{[c.name for c in self.cells]}"
                )
            chosen_cells = tuple(c for c in self.cells if c.name in names)
        chosen_planners = self.planners
        if planners is not None:
            labels = set(planners)
            unknown = sorted(labels - {p.label for p in self.planners})
            if unknown:
                raise SuiteError(
                    f"suite {self.name!r} has no planner(s) {unknown}; its planners: "
                    f"{[p.label for p in self.planners]}"
                )
            labels.add(self.reference)
            chosen_planners = tuple(p for p in self.planners if p.label in labels)
        chosen_names = {c.name for c in chosen_cells}
        chosen_planners = tuple(
            p
            for p in chosen_planners
            if p.label == self.reference or p.cells is None or chosen_names & set(p.cells)
        )
        if episodes is not None:
            if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
                raise SuiteError(f"episodes must be an integer ≥ 1, got {episodes!r}")
            chosen_cells = tuple(
                dataclasses.replace(c, seeds=SeedRange(c.seeds.start, episodes))
                for c in chosen_cells
            )
        return dataclasses.replace(self, cells=chosen_cells, planners=chosen_planners)

    def check_planners(self) -> None:
        """Build every planner once, on the env of the first cell it runs on, so bad
        options fail now.

        Raises:
            SuiteError: a planner rejects its options (or cannot be built on its cell's
                env, e.g. a trained model for another observation shape, or a model file
                that is missing, like the training seeds in a wheel install); the message
                names the planner, the options, the cell and the planner's own message.
        """
        first: dict[str, list[PlannerEntry]] = {}
        for p in self.planners:
            cell = next((c for c in self.cells if p.runs_on(c.name)), None)
            if cell is not None:
                first.setdefault(cell.name, []).append(p)
        for name, entries in first.items():
            env = self.cell(name).env_factory()()
            try:
                for p in entries:
                    try:
                        p.factory()(env)
                    except (TypeError, ValueError, FileNotFoundError) as exc:
                        raise SuiteError(
                            f"suite {self.name!r}: planner {p.label!r} ({p.planner} with "
                            f"options {p.options}) cannot be built on cell {name!r}: {exc}"
                        ) from None
            finally:
                env.close()

    def manifest(self) -> dict[str, Any]:
        """The suite as plain JSON values (written beside the results as ``suite.json``)."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "sha256": self.sha256,
            "reference": self.reference,
            "alpha": self.alpha,
            "statistics": list(self.statistics),
            "planners": [
                {k: v for k, v in dataclasses.asdict(p).items() if v is not None}
                for p in self.planners
            ],
            "cells": [dataclasses.asdict(c) for c in self.cells],
            "text": self.text,
        }


def _package_dir() -> Any:
    return importlib.resources.files("vo_gym").joinpath("evaluation", "suites")


def available_suites() -> list[str]:
    """Names of the suites shipped in ``vo_gym/evaluation/suites/``."""
    return sorted(
        p.name.removesuffix(".toml") for p in _package_dir().iterdir() if p.name.endswith(".toml")
    )


def suite_path(name_or_path: str | os.PathLike[str]) -> Path:
    """The file of a shipped suite's name, or the given path if it is a file.

    Raises:
        SuiteError: neither a shipped suite nor an existing file.
    """
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.is_file():
        return path
    shipped = _package_dir().joinpath(f"{text}.toml")
    if "/" not in text and shipped.is_file():
        return Path(str(shipped))
    raise SuiteError(
        f"no suite file {text!r}: not a file, and not a shipped suite "
        f"({', '.join(available_suites())})"
    )


def _table(data: Any, where: str, keys: set[str]) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise SuiteError(f"{where} must be a table, got {type(data).__name__}")
    unknown = sorted(set(data) - keys)
    if unknown:
        raise SuiteError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(keys)}")
    return dict(data)


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not _NAME.match(value):
        raise SuiteError(
            f"{where} must be a name of letters, digits, '.', '_' or '-', got {value!r}"
        )
    return value


def _int(value: Any, where: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SuiteError(f"{where} must be an integer ≥ {low}, got {value!r}")
    return value


def _seeds(data: Any, where: str, base: SeedRange | None) -> SeedRange:
    table = _table(data, where, {"start", "count"})
    start = table.get("start", base.start if base else None)
    count = table.get("count", base.count if base else None)
    if start is None or count is None:
        raise SuiteError(f"{where} needs both start and count")
    return SeedRange(_int(start, f"{where}.start", 0), _int(count, f"{where}.count", 1))


def _mapping(data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise SuiteError(f"{where} must be a table, got {type(data).__name__}")
    return _tuples(data)


def parse_suite(text: str, source: str = "<string>") -> Suite:
    """Parse and check a suite's TOML text (see the module docstring for the format).

    Raises:
        SuiteError: malformed TOML or a structural problem (the message names the key).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{source}: not valid TOML: {exc}") from None
    top = _table(data, source, {"suite", "planners", "cells"})
    head = _table(top.get("suite", {}), f"{source} [suite]", _SUITE_KEYS)
    name = _name(head.get("name", Path(source).stem), f"{source} suite.name")
    base = _seeds(head["seeds"], f"{source} suite.seeds", None) if "seeds" in head else None
    alpha = head.get("alpha", 0.05)
    if isinstance(alpha, bool) or not isinstance(alpha, int | float) or not 0.0 < alpha < 1.0:
        raise SuiteError(f"{source} suite.alpha must be a number in (0, 1), got {alpha!r}")
    stats = head.get("statistics", list(STATISTICS))
    if not isinstance(stats, list) or not all(isinstance(s, str) for s in stats):
        raise SuiteError(f"{source} suite.statistics must be a list of names")
    bad = [s for s in stats if s not in STATISTICS]
    if bad:
        raise SuiteError(f"{source} suite.statistics: unknown {bad}; known: {list(STATISTICS)}")

    raw_planners = top.get("planners", [])
    if not isinstance(raw_planners, list) or not raw_planners:
        raise SuiteError(f"{source} needs at least one [[planners]] entry")
    planners: list[PlannerEntry] = []
    for i, entry in enumerate(raw_planners):
        where = f"{source} planners[{i}]"
        table = _table(entry, where, _PLANNER_KEYS)
        label = _name(table.get("label", table.get("planner")), f"{where}.label")
        planner = table.get("planner", label)
        if not isinstance(planner, str) or not planner:
            raise SuiteError(f"{where}.planner must be a planner name, got {planner!r}")
        runs_on = table.get("cells")
        if runs_on is not None and (
            not isinstance(runs_on, list)
            or not runs_on
            or not all(isinstance(c, str) for c in runs_on)
        ):
            raise SuiteError(
                f"{where}.cells must be a non-empty list of cell names, got {runs_on!r}"
            )
        group = table.get("group")
        planners.append(
            PlannerEntry(
                label,
                planner,
                _mapping(table.get("options", {}), where),
                None if runs_on is None else tuple(runs_on),
                None if group is None else _name(group, f"{where}.group"),
            )
        )
    labels = [p.label for p in planners]
    if len(set(labels)) != len(labels):
        raise SuiteError(f"{source}: planner labels must be unique, got {labels}")
    reference = head.get("reference", labels[0])
    if reference not in labels:
        raise SuiteError(f"{source} suite.reference {reference!r} is not a planner label {labels}")

    raw_cells = top.get("cells", [])
    if not isinstance(raw_cells, list) or not raw_cells:
        raise SuiteError(f"{source} needs at least one [[cells]] entry")
    cells: list[Cell] = []
    for i, entry in enumerate(raw_cells):
        where = f"{source} cells[{i}]"
        table = _table(entry, where, _CELL_KEYS)
        if "name" not in table or "env" not in table:
            raise SuiteError(f"{where} needs a name and an env")
        env = table["env"]
        if not isinstance(env, str) or not env:
            raise SuiteError(f"{where}.env must be an env id, got {env!r}")
        if "seeds" not in table and base is None:
            raise SuiteError(f"{where} has no seeds and the suite has no suite.seeds")
        seeds = _seeds(table.get("seeds", {}), f"{where}.seeds", base)
        max_steps = table.get("max_steps")
        cells.append(
            Cell(
                name=_name(table["name"], f"{where}.name"),
                env=env,
                overrides=_mapping(table.get("overrides", {}), f"{where}.overrides"),
                reset_options=_mapping(table.get("reset_options", {}), f"{where}.reset_options"),
                seeds=seeds,
                max_steps=None if max_steps is None else _int(max_steps, f"{where}.max_steps", 1),
            )
        )
    names = [c.name for c in cells]
    if len(set(names)) != len(names):
        raise SuiteError(f"{source}: cell names must be unique, got {names}")
    for i, p in enumerate(planners):
        if unknown := [c for c in p.cells or () if c not in names]:
            raise SuiteError(f"{source} planners[{i}].cells: no cell(s) {unknown}; cells: {names}")
    if next(p for p in planners if p.label == reference).cells is not None:
        raise SuiteError(
            f"{source}: the reference planner {reference!r} must run on every cell (no cells key)"
        )
    description = head.get("description", "")
    return Suite(
        name=name,
        description=str(description),
        source=source,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        text=text,
        reference=reference,
        alpha=float(alpha),
        statistics=tuple(s for s in STATISTICS if s in stats),
        planners=tuple(planners),
        cells=tuple(cells),
    )


def load_suite(name_or_path: str | os.PathLike[str]) -> Suite:
    """Load a shipped suite by name (``"smoke"``) or a suite file by path.

    The sha256 is of the file's bytes.

    Raises:
        SuiteError: no such suite, or the file is malformed.
    """
    path = suite_path(name_or_path)
    raw = path.read_bytes()
    suite = parse_suite(raw.decode("utf-8"), source=str(path))
    return dataclasses.replace(suite, sha256=hashlib.sha256(raw).hexdigest())
