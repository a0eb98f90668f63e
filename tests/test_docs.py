"""The documentation site: its tutorials run, it builds in strict mode, a browser renders it.

The build runs once per session (``site`` fixture) into a temporary directory, with
``mkdocs build --strict``: any warning (a broken link or cross-reference, a docstring the
API reference cannot parse, a page missing from the nav) fails it. The generated pages
are checked against the code they come from: one page per ``vo_gym.ENV_IDS`` id with its
GIF and every config field, one per ``planners.available()`` name, the CLI reference with
every subcommand. The front page is then opened in headless Chromium (Debian's package,
``make browser`` installs it) over HTTP: the screenshot must not be blank, the DOM must
hold the title and the quick start, no error box, and the browser must have fetched the
front page's animation.
"""

from __future__ import annotations

import dataclasses
import functools
import http.server
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = ("tutorials/add-scenario.md", "tutorials/add-planner.md")
EXECUTED_NOTEBOOK = "02_seed_experiment"
"""The notebook the tests' build executes (quick mode)."""
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)

QUIET_BANNERS = {"DISABLE_MKDOCS_2_WARNING": "true", "NO_MKDOCS_2_WARNING": "1"}
"""Turn off the notices Material and ProperDocs print about MkDocs' future (not about the
site; the Makefile's ``docs`` target sets them too)."""

pytestmark = pytest.mark.xdist_group("docs")


def in_ci() -> bool:
    """As ``tests/conftest.py`` reads it: ``CI`` set, and not to ``0``/``false``/``no``."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def python_blocks(page: str) -> list[str]:
    """The ```python blocks of a docs page, in order."""
    return re.findall(
        r"^```python\n(.*?)^```", (DOCS / page).read_text(encoding="utf-8"), re.M | re.S
    )


def run_python(code: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    env["MPLBACKEND"] = "Agg"
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


# ---------------------------------------------------------------- tutorials


@pytest.mark.parametrize("page", TUTORIALS)
def test_tutorial_code_blocks_run_as_one_script(page: str, tmp_path: Path) -> None:
    blocks = python_blocks(page)
    assert len(blocks) >= 4, f"{page} lost its code blocks"
    result = run_python("\n".join(blocks), tmp_path)
    assert result.returncode == 0, f"{page}'s code failed:\n{result.stderr[-3000:]}"


def test_a_failing_tutorial_block_fails(tmp_path: Path) -> None:
    """The runner above reports a broken block (so the tutorial tests can fail)."""
    result = run_python(python_blocks(TUTORIALS[0])[0] + "\nassert False, 'broken'\n", tmp_path)
    assert result.returncode != 0 and "broken" in result.stderr


# ---------------------------------------------------------------- page metadata


def _script(name: str) -> ModuleType:
    """``docs/scripts/<name>.py``, loaded from its file (the folder is not a package)."""
    key = f"vo_gym_docs_{name}"
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, DOCS / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _docmeta() -> ModuleType:
    return _script("docmeta")


def test_units_and_sections_are_read_from_docstrings() -> None:
    meta = _docmeta()
    doc = """Something.

    Args:
        spec: the env's control spec.
        rings, spokes: polar samples.
        neighbor_dist: [m]. max_neighbors: count. horizon: look-ahead
            over [s], in [0, 5].
    """
    entries = meta.section_entries(doc, "Args")
    assert entries["rings"] == entries["spokes"] == "polar samples."
    assert entries["neighbor_dist"] == "[m]."
    assert entries["max_neighbors"] == "count."
    assert entries["horizon"] == "look-ahead over [s], in [0, 5]."
    assert meta.unit_of("over [0, 5] and [m/s^2]") == "m/s^2"
    assert meta.unit_of("cost per metre [1/m, the cost's units per m]") == "1/m"
    assert meta.unit_of("no unit, in [1, inf)") == "—"


def test_ranges_are_what_the_validators_answer() -> None:
    from envs.scenarios.crowd import CrowdConfig
    from envs.scenarios.scurve import SCurveConfig

    meta = _docmeta()
    rows = {r.name: r for r in meta.config_rows(SCurveConfig)}
    assert {f.name for f in dataclasses.fields(SCurveConfig)} - {"robot", "reward_weights"} <= set(
        rows
    )
    assert (rows["dt"].unit, rows["dt"].default, rows["dt"].allowed) == ("s", "0.1", "(0, 10]")
    assert rows["robot.radius"].unit == "m"
    assert rows["max_obstacles"].allowed == "[1, 1000]"
    assert rows["radius_range"].allowed == "each in [0.01, 100], min ≤ max"
    assert rows["action_mode"].allowed == "one of `twist`, `velocity`, `wheels`"
    for row in rows.values():  # each stated range is enforced: its lower end - 1 is refused
        match = re.fullmatch(r"[\[(](-?[\d.]+), .*", row.allowed)
        if match and "." not in row.name and "range" not in row.name:
            low = float(match[1]) - 1.0
            with pytest.raises(ValueError, match=row.name):
                SCurveConfig(**{row.name: low})
    crowd = {r.name: r for r in meta.config_rows(CrowdConfig)}
    assert crowd["robot_visible"].allowed == "bool"
    assert crowd["dt"].default == "0.25"


# ---------------------------------------------------------------- the build


@pytest.fixture(scope="session")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site built by ``mkdocs build --strict`` into a temporary directory."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    out = tmp_path_factory.mktemp("site")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        # one notebook executed at build time (make docs runs all five; test_notebooks
        # runs every one anyway), so the build's execution path is tested cheaply
        "VO_GYM_DOCS_EXECUTE": EXECUTED_NOTEBOOK,
    }
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stderr[-5000:]}"
    warnings = [line for line in result.stderr.splitlines() if re.match(r"WARNING\s+-", line)]
    assert not warnings, "\n".join(warnings)
    return out


@pytest.mark.parametrize(
    ("page", "complaint"),
    [
        ("See [the guide](no-such-page.md).", "no-such-page.md"),
        ("See [`Thing`][vo_gym.no_such_object].", "vo_gym.no_such_object"),
        ("See [the home page](index.md).", None),  # the control: a good link passes
    ],
)
def test_strict_settings_fail_a_broken_link_or_cross_reference(
    page: str, complaint: str | None, tmp_path: Path
) -> None:
    """mkdocs.yml's strictness and link validation, on a two-page site with one bad link."""
    yaml = pytest.importorskip("yaml")
    pytest.importorskip("mkdocs")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    assert config["strict"] is True
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Home\n\n[the other page](other.md)\n", encoding="utf-8")
    (docs / "other.md").write_text(f"# Other\n\n{page}\n", encoding="utf-8")
    keep = ("site_name", "strict", "validation", "markdown_extensions")
    small = {key: config[key] for key in keep}
    small.update(docs_dir=str(docs), site_dir=str(tmp_path / "site"), plugins=["autorefs"])
    small["nav"] = ["index.md", "other.md"]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(small), encoding="utf-8")
    env = {**os.environ, **QUIET_BANNERS}
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "-f", str(tmp_path / "mkdocs.yml")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    if complaint is None:
        assert result.returncode == 0, result.stderr[-3000:]
    else:
        assert result.returncode != 0, "a broken link passed the strict build"
        assert complaint in result.stderr


def test_site_has_a_generated_page_per_env(site: Path) -> None:
    import gymnasium as gym

    import vo_gym

    gym.register_envs(vo_gym)
    for env_id in vo_gym.ENV_IDS:
        name = env_id.split("/")[-1]
        page = (site / "envs" / name / "index.html").read_text(encoding="utf-8")
        assert env_id in page
        gif = site / "envs" / f"{name}.gif"
        assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a"), f"{gif} is not a GIF"
        assert f"{name}.gif" in page
        env = gym.make(env_id)
        assert str(env.action_space) in page
        config = env.unwrapped.config
        env.close()
        for field in dataclasses.fields(config):
            assert f"<code>{field.name}" in page, f"{env_id}: no row for {field.name}"


def test_site_has_a_generated_page_per_planner(site: Path) -> None:
    import planners

    bench = json.loads((DOCS / "results" / "latency" / "latency.json").read_text(encoding="utf-8"))
    measured = {row["planner"] for row in bench["rows"]}
    for name in planners.available():
        page = (site / "planners" / name / "index.html").read_text(encoding="utf-8")
        assert f"planners.make(&quot;{name}&quot;" in page or f'planners.make("{name}"' in page
        assert "Options" in page
        if name in measured:
            assert bench["command"] in page.replace("&quot;", '"')
            assert bench["date"] in page


def test_site_has_a_results_page_per_result_folder(site: Path) -> None:
    """Each results page shows the command, date and commit of its folder's provenance,
    and numbers read from its files (a changed file changes the page: see test_readme)."""
    results = _script("results")
    for stem, entry in results.PAGES.items():
        page = (site / "results" / stem / "index.html").read_text(encoding="utf-8")
        page = page.replace("&quot;", '"').replace("&amp;", "&")
        if not (results.RESULTS / entry.folder).is_dir():
            assert "No result is committed yet" in page
            continue
        for step in results.provenance(entry.folder):
            assert step["command"] in page and step["date"] in page, stem
            assert str(step["commit"]) in page, stem
    seed = json.loads((results.RESULTS / "seed" / "report.json").read_text(encoding="utf-8"))
    page = (site / "results" / "seed" / "index.html").read_text(encoding="utf-8")
    assert all(row["time to goal [s]"] in page for row in seed["rows"])
    crowds = (site / "results" / "crowds" / "index.html").read_text(encoding="utf-8")
    assert 'src="../crowds.png"' in crowds or "crowds.png" in crowds
    png = site / "results" / "crowds.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    layout = (site / "layout" / "index.html").read_text(encoding="utf-8")
    for module in ("vo_gym/walls.py", "vo_gym/kalman.py", "vo_gym/rvo.py", "planners/vo_tree/"):
        assert module in layout, module


def test_site_has_the_cli_reference(site: Path) -> None:
    from vo_gym.cli import build_parser

    page = (site / "cli" / "index.html").read_text(encoding="utf-8")
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for command in sub.choices:
        assert f"vo-gym {command}" in page


def test_site_renders_the_notebooks_and_the_api(site: Path) -> None:
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks
    for stem in notebooks:
        assert (site / "notebooks" / stem / "index.html").is_file()
    # executed at build time (quick mode): the pages hold the figures the cells drew
    # (mkdocs-jupyter's stylesheet embeds PNG icons as url(data:...) on every page; a
    # figure a cell drew is an <img> with a data URL)
    figure = re.compile(r'<img[^>]*src="data:image/png;base64,')
    page = (site / "notebooks" / EXECUTED_NOTEBOOK / "index.html").read_text(encoding="utf-8")
    assert figure.search(page), "the executed notebook's page shows no figure"
    cleared = (site / "notebooks" / "05_custom_scenario" / "index.html").read_text("utf-8")
    assert not figure.search(cleared)  # not executed in this build
    assert "quick mode" in (site / "notebooks" / "index.html").read_text(encoding="utf-8")
    geometry = (site / "api" / "vo_gym" / "geometry" / "index.html").read_text(encoding="utf-8")
    assert "vo_value" in geometry


# ---------------------------------------------------------------- the browser


class _Handler(http.server.SimpleHTTPRequestHandler):
    served: list[tuple[str, int]]

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        self.served.append((self.path, int(code) if str(code).isdigit() else 0))

    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def served_site(site: Path) -> Iterator[tuple[str, list[tuple[str, int]]]]:
    """The built site over HTTP on localhost: (base URL, requests served as (path, code))."""
    served: list[tuple[str, int]] = []
    handler = type("Handler", (_Handler,), {"served": served})
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(handler, directory=str(site))
    )
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", served
    finally:
        server.shutdown()
        server.server_close()


def chromium() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        message = (
            "chromium is not installed; to run this test, `make browser` installs Debian's "
            "package (needs root or sudo)"
        )
        if in_ci():
            pytest.fail(f"a required program is missing in CI (CI is set): {message}")
        pytest.skip(message)
    return path


def run_chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess[str]:
    profile.mkdir()
    return subprocess.run(
        [chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_front_page_renders_in_headless_chromium(
    served_site: tuple[str, list[tuple[str, int]]], tmp_path: Path
) -> None:
    from PIL import Image

    url, served = served_site
    png = tmp_path / "front.png"
    shot = run_chromium(
        [f"--screenshot={png}", "--window-size=1280,1400", "--virtual-time-budget=5000", url],
        tmp_path / "profile-shot",
    )
    assert png.is_file(), f"no screenshot:\n{shot.stderr[-3000:]}"
    dom = run_chromium(["--dump-dom", "--virtual-time-budget=5000", url], tmp_path / "profile-dom")
    assert dom.returncode == 0, dom.stderr[-3000:]
    html = dom.stdout
    assert re.search(r"<title>\s*vo-gym\s*</title>", html), "the page has no vo-gym title"
    text = re.sub(r"\s+", " ", re.sub(r"<[^>]+>", "", html))
    assert 'id="quick-start"' in html and "Quick start" in text
    assert "make demo" in text and "make test" in text
    for error in ("404", "Traceback", 'class="admonition error"', "Page not found"):
        assert error not in html, f"the front page shows {error!r}"
    assert ("/envs/SCurve-v1.gif", 200) in served, f"the animation was not fetched: {served}"
    assert ("/", 200) in served
    pixels = np.asarray(Image.open(png).convert("RGB"), dtype=np.float64)
    assert pixels.shape[:2] == (1400, 1280)
    assert pixels.std() > 20.0, "the screenshot is blank"
    colours = np.unique(pixels.reshape(-1, 3)[::7], axis=0)
    assert len(colours) > 50, f"the screenshot has {len(colours)} colours: nothing rendered"
    keep = os.environ.get("VO_GYM_SCREENSHOT")  # a path to keep the screenshot at, to look at
    if keep:
        shutil.copy(png, keep)


def test_site_has_the_forecast_accuracy_page(site: Path) -> None:
    doc = json.loads((DOCS / "forecast.json").read_text(encoding="utf-8"))
    page = (site / "forecast" / "index.html").read_text(encoding="utf-8")
    assert doc["command"] in page.replace("&quot;", '"')
    assert doc["date"] in page and str(doc["git_commit"]) in page
    assert (site / "forecast.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for row in doc["rows"]:
        assert f"{row['fde_3']:.3f}" in page
        assert f"<code>{row['forecaster']}</code>" in page
    # every pre-registered forecaster round's CrowdNav runs, each crowd a row of its table
    rounds = sorted((DOCS / "results").glob("crowdnav-round*/*/crowdnav.csv"))
    assert {f.parent.name for f in rounds} >= {"orca", "social-force", "visible", "people10"}
    for f in rounds:
        assert f"Round {f.parent.parent.name.removeprefix('crowdnav-round')}" in page
        assert f"holonomic, circle, {f.parent.name}" in page
