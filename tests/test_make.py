"""The Makefile and the CI script: a test command never asks for root."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _dry_run(*targets: str) -> str:
    """What ``make -n`` would run for ``targets``, with this interpreter's venv as VENV
    (so the install stamp is up to date and only the targets' own recipes show)."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    venv = Path(sys.prefix)
    done = subprocess.run(
        ["make", "-n", "-C", str(ROOT), f"VENV={venv}", f"STAMP={venv}/pyvenv.cfg", *targets],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_make_test_and_test_fast_never_call_sudo_or_apt() -> None:
    commands = _dry_run("test", "test-fast")
    assert "pytest" in commands
    for word in ("sudo", "apt-get", "apt "):
        assert word not in commands, commands


def test_ci_script_installs_chromium_as_root_before_make_test() -> None:
    script = (ROOT / ".ci" / "run").read_text()
    update = script.index("apt-get update")
    install = script.index("DEBIAN_FRONTEND=noninteractive apt-get install -y")
    assert "chromium" in script[install:].splitlines()[0]
    assert update < install < script.rindex("make test")
    assert "sudo" not in script
