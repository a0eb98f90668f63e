"""The README: short, its generated blocks equal to what the code and the result files
give, and no notebook or hand-written page that types a result number in."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SCRIPTS = ROOT / "docs" / "scripts"
MAX_LINES = 200


def _script(name: str) -> ModuleType:
    key = f"vo_gym_docs_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, SCRIPTS / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


@pytest.fixture(scope="module")
def generator() -> ModuleType:
    return _script("readme_results")


def test_readme_is_short_and_keeps_the_two_commands() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES
    assert "make demo" in text and "make test" in text
    assert re.search(r"^pip install vo-gym", text, re.M), "no pip install line"


def test_readme_blocks_match_the_code_and_the_result_files(generator: ModuleType) -> None:
    text = README.read_text(encoding="utf-8")
    assert generator.rewrite(text) == text, (
        "README.md's generated blocks drifted: run python docs/scripts/readme_results.py"
    )


def test_a_changed_result_file_changes_the_readme(
    generator: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The drift check can fail: a result file with another number gives another block."""
    results = generator.results
    copy = tmp_path / "results"
    shutil.copytree(results.RESULTS, copy)
    csv_path = copy / "crowdnav" / "crowdnav.csv"
    rows = csv_path.read_text(encoding="utf-8").splitlines()
    header = rows[0].split(",")
    at = header.index("success")
    for i, row in enumerate(rows[1:], 1):
        cells = row.split(",")
        if cells[header.index("planner")] == "vo-mpc":
            cells[at] = "0.123"
            rows[i] = ",".join(cells)
    csv_path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    monkeypatch.setattr(results, "RESULTS", copy)
    text = README.read_text(encoding="utf-8")
    changed = generator.rewrite(text)
    assert changed != text
    assert "| 0.123 |" in changed


def test_the_readme_numbers_come_from_the_files(generator: ModuleType) -> None:
    """Each VO and VO-MPC number of the headline block is in the result folder it links to
    (the agent's column is a mean over its seeds' rows, checked by the rewrite above)."""
    text = README.read_text(encoding="utf-8")
    block = text.split("<!-- begin results")[1].split("<!-- end results -->")[0]
    folders = re.findall(r"\]\(docs/results/([\w-]+)/\)", block)
    assert set(folders) >= {"seed", "crowdnav", "rl-baselines"}
    results = generator.results
    sources = {}
    for f in set(folders):
        files = [p for p in (results.RESULTS / f).iterdir() if p.suffix in (".json", ".csv")]
        sources[f] = " ".join(p.read_text(encoding="utf-8") for p in files)
    seeds = json.loads((results.RESULTS / "seed" / "report.json").read_text(encoding="utf-8"))
    assert seeds["rows"][1]["success"] in block  # the seed table's cells, as written
    lines = [line for line in block.splitlines() if line.startswith("| ") and "---" not in line]
    for line in lines[1:]:  # the rows under the header
        folder = re.search(r"docs/results/([\w-]+)/", line)
        assert folder, line
        planners = " ".join(line.split("|")[2:4])  # VO and VO-MPC; the agent's is a mean
        for number in re.findall(r"\b\d+\.\d{3}\b", planners):  # 0.928: a rate, 3 digits
            value = float(number)
            found = re.findall(r"\d+\.\d+", sources[folder[1]])
            assert any(abs(float(x) - value) < 5e-4 for x in found), (number, folder[1])


HAND_NUMBER = re.compile(r"(?<![\w.])0\.\d{3}(?!\d)")
"""A rate written to three digits (0.928): what a result file holds, not a parameter."""


def _headline_numbers(generator: ModuleType) -> set[str]:
    text = README.read_text(encoding="utf-8")
    block = text.split("<!-- begin results")[1].split("<!-- end results -->")[0]
    times = {t for t in re.findall(r"\b\d+\.\d\d\b", block) if float(t) >= 1.0}  # 9.62 s
    return set(HAND_NUMBER.findall(block)) | times


def test_no_notebook_types_a_result_number(generator: ModuleType) -> None:
    numbers = _headline_numbers(generator)
    assert numbers, "the headline block has no numbers to look for"
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        for i, cell in enumerate(cells):
            source = "".join(cell["source"])
            typed = {n for n in numbers if re.search(rf"(?<![\d.]){re.escape(n)}(?!\d)", source)}
            assert not typed, f"{path.name} cell {i} types {sorted(typed)}: read the result file"


def test_no_hand_written_page_types_a_result_number(generator: ModuleType) -> None:
    """The guide, tutorials and front pages carry no headline number (the research log is
    the labelled archive of hand-typed measurements)."""
    numbers = _headline_numbers(generator)
    pages = [
        *(ROOT / "docs").glob("*.md"),
        *(ROOT / "docs" / "guide").glob("*.md"),
        *(ROOT / "docs" / "tutorials").glob("*.md"),
        ROOT / "notebooks" / "README.md",
    ]
    for page in pages:
        if page.name == "research-log.md":
            continue
        text = page.read_text(encoding="utf-8")
        # a block between <!-- name:begin --> and <!-- name:end --> is generated from its
        # result file (docs/scripts/crowd_tables.py; tests/test_crowd.py checks it)
        text = re.sub(r"<!-- (\S+):begin -->.*?<!-- \1:end -->", "", text, flags=re.S)
        typed = {n for n in numbers if re.search(rf"(?<![\d.]){re.escape(n)}(?!\d)", text)}
        assert not typed, f"{page.relative_to(ROOT)} types {sorted(typed)}"


PERFORMANCE = ROOT / "docs" / "performance.md"
MEASURED = re.compile(r"\d[\d,.]*\s*(?:steps/s|ms|µs|MiB|×|%)")
"""A figure with a unit of what the benchmarks measure (35,232 steps/s, 0.12 ms, 3.9×)."""


def test_performance_blocks_match_the_result_files() -> None:
    """docs/performance.md's blocks are what docs/scripts/performance_tables.py renders from
    the committed result files."""
    tables = _script("performance_tables")
    text = PERFORMANCE.read_text(encoding="utf-8")
    for name in tables.BLOCKS:
        assert tables.block(text, name) == tables.render(name), (
            f"docs/performance.md's {name} block drifted: run"
            " python docs/scripts/performance_tables.py --write"
        )


def test_a_changed_result_file_changes_a_performance_block(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    tables = _script("performance_tables")
    copy = tmp_path / "results"
    shutil.copytree(tables.results.RESULTS, copy)
    path = copy / "vector" / "vector.json"
    bench = json.loads(path.read_text(encoding="utf-8"))
    bench["throughput"]["rows"][-1]["native"] = 123456.0
    path.write_text(json.dumps(bench), encoding="utf-8")
    before = tables.render("vector")
    monkeypatch.setattr(tables.results, "RESULTS", copy)
    after = tables.render("vector")
    assert after != before
    assert "| 123,456 |" in after


def test_performance_page_types_no_measured_figure() -> None:
    """Outside its generated blocks (and the targets of issue #15, which are requirements)
    docs/performance.md names commands, not figures."""
    text = PERFORMANCE.read_text(encoding="utf-8")
    text = re.sub(r"<!-- (\S+):begin -->.*?<!-- \1:end -->", "", text, flags=re.S)
    text = text.split("## The targets of issue #15")[0]
    assert not MEASURED.findall(text)


def test_citation_file_is_cff_1_2_0_and_matches_the_package() -> None:
    yaml = pytest.importorskip("yaml")
    import vo_gym

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    # the keys CFF 1.2.0 requires, with their types
    assert cff["cff-version"] == "1.2.0"
    assert isinstance(cff["message"], str) and cff["message"]
    assert isinstance(cff["title"], str) and cff["title"]
    assert cff["authors"] and all("name" in a or "family-names" in a for a in cff["authors"])
    assert cff["type"] in ("software", "dataset")
    assert str(cff["version"]) == vo_gym.__version__
    assert cff["license"] == "MIT" and "MIT License" in (ROOT / "LICENSE").read_text()
    for ref in cff.get("references", []):
        assert {"type", "title", "authors"} <= set(ref)


def test_contributing_names_the_commands_it_asks_for() -> None:
    text = (ROOT / "CONTRIBUTING.md").read_text(encoding="utf-8")
    for command in (
        "make test",
        "make lint",
        "tests/studies/fingerprints.py --write",
        "tests/studies/fingerprints.py --check",
        "vo-gym benchmark run",
        "python docs/scripts/readme_results.py",
        "python docs/scripts/performance_tables.py --write",
    ):
        assert command in text, command
    for tutorial in ("docs/tutorials/add-scenario.md", "docs/tutorials/add-planner.md"):
        assert tutorial in text and (ROOT / tutorial).is_file()


def test_a_learned_planners_seed_rows_become_one_mean_row(generator: ModuleType) -> None:
    results = generator.results
    row = results.CrowdRow
    rows = [
        row("circle_crossing", "vo", 500, 1.0, 0.0, 0.0, 9.0, 0.3),
        row("circle_crossing", "sarl-seed0", 500, 0.9, 0.1, 0.0, 10.0, 0.1),
        row("circle_crossing", "sarl-seed2", 400, 0.8, 0.1, 0.1, 12.0, 0.2),
        row("square_crossing", "sarl-seed0", 500, 0.5, 0.5, 0.0, 8.0, 0.0),
    ]
    out = {(r.scene, r.planner): r for r in results._seed_means(rows)}
    assert out[("circle_crossing", "vo")] == rows[0]
    mean = out[("circle_crossing", "sarl (2 seeds)")]
    assert (mean.cases, mean.nav_time) == (400, 11.0) and abs(mean.success - 0.85) < 1e-12
    assert abs(mean.success_std - 0.0707107) < 1e-6
    alone = out[("square_crossing", "sarl (1 seeds)")]
    assert alone.success == 0.5 and alone.success_std is None
