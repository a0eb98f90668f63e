"""The distribution: what the wheel holds, and the guard against foreign ``envs``/``planners``."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _import_vo_gym_with(tmp_path: Path, name: str, init_text: str) -> subprocess.CompletedProcess:
    """Run ``import vo_gym`` in a fresh interpreter where ``name`` resolves to a fake package."""
    fake = tmp_path / name
    fake.mkdir()
    (fake / "__init__.py").write_text(init_text)
    code = "import sys; sys.path.insert(0, sys.argv[1]); import vo_gym"
    return subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )


@pytest.mark.parametrize("name", ["envs", "planners"])
def test_import_vo_gym_names_a_foreign_sibling_package(tmp_path, name):
    done = _import_vo_gym_with(tmp_path, name, '"""Someone else\'s package."""\n')
    assert done.returncode != 0
    assert "ImportError" in done.stderr
    assert f"the {name!r} package found at" in done.stderr
    assert f"pip uninstall {name}" in done.stderr


def test_import_vo_gym_accepts_its_own_siblings():
    done = subprocess.run(
        [sys.executable, "-c", "import vo_gym, envs, planners; print(envs.__distribution__)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "vo-gym"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    out = tmp_path_factory.mktemp("wheel")
    # setuptools builds inside its source tree (build/, *.egg-info): build from a copy.
    src = tmp_path_factory.mktemp("src") / "vo-gym"
    ignore = shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".*_cache", "results"
    )
    shutil.copytree(ROOT, src, ignore=ignore)
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    subprocess.run(
        [*command, "-q", "-w", str(out), str(src)],
        cwd=src,
        check=True,
        timeout=600,
        capture_output=True,
    )
    (path,) = out.glob("vo_gym-*.whl")
    return zipfile.ZipFile(path)


def test_wheel_holds_the_three_typed_packages_and_the_license(wheel):
    names = set(wheel.namelist())
    for pkg in ("vo_gym", "envs", "planners"):
        assert f"{pkg}/__init__.py" in names
        assert f"{pkg}/py.typed" in names
    assert any(
        n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names
    ), sorted(n for n in names if "dist-info" in n)
    assert not any(n.startswith("tests/") for n in names)
    assert any(n.startswith("planners/models/") and n.endswith(".zip") for n in names)
    # the rl-baselines suite's models (every training seed's) are in the wheel too
    import vo_gym.evaluation.suite as suites

    models = [
        f"planners/models/{p.options['path'].removeprefix('shipped:')}"
        for p in suites.load_suite("rl-baselines").planners
        if "path" in p.options
    ]
    assert models and all(m in names for m in models), sorted(set(models) - names)
    assert all(m.replace(".zip", "_vecnormalize.pkl") in names for m in models)


def test_wheel_metadata_declares_license_urls_and_extras(wheel):
    (meta_name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    meta = wheel.read(meta_name).decode()
    assert "License-Expression: MIT" in meta
    assert "Robot Framework" not in meta
    assert "Project-URL: Changelog" in meta
    for extra in ("rl", "viz", "video", "notebooks", "dev"):
        assert f"Provides-Extra: {extra}" in meta
