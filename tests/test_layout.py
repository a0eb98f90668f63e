"""The architecture's import rules, read from the source (every import, lazy ones too).

- ``planners`` never imports ``envs``: a planner sees observations, never the simulator.
- ``vo_gym``'s core (its modules outside the wings) imports neither ``envs`` nor
  ``planners`` nor the wings (``vo_gym.evaluation``, ``vo_gym.experiments``,
  ``vo_gym.rl``) nor the command line (``vo_gym.cli``).
- ``envs`` imports neither ``planners`` nor the wings nor the command line.
- The evaluation wing (suites, runners, records) never imports the experiments wing
  (the paper reproductions built on it).
- No import cycles between modules.

Modules are split by meaning, not by a line count: a module over
:data:`REVIEW_LINES` draws a warning for a reviewer to look at, never a failure.
"""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vo_gym", "envs", "planners")
WINGS = ("vo_gym.evaluation", "vo_gym.experiments", "vo_gym.rl", "vo_gym.cli")
REVIEW_LINES = 800
"""A module longer than this is worth a reviewer's look (a warning, not a failure)."""
FACADE_EXPORTS: dict[str, set[str]] = {"vo_gym": {"vo_gym.evaluation", "vo_gym.evaluation.runner"}}
"""The package's front door may re-export from a wing, lazily (``vo_gym.evaluate``
loads ``vo_gym.evaluation`` on first use); nothing else in the core may."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Project modules that ``name`` imports anywhere in its source."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    type_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING")
        for stmt in node.body
        for inner in ast.walk(stmt)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in type_only:  # annotations only, never imported at run time
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            if target in MODULES:
                found.add(target)
    found.discard(name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def _is_core(module: str) -> bool:
    return _within(module, "vo_gym") and not any(_within(module, w) for w in WINGS)


def test_the_scan_sees_the_packages():
    assert "vo_gym.interface" in GRAPH and "planners.vo.planner" in GRAPH and "envs.base" in GRAPH
    assert "vo_gym.interface" in GRAPH["planners.base"]


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _within(m, "planners")))
def test_planners_never_import_envs(module):
    bad = sorted(t for t in GRAPH[module] if _within(t, "envs"))
    assert not bad, f"{module} imports {bad}"


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _is_core(m)))
def test_core_imports_only_core(module):
    allowed = FACADE_EXPORTS.get(module, set())
    bad = sorted(t for t in GRAPH[module] if not _is_core(t) and t not in allowed)
    assert not bad, f"{module} (vo_gym's core) imports {bad}"


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _within(m, "envs")))
def test_envs_never_import_planners_or_the_wings(module):
    bad = sorted(
        t for t in GRAPH[module] if _within(t, "planners") or any(_within(t, w) for w in WINGS)
    )
    assert not bad, f"{module} imports {bad}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            # Importing an ancestor package adds nothing: Python initialises a module's
            # packages before the module itself, whatever the module imports.
            if v.startswith(w + "."):
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    assert _cycles(GRAPH) == []


def test_cycle_finder_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"p": {"p.x"}, "p.x": {"p"}}) == []  # p.x imports its own package
    assert _cycles({"p": {"p.x"}, "p.x": {"q"}, "q": {"p"}}) == [["p", "p.x", "q"]]


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _within(m, "vo_gym.evaluation")))
def test_evaluation_never_imports_the_experiments(module):
    bad = sorted(t for t in GRAPH[module] if _within(t, "vo_gym.experiments"))
    assert not bad, f"{module} imports {bad}"


def test_long_modules_are_flagged_for_review():
    long = {
        name: lines
        for name, path in MODULES.items()
        if (lines := path.read_text(encoding="utf-8").count("\n")) > REVIEW_LINES
    }
    if long:
        warnings.warn(f"modules over {REVIEW_LINES} lines, worth a look: {long}", stacklevel=1)
