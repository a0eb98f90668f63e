"""The distribution: what the wheel holds, and the guard against foreign ``envs``/``planners``."""

from __future__ import annotations

import os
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


# bytes (issue 27: it was 14.9 MB, 7.2 MB of it training seeds). Of 6.00 MB at 5f2cad7,
# 5.52 MB are the shipped models (compressed) and 0.48 MB code and suites, which grow with
# every round's suite file; the models are pinned exactly by the test below, so this is a
# backstop against shipping what is not loaded, with 0.2 MB of room for the code.
WHEEL_LIMIT = 6_200_000


def _loaded_models() -> set[str]:
    """Every file ``planners.make`` reads for a shipped model of a registered id (the
    model, its metadata and its VecNormalize statistics), as wheel paths."""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the ids)
    from planners.rl import ALGOS, MODELS_DIR, POLICIES, default_model_path

    found = set()
    for env_id in (k for k in gym.registry if k.startswith("vo_gym/")):
        for algo in ALGOS:
            for policy in POLICIES:
                model = default_model_path(algo, env_id, policy)
                for path in (
                    model,
                    model.with_suffix(".json"),
                    model.with_name(f"{model.stem}_vecnormalize.pkl"),
                ):
                    if path.is_file():
                        found.add(f"planners/models/{path.relative_to(MODELS_DIR)}")
    from planners.sarl.policy import default_model_path as sarl_model

    for kinematics in ("holonomic", "gbm"):  # planners.make("sarl", env), by robot model
        for path in (sarl_model(kinematics), sarl_model(kinematics).with_suffix(".json")):
            if path.is_file():
                found.add(f"planners/models/{path.relative_to(MODELS_DIR)}")
    return found


def test_wheel_is_small_and_ships_only_the_models_planners_make_loads(wheel):
    size = Path(wheel.filename).stat().st_size
    assert size <= WHEEL_LIMIT, f"the wheel is {size / 1e6:.2f} MB (limit {WHEEL_LIMIT / 1e6} MB)"
    models = {n for n in wheel.namelist() if n.startswith("planners/models/")}
    loaded = _loaded_models()
    assert any(m.endswith(".zip") for m in loaded)
    assert models == loaded | {"planners/models/README.md"}, sorted(models ^ loaded)


def test_the_training_seeds_stay_in_the_repository_and_load_from_a_checkout(wheel):
    import planners
    from planners.rl import MODELS_DIR, model_file
    from vo_gym.evaluation.suite import load_suite

    paths = [p.options["path"] for p in load_suite("rl-baselines").planners if "path" in p.options]
    assert paths and all(p.startswith("shipped:runs/") for p in paths)
    assert all(model_file(p).is_file() for p in paths)  # the checkout has them
    assert not any(n.startswith("planners/models/runs/") for n in wheel.namelist())
    assert MODELS_DIR.is_relative_to(ROOT)  # this test runs on a checkout
    env = __import__("gymnasium").make("vo_gym/SCurve-v1")
    planners.make("ppo", env, path=paths[0])  # loads in a checkout
    env.close()


def test_the_rl_baselines_suite_from_a_wheel_install_fails_with_one_clear_line(
    wheel, tmp_path: Path
):
    site = tmp_path / "site"
    wheel.extractall(site)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "vo_gym.cli", "benchmark", "run", "rl-baselines", "-n", "1",
         "--out", str(out)],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
        env={**os.environ, "PYTHONPATH": str(site)},
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert f"{site / 'planners' / 'models'} has no runs/" in done.stderr  # the wheel's copy
    assert "kept in the vo-gym repository" in done.stderr and "pip install -e" in done.stderr
    assert not out.exists()


def test_wheel_metadata_declares_license_urls_and_extras(wheel):
    (meta_name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    meta = wheel.read(meta_name).decode()
    assert "License-Expression: MIT" in meta
    assert "Robot Framework" not in meta
    assert "Project-URL: Changelog" in meta
    for extra in ("rl", "viz", "video", "notebooks", "dev"):
        assert f"Provides-Extra: {extra}" in meta
