"""Every notebook under notebooks/ runs top to bottom in quick mode (VO_GYM_QUICK=1).

Each notebook is executed with nbclient in a fresh kernel whose environment has
``VO_GYM_QUICK=1``, with a per-cell timeout, from the notebooks directory. A cell that
raises fails the test with the cell's source and the kernel's traceback. The kernel
runs the interpreter running the tests (``sys.executable``), so the notebooks see the
same installed packages.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from nbclient.exceptions import CellExecutionError  # noqa: E402

NOTEBOOKS_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
CELL_TIMEOUT = 300  # [s] per cell, far above what a quick-mode cell takes
KERNEL_NAME = "vo-gym-test-python3"
_ANSI = re.compile(r"\x1b\[[0-9;]*m")  # colour codes in the kernel's tracebacks

pytestmark = pytest.mark.notebooks


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private Jupyter data dir holding a kernelspec that runs ``sys.executable``.

    jupyter_client already maps the stock "python3" spec's bare ``python`` to
    ``sys.executable``, but a user-level "python3" spec with an absolute interpreter path
    would take precedence over it; this one is pinned to the interpreter (and so the
    virtualenv) running the tests.
    """
    root = tmp_path_factory.mktemp("jupyter")
    spec_dir = root / "kernels" / KERNEL_NAME
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "vo-gym tests",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    return root


def test_notebooks_exist() -> None:
    names = [p.name for p in NOTEBOOKS]
    assert names == [
        "01_quickstart.ipynb",
        "02_seed_experiment.ipynb",
        "03_prediction_horizon.ipynb",
        "04_rl_vs_planners.ipynb",
        "05_custom_scenario.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    with_outputs = [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and (c.outputs or c.execution_count)
    ]
    assert with_outputs == [], f"{path.name}: clear the outputs of cells {with_outputs}"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_quick_mode(
    path: Path, kernel_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The kernel inherits this process's environment: quick mode, scratch files (the
    # notebooks' tempfile directories) under pytest's tmp_path, and the pinned
    # kernelspec found through JUPYTER_PATH.
    monkeypatch.setenv("VO_GYM_QUICK", "1")
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    search = [str(kernel_dir), *filter(None, os.environ.get("JUPYTER_PATH", "").split(os.pathsep))]
    monkeypatch.setenv("JUPYTER_PATH", os.pathsep.join(search))
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name=KERNEL_NAME,
        resources={"metadata": {"path": str(NOTEBOOKS_DIR)}},
    )
    failure = None
    try:
        client.execute()
    except CellExecutionError as exc:
        failure = _ANSI.sub("", str(exc))
    if failure is not None:
        pytest.fail(f"{path.name}: a cell raised\n{failure}", pytrace=False)
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.outputs
        if o.get("output_type") == "error"
    ]
    assert errors == [], f"{path.name}: error outputs {[e.get('ename') for e in errors]}"
    executed = [c for c in nb.cells if c.cell_type == "code"]
    assert executed and all(c.execution_count for c in executed), "not every cell ran"
