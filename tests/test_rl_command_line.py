"""The command a training run records in its metadata (``command_line``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import vo_gym
from vo_gym.rl import metadata

PACKAGE = Path(vo_gym.__file__).resolve().parent


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["/opt/venv/bin/vo-gym", "train", "--seeds", "0"], "vo-gym train --seeds 0"),
        (
            [str(PACKAGE / "cli" / "__main__.py"), "train", "--out", "a b"],
            "vo-gym train --out 'a b'",
        ),
        ([str(PACKAGE / "rl" / "cli.py"), "ppo", "x"], "python -m vo_gym.rl.cli ppo x"),
        (
            ["tests/speed/bench_training.py", "--quick"],
            "python tests/speed/bench_training.py --quick",
        ),
        (
            ["/elsewhere/vo_gym/cli/__init__.py", "train"],
            "python /elsewhere/vo_gym/cli/__init__.py train",
        ),
    ],
)
def test_command_line_as_typed(
    monkeypatch: pytest.MonkeyPatch, argv: list[str], expected: str
) -> None:
    monkeypatch.setattr(sys, "argv", argv)
    assert metadata.command_line() == expected
