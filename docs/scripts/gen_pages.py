"""mkdocs-gen-files script: the pages that are read from the code at build time.

* ``envs/<Name>.md`` per id of :data:`vo_gym.ENV_IDS`: the class docstring, the config
  table (units from the docstrings, defaults from the dataclass, ranges from the
  validator), the spaces as ``gymnasium.make(id)`` reports them, the id's lines of
  CHANGELOG.md and a GIF of one seeded episode drawn with :mod:`vo_gym.evaluation.viz`;
* ``planners/<name>.md`` per name of :func:`planners.available`: the method (module
  docstring), the class docstring, the options table and the committed latency rows of
  ``docs/results/latency/latency.json`` (written by ``tests/speed/bench_planners.py --out``);
* ``cli.md``: every subcommand's ``--help`` from the argparse parser;
* ``forecast.md``: the forecast-accuracy tables and figure, from the committed result file
  ``docs/forecast.json`` (written by ``vo-gym experiment forecast``);
* ``api/...``: one mkdocstrings page per public module;
* ``notebooks/*.ipynb``: the committed notebooks, executed in quick mode (``VO_GYM_QUICK=1``)
  and rendered by mkdocs-jupyter (``VO_GYM_DOCS_EXECUTE=0``: as committed, unexecuted);
* ``results/*.md``: one page per result family, from ``docs/results/`` (:mod:`results`);
* ``layout.md``: every module with its docstring's first line.

A name without a page (a planner whose class cannot be found) fails the build.
"""

from __future__ import annotations

import csv
import importlib
import importlib.util
import inspect
import io
import json
import logging
import os
import pkgutil
import re
import sys
import tempfile
from contextlib import redirect_stdout
from pathlib import Path
from types import ModuleType
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")

import gymnasium as gym
import mkdocs_gen_files

import planners
import vo_gym

ROOT = Path(__file__).resolve().parents[2]


def _load_script(name: str) -> ModuleType:
    """``<name>.py`` beside this script (``docs/scripts`` is not a package)."""
    spec = importlib.util.spec_from_file_location(
        f"vo_gym_docs_{name}", Path(__file__).with_name(f"{name}.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


docmeta = _load_script("docmeta")
results = _load_script("results")

log = logging.getLogger("mkdocs.plugins.gen_pages")
gym.register_envs(vo_gym)

ANIMATION_SEED = 0
"""Seed of the episode each env page animates."""
ANIMATION_PLANNER = "vo"
"""The planner driving it (the fastest of the model-based ones)."""
ANIMATION_FRAMES = 24
ANIMATION_SECONDS = 4.0
ANIMATION_DPI = 60
API_PACKAGES = ("vo_gym", "envs", "planners")
MODULE_SKIP = re.compile(r"(^|\.)_|\.cli(\.|$)")


def env_name(env_id: str) -> str:
    return env_id.split("/")[-1]


def env_class(env_id: str) -> type:
    module, _, name = vo_gym.ENV_IDS[env_id][0].partition(":")
    return getattr(importlib.import_module(module), name)


def changelog_lines(name: str) -> list[tuple[str, str]]:
    """(release heading, bullet) of every CHANGELOG.md bullet naming the env ``name``."""
    base = name.split("-v")[0]
    release, bullet, out = "", [], []
    pattern = re.compile(rf"\b{re.escape(base)}\b")

    def flush() -> None:
        text = " ".join(bullet)
        if text and pattern.search(text):
            out.append((release, text))

    for line in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            flush()
            release, bullet = line[3:].strip(), []
        elif line.startswith("- ") or line.startswith("#"):
            flush()
            bullet = [line[2:].strip()] if line.startswith("- ") else []
        elif line.startswith("  ") and bullet:
            bullet.append(line.strip())
        else:
            flush()
            bullet = []
    flush()
    return out


def animation(env_id: str) -> tuple[bytes, str]:
    """A GIF of one seeded episode of :data:`ANIMATION_PLANNER` and its one-line result."""
    from vo_gym.evaluation import viz
    from vo_gym.evaluation.rollout import run_episode

    env = gym.make(env_id)
    try:
        policy = planners.make(ANIMATION_PLANNER, env)
        record, trace = run_episode(env, policy, ANIMATION_SEED, None, record=True)
    finally:
        env.close()
    frames = min(ANIMATION_FRAMES, trace.robot_position.shape[0])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "episode.gif"
        viz.animate_episode(
            trace,
            path,
            fps=frames / ANIMATION_SECONDS,
            max_frames=frames,
            dpi=ANIMATION_DPI,
            title=f"{ANIMATION_PLANNER} on {env_name(env_id)}, seed {ANIMATION_SEED}",
        )
        data = path.read_bytes()
    time = f" in {record.time_to_goal:.2f} s" if record.outcome == "success" else ""
    return data, f"{record.outcome}{time} ({record.steps} steps)"


def env_page(env_id: str) -> str:
    name = env_name(env_id)
    cls = env_class(env_id)
    config = cls.config_class
    env = gym.make(env_id)
    spaces = (str(env.observation_space), str(env.action_space), env.spec.max_episode_steps)
    env.close()
    gif, result = animation(env_id)
    with mkdocs_gen_files.open(f"envs/{name}.gif", "wb") as fh:
        fh.write(gif)
    rows = list(docmeta.config_rows(config))
    obs = spaces[0].replace("Dict(", "Dict(\n    ").replace("), '", "),\n    '")
    parts = [
        f"# `{env_id}`",
        "",
        f"![{ANIMATION_PLANNER} on {name}, seed {ANIMATION_SEED}]({name}.gif)",
        "",
        f'*`planners.make("{ANIMATION_PLANNER}", env)` on `env.reset(seed={ANIMATION_SEED})`:'
        f" {result}. Drawn at build time by `vo_gym.evaluation.viz.animate_episode`.*",
        "",
        f"Entry point `{vo_gym.ENV_IDS[env_id][0]}`, config"
        f" `{config.__module__}.{config.__name__}`, `max_episode_steps={spaces[2]}`.",
        "",
        docmeta.markdown_docstring(cls.__doc__, heading_level=2, owner=cls),
        "",
        "## Spaces, as `gymnasium.make` reports them",
        "",
        "```text",
        f"observation_space = {obs}",
        f"action_space = {spaces[1]}",
        "```",
        "",
        "## Configuration",
        "",
        f'Every field of `{config.__name__}`: pass it to `gymnasium.make("{env_id}", ...)`'
        ' (nested fields as a dict, e.g. `robot={"radius": 0.3}`, or by their flat aliases'
        f" {', '.join(f'`{a}`' for a in _aliases())}). *Allowed* is what the validator answers"
        " to a value outside every range.",
        "",
        docmeta.markdown_table(rows),
        "",
        "## Changes in CHANGELOG.md",
        "",
    ]
    changes = changelog_lines(name)
    if changes:
        parts += [f"- **{release}**: {docmeta.markdown_inline(text)}" for release, text in changes]
    else:
        parts.append("No entry names this scenario.")
    return "\n".join(parts) + "\n"


def _aliases() -> list[str]:
    from envs.config import ROBOT_ALIASES

    return list(ROBOT_ALIASES)


# ---------------------------------------------------------------- planners


def planner_classes() -> dict[str, type]:
    """``name -> class`` of every model-based planner (subclasses of ``planners.Planner``)."""
    for info in pkgutil.walk_packages(planners.__path__, "planners."):
        importlib.import_module(info.name)  # every planner class, including new ones
    found: dict[str, type] = {}
    todo = [planners.Planner]
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        name = cls.__dict__.get("name")
        if isinstance(name, str) and cls.__module__.startswith("planners."):
            found[name] = cls
    return found


def planner_rows(cls: type, spec: Any) -> list[docmeta.FieldRow]:
    params = inspect.signature(cls.__init__).parameters
    config = params.get("config")
    if config is not None:
        hints = inspect.get_annotations(cls.__init__, eval_str=True)
        config_cls = next(
            t
            for t in getattr(hints["config"], "__args__", (hints["config"],))
            if t is not type(None)
        )
        return list(docmeta.config_rows(config_cls))
    return list(
        docmeta.parameter_rows(
            cls.__init__, cls.__doc__, ("self", "spec"), lambda **kw: cls(spec, **kw)
        )
    )


def latency_section(name: str, bench: dict[str, Any]) -> list[str]:
    rows = [r for r in bench["rows"] if r["planner"] == name]
    head = [
        "## Latency",
        "",
    ]
    if not rows:
        return [
            *head,
            f"The committed benchmark (`docs/results/latency/latency.json`, {bench['date']}) has"
            f" no row for `{name}`.",
            "",
        ]
    lines = [
        *head,
        "act() latency from the committed benchmark file `docs/results/latency/latency.json`,"
        f" measured on {bench['date']} with `{bench['command']}` ({bench['calls']} calls a row,"
        f" load average {bench['load_average']:.1f} at the start; {bench['machine']}).",
        "Not re-measured at build time.",
        "",
        "| row | scene | obstacles | median [ms] | p95 [ms] | CPU median [ms] | fallbacks [%] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['table']} | {r['obstacles']} | {r['median_ms']:.2f} |"
            f" {r['p95_ms']:.2f} | {r['cpu_median_ms']:.2f} | {r['fallback_pct']:.1f} |"
        )
    return [*lines, ""]


def planner_page(name: str, cls: type | None, spec: Any, bench: dict[str, Any]) -> str:
    parts = [f"# `{name}`", ""]
    if cls is None and name == "sarl":  # a trained value network: SARLPolicy.load
        from planners.sarl.policy import SARLPolicy

        module = importlib.import_module(SARLPolicy.__module__)
        parts += [
            '`planners.make("sarl", env, **options)` loads a SARL value network through'
            f" `{SARLPolicy.__module__}.SARLPolicy.load`: without `path`, the shipped model"
            " for the env's robot model, `planners/models/sarl_Crowd-v1.pt` (holonomic) or"
            " `sarl_Crowd-v1-gbm.pt` (GBM). Training and scores: the guide's SARL page.",
            "",
            "## Method",
            "",
            docmeta.markdown_docstring(module.__doc__, 3),
            "",
            "## Options",
            "",
            docmeta.markdown_table(
                [
                    *docmeta.parameter_rows(
                        SARLPolicy.load, SARLPolicy.load.__doc__, ("cls", "env"), None
                    ),
                    *docmeta.parameter_rows(
                        SARLPolicy.__init__,
                        SARLPolicy.__doc__,
                        ("self", "spec", "model", "reward"),
                        None,
                    ),
                ]
            ),
            "",
        ]
        return "\n".join(parts + latency_section(name, bench))
    if cls is None:  # an RL algorithm: RLPolicy.load
        from planners.rl import RLPolicy
        from vo_gym.artifacts import ALGOS

        algo, _, network = name.partition("-")
        if algo not in ALGOS or network not in ("", "attention"):
            raise RuntimeError(f"planner {name!r} has no class to document; add it to gen_pages")
        module = importlib.import_module(RLPolicy.__module__)
        shipped = (
            "the shipped model with the set-attention features extractor"
            " (`vo_gym.rl.attention.CrowdAttention`), `planners/models/"
            f"{name}_<EnvName>.zip`"
            if network
            else f"the shipped model `planners/models/{algo}_<EnvName>.zip` (flat MLP)"
        )
        parts += [
            f'`planners.make("{name}", env, **options)` loads a stable-baselines3'
            f" {algo.upper()} model through `{RLPolicy.__module__}.RLPolicy.load`: without"
            f" `path`, {shipped}.",
            "",
            "## Method",
            "",
            docmeta.markdown_docstring(module.__doc__, 3),
            "",
            "## The policy",
            "",
            docmeta.markdown_docstring(RLPolicy.__doc__, 3),
            "",
            "## Options",
            "",
            docmeta.markdown_table(
                list(
                    docmeta.parameter_rows(
                        RLPolicy.load,
                        RLPolicy.load.__doc__,
                        ("cls", "algo", "env_or_spec_or_env_id"),
                        None,
                    )
                )
            ),
            "",
        ]
    else:
        module = importlib.import_module(
            cls.__module__.rsplit(".", 1)[0]
            if cls.__module__.endswith(".planner")
            else cls.__module__
        )
        parts += [
            f'`planners.make("{name}", env, **options)` builds `{cls.__module__}.{cls.__name__}`'
            " from the env's `ControlSpec`; the options are the keywords below.",
            "",
            "## Method",
            "",
            docmeta.markdown_docstring(module.__doc__, 3),
            "",
            f"## `{cls.__name__}`",
            "",
            docmeta.markdown_docstring(cls.__doc__, 3),
            "",
            "## Options",
            "",
            "*Allowed* is what the planner's validator answers to a value outside every range.",
            "",
            docmeta.markdown_table(planner_rows(cls, spec)),
            "",
        ]
    return "\n".join(parts + latency_section(name, bench))


# ---------------------------------------------------------------- CLI


def cli_page() -> str:
    from vo_gym.cli import build_parser

    parser = build_parser()
    parts = [
        "# Command line",
        "",
        "Generated from `vo_gym.cli.build_parser()`: each command's `--help`.",
        "",
        "```text",
        parser.format_help().rstrip(),
        "```",
        "",
    ]

    def walk(p: Any, words: list[str]) -> None:
        for action in p._actions:
            if action.__class__.__name__ == "_SubParsersAction":
                for name, sub in action.choices.items():
                    parts.extend([f"## `{' '.join([*words, name])}`", "", "```text"])
                    parts.append(sub.format_help().rstrip())
                    parts.extend(["```", ""])
                    walk(sub, [*words, name])

    walk(parser, ["vo-gym"])
    return "\n".join(parts)


# ---------------------------------------------------------------- API


def public_modules() -> list[str]:
    names = []
    for package in API_PACKAGES:
        pkg = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
            if not MODULE_SKIP.search(info.name):
                names.append(info.name)
    return sorted(names)


def summary(text: str | None) -> str:
    """The first line of a docstring, as Markdown."""
    return docmeta.markdown_inline((text or "").strip().splitlines()[0] if text else "")


def results_pages() -> None:
    """The results section: one page per family of :data:`results.PAGES`, each read from
    its committed folder under ``docs/results/`` (a missing folder gives a page that says
    which command fills it)."""
    nav = mkdocs_gen_files.Nav()
    nav["Overview"] = "index.md"
    index = [
        "# Results",
        "",
        "Every number on these pages is read, when the site is built, from the result files"
        " committed under `docs/results/`: the files the experiments and suites write, each"
        " folder with the `provenance.json` (command, UTC date, commit) of the run that made it."
        " Re-run a command and commit its output there, and the page follows.",
        "",
        "| page | from |",
        "|---|---|",
    ]
    for stem, entry in results.PAGES.items():
        text, found = results.page(stem)
        if not found:
            log.info("results page %s: no folder docs/results/%s", stem, entry.folder)
        write(f"results/{stem}.md", text)
        nav[entry.title] = f"{stem}.md"
        index.append(f"| [{entry.title}]({stem}.md) | `docs/results/{entry.folder}/` |")
    write("results/index.md", "\n".join(index) + "\n")
    with mkdocs_gen_files.open("results/crowds.png", "wb") as fh:
        fh.write(results.crowd_figure(results.crowd_rows()))
    with mkdocs_gen_files.open("results/SUMMARY.md", "w") as fh:
        fh.writelines(nav.build_literate_nav())


LAYOUT_ROOTS = ("vo_gym", "envs", "planners", "tests/speed", "tests/studies")
"""The folders the layout page walks (every ``.py`` file below them)."""


def first_line(path: Path) -> str:
    """The first line of a Python file's module docstring, read without importing it."""
    import ast

    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    return doc.strip().splitlines()[0] if doc else ""


def layout_page() -> str:
    """The repository's layout: every package and module under :data:`LAYOUT_ROOTS` with the
    first line of its docstring (so a new module appears, and a missing docstring shows)."""
    parts = [
        "# Layout",
        "",
        "Every package and module of the repository, with the first line of its docstring,"
        " read from the files when the site is built. The import direction between them is"
        " in [Development](development.md#import-direction).",
        "",
    ]
    for root in LAYOUT_ROOTS:
        base = ROOT / root
        parts += [f"## `{root}/`", "", "| file | what it is |", "|---|---|"]
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(ROOT)
            if "__pycache__" in rel.parts or path.name == "__main__.py":
                continue
            name = rel.parent.as_posix() + "/" if path.name == "__init__.py" else rel.as_posix()
            line = docmeta.markdown_inline(first_line(path) or "*(no docstring)*")
            cell = line.replace("|", "\\|")
            parts.append(f"| `{name}` | {cell} |")
        parts.append("")
    return "\n".join(parts)


def forecast_page(doc: dict[str, Any]) -> tuple[str, bytes]:
    """The forecast-accuracy page and its figure (PNG) from ``docs/forecast.json``: one
    table per crowd, the best forecaster of each column (the references that know the
    true goals aside) in bold."""
    from vo_gym.experiments import forecast

    fig = forecast.forecast_figure(doc["rows"])
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    columns = [(f"{m}_{int(t)}", f"{m.upper()} {t:g} s") for t in doc["horizons_s"]
               for m in ("ade", "fde")]  # fmt: skip
    rows = doc["rows"]
    lines = [
        "# Forecast accuracy",
        "",
        summary(forecast.__doc__) + ". " + "How far off, in metres, each forecaster of the "
        "obstacle tracker (`TrackerConfig(forecast=..., preference=...)`, "
        "[`vo_gym.forecasters`](api/vo_gym/forecasters.md)) is from where CrowdNav's people "
        "really are 1, 2 and 3 s later: ADE averages the displacement error over the "
        "forecast's instants up to that time, FDE is the error at it. The method is "
        "[`vo_gym.experiments.forecast`](api/vo_gym/experiments/forecast.md)'s.",
        "",
        f"Measured by `{doc['command']}` on {doc['date']} (commit `{doc['git_commit']}`), "
        f"{rows[0]['cases']} test cases per scene, a forecast every "
        f"{doc['issue_every_steps']} steps; the robot is driven by `{doc['driver']}`. "
        "The rows `orca/true-goals` and `social-force/true-goals` know each person's true "
        "goal: references for analysis only, never a planner's input.",
        "",
        "![FDE at 3 s of every forecaster](forecast.png)",
        "",
    ]
    keys = list(dict.fromkeys((r["scene"], r["people"], r["visible"], r["n_people"]) for r in rows))
    for key in keys:
        block = [r for r in rows if (r["scene"], r["people"], r["visible"], r["n_people"]) == key]
        label = forecast.Variant(*key).label
        lines += [
            f"## {label}",
            "",
            f"{block[0]['samples']} forecasts (issue step, person) over {block[0]['cases']} cases.",
            "",
            "| forecaster | " + " | ".join(title for _, title in columns) + " |",
            "|---|" + "---:|" * len(columns),
        ]
        fair = [r for r in block if r["forecaster"] not in forecast.ORACLES]
        best = {c: min(r[c] for r in fair) for c, _ in columns}
        for r in block:
            cells = [
                f"**{r[c]:.3f}**" if r in fair and r[c] == best[c] else f"{r[c]:.3f}"
                for c, _ in columns
            ]
            lines.append(f"| `{r['forecaster']}` | " + " | ".join(cells) + " |")
        lines.append("")
    lines += planner_forecast_section(ROOT / "docs" / "results")
    lines += headroom_section(ROOT / "docs" / "results" / "forecast-headroom" / "headroom.json")
    return "\n".join(lines), buffer.getvalue()


FORECAST_ROUNDS = (6, 7, 8, 9)
"""Issue 26's pre-registered forecaster rounds (round 9: the GBM's forecast margin),
``docs/preregistered/issue26-round<k>.toml``, run into
``docs/results/crowdnav-round<k>/<crowd>/`` (holonomic robot; the crowds of
:data:`ROUND_CROWDS`) and ``docs/results/vo-mpc-r<k>/`` (GBM robot)."""

ROUND_CROWDS = ("orca", "social-force", "visible", "people10")
"""The crowds of a round's CrowdNav runs, as its result folders name them: ORCA people
(CrowdNav's setting), social-force people, people who see the robot, 10 people."""


def planner_forecast_section(results: Path) -> list[str]:
    """Does a better forecast help VO-MPC? Each forecaster round's success per run (a
    CrowdNav scene with ORCA or social-force people, a GBM suite cell), from its files."""
    lines: list[str] = []
    for k in FORECAST_ROUNDS:
        columns: dict[str, dict[str, str]] = {}  # run -> label -> success
        for people in ROUND_CROWDS:
            path = results / f"crowdnav-round{k}" / people / "crowdnav.csv"
            if path.is_file():
                with path.open(encoding="utf-8") as fh:
                    for r in csv.DictReader(fh):
                        run = f"holonomic, {r['scene'].removesuffix('_crossing')}, {people}"
                        columns.setdefault(run, {})[r["planner"]] = f"{float(r['success']):.3f}"
        report = results / f"vo-mpc-r{k}" / "report.json"
        if report.is_file():
            doc = json.loads(report.read_text(encoding="utf-8"))
            for cell, stats in doc["cells"].items():
                for label, s in stats["planners"].items():
                    columns.setdefault(f"GBM, {cell}", {})[label] = f"{s['success']['rate']:.3f}"
        if not columns:
            continue
        labels = list(dict.fromkeys(x for by in columns.values() for x in by))
        if not lines:
            lines += [
                "## Does a better forecast help the planner?",
                "",
                "Accuracy is not the planner's success. Each round below was pre-registered"
                " (its file under `docs/preregistered/`, committed before its runs, with the"
                " decision rule) and run on fresh cases: VO-MPC's success with each"
                " forecaster, holonomic robot in CrowdNav's setting (`vo-gym experiment"
                " crowdnav --variants ...`, 200 cases a scene) and GBM robot in the suite's"
                " crowd cells (`vo-gym benchmark run vo-mpc-r<k>`, 200 seeds a cell).",
                "",
            ]
        lines += [
            f"### Round {k} (`docs/preregistered/issue26-round{k}.toml`)",
            "",
            "| run | " + " | ".join(f"`{x}`" for x in labels) + " |",
            "|---|" + "---:|" * len(labels),
        ]
        for run, by in columns.items():
            lines.append(f"| {run} | " + " | ".join(by.get(x, "–") for x in labels) + " |")
        lines.append("")
    return lines


def headroom_section(path: Path) -> list[str]:
    """What a perfect forecast would give VO-MPC (``docs/diagnostics/forecast_headroom.py``'s
    ``headroom.json``), or nothing where the file is absent."""
    if not path.is_file():
        return []
    doc = json.loads(path.read_text(encoding="utf-8"))
    run = json.loads((path.parent / "provenance.json").read_text(encoding="utf-8"))["steps"][-1]
    names = {
        "own": "its own forecast (as shipped)",
        "true-means": "the true future means, its own uncertainty",
        "true": "the true future means, no uncertainty",
    }
    first, last = doc["seeds"]
    kwargs = ", ".join(f"{k}={v!r}" for k, v in doc["env_kwargs"].items())
    lines = [
        "## What a perfect forecast would give the planner",
        "",
        "People who do not see the robot move the same whatever it does, so their whole"
        " futures can be recorded at reset. VO-MPC (its defaults) then plans on them in"
        " place of its forecast's means: an upper bound on what any forecaster could give"
        " it, for analysis only (the true futures are the people's intentions, which no"
        f" planner may know). `{doc['env_id']}` with `{kwargs}`, seeds"
        f" {first}–{last}, measured by `{run['command']}` on {run['date'][:10]} (commit"
        f" `{run['commit']}`).",
        "",
        "| VO-MPC's forecast | success | against its own: wins / losses, McNemar p |"
        " time on common successes [s] |",
        "|---|---:|---|---|",
    ]
    for mode, s in doc["summary"].items():
        if mode == "own":
            lines.append(f"| {names[mode]} | {s['success']:.3f} | reference | reference |")
        else:
            lines.append(
                f"| {names[mode]} | {s['success']:.3f} | {s['wins']} / {s['losses']},"
                f" {s['mcnemar_p']:.2g} | {s['time_diff']:+.2f} ± {s['time_diff_half']:.2f}"
                f" ({s['pairs']} pairs) |"
            )
    lines.append("")
    return lines


def write(path: str, text: str) -> None:
    with mkdocs_gen_files.open(path, "w") as fh:
        fh.write(text)


_NOTEBOOK_NOTE = """
The notebooks are committed without outputs; the pages of this section show each one
**executed when the site was built, in quick mode** (`VO_GYM_QUICK=1`: a few seeds and
episodes per run, as the test suite runs them), so the figures and tables are there but
their numbers come from small samples. Run a notebook with Jupyter (without
`VO_GYM_QUICK`) for the full figures; the measured results are on the
[Results](../results/index.md) pages.
"""

_NOTEBOOK_NOTE_CLEARED = """
This build shows each notebook as committed (cleared), without executing it
(`VO_GYM_DOCS_EXECUTE=0`); run them with Jupyter to see the figures.
"""

NOTEBOOK_CELL_TIMEOUT = 600  # [s] per cell, far above what a quick-mode cell takes
_EXECUTE = os.environ.get("VO_GYM_DOCS_EXECUTE", "all").strip()


def execute_notebook(stem: str) -> bool:
    """Whether the build executes notebook ``stem``: ``VO_GYM_DOCS_EXECUTE`` is ``all``
    (the default), ``0`` / ``none`` (show them cleared), or a comma-separated list of stems
    (the test suite's build executes one, so as not to run them all twice)."""
    if _EXECUTE.lower() in ("all", "1", ""):
        return True
    if _EXECUTE.lower() in ("0", "none"):
        return False
    return stem in {s.strip() for s in _EXECUTE.split(",")}


EXECUTE_NOTEBOOKS = _EXECUTE.lower() not in ("0", "none")


def executed_notebook(path: Path) -> bytes:
    """The notebook at ``path`` executed top to bottom in quick mode, from the notebooks
    folder, in a kernel running this interpreter; a cell that raises fails the build."""
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    saved = {k: os.environ.get(k) for k in ("VO_GYM_QUICK", "JUPYTER_PATH", "MPLBACKEND")}
    with tempfile.TemporaryDirectory() as tmp:
        spec_dir = Path(tmp) / "kernels" / "vo-gym-docs"
        spec_dir.mkdir(parents=True)
        spec = {
            "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            "display_name": "vo-gym docs",
            "language": "python",
        }
        (spec_dir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
        os.environ.update(VO_GYM_QUICK="1", JUPYTER_PATH=tmp)
        os.environ.pop("MPLBACKEND", None)  # the notebooks choose %matplotlib inline
        try:
            nbclient.NotebookClient(
                nb,
                timeout=NOTEBOOK_CELL_TIMEOUT,
                kernel_name="vo-gym-docs",
                resources={"metadata": {"path": str(path.parent)}},
            ).execute()
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
    return nbformat.writes(nb).encode("utf-8")


def main() -> None:
    nav = mkdocs_gen_files.Nav()
    index = [
        "# Environments",
        "",
        "One page per id of `vo_gym.ENV_IDS`, generated from the code when the site is built.",
        "",
        "| id | scene |",
        "|---|---|",
    ]
    nav["Overview"] = "index.md"
    for env_id in vo_gym.ENV_IDS:
        name = env_name(env_id)
        write(f"envs/{name}.md", env_page(env_id))
        nav[name] = f"{name}.md"
        module = importlib.import_module(env_class(env_id).__module__)
        scene = summary(module.__doc__).split(": ", 1)[-1]
        index.append(f"| [`{env_id}`]({name}.md) | {scene} |")
    write("envs/index.md", "\n".join(index) + "\n")
    results_pages()
    write("layout.md", layout_page())
    with mkdocs_gen_files.open("envs/SUMMARY.md", "w") as fh:
        fh.writelines(nav.build_literate_nav())

    bench = results.latency()
    classes = planner_classes()
    env = gym.make("vo_gym/Crossing-v1")
    spec = planners.control_spec_of(env)
    env.close()
    nav = mkdocs_gen_files.Nav()
    nav["Overview"] = "index.md"
    index = [
        "# Planners",
        "",
        "One page per name of `planners.available()`, generated from the code when the site is"
        " built. Every one is built by `planners.make(name, env, **options)`.",
        "",
        "| name | what it is |",
        "|---|---|",
    ]
    for name in planners.available():
        cls = classes.get(name)
        write(f"planners/{name}.md", planner_page(name, cls, spec, bench))
        nav[name] = f"{name}.md"
        algo, _, network = name.partition("-")
        what = (
            summary(cls.__doc__)
            if cls
            else f"a trained stable-baselines3 {algo.upper()} model"
            + (" with the set-attention extractor" if network else "")
        )
        index.append(f"| [`{name}`]({name}.md) | {what} |")
    write("planners/index.md", "\n".join(index) + "\n")
    with mkdocs_gen_files.open("planners/SUMMARY.md", "w") as fh:
        fh.writelines(nav.build_literate_nav())

    with mkdocs_gen_files.open("cli.md", "w") as fh:
        fh.write(cli_page())

    page, figure = forecast_page(
        json.loads((ROOT / "docs" / "forecast.json").read_text(encoding="utf-8"))
    )
    write("forecast.md", page)
    with mkdocs_gen_files.open("forecast.png", "wb") as fh:
        fh.write(figure)

    nav = mkdocs_gen_files.Nav()
    nav["Overview"] = "index.md"
    index = ["# API reference", "", "Every public module, documented from its docstrings.", ""]
    for module in public_modules():
        link = Path(*module.split(".")).with_suffix(".md").as_posix()
        index.append(f"- [`{module}`]({link}): {summary(importlib.import_module(module).__doc__)}")
    write("api/index.md", "\n".join(index) + "\n")
    for module in public_modules():
        path = Path("api", *module.split(".")).with_suffix(".md")
        with mkdocs_gen_files.open(path.as_posix(), "w") as fh:
            fh.write(f"# `{module}`\n\n::: {module}\n")
        nav[module.split(".")] = Path(*module.split(".")).with_suffix(".md").as_posix()
    with mkdocs_gen_files.open("api/SUMMARY.md", "w") as fh:
        fh.writelines(nav.build_literate_nav())

    nav = mkdocs_gen_files.Nav()
    nav["Overview"] = "index.md"
    readme = (ROOT / "notebooks" / "README.md").read_text(encoding="utf-8")
    note = _NOTEBOOK_NOTE if EXECUTE_NOTEBOOKS else _NOTEBOOK_NOTE_CLEARED
    write("notebooks/index.md", readme + note)
    for notebook in sorted((ROOT / "notebooks").glob("*.ipynb")):
        run = execute_notebook(notebook.stem)
        data = executed_notebook(notebook) if run else notebook.read_bytes()
        with mkdocs_gen_files.open(f"notebooks/{notebook.name}", "wb") as fh:
            fh.write(data)
        nav[notebook.stem] = notebook.name
    with mkdocs_gen_files.open("notebooks/SUMMARY.md", "w") as fh:
        fh.writelines(nav.build_literate_nav())


with redirect_stdout(io.StringIO()):  # a library that prints must not write into the build log
    main()
